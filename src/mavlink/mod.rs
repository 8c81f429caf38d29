//! The only module that speaks MAVLink: one owned UDP socket per link with
#![allow(deprecated)] // SET_MODE and PING are deprecated but clients still send them
//! a peer table (every client that sends is answered at its own address,
//! several at once), inbound handling and outbound telemetry streams.

pub mod codec;
pub mod mission;

use crate::service::params::{ParamError, PARAMS};
use crate::service::SimHandle;
use codec::{AckResult, Action, Home, STREAMS};
use mavlink::dialects::common::*;
use mavlink::{MAVLinkMessageRaw, MavlinkVersion, Message, MessageData};

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

/// A peer forgets a client that has been silent this long.
const PEER_TIMEOUT: Duration = Duration::from_secs(10);
/// At most this many clients per link receive telemetry.
const MAX_PEERS: usize = 32;

#[derive(Debug, Clone, Copy)]
struct Peer {
    last_seen: Instant,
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
    peers: HashMap<SocketAddr, Peer>,
    streams: Vec<Stream>,
}

/// Counters of one link.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub rx_frames: AtomicU64,
    pub rx_bad: AtomicU64,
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
    signing: Option<mavlink::SigningData>,
    pub stats: LinkStats,
}

fn period(hz: f64) -> Option<Duration> {
    (hz > 0.0).then(|| Duration::from_secs_f64(1.0 / hz))
}

