//! The SITL service: one thread owns the [`Vehicle`] and steps it on
//! simulated time, paced against the wall clock by a speed factor; MAVLink
//! links run on their own threads (a single-threaded tokio runtime each) and
//! talk to it through a bounded request
//! channel (requests in) and a `watch` channel (snapshots out).

pub mod params;

use crate::config::Config;
use crate::control::fuzzy::N_PARAMS;
use crate::sim::vehicle::{options_from_config, Command, Event, Reject, Snapshot, Vehicle};
use anyhow::{Context, Result};
use params::{ParamError, ParamState, ParamValue};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, oneshot, watch};

/// A request to the simulation thread.
pub enum Request {
    Command(Command, oneshot::Sender<Result<(), Reject>>),
    /// INJECT_FAILURE: motor 0 = all; `lost` None = SIM_FAULT_FRAC, Some(1) = off, Some(0) = clear
    Fault {
        motor: u8,
        lost: Option<f64>,
        reply: oneshot::Sender<Result<(), Reject>>,
    },
    ParamSet(String, f64, oneshot::Sender<Result<ParamValue, ParamError>>),
    Shutdown,
}

/// Cheap clonable handle to the simulation thread.
#[derive(Clone)]
pub struct SimHandle {
    tx: SyncSender<Request>,
    pub snapshots: watch::Receiver<Arc<Snapshot>>,
    /// every parameter's current value, republished after each request and
    /// each batch of steps: reads never wait for the simulation thread
    pub params: watch::Receiver<Arc<Vec<ParamValue>>>,
    pub events: broadcast::Sender<Event>,
    /// simulated seconds per wall second
    pub speed: f64,
    /// snapshots at [`RECORD_HZ`] of simulated time, for the ULog logger
    pub recorder: Arc<Recorder>,
}

/// How often the simulation thread records a snapshot for the logger [Hz
/// of simulated time] (PX4's logger default rate for the topics logged).
pub const RECORD_HZ: f64 = crate::ulog::RECORD_HZ;
/// Snapshots the recorder keeps for a logger that falls behind (80 s of
/// simulated time); beyond that the oldest are dropped and counted.
const RECORD_KEEP: usize = 4_000;

/// Snapshots taken by the simulation thread on simulated time, every
/// 1 / [`RECORD_HZ`] s exactly, while a logger has asked for them: the
/// ULog records do not depend on how the wall clock batches the steps.
#[derive(Default)]
pub struct Recorder {
    on: std::sync::atomic::AtomicBool,
    buf: std::sync::Mutex<std::collections::VecDeque<Arc<Snapshot>>>,
    dropped: std::sync::atomic::AtomicU64,
}

impl Recorder {
    /// Starts recording (a logger is listening).
    pub fn start(&self) {
        self.on.store(true, std::sync::atomic::Ordering::Release);
    }

    fn recording(&self) -> bool {
        self.on.load(std::sync::atomic::Ordering::Acquire)
    }

    fn push(&self, s: Snapshot) {
        if let Ok(mut b) = self.buf.lock() {
            if b.len() >= RECORD_KEEP {
                b.pop_front();
                self.dropped
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            b.push_back(Arc::new(s));
        }
    }

    /// The snapshots recorded since the last call, oldest first.
    pub fn drain(&self) -> Vec<Arc<Snapshot>> {
        self.buf
            .lock()
            .map(|mut b| b.drain(..).collect())
            .unwrap_or_default()
    }

    /// Snapshots dropped because the logger fell behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(std::sync::atomic::Ordering::Relaxed)
    }
}

fn busy() -> Reject {
    Reject::Temporarily("simulation busy".into())
}

