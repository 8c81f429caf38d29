//! The only module that speaks MAVLink: one owned UDP socket per link with
#![allow(deprecated)] // SET_MODE and PING are deprecated but clients still send them
//! a peer table (every client that sends is answered at its own address,
//! several at once), inbound handling and outbound telemetry streams.

pub mod codec;
pub mod command;
pub mod frame;
pub mod geo;
pub mod ids;
pub mod items;
mod logs;
pub mod mission;
pub mod modes;
pub mod params;
pub mod peers;
pub mod setpoint;
pub mod signing;
pub mod telemetry;

use crate::service::params::{ParamError, PARAMS};
use crate::service::SimHandle;
use codec::{AckResult, Action, Home, STREAMS};
use mavlink::dialects::common::*;
use mavlink::{MAVLinkMessageRaw, MavlinkVersion, Message, MessageData};

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

/// Parameter-list downloads served at once per link; more are dropped
/// (the client retries), so a flood of requests costs a bounded queue.
const MAX_PARAM_JOBS: usize = 8;
/// PARAM_VALUEs sent per job per 5 ms telemetry tick (400 per second): a
/// request datagram is answered over time, not in one burst.
const PARAMS_PER_TICK: usize = 2;

/// A PARAM_REQUEST_LIST being answered.
struct ParamJob {
    to: SocketAddr,
    values: Vec<crate::service::params::ParamValue>,
    next: usize,
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    id: u32,
    /// None: disabled
    period: Option<Duration>,
    default: Option<Duration>,
    next: Instant,
}

struct LinkState {
    peers: peers::PeerTable,
    streams: Vec<Stream>,
    param_jobs: Vec<ParamJob>,
    log_jobs: Vec<logs::LogJob>,
    /// the parameter values last seen (None: not yet): a change made
    /// elsewhere (another link, the dashboard, a fault) goes out as
    /// PARAM_VALUE, as PX4 announces every change
    params_seen: Option<Arc<Vec<crate::service::params::ParamValue>>>,
    /// values this link's own PARAM_SET already echoed
    params_echoed: Vec<(&'static str, f64)>,
}

/// Counters of one link.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub rx_frames: AtomicU64,
    pub rx_bad: AtomicU64,
    /// frames refused by signing
    pub rx_unauthenticated: AtomicU64,
    /// state-changing frames from a system id outside `command_sysids`
    pub rx_filtered: AtomicU64,
    /// PARAM_REQUEST_LISTs coalesced with one in progress or dropped
    pub param_lists_coalesced: AtomicU64,
    pub tx_errors: AtomicU64,
}

/// One MAVLink link: a UDP socket, its peers and streams.
pub struct Link {
    name: &'static str,
    sock: Arc<UdpSocket>,
    default_target: Option<SocketAddr>,
    sysid: u8,
    compid: u8,
    home: Home,
    seq: AtomicU8,
    state: Mutex<LinkState>,
    upload: Mutex<Option<mission::Upload>>,
    max_alt: f64,
    /// MAVLink 2 signing of this link (None: unsigned)
    signing: Option<signing::Signer>,
    /// system ids obeyed for state-changing messages (empty: all)
    command_sysids: Vec<u8>,
    autopilot: MavAutopilot,
    /// when a ground-station heartbeat was last passed to the simulation
    last_gcs_forward: Mutex<Option<Instant>>,
    /// the vehicle's flight log: every frame in and out is recorded
    tlog: Option<Arc<crate::tlog::Tlog>>,
    /// on a lockstep clock: how the link keeps step (None: the wall clock)
    lockstep: Option<LinkLockstep>,
    pub stats: LinkStats,
}

/// SYSTEM_TIME's Unix time at simulated time zero on a lockstep clock
/// (2026-01-01T00:00:00Z) [us].
pub const LOCKSTEP_EPOCH_US: u64 = 1_767_225_600_000_000;

/// A link's part of a lockstep clock ([`crate::service::Lockstep`]).
pub struct LinkLockstep {
    /// the tick this link has handled
    pub handled: Arc<std::sync::atomic::AtomicU64>,
    /// the tick the clock asks the links to handle
    pub settle: tokio::sync::watch::Receiver<u64>,
    /// simulated time zero of the stream schedules
    base: Instant,
    /// simulated time as an instant (base + simulated seconds)
    now: Mutex<Instant>,
}

impl LinkLockstep {
    pub fn new(clock: &crate::service::Lockstep) -> LinkLockstep {
        let (handled, settle) = clock.register_link();
        let base = Instant::now();
        LinkLockstep {
            handled,
            settle,
            base,
            now: Mutex::new(base),
        }
    }
}

/// Where a link listens and whom it obeys.
pub struct LinkConfig {
    pub name: &'static str,
    pub default_target: Option<SocketAddr>,
    pub sysid: u8,
    pub compid: u8,
    pub home: Home,
    pub max_alt_m: f64,
    pub signing: Option<signing::Signer>,
    pub command_sysids: Vec<u8>,
    pub autopilot: crate::config::Autopilot,
    pub tlog: Option<Arc<crate::tlog::Tlog>>,
    pub lockstep: Option<LinkLockstep>,
}