impl Link {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &'static str,
        sock: UdpSocket,
        default_target: Option<SocketAddr>,
        sysid: u8,
        compid: u8,
        lat: f64,
        lon: f64,
        alt: f64,
        max_alt: f64,
        signing: Option<mavlink::SigningConfig>,
    ) -> Arc<Link> {
        let now = Instant::now();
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
            name,
            sock: Arc::new(sock),
            default_target,
            sysid,
            compid,
            home: Home {
                lat_deg: lat,
                lon_deg: lon,
                alt_m: alt,
            },
            seq: AtomicU8::new(0),
            state: Mutex::new(LinkState {
                peers: HashMap::new(),
                streams,
            }),
            upload: Mutex::new(None),
            max_alt,
            signing: signing.map(mavlink::SigningData::from_config),
            stats: LinkStats::default(),
        })
    }

    /// Starts the receive and telemetry tasks.
    pub fn spawn(self: Arc<Self>, sim: SimHandle) -> Vec<tokio::task::JoinHandle<()>> {
        let rx = {
            let link = self.clone();
            let sim = sim.clone();
            tokio::spawn(async move { link.recv_loop(sim).await })
        };
        let tx = tokio::spawn(async move { self.telemetry_loop(sim).await });
        vec![rx, tx]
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
            let unix_us = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_micros() as u64)
                .unwrap_or(0);
            return vec![codec::system_time(snap, unix_us)];
        }
        codec::telemetry(id, snap, &self.home, self.sysid)
    }

    fn encode(&self, m: &MavMessage) -> Vec<u8> {
        codec::encode_signed(
            self.next_seq(),
            self.sysid,
            self.compid,
            m,
            self.signing.as_ref(),
        )
    }

    /// Signs a hand-built frame when this link signs.
    pub(crate) fn finish(&self, frame: Vec<u8>) -> Vec<u8> {
        match &self.signing {
            Some(s) => codec::sign_frame(&frame, s),
            None => frame,
        }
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

    fn targets(&self) -> Vec<SocketAddr> {
        let mut st = match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        };
        let now = Instant::now();
        st.peers
            .retain(|_, p| now.duration_since(p.last_seen) < PEER_TIMEOUT);
        let mut v: Vec<SocketAddr> = st.peers.keys().copied().collect();
        if let Some(d) = self.default_target {
            if !v.contains(&d) {
                v.push(d);
            }
        }
        v
    }

    async fn broadcast(&self, m: &MavMessage) {
        let b = self.encode(m);
        for t in self.targets() {
            self.send_to(&b, t).await;
        }
    }

    async fn telemetry_loop(self: Arc<Self>, sim: SimHandle) {
        let mut events = sim.events.subscribe();
        let mut tick = tokio::time::interval(Duration::from_millis(5));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut last_state = None;
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let now = Instant::now();
                    // state changes (arming, mode, landed state) go out at once,
                    // not at the next 1 Hz slot
                    let s = sim.snapshot();
                    let state = (s.armed, s.mode, s.landed);
                    if last_state.is_some_and(|l| l != state) {
                        for id in [HEARTBEAT_DATA::ID, EXTENDED_SYS_STATE_DATA::ID] {
                            for m in codec::telemetry(id, &s, &self.home, self.sysid) {
                                self.broadcast(&m).await;
                            }
                        }
                    }
                    last_state = Some(state);
                    self.mission_retry().await;
                    let due: Vec<u32> = {
                        let mut st = match self.state.lock() { Ok(s) => s, Err(p) => p.into_inner() };
                        st.streams.iter_mut().filter_map(|s| {
                            let p = s.period?;
                            if now >= s.next {
                                s.next = if now.duration_since(s.next) > p { now + p } else { s.next + p };
                                Some(s.id)
                            } else { None }
                        }).collect()
                    };
                    if due.is_empty() { continue; }
                    let snap = sim.snapshot();
                    for id in due {
                        for m in self.messages(id, &snap) {
                            self.broadcast(&m).await;
                        }
                    }
                }
                ev = events.recv() => {
                    match ev {
                        Ok(e) => {
                            if let Some(seq) = e.reached {
                                let m = MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq });
                                self.broadcast(&m).await;
                                let s = sim.snapshot();
                                for m in codec::telemetry(MISSION_CURRENT_DATA::ID, &s, &self.home, self.sysid) {
                                    self.broadcast(&m).await;
                                }
                            }
                            for m in codec::statustext(e.severity, &e.text) {
                                self.broadcast(&m).await;
                            }
                        }
                        Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                        Err(_) => break,
                    }
                }
            }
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
            let mut frames = Vec::new();
            {
                let mut r = mavlink::MavlinkReader::new(&buf[..n]);
                for _ in 0..64 {
                    match r.read_any_raw_message_signed::<MavMessage>(self.signing.as_ref()) {
                        Ok(raw) => frames.push(raw),
                        Err(mavlink::error::MessageReadError::Io(_)) => break,
                        Err(_) => self.bad_frame("undecodable frame"),
                    }
                }
            }
            if frames.is_empty() {
                self.bad_frame("datagram without a valid frame");
                continue;
            }
            {
                let mut st = match self.state.lock() {
                    Ok(s) => s,
                    Err(p) => p.into_inner(),
                };
                if !st.peers.contains_key(&from) && st.peers.len() >= MAX_PEERS {
                    // a full table forgets its quietest client
                    if let Some(oldest) = st
                        .peers
                        .iter()
                        .min_by_key(|(_, p)| p.last_seen)
                        .map(|(a, _)| *a)
                    {
                        st.peers.remove(&oldest);
                    }
                }
                st.peers.insert(
                    from,
                    Peer {
                        last_seen: Instant::now(),
                    },
                );
            }
            for raw in frames {
                self.stats.rx_frames.fetch_add(1, Ordering::Relaxed);
                self.handle_frame(&sim, &raw, from).await;
            }
        }
    }

    fn for_us(&self, ts: u8, tc: u8) -> bool {
        (ts == 0 || ts == self.sysid) && (tc == 0 || tc == self.compid)
    }

    async fn handle_frame(&self, sim: &SimHandle, raw: &MAVLinkMessageRaw, from: SocketAddr) {
        let src_sys = raw.system_id() as u8;
        let src_comp = raw.component_id();
        let msgid = raw.message_id();
        tracing::trace!(link = self.name, msgid, src_sys, src_comp, %from, "frame in");
        if msgid == COMMAND_LONG_DATA::ID || msgid == COMMAND_INT_DATA::ID {
            if let Some(c) = codec::decode_command(msgid, raw.payload()) {
                if self.for_us(c.target_system, c.target_component) {
                    self.handle_command(sim, c, src_sys, src_comp, from).await;
                }
            }
            return;
        }
        if msgid == MISSION_ITEM_INT_DATA::ID || msgid == MISSION_ITEM_DATA::ID {
            if let Some(it) = mission::decode_item(msgid, raw.payload()) {
                if self.for_us(it.target_system, it.target_component) {
                    self.mission_item(sim, it, from).await;
                }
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
            MavMessage::PARAM_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                for p in sim.param_list().await {
                    self.reply(&codec::param_value_msg(&p), from).await;
                }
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
            MavMessage::PARAM_SET(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let name = codec::param_name(&m.param_id[..]);
                let Some(def) = PARAMS.iter().find(|d| d.name == name) else {
                    self.text(
                        crate::sim::vehicle::Severity::Warning,
                        &format!("param {name} unknown"),
                        from,
                    )
                    .await;
                    let e = codec::param_error(
                        -1,
                        &m.param_id[..],
                        MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                        src_sys,
                        src_comp,
                    );
                    self.reply(&e, from).await;
                    return;
                };
                let v = codec::param_set_value(m.param_value, m.param_type as u8, def.kind);
                match sim.param_set(&name, v).await {
                    Ok(p) => self.broadcast(&codec::param_value_msg(&p)).await,
                    Err(ParamError::Refused(cur, why)) => {
                        self.text(crate::sim::vehicle::Severity::Warning, &why, from)
                            .await;
                        self.reply(&codec::param_value_msg(&cur), from).await;
                        let kind = if cur.name == "MAV_SYS_ID" {
                            MavParamError::MAV_PARAM_ERROR_READ_ONLY
                        } else {
                            MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                        };
                        let e = codec::param_error(
                            cur.index as i16,
                            &m.param_id[..],
                            kind,
                            src_sys,
                            src_comp,
                        );
                        self.reply(&e, from).await;
                    }
                    Err(ParamError::Unknown) => {}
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
                let r = if matches!(
                    m.mission_type,
                    MavMissionType::MAV_MISSION_TYPE_MISSION | MavMissionType::MAV_MISSION_TYPE_ALL
                ) {
                    match sim
                        .command(crate::sim::vehicle::Command::ClearMission)
                        .await
                    {
                        Ok(()) => MavMissionResult::MAV_MISSION_ACCEPTED,
                        Err(_) => MavMissionResult::MAV_MISSION_ERROR,
                    }
                } else {
                    MavMissionResult::MAV_MISSION_ACCEPTED
                };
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
                payload[0..2].copy_from_slice(&m.payload[0..2]); // seq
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
                s.next = Instant::now();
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
        let action = codec::command_action(&c, &snap, &self.home);
        let mut then_send: Option<u32> = None;
        let result = match action {
            Action::Ack(r, why) => (r, why),
            Action::Vehicle(cmd) => ack_of(sim.command(cmd).await),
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
    use crate::sim::vehicle::Reject;
    match r {
        Reject::Denied(s) | Reject::Failed(s) | Reject::Temporarily(s) => s.clone(),
    }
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