impl SimHandle {
    fn send(&self, r: Request) -> bool {
        match self.tx.try_send(r) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// Applies a vehicle command.
    pub async fn command(&self, c: Command) -> Result<(), Reject> {
        let (tx, rx) = oneshot::channel();
        if !self.send(Request::Command(c, tx)) {
            return Err(busy());
        }
        rx.await.unwrap_or_else(|_| Err(busy()))
    }

    /// Injects or clears a motor fault.
    pub async fn fault(&self, motor: u8, lost: Option<f64>) -> Result<(), Reject> {
        let (tx, rx) = oneshot::channel();
        if !self.send(Request::Fault {
            motor,
            lost,
            reply: tx,
        }) {
            return Err(busy());
        }
        rx.await.unwrap_or_else(|_| Err(busy()))
    }

    pub async fn param_list(&self) -> Vec<ParamValue> {
        self.params.borrow().as_ref().clone()
    }

    pub async fn param_by_name(&self, name: &str) -> Option<ParamValue> {
        self.params
            .borrow()
            .iter()
            .find(|p| p.name == name)
            .cloned()
    }

    pub async fn param_by_index(&self, i: usize) -> Option<ParamValue> {
        self.params.borrow().get(i).cloned()
    }

    pub async fn param_set(&self, name: &str, v: f64) -> Result<ParamValue, ParamError> {
        let (tx, rx) = oneshot::channel();
        if !self.send(Request::ParamSet(name.to_string(), v, tx)) {
            return Err(ParamError::Unknown);
        }
        rx.await.unwrap_or(Err(ParamError::Unknown))
    }

    /// Latest snapshot.
    pub fn snapshot(&self) -> Arc<Snapshot> {
        self.snapshots.borrow().clone()
    }
}

const MAX_BATCH: u64 = 5_000;
/// Within a batch, pending requests are served every this many ticks.
const POLL_EVERY: u64 = 128;
/// Shortest sleep of the simulation thread between batches [s].
const WAKE_S: f64 = 0.004;
/// Longest sleep of a fleet's simulation thread, which polls its vehicles'
/// requests at each wake-up instead of waiting on one channel [s].
const FLEET_WAKE_S: f64 = 0.002;
/// Wall time the simulation may fall behind before it drops the backlog [s].
const BACKLOG_WALL_S: f64 = 0.25;

/// Handles one request. A request that changes the vehicle publishes the
/// new snapshot before it answers, so a client that acts on the answer
/// (a MISSION_ACK, say) never reads the state from before it.
fn handle_request(v: &mut Vehicle, p: &mut ParamState, out: &Outputs, r: Request) -> bool {
    let publish = |v: &Vehicle, p: &ParamState| out.publish(v, p);
    match r {
        Request::Command(c, reply) => {
            let r = apply_command(v, p, c);
            publish(v, p);
            let _ = reply.send(r);
        }
        Request::Fault { motor, lost, reply } => {
            let r = apply_fault(v, p, motor, lost);
            publish(v, p);
            let _ = reply.send(r);
        }
        Request::ParamSet(n, val, reply) => {
            let r = p.set(v, &n, val);
            publish(v, p);
            let _ = reply.send(r);
        }
        Request::Shutdown => return false,
    }
    true
}

fn failure_disabled() -> Reject {
    Reject::Denied("failure injection disabled (SYS_FAILURE_EN = 0)".into())
}

/// Applies a command as the simulation thread does: sensor faults only
/// while SYS_FAILURE_EN is set.
pub fn apply_command(v: &mut Vehicle, p: &ParamState, c: Command) -> Result<(), Reject> {
    if matches!(c, Command::SensorFault { .. }) && !p.failure_enabled {
        return Err(failure_disabled());
    }
    v.apply(c)
}

/// Injects a motor fault as the simulation thread does (motor 0 = all;
/// `lost` None = SIM_FAULT_FRAC), only while SYS_FAILURE_EN is set.
pub fn apply_fault(
    v: &mut Vehicle,
    p: &ParamState,
    motor: u8,
    lost: Option<f64>,
) -> Result<(), Reject> {
    if !p.failure_enabled {
        return Err(failure_disabled());
    }
    let lost = lost.unwrap_or(p.fault_fraction);
    v.apply(Command::SetEffectiveness {
        motor,
        effectiveness: 1.0 - lost,
    })
}

/// Where the simulation thread publishes: snapshots and parameter values.
struct Outputs {
    snapshots: watch::Sender<Arc<Snapshot>>,
    params: watch::Sender<Arc<Vec<ParamValue>>>,
    recorder: Arc<Recorder>,
    /// ticks between recorded snapshots, and ticks since the last one
    record_every: u64,
    since_record: u64,
}

impl Outputs {
    fn publish(&self, v: &Vehicle, p: &ParamState) {
        self.snapshots.send_replace(Arc::new(v.snapshot()));
        // compared in place: the list is built only when a value changed
        // (PX4's kept parameters make it over a thousand long)
        self.params.send_if_modified(|cur| {
            let changed = !p.lists_as(v, cur);
            if changed {
                *cur = Arc::new(p.list(v));
            }
            changed
        });
    }
}

/// Publishes the vehicle's pending events; true if there were any.
fn flush_events(v: &mut Vehicle, ev_tx: &broadcast::Sender<Event>) -> bool {
    let t = v.time_s();
    let evs: Vec<Event> = v.events.drain(..).collect();
    for e in &evs {
        tracing::info!(sim_time = t, text = %e.text, "event");
        let _ = ev_tx.send(e.clone());
    }
    !evs.is_empty()
}

/// One vehicle of the simulation thread: its state and its channels.
struct Slot {
    v: Vehicle,
    params: ParamState,
    rx: mpsc::Receiver<Request>,
    out: Outputs,
    ev_tx: broadcast::Sender<Event>,
}

impl Slot {
    /// Serves every pending request; false once shut down.
    fn serve(&mut self) -> bool {
        let mut served = false;
        loop {
            match self.rx.try_recv() {
                Ok(r) => {
                    served = true;
                    if !handle_request(&mut self.v, &mut self.params, &self.out, r) {
                        return false;
                    }
                }
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => return false,
            }
        }
        if served {
            flush_events(&mut self.v, &self.ev_tx);
            self.out.publish(&self.v, &self.params);
        }
        true
    }