fn period(hz: f64) -> Option<Duration> {
    (hz > 0.0).then(|| Duration::from_secs_f64(1.0 / hz))
}

impl Link {
    pub fn new(sock: UdpSocket, c: LinkConfig) -> Arc<Link> {
        let now = c
            .lockstep
            .as_ref()
            .map(|l| l.base)
            .unwrap_or_else(Instant::now);
        let streams = STREAMS
            .iter()
            .map(|(id, hz)| Stream {
                id: *id,
                period: period(*hz),
                default: period(*hz),
                next: now,
            })
            .collect();
        Arc::new(Link {
            name: c.name,
            sock: Arc::new(sock),
            default_target: c.default_target,
            sysid: c.sysid,
            compid: c.compid,
            home: c.home,
            seq: AtomicU8::new(0),
            state: Mutex::new(LinkState {
                peers: peers::PeerTable::default(),
                streams,
                param_jobs: Vec::new(),
                log_jobs: Vec::new(),
                params_seen: None,
                params_echoed: Vec::new(),
            }),
            upload: Mutex::new(None),
            max_alt: c.max_alt_m,
            signing: c.signing,
            command_sysids: c.command_sysids,
            autopilot: match c.autopilot {
                crate::config::Autopilot::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
                crate::config::Autopilot::Generic => MavAutopilot::MAV_AUTOPILOT_GENERIC,
            },
            last_gcs_forward: Mutex::new(None),
            tlog: c.tlog,
            stats: LinkStats::default(),
            lockstep: c.lockstep,
        })
    }

    /// Runs the link on its own thread with a single-threaded runtime (its
    /// receive and telemetry loops) until `stop` turns true. A link per
    /// thread keeps a flood on one link from delaying the other: the
    /// operating system, not one shared pool of workers, shares the CPU.
    pub fn spawn_thread(
        sock: std::net::UdpSocket,
        cfg: LinkConfig,
        sim: SimHandle,
        mut stop: tokio::sync::watch::Receiver<bool>,
    ) -> std::io::Result<std::thread::JoinHandle<()>> {
        let name = cfg.name;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        std::thread::Builder::new()
            .name(format!("link-{name}"))
            .spawn(move || {
                rt.block_on(async move {
                    let sock = match UdpSocket::from_std(sock) {
                        Ok(s) => s,
                        Err(e) => {
                            tracing::error!(link = name, error = %e, "cannot register the socket");
                            return;
                        }
                    };
                    let link = Link::new(sock, cfg);
                    tokio::select! {
                        _ = link.clone().run(sim) => {}
                        _ = stop.wait_for(|s| *s) => {}
                    }
                })
            })
    }

