//! The only module that speaks MAVLink: one owned UDP socket per link with
#![allow(deprecated)] // SET_MODE and PING are deprecated but clients still send them
//! a peer table (every client that sends is answered at its own address,
//! several at once), inbound handling and outbound telemetry streams.

pub mod command;
mod dispatch;
pub mod forward;
pub mod frame;
pub mod ftp;
pub mod ftp_link;
pub mod geo;
pub mod ids;
pub mod items;
mod logs;
pub mod mission;
pub mod modes;
mod pacing;
pub mod params;
pub mod peers;
mod reply;
mod schedule;
pub mod setpoint;
pub mod signing;
pub mod signing_setup;
mod storage;
pub mod telemetry;
#[cfg(test)]
mod wire_tests;

use crate::service::params::ParamError;
use crate::service::SimHandle;
use command::{AckResult, Action};
use geo::Home;
use mavlink::dialects::common::*;
use mavlink::{MAVLinkMessageRaw, MavlinkVersion, Message, MessageData};
use reply::ack_of;
pub(crate) use reply::reject_text;
use schedule::period;
use telemetry::STREAMS;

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
    /// the MAVLink FTP server over the vehicle's sandbox (None: FTP off)
    ftp: Option<ftp::Server>,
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
    /// frames forwarded here from the vehicle's other links, and those
    /// dropped over the forwarding budget
    pub forwarded: AtomicU64,
    pub forward_dropped: AtomicU64,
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
    /// MAVLink 2 signing of this link (None: unsigned), with the key
    /// generation it was built for ([`Link::signer`])
    signing: Mutex<(u64, Option<Arc<signing::Signer>>)>,
    /// the vehicle's key as SETUP_SIGNING sets it (shared by its links)
    key_slot: Arc<signing::KeySlot>,
    link_id: u8,
    allow_unsigned: bool,
    /// system ids obeyed for state-changing messages (empty: all)
    command_sysids: Vec<u8>,
    autopilot: MavAutopilot,
    /// when a ground-station heartbeat was last passed to the simulation
    last_gcs_forward: Mutex<Option<Instant>>,
    /// the vehicle's flight log: every frame in and out is recorded
    tlog: Option<Arc<crate::tlog::Tlog>>,
    /// the vehicle's ULog flight logs (what LOG_* serves when present)
    ulog: Option<Arc<crate::ulog::Ulog>>,
    /// on a lockstep clock: how the link keeps step (None: the wall clock)
    lockstep: Option<LinkLockstep>,
    /// simulated time zero of the stream schedules: streams keep simulated
    /// time on either clock, as PX4's SITL does
    stream_base: Instant,
    /// the simulated time of the last telemetry step (stream_base + t)
    stream_now: Mutex<Instant>,
    /// parameter defaults, for `@PARAM/param.pck?withdefaults=1`
    param_defaults: Arc<Vec<(&'static str, f64)>>,
    /// the vehicle's state folder (MAV_CMD_PREFLIGHT_STORAGE)
    state_dir: Option<std::path::PathBuf>,
    persist_learning: bool,
    pub stats: LinkStats,
    /// forwarding to the vehicle's other links (None: off)
    router: Option<Arc<forward::Router>>,
    /// the (system, component) pairs heard on this link
    seen: Mutex<Vec<(u8, u8)>>,
    /// the forwarding budget into this link: tokens and when last filled
    forward_budget: Mutex<(f64, Instant)>,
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
    pub key_slot: Arc<signing::KeySlot>,
    pub link_id: u8,
    pub allow_unsigned: bool,
    pub command_sysids: Vec<u8>,
    pub autopilot: crate::config::Autopilot,
    pub tlog: Option<Arc<crate::tlog::Tlog>>,
    pub ulog: Option<Arc<crate::ulog::Ulog>>,
    pub lockstep: Option<LinkLockstep>,
    /// the vehicle's FTP sandbox (its `/`; None: FTP answers "not found")
    pub ftp_root: Option<std::path::PathBuf>,
    pub param_defaults: Arc<Vec<(&'static str, f64)>>,
    pub state_dir: Option<std::path::PathBuf>,
    pub persist_learning: bool,
    /// the vehicle's links forward to each other through this (None: off)
    pub router: Option<Arc<forward::Router>>,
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
        let link = Arc::new(Link {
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
                ftp: c.ftp_root.as_deref().and_then(|r| match ftp::Server::new(r) {
                    Ok(s) => Some(s),
                    Err(e) => {
                        tracing::warn!(link = c.name, root = %r.display(), error = %e, "MAVLink FTP off");
                        None
                    }
                }),
            }),
            upload: Mutex::new(None),
            max_alt: c.max_alt_m,
            signing: Mutex::new((0, c.signing.map(Arc::new))),
            key_slot: c.key_slot,
            link_id: c.link_id,
            allow_unsigned: c.allow_unsigned,
            command_sysids: c.command_sysids,
            autopilot: match c.autopilot {
                crate::config::Autopilot::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
                crate::config::Autopilot::Generic => MavAutopilot::MAV_AUTOPILOT_GENERIC,
            },
            last_gcs_forward: Mutex::new(None),
            tlog: c.tlog,
            ulog: c.ulog,
            stats: LinkStats::default(),
            lockstep: c.lockstep,
            stream_base: now,
            stream_now: Mutex::new(now),
            param_defaults: c.param_defaults,
            state_dir: c.state_dir,
            persist_learning: c.persist_learning,
            router: c.router,
            seen: Mutex::new(Vec::new()),
            forward_budget: Mutex::new((forward::BURST, now)),
        });
        if let Some(r) = &link.router {
            r.register(&link);
        }
        link
    }

    /// Notes a component heard on this link.
    pub(crate) fn saw(&self, sys: u8, comp: u8) {
        let mut s = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        if !s.contains(&(sys, comp)) {
            if s.len() >= forward::SEEN_MAX {
                s.remove(0);
            }
            s.push((sys, comp));
        }
    }

    /// PX4's `component_was_seen`: a broadcast (system 0) needs any
    /// component heard on this link; else that system, and that component
    /// unless it is 0.
    pub(crate) fn component_was_seen(&self, sys: u8, comp: u8) -> bool {
        let s = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        if sys == 0 {
            return !s.is_empty();
        }
        s.iter()
            .any(|(a, b)| *a == sys && (comp == 0 || *b == comp))
    }

    /// A frame forwarded from another link: sent as it is to this link's
    /// peers (dropped where the socket would block, as PX4 drops on a full
    /// buffer), and recorded in the flight log.
    pub(crate) fn forward_out(&self, bytes: &[u8], msgid: u32) {
        {
            // a flood on another link must not flood this one's peers
            let mut b = self
                .forward_budget
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            let now = Instant::now();
            let fill = now.duration_since(b.1).as_secs_f64() * forward::RATE_PER_S;
            *b = ((b.0 + fill).min(forward::BURST), now);
            if b.0 < 1.0 {
                self.stats.forward_dropped.fetch_add(1, Ordering::Relaxed);
                return;
            }
            b.0 -= 1.0;
        }
        self.record(bytes);
        for t in self.targets(msgid) {
            if self.sock.try_send_to(bytes, t).is_err() {
                self.stats.tx_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.stats.forwarded.fetch_add(1, Ordering::Relaxed);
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

    fn ident(&self) -> telemetry::Identity {
        telemetry::Identity {
            sysid: self.sysid,
            autopilot: self.autopilot,
        }
    }

    /// This link's signer now: rebuilt from the vehicle's key when
    /// SETUP_SIGNING changed it (an all-zero key: unsigned).
    pub(crate) fn signer(&self) -> Option<Arc<signing::Signer>> {
        let g = self.key_slot.generation();
        let mut s = match self.signing.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        };
        if s.0 != g {
            s.1 = self
                .key_slot
                .key()
                .map(|k| Arc::new(signing::Signer::new(k, self.link_id, self.allow_unsigned)));
            s.0 = g;
        }
        s.1.clone()
    }

    fn lock_state(&self) -> std::sync::MutexGuard<'_, LinkState> {
        match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        }
    }
}