    fn publish(&mut self) {
        flush_events(&mut self.v, &self.ev_tx);
        self.out.publish(&self.v, &self.params);
    }
}

/// Steps every slot `n` ticks in lockstep, serving requests every
/// [`POLL_EVERY`] ticks; false once any vehicle is shut down.
fn step_all(slots: &mut [Slot], n: u64) -> bool {
    for k in 1..=n {
        for s in slots.iter_mut() {
            s.v.step();
            let o = &mut s.out;
            o.since_record += 1;
            if o.since_record >= o.record_every {
                o.since_record = 0;
                if o.recorder.recording() {
                    o.recorder.push(s.v.snapshot());
                }
            }
        }
        if k % POLL_EVERY == 0 && k < n && !slots.iter_mut().all(|s| s.serve()) {
            return false;
        }
    }
    true
}

/// The simulation loop on the wall clock: steps every vehicle on one
/// simulated clock paced by `speed`.
fn wall_loop(mut slots: Vec<Slot>, speed: f64) {
    let dt = slots[0].v.dt();
    let mut start = Instant::now();
    let mut base_ticks: u64 = 0;
    let mut done: u64 = 0;
    loop {
        let elapsed = start.elapsed().as_secs_f64();
        let due = base_ticks + (elapsed * speed / dt) as u64;
        let n = due.saturating_sub(done).min(MAX_BATCH);
        if n > 0 {
            if !step_all(&mut slots, n) {
                return;
            }
            done += n;
        }
        // further behind than a second of simulated time and a quarter of a
        // second of wall time: drop the backlog (at high speed factors one
        // simulated second is a few milliseconds, which a busy machine loses
        // in one scheduling hiccup)
        if due > done + (1.0f64.max(BACKLOG_WALL_S * speed) / dt) as u64 {
            start = Instant::now();
            base_ticks = done;
        }
        for s in slots.iter_mut() {
            if n > 0 || !s.v.events.is_empty() {
                s.publish();
            }
        }
        let now = start.elapsed().as_secs_f64();
        let next = (done + 1 - base_ticks) as f64 * dt / speed;
        // wake at most every WAKE_S: the physics runs in batches; requests
        // are served at the wake-up (a single vehicle waits on its channel,
        // so they interrupt the wait at once)
        let wait = if next <= now {
            0.0
        } else {
            (next - now).clamp(WAKE_S, 0.5)
        };
        if slots.len() == 1 {
            let got = if wait == 0.0 {
                slots[0].rx.try_recv().map_err(|e| match e {
                    mpsc::TryRecvError::Empty => RecvTimeoutError::Timeout,
                    mpsc::TryRecvError::Disconnected => RecvTimeoutError::Disconnected,
                })
            } else {
                slots[0].rx.recv_timeout(Duration::from_secs_f64(wait))
            };
            match got {
                Ok(r) => {
                    let s = &mut slots[0];
                    if !handle_request(&mut s.v, &mut s.params, &s.out, r) {
                        return;
                    }
                    if !s.serve() {
                        return;
                    }
                    s.publish();
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
        } else {
            if !slots.iter_mut().all(|s| s.serve()) {
                return;
            }
            if wait > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(wait.min(FLEET_WAKE_S)));
            }
        }
    }
}

/// The simulation loop on a [`Lockstep`] clock: every vehicle steps only
/// as far as the clock has been advanced; requests are served meanwhile.
fn lockstep_loop(mut slots: Vec<Slot>, clock: Lockstep) {
    let mut done: u64 = 0;
    loop {
        if !slots.iter_mut().all(|s| s.serve()) {
            return;
        }
        let target = clock.wait_target(done, Duration::from_millis(1));
        if target > done {
            if !step_all(&mut slots, target - done) {
                return;
            }
            done = target;
            for s in slots.iter_mut() {
                s.publish();
            }
            clock.stepped(done);
        }
    }
}

/// How simulated time advances.
#[derive(Clone)]
pub enum Clock {
    /// paced against the wall clock: `service.speed` simulated seconds per
    /// wall second
    Wall,
    /// advances only when [`Lockstep::advance`] says so (tests)
    Lockstep(Lockstep),
}

/// A clock that tests advance: the simulation steps to the ticks it is
/// given, every link then sends what is due at that simulated time, and
/// only then does [`Lockstep::advance`] return. The same advances and the
/// same requests give the same telemetry, byte for byte.
#[derive(Clone)]
pub struct Lockstep {
    inner: Arc<LockstepInner>,
}

impl Default for Lockstep {
    fn default() -> Self {
        Lockstep::new()
    }
}

struct LockstepInner {
    target: std::sync::Mutex<u64>,
    moved: std::sync::Condvar,
    done: std::sync::atomic::AtomicU64,
    /// the tick each registered link last handled
    links: std::sync::Mutex<Vec<Arc<std::sync::atomic::AtomicU64>>>,
    /// the tick the links are asked to handle
    settle: watch::Sender<u64>,
}

impl Lockstep {
    pub fn new() -> Lockstep {
        Lockstep {
            inner: Arc::new(LockstepInner {
                target: std::sync::Mutex::new(0),
                moved: std::sync::Condvar::new(),
                done: std::sync::atomic::AtomicU64::new(0),
                links: std::sync::Mutex::new(Vec::new()),
                settle: watch::channel(0).0,
            }),
        }
    }