    /// Runs several links on one thread (a fleet's: one runtime serves
    /// every vehicle's links) until `stop` turns true.
    pub fn spawn_group(
        links: Vec<(std::net::UdpSocket, LinkConfig, SimHandle)>,
        mut stop: tokio::sync::watch::Receiver<bool>,
    ) -> std::io::Result<std::thread::JoinHandle<()>> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        std::thread::Builder::new()
            .name("links".into())
            .spawn(move || {
                let local = tokio::task::LocalSet::new();
                local.block_on(&rt, async move {
                    let mut tasks = Vec::new();
                    for (sock, cfg, sim) in links {
                        let name = cfg.name;
                        match UdpSocket::from_std(sock) {
                            Ok(s) => {
                                let link = Link::new(s, cfg);
                                tasks.push(tokio::task::spawn_local(link.run(sim)));
                            }
                            Err(e) => {
                                tracing::error!(link = name, error = %e, "cannot register the socket")
                            }
                        }
                    }
                    let _ = stop.wait_for(|s| *s).await;
                    for t in tasks {
                        t.abort();
                    }
                })
            })
    }

    /// The link's receive loop and its telemetry (wall or lockstep).
    async fn run(self: Arc<Self>, sim: SimHandle) {
        if self.lockstep.is_some() {
            tokio::select! {
                _ = self.clone().recv_loop(sim.clone()) => {}
                _ = self.clone().lockstep_telemetry_loop(sim) => {}
            }
        } else {
            tokio::select! {
                _ = self.clone().recv_loop(sim.clone()) => {}
                _ = self.clone().telemetry_loop(sim) => {}
            }
        }
    }

    fn lock_upload(&self) -> std::sync::MutexGuard<'_, Option<mission::Upload>> {
        match self.upload.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        }
    }

    pub(crate) fn next_seq(&self) -> u8 {
        self.seq.fetch_add(1, Ordering::Relaxed)
    }

    /// Telemetry message(s) `id` for a snapshot; SYSTEM_TIME carries the
    /// host's Unix time (the only wall-clock value on the wire).
    fn messages(&self, id: u32, snap: &crate::sim::vehicle::Snapshot) -> Vec<MavMessage> {
        if id == SYSTEM_TIME_DATA::ID {
            // on a lockstep clock a fixed epoch plus simulated time, so that
            // two runs send the same bytes
            let unix_us = if self.lockstep.is_some() {
                LOCKSTEP_EPOCH_US + (snap.time_s * 1e6) as u64
            } else {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_micros() as u64)
                    .unwrap_or(0)
            };
            return vec![codec::system_time(snap, unix_us)];
        }
        codec::telemetry(id, snap, &self.home, &self.ident())
    }

    /// One outgoing frame (recorded in the flight log once, however many
    /// peers it goes to).
    fn encode(&self, m: &MavMessage) -> Vec<u8> {
        let f = codec::encode_signed(
            self.next_seq(),
            self.sysid,
            self.compid,
            m,
            self.signing.as_ref(),
        );
        self.record(&f);
        f
    }

    /// Signs a hand-built frame when this link signs (and records it).
    pub(crate) fn finish(&self, frame: Vec<u8>) -> Vec<u8> {
        let f = match &self.signing {
            Some(s) => s.sign_bytes(&frame, signing::wall_timestamp()),
            None => frame,
        };
        self.record(&f);
        f
    }

    fn record(&self, frame: &[u8]) {
        if let Some(t) = &self.tlog {
            t.record(frame);
        }
    }

    fn ident(&self) -> codec::Identity {
        codec::Identity {
            sysid: self.sysid,
            autopilot: self.autopilot,
        }
    }

    fn lock_state(&self) -> std::sync::MutexGuard<'_, LinkState> {
        match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        }
    }

    /// Whether `sysid` may change the vehicle's state (`command_sysids`).
    fn obeys(&self, sysid: u8) -> bool {
        self.command_sysids.is_empty() || self.command_sysids.contains(&sysid)
    }

    fn filtered(&self, msgid: u32, sysid: u8) {
        let n = self.stats.rx_filtered.fetch_add(1, Ordering::Relaxed) + 1;
        tracing::debug!(
            link = self.name,
            msgid,
            sysid,
            rx_filtered = n,
            "sender not in command_sysids"
        );
    }

    /// Counts and skips a bad input frame.
    fn bad_frame(&self, why: &str) {
        let bad = self.stats.rx_bad.fetch_add(1, Ordering::Relaxed) + 1;
        let good = self.stats.rx_frames.load(Ordering::Relaxed);
        tracing::debug!(
            link = self.name,
            rx_bad = bad,
            rx_frames = good,
            why,
            "bad frame skipped"
        );
    }

    pub(crate) async fn send_to(&self, bytes: &[u8], to: SocketAddr) {
        if self.sock.send_to(bytes, to).await.is_err() {
            let n = self.stats.tx_errors.fetch_add(1, Ordering::Relaxed) + 1;
            tracing::debug!(link = self.name, %to, tx_errors = n, "send failed");
        }
    }

    pub(crate) async fn reply(&self, m: &MavMessage, to: SocketAddr) {
        let b = self.encode(m);
        self.send_to(&b, to).await;
    }

    /// Where message `id` is streamed: identified peers (HEARTBEAT: every
    /// peer) and the default target.
    fn targets(&self, id: u32) -> Vec<SocketAddr> {
        let mut v = self
            .lock_state()
            .peers
            .targets(Instant::now(), id == HEARTBEAT_DATA::ID);
        if let Some(d) = self.default_target {
            if !v.contains(&d) {
                v.push(d);
            }
        }
        v
    }

    async fn broadcast(&self, m: &MavMessage) {
        let b = self.encode(m);
        for t in self.targets(m.message_id()) {
            self.send_to(&b, t).await;
        }
    }

    /// The link's clock for stream schedules: the wall clock, or on a
    /// lockstep clock the simulated time since the link started.
    fn clock_now(&self) -> Instant {
        match &self.lockstep {
            Some(l) => match l.now.lock() {
                Ok(n) => *n,
                Err(p) => *p.into_inner(),
            },
            None => Instant::now(),
        }
    }

    /// One event of the simulation on the wire: MISSION_ITEM_REACHED (with
    /// MISSION_CURRENT) and the STATUSTEXT chunks.
    async fn send_event(&self, sim: &SimHandle, e: crate::sim::vehicle::Event) {
        if let Some(seq) = e.reached {
            let m = MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq });
            self.broadcast(&m).await;
            let s = sim.snapshot();
            for m in codec::telemetry(MISSION_CURRENT_DATA::ID, &s, &self.home, &self.ident()) {
                self.broadcast(&m).await;
            }
        }
        if e.text.is_empty() {
            return;
        }
        for m in codec::statustext(e.severity, &e.text) {
            self.broadcast(&m).await;
        }
    }

    /// What is due at `now`: state changes at once, retries, parameter and
    /// log downloads, and the streams whose period has come.
    async fn telemetry_step(
        &self,
        sim: &SimHandle,
        now: Instant,
        last_state: &mut Option<(
            bool,
            crate::sim::vehicle::FlightMode,
            crate::sim::vehicle::LandedState,
        )>,
    ) {
        // state changes (arming, mode, landed state) go out at once, not at
        // the next 1 Hz slot
        let s = sim.snapshot();
        let state = (s.armed, s.mode, s.landed);
        if last_state.is_some_and(|l| l != state) {
            for id in [HEARTBEAT_DATA::ID, EXTENDED_SYS_STATE_DATA::ID] {
                for m in codec::telemetry(id, &s, &self.home, &self.ident()) {
                    self.broadcast(&m).await;
                }
            }
        }
        *last_state = Some(state);
        for p in self.params_changed(sim) {
            self.broadcast(&codec::param_value_msg(&p)).await;
        }
        self.mission_retry().await;
        self.param_jobs_tick().await;
        self.log_jobs_tick().await;
        let due: Vec<u32> = {
            let mut st = self.lock_state();
            st.streams
                .iter_mut()
                .filter_map(|s| {
                    let p = s.period?;
                    if now >= s.next {
                        s.next = if now.duration_since(s.next) > p {
                            now + p
                        } else {
                            s.next + p
                        };
                        Some(s.id)
                    } else {
                        None
                    }
                })
                .collect()
        };
        if due.is_empty() {
            return;
        }
        for id in due {
            for m in self.messages(id, &s) {
                self.broadcast(&m).await;
            }
        }
    }

    /// Telemetry on the wall clock: every 5 ms, and each event at once.
    async fn telemetry_loop(self: Arc<Self>, sim: SimHandle) {
        let mut events = sim.events.subscribe();
        let mut tick = tokio::time::interval(Duration::from_millis(5));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut last_state = None;
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    self.telemetry_step(&sim, Instant::now(), &mut last_state).await;
                }
                ev = events.recv() => {
                    match ev {
                        Ok(e) => self.send_event(&sim, e).await,
                        Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                        Err(_) => break,
                    }
                }
            }
        }
    }

    /// Telemetry on a lockstep clock: each time the clock has moved, the
    /// events of the steps taken, then what is due at the new simulated
    /// time; then the link reports the tick handled. Nothing is sent in
    /// between but answers to requests.
    async fn lockstep_telemetry_loop(self: Arc<Self>, sim: SimHandle) {
        let Some(l) = &self.lockstep else { return };
        let (handled, mut settle) = (l.handled.clone(), l.settle.clone());
        let base = l.base;
        let mut events = sim.events.subscribe();
        let mut last_state = None;
        while settle.changed().await.is_ok() {
            let target = *settle.borrow_and_update();
            loop {
                match events.try_recv() {
                    Ok(e) => self.send_event(&sim, e).await,
                    Err(tokio::sync::broadcast::error::TryRecvError::Lagged(_)) => continue,
                    Err(_) => break,
                }
            }
            let now = base + Duration::from_secs_f64(sim.snapshot().time_s.max(0.0));
            if let Ok(mut n) = l.now.lock() {
                *n = now;
            }
            self.telemetry_step(&sim, now, &mut last_state).await;
            handled.store(target, Ordering::Release);
        }
    }

    async fn recv_loop(self: Arc<Self>, sim: SimHandle) {
        let mut buf = vec![0u8; 65_536];
        loop {
            let (n, from) = match self.sock.recv_from(&mut buf).await {
                Ok(x) => x,
                Err(e) => {
                    // ICMP port-unreachable from a silent default target
                    // surfaces here on Linux: not fatal.
                    tracing::debug!(link = self.name, error = %e, "recv error");
                    tokio::time::sleep(Duration::from_millis(1)).await;
                    continue;
                }
            };
            let frames = self.decode_datagram(&buf[..n]);
            if frames.is_empty() {
                continue;
            }
            let identified = frames
                .iter()
                .any(|f| f.message_id() == HEARTBEAT_DATA::ID && peers::identifies(f.payload()));
            self.lock_state()
                .peers
                .heard(from, identified, Instant::now());
            for raw in frames {
                self.stats.rx_frames.fetch_add(1, Ordering::Relaxed);
                self.record(match &raw {
                    MAVLinkMessageRaw::V1(m) => m.raw_bytes(),
                    MAVLinkMessageRaw::V2(m) => m.raw_bytes(),
                });
                self.handle_frame(&sim, &raw, from).await;
            }
        }
    }

    /// The frames of one datagram that pass CRC and, on a signed link, the
    /// signature checks (at most 64 per datagram); refusals are counted.
    fn decode_datagram(&self, bytes: &[u8]) -> Vec<MAVLinkMessageRaw> {
        let mut frames = Vec::new();
        let mut any = false;
        let mut r = mavlink::MavlinkReader::new(bytes);
        let now = self.signing.as_ref().map(|_| signing::wall_timestamp());
        for _ in 0..64 {
            match r.read_any_raw_message::<MavMessage>() {
                Ok(raw) => {
                    any = true;
                    match (&self.signing, now) {
                        (Some(s), Some(now)) => match s.verify(&raw, now) {
                            Ok(()) => frames.push(raw),
                            Err(e) => {
                                let n = self
                                    .stats
                                    .rx_unauthenticated
                                    .fetch_add(1, Ordering::Relaxed)
                                    + 1;
                                tracing::debug!(link = self.name, why = %e, rx_unauthenticated = n, "frame refused by signing");
                            }
                        },
                        _ => frames.push(raw),
                    }
                }
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(_) => self.bad_frame("undecodable frame"),
            }
        }
        if !any {
            self.bad_frame("datagram without a valid frame");
        }
        frames
    }

    fn for_us(&self, ts: u8, tc: u8) -> bool {
        (ts == 0 || ts == self.sysid) && (tc == 0 || tc == self.compid)
    }

    async fn handle_frame(&self, sim: &SimHandle, raw: &MAVLinkMessageRaw, from: SocketAddr) {
        let src_sys = raw.system_id() as u8;
        let src_comp = raw.component_id();
        let msgid = raw.message_id();
        tracing::trace!(link = self.name, msgid, src_sys, src_comp, %from, "frame in");
        let obeyed = self.obeys(src_sys);
        if msgid == COMMAND_LONG_DATA::ID || msgid == COMMAND_INT_DATA::ID {
            if let Some(c) = codec::decode_command(msgid, raw.payload()) {
                if self.for_us(c.target_system, c.target_component) {
                    if obeyed || codec::is_read_only_command(c.command) {
                        self.handle_command(sim, c, src_sys, src_comp, from).await;
                    } else {
                        self.filtered(msgid, src_sys);
                        let why = format!("system {src_sys} may not command (command_sysids)");
                        self.ack(
                            c.command,
                            (AckResult::Denied, Some(why)),
                            src_sys,
                            src_comp,
                            from,
                        )
                        .await;
                    }
                }
            }
            return;
        }
        if !obeyed && codec::is_state_changing(msgid) {
            self.filtered(msgid, src_sys);
            self.refuse_filtered(msgid, raw.payload(), src_sys, src_comp, from)
                .await;
            return;
        }
        if let Some((ts, tc, t)) = mission::raw_mission_type(msgid, raw.payload()) {
            if !mission::known_mission_type(t) {
                if self.for_us(ts, tc) {
                    let f = mission::ack_frame(
                        self.next_seq(),
                        self.sysid,
                        self.compid,
                        MavMissionResult::MAV_MISSION_UNSUPPORTED as u8,
                        t,
                        src_sys,
                        src_comp,
                        self.signing.is_some(),
                    );
                    self.send_to(&self.finish(f), from).await;
                }
                return;
            }
        }
        if msgid == MISSION_ITEM_INT_DATA::ID || msgid == MISSION_ITEM_DATA::ID {
            if let Some(it) = mission::decode_item(msgid, raw.payload()) {
                if self.for_us(it.target_system, it.target_component) {
                    self.mission_item(sim, it, from).await;
                }
            }
            return;
        }
        if msgid == HEARTBEAT_DATA::ID && raw.payload().get(4) == Some(&6) {
            // a ground station (MAV_TYPE_GCS) is alive: the data-link
            // failsafe hears of it at most twice a second, however many send
            let due = {
                let mut last = match self.last_gcs_forward.lock() {
                    Ok(g) => g,
                    Err(p) => p.into_inner(),
                };
                let now = Instant::now();
                let due = last.is_none_or(|t| now.duration_since(t) >= Duration::from_millis(500));
                if due {
                    *last = Some(now);
                }
                due
            };
            if due {
                let _ = sim
                    .command(crate::sim::vehicle::Command::GroundStationAlive)
                    .await;
            }
            return;
        }
        if msgid == PARAM_SET_DATA::ID {
            // raw: a param_type outside MAV_PARAM_TYPE must still be answered
            let m = codec::decode_param_set(raw.payload());
            if self.for_us(m.target_system, m.target_component) {
                self.param_set(sim, m, src_sys, src_comp, from).await;
            }
            return;
        }
        let msg = match MavMessage::parse(MavlinkVersion::V2, msgid, raw.payload()) {
            Ok(m) => m,
            Err(_) => {
                self.bad_frame("payload does not parse");
                return;
            }
        };
        match msg {
            MavMessage::LOG_REQUEST_LIST(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_list(m.start, m.end, from).await;
            }
            MavMessage::LOG_REQUEST_DATA(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_request_data(m.id, m.ofs, m.count, from).await;
            }
            MavMessage::LOG_REQUEST_END(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_request_end(from);
            }
            MavMessage::LOG_ERASE(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_erase();
            }
            MavMessage::PARAM_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.param_list_request(sim, from).await;
            }
            MavMessage::PARAM_REQUEST_READ(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let p = if m.param_index >= 0 {
                    sim.param_by_index(m.param_index as usize).await
                } else {
                    sim.param_by_name(&codec::param_name(&m.param_id[..])).await
                };
                match p {
                    Some(p) => self.reply(&codec::param_value_msg(&p), from).await,
                    None => {
                        let e = codec::param_error(
                            m.param_index,
                            &m.param_id[..],
                            MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                            src_sys,
                            src_comp,
                        );
                        self.reply(&e, from).await;
                    }
                }
            }
            MavMessage::SET_MODE(m) => {
                if m.target_system != self.sysid && m.target_system != 0 {
                    return;
                }
                let main = (m.custom_mode >> 16) & 0xff;
                let sub = m.custom_mode >> 24;
                let result = match codec::mode_from_px4(main, sub) {
                    Some(mode) => ack_of(
                        sim.command(crate::sim::vehicle::Command::SetMode(mode))
                            .await,
                    ),
                    None => (
                        AckResult::Denied,
                        Some(format!("mode {main}/{sub} not supported")),
                    ),
                };
                self.ack(176, result, src_sys, src_comp, from).await;
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let snap = sim.snapshot();
                let r = codec::setpoint_local(&m, &snap);
                self.apply_setpoint(sim, r, from).await;
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let snap = sim.snapshot();
                let r = codec::setpoint_global(&m, &snap, &self.home);
                self.apply_setpoint(sim, r, from).await;
            }
            MavMessage::MANUAL_CONTROL(m) => {
                if m.target != self.sysid {
                    return;
                }
                let s = codec::sticks(&m);
                if let Err(e) = sim.command(crate::sim::vehicle::Command::Sticks(s)).await {
                    tracing::debug!(link = self.name, ?e, "sticks refused");
                }
            }
            MavMessage::PING(m) if m.target_system == 0 && m.target_component == 0 => {
                let r = MavMessage::PING(PING_DATA {
                    time_usec: m.time_usec,
                    seq: m.seq,
                    target_system: src_sys,
                    target_component: src_comp,
                });
                self.reply(&r, from).await;
            }
            MavMessage::TIMESYNC(m) if m.tc1 == 0 => {
                let now = sim.snapshot().time_s;
                let r = MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: ((now * 1e9) as i64).max(1), // 0 would mean "request"
                    ts1: m.ts1,
                    target_system: src_sys,
                    target_component: src_comp,
                });
                self.reply(&r, from).await;
            }
            MavMessage::MISSION_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_list(sim, m.mission_type, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_COUNT(m) if self.for_us(m.target_system, m.target_component) => {
                self.mission_count(sim, m, src_sys, src_comp, from).await;
            }
            MavMessage::MISSION_REQUEST_INT(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_send_item(sim, m.seq, m.mission_type as u8, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_REQUEST(m) if self.for_us(m.target_system, m.target_component) => {
                self.mission_send_item(sim, m.seq, m.mission_type as u8, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_SET_CURRENT(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_set_current(sim, m.seq, from).await;
            }
            MavMessage::MISSION_CLEAR_ALL(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let r = self.mission_clear(sim, m.mission_type as u8).await;
                self.mission_ack(r, m.mission_type, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(m) => {
                if m.target_system != self.sysid && m.target_system != 0 {
                    return;
                }
                // No MAVLink FTP: NAK every request at once so clients fall
                // back (to PARAM_REQUEST_LIST) instead of timing out.
                let mut payload = [0u8; 251];
                // a reply carries the request's sequence number + 1
                let seq = u16::from_le_bytes([m.payload[0], m.payload[1]]).wrapping_add(1);
                payload[0..2].copy_from_slice(&seq.to_le_bytes());
                payload[2] = m.payload[2]; // session
                payload[3] = 129; // NAK
                payload[4] = 1; // size
                payload[5] = m.payload[3]; // req opcode
                payload[12] = 10; // FileNotFound
                let r = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
                    target_network: 0,
                    target_system: src_sys,
                    target_component: src_comp,
                    payload,
                });
                self.reply(&r, from).await;
            }
            _ => {}
        }
    }

    /// The parameters whose values changed since the last call, but for
    /// those this link's PARAM_SET has echoed already.
    fn params_changed(&self, sim: &SimHandle) -> Vec<crate::service::params::ParamValue> {
        let now = sim.params.borrow().clone();
        let mut st = self.lock_state();
        let Some(seen) = st.params_seen.replace(now.clone()) else {
            return Vec::new();
        };
        if Arc::ptr_eq(&seen, &now) {
            return Vec::new();
        }
        let mut out = Vec::new();
        for (old, new) in seen.iter().zip(now.iter()) {
            // NaN-safe: a value that stays NaN is no change
            if old.value.to_bits() == new.value.to_bits() {
                continue;
            }
            if let Some(i) = st
                .params_echoed
                .iter()
                .position(|(n, v)| *n == new.name && v.to_bits() == new.value.to_bits())
            {
                st.params_echoed.swap_remove(i);
                continue;
            }
            out.push(new.clone());
        }
        st.params_echoed.clear();
        out
    }

    /// PARAM_SET: the echo (PARAM_VALUE) on success; on refusal the
    /// current value and a PARAM_ERROR, so no set goes unanswered.
    async fn param_set(
        &self,
        sim: &SimHandle,
        m: codec::ParamSetIn,
        src_sys: u8,
        src_comp: u8,
        from: SocketAddr,
    ) {
        let name = codec::param_name(&m.param_id);
        let Some(def) = PARAMS.iter().find(|d| d.name == name) else {
            self.text(
                crate::sim::vehicle::Severity::Warning,
                &format!("param {} unknown", name.escape_debug()),
                from,
            )
            .await;
            let e = codec::param_error(
                -1,
                &m.param_id,
                MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                src_sys,
                src_comp,
            );
            self.reply(&e, from).await;
            return;
        };
        let refused = |cur: &crate::service::params::ParamValue, kind| {
            codec::param_error(cur.index as i16, &m.param_id, kind, src_sys, src_comp)
        };
        if !codec::valid_param_type(m.param_type) {
            if let Some(cur) = sim.param_by_name(&name).await {
                self.text(
                    crate::sim::vehicle::Severity::Warning,
                    &format!(
                        "param {name}: param_type {} is not a MAV_PARAM_TYPE",
                        m.param_type
                    ),
                    from,
                )
                .await;
                self.reply(&codec::param_value_msg(&cur), from).await;
                let e = refused(&cur, MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED);
                self.reply(&e, from).await;
            }
            return;
        }
        let v = codec::param_set_value(m.param_value, m.param_type, def.kind);
        match sim.param_set(&name, v).await {
            Ok(p) => {
                self.lock_state().params_echoed.push((p.name, p.value));
                self.broadcast(&codec::param_value_msg(&p)).await
            }
            Err(ParamError::Refused(cur, why)) => {
                self.text(crate::sim::vehicle::Severity::Warning, &why, from)
                    .await;
                self.reply(&codec::param_value_msg(&cur), from).await;
                let kind = if cur.name == "MAV_SYS_ID" {
                    MavParamError::MAV_PARAM_ERROR_READ_ONLY
                } else {
                    MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                };
                self.reply(&refused(&cur, kind), from).await;
            }
            Err(ParamError::Unknown) => {}
        }
    }

    /// Answers a state-changing message from a system outside
    /// `command_sysids` where the protocol has an answer.
    async fn refuse_filtered(&self, msgid: u32, payload: &[u8], ss: u8, sc: u8, from: SocketAddr) {
        if msgid == PARAM_SET_DATA::ID {
            let m = codec::decode_param_set(payload);
            if self.for_us(m.target_system, m.target_component) {
                let e = codec::param_error(
                    -1,
                    &m.param_id,
                    MavParamError::MAV_PARAM_ERROR_PERMISSION_DENIED,
                    ss,
                    sc,
                );
                self.reply(&e, from).await;
            }
        } else if msgid == SET_MODE_DATA::ID {
            self.ack(
                176,
                (
                    AckResult::Denied,
                    Some(format!(
                        "mode changes from system {ss} refused (service.command_sysids)"
                    )),
                ),
                ss,
                sc,
                from,
            )
            .await;
        } else if let Some((ts, tc, t)) = mission::raw_mission_type(msgid, payload) {
            let item = msgid == MISSION_ITEM_DATA::ID || msgid == MISSION_ITEM_INT_DATA::ID;
            if self.for_us(ts, tc) && !item {
                let f = mission::ack_frame(
                    self.next_seq(),
                    self.sysid,
                    self.compid,
                    MavMissionResult::MAV_MISSION_DENIED as u8,
                    t,
                    ss,
                    sc,
                    self.signing.is_some(),
                );
                self.send_to(&self.finish(f), from).await;
            }
        }
        // setpoints and mission items are dropped silently (counted):
        // they stream at 20 Hz and an answer to each would be a flood
    }

    /// PARAM_REQUEST_LIST: queued and sent at [`PARAMS_PER_TICK`] per tick;
    /// a request from a peer whose list is still being sent is coalesced
    /// with it, and at most [`MAX_PARAM_JOBS`] lists are in flight.
    async fn param_list_request(&self, sim: &SimHandle, from: SocketAddr) {
        {
            let st = self.lock_state();
            if st.param_jobs.iter().any(|j| j.to == from) || st.param_jobs.len() >= MAX_PARAM_JOBS {
                drop(st);
                let n = self
                    .stats
                    .param_lists_coalesced
                    .fetch_add(1, Ordering::Relaxed)
                    + 1;
                tracing::debug!(link = self.name, %from, coalesced = n, "PARAM_REQUEST_LIST coalesced");
                return;
            }
        }
        let values = sim.param_list().await;
        let mut st = self.lock_state();
        if !st.param_jobs.iter().any(|j| j.to == from) && st.param_jobs.len() < MAX_PARAM_JOBS {
            st.param_jobs.push(ParamJob {
                to: from,
                values,
                next: 0,
            });
        }
    }

    /// Sends the next PARAM_VALUEs of every queued list.
    async fn param_jobs_tick(&self) {
        let batch: Vec<(SocketAddr, Vec<crate::service::params::ParamValue>)> = {
            let mut st = self.lock_state();
            if st.param_jobs.is_empty() {
                return;
            }
            let out = st
                .param_jobs
                .iter_mut()
                .map(|j| {
                    let end = (j.next + PARAMS_PER_TICK).min(j.values.len());
                    let part = j.values[j.next..end].to_vec();
                    j.next = end;
                    (j.to, part)
                })
                .collect();
            st.param_jobs.retain(|j| j.next < j.values.len());
            out
        };
        for (to, values) in batch {
            for p in values {
                self.reply(&codec::param_value_msg(&p), to).await;
            }
        }
    }

    async fn apply_setpoint(
        &self,
        sim: &SimHandle,
        r: Result<crate::sim::vehicle::Command, String>,
        from: SocketAddr,
    ) {
        let why = match r {
            Ok(c) => match sim.command(c).await {
                Ok(()) => return,
                Err(e) => reject_text(&e),
            },
            Err(e) => e,
        };
        self.text(crate::sim::vehicle::Severity::Warning, &why, from)
            .await;
    }

    pub(crate) async fn text(
        &self,
        sev: crate::sim::vehicle::Severity,
        text: &str,
        to: SocketAddr,
    ) {
        for m in codec::statustext(sev, text) {
            self.reply(&m, to).await;
        }
    }

    async fn ack(&self, cmd: u16, r: (AckResult, Option<String>), ts: u8, tc: u8, to: SocketAddr) {
        let f = codec::command_ack_frame(
            self.next_seq(),
            self.sysid,
            self.compid,
            cmd,
            r.0,
            ts,
            tc,
            self.signing.is_some(),
        );
        self.send_to(&self.finish(f), to).await;
        if let Some(text) = r.1 {
            let sev = if r.0 == AckResult::Accepted {
                crate::sim::vehicle::Severity::Info
            } else {
                crate::sim::vehicle::Severity::Warning
            };
            self.text(sev, &text, to).await;
        }
    }

    fn set_interval(&self, id: u32, iv: Option<Option<f64>>) -> bool {
        let mut st = match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        };
        match st.streams.iter_mut().find(|s| s.id == id) {
            Some(s) => {
                s.period = match iv {
                    None => s.default,
                    Some(None) => None,
                    Some(Some(secs)) => Some(Duration::from_secs_f64(secs.clamp(0.001, 86_400.0))),
                };
                s.next = self.clock_now();
                true
            }
            None => false,
        }
    }

    async fn handle_command(
        &self,
        sim: &SimHandle,
        c: codec::CommandIn,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let snap = sim.snapshot();
        tracing::debug!(link = self.name, command = c.command, params = ?c.params, int = ?c.int, "command in");
        let action = codec::command_action(&c, &snap, &self.home);
        let mut then_send: Option<u32> = None;
        let result = match action {
            Action::Ack(r, why) => (r, why),
            Action::Vehicle(cmd) => ack_of(sim.command(cmd).await),
            Action::Vehicles(cmds) => {
                let mut r = Ok(());
                for cmd in cmds {
                    r = sim.command(cmd).await;
                    if r.is_err() {
                        break;
                    }
                }
                ack_of(r)
            }
            Action::Fault { motor, lost } => ack_of(sim.fault(motor, lost).await),
            Action::Mission(seq) => {
                use crate::sim::vehicle::{Command, FlightMode};
                match sim.command(Command::SetMissionCurrent(seq)).await {
                    Ok(()) => ack_of(sim.command(Command::SetMode(FlightMode::Mission)).await),
                    Err(e) => ack_of(Err(e)),
                }
            }
            Action::Interval(id, iv) => {
                if self.set_interval(id, iv) {
                    (AckResult::Accepted, None)
                } else {
                    (
                        AckResult::Unsupported,
                        Some(format!("message {id} cannot be streamed")),
                    )
                }
            }
            Action::Request(id) => {
                if STREAMS.iter().any(|(s, _)| *s == id) {
                    then_send = Some(id);
                    (AckResult::Accepted, None)
                } else {
                    (AckResult::Unsupported, None)
                }
            }
        };
        self.ack(c.command, result, ss, sc, from).await;
        if let Some(id) = then_send {
            let snap = sim.snapshot();
            for m in self.messages(id, &snap) {
                self.reply(&m, from).await;
            }
        }
    }
}

pub(crate) fn reject_text(r: &crate::sim::vehicle::Reject) -> String {
    r.text().to_string()
}

fn ack_of(r: Result<(), crate::sim::vehicle::Reject>) -> (AckResult, Option<String>) {
    use crate::sim::vehicle::Reject;
    match r {
        Ok(()) => (AckResult::Accepted, None),
        Err(Reject::Denied(s)) => (AckResult::Denied, Some(s)),
        Err(Reject::Failed(s)) => (AckResult::Failed, Some(s)),
        Err(Reject::Temporarily(s)) => (AckResult::TemporarilyRejected, Some(s)),
    }
}