    /// Ticks stepped so far.
    pub fn ticks(&self) -> u64 {
        self.inner.done.load(std::sync::atomic::Ordering::Acquire)
    }

    /// Registers a link: it reports through the counter the tick it has
    /// handled, and learns from the receiver which tick to handle.
    pub fn register_link(&self) -> (Arc<std::sync::atomic::AtomicU64>, watch::Receiver<u64>) {
        let c = Arc::new(std::sync::atomic::AtomicU64::new(0));
        match self.inner.links.lock() {
            Ok(mut l) => l.push(c.clone()),
            Err(p) => p.into_inner().push(c.clone()),
        }
        (c, self.inner.settle.subscribe())
    }

    /// Advances the clock by `ticks` and waits until the simulation has
    /// stepped there and every link has sent what is due (at most
    /// `timeout`; false if that ran out).
    pub fn advance(&self, ticks: u64, timeout: Duration) -> bool {
        use std::sync::atomic::Ordering;
        let target = {
            let mut t = match self.inner.target.lock() {
                Ok(t) => t,
                Err(p) => p.into_inner(),
            };
            *t += ticks;
            *t
        };
        self.inner.moved.notify_all();
        let end = Instant::now() + timeout;
        while self.ticks() < target {
            if Instant::now() > end {
                return false;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        self.inner.settle.send_replace(target);
        let links: Vec<_> = match self.inner.links.lock() {
            Ok(l) => l.clone(),
            Err(p) => p.into_inner().clone(),
        };
        while links.iter().any(|c| c.load(Ordering::Acquire) < target) {
            if Instant::now() > end {
                return false;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        true
    }

    /// The simulation thread: the target once it is beyond `done`, waiting
    /// at most `wait` for it to move.
    fn wait_target(&self, done: u64, wait: Duration) -> u64 {
        let t = match self.inner.target.lock() {
            Ok(t) => t,
            Err(p) => p.into_inner(),
        };
        if *t > done {
            return *t;
        }
        match self.inner.moved.wait_timeout(t, wait) {
            Ok((t, _)) => *t,
            Err(p) => *p.into_inner().0,
        }
    }

    fn stepped(&self, done: u64) {
        self.inner
            .done
            .store(done, std::sync::atomic::Ordering::Release);
    }
}

/// The simulation thread, running: the handles of its vehicles and how to
/// stop it.
pub struct Sim {
    pub handles: Vec<SimHandle>,
    thread: Option<std::thread::JoinHandle<()>>,
    txs: Vec<SyncSender<Request>>,
}

impl Sim {
    /// Asks the simulation thread to stop; `join` waits for it.
    pub fn stop(&self) {
        for tx in &self.txs {
            let _ = tx.send(Request::Shutdown);
        }
    }

    pub fn join(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One vehicle to simulate: its configuration and the system id MAV_SYS_ID
/// reads.
pub struct VehicleSpec {
    pub cfg: Config,
    pub system_id: u8,
}

/// Builds the vehicles (with initial membership functions `theta`) and
/// starts the one thread that steps them all on one simulated `clock`
/// (the wall clock paced by the first vehicle's `service.speed`, or a
/// lockstep clock).
pub fn spawn_sim(
    vehicles: Vec<VehicleSpec>,
    theta: Option<[f64; N_PARAMS]>,
    clock: Clock,
) -> Result<Sim> {
    anyhow::ensure!(!vehicles.is_empty(), "no vehicle to simulate");
    let speed = match clock {
        Clock::Wall => vehicles[0].cfg.service.speed,
        Clock::Lockstep(_) => 1.0,
    };
    let mut slots = Vec::new();
    let mut handles = Vec::new();
    let mut txs = Vec::new();
    for spec in &vehicles {
        let cfg = &spec.cfg;
        let mut v = Vehicle::new(cfg, options_from_config(cfg)).context("vehicle design failed")?;
        if let Some(th) = theta {
            v.autopilot.set_initial_theta(th);
        }
        let params = ParamState::new(cfg, spec.system_id);
        let v_dt = v.dt();
        let (tx, rx) = mpsc::sync_channel(256);
        let (snap_tx, snap_rx) = watch::channel(Arc::new(v.snapshot()));
        let (param_tx, param_rx) = watch::channel(Arc::new(params.list(&v)));
        let (ev_tx, _) = broadcast::channel(64);
        let recorder = Arc::new(Recorder::default());
        handles.push(SimHandle {
            tx: tx.clone(),
            snapshots: snap_rx,
            params: param_rx,
            events: ev_tx.clone(),
            speed,
            recorder: recorder.clone(),
        });
        txs.push(tx);
        slots.push(Slot {
            v,
            params,
            rx,
            out: Outputs {
                snapshots: snap_tx,
                params: param_tx,
                recorder,
                record_every: ((1.0 / (RECORD_HZ * v_dt)).round() as u64).max(1),
                since_record: 0,
            },
            ev_tx,
        });
    }
    let thread = std::thread::Builder::new()
        .name("sim".into())
        .spawn(move || match clock {
            Clock::Wall => wall_loop(slots, speed),
            Clock::Lockstep(l) => lockstep_loop(slots, l),
        })
        .context("cannot start the simulation thread")?;
    Ok(Sim {
        handles,
        thread: Some(thread),
        txs,
    })
}
