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
/// Wall time the simulation may fall behind before it drops the backlog [s].
const BACKLOG_WALL_S: f64 = 0.25;

/// Handles one request. A request that changes the vehicle publishes the
/// new snapshot before it answers, so a client that acts on the answer
/// (a MISSION_ACK, say) never reads the state from before it.
fn handle_request(v: &mut Vehicle, p: &mut ParamState, out: &Outputs, r: Request) -> bool {
    let publish = |v: &Vehicle, p: &ParamState| out.publish(v, p);
    match r {
        Request::Command(c, reply) => {
            if matches!(c, Command::SensorFault { .. }) && !p.failure_enabled {
                let _ = reply.send(Err(Reject::Denied(
                    "failure injection disabled (SYS_FAILURE_EN = 0)".into(),
                )));
                return true;
            }
            let r = v.apply(c);
            publish(v, p);
            let _ = reply.send(r);
        }
        Request::Fault { motor, lost, reply } => {
            if !p.failure_enabled {
                let _ = reply.send(Err(Reject::Denied(
                    "failure injection disabled (SYS_FAILURE_EN = 0)".into(),
                )));
                return true;
            }
            let lost = lost.unwrap_or(p.fault_fraction);
            let r = v.apply(Command::SetEffectiveness {
                motor,
                effectiveness: 1.0 - lost,
            });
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

/// Where the simulation thread publishes: snapshots and parameter values.
struct Outputs {
    snapshots: watch::Sender<Arc<Snapshot>>,
    params: watch::Sender<Arc<Vec<ParamValue>>>,
}

impl Outputs {
    fn publish(&self, v: &Vehicle, p: &ParamState) {
        self.snapshots.send_replace(Arc::new(v.snapshot()));
        let list = p.list(v);
        self.params.send_if_modified(|cur| {
            let changed = cur.as_slice() != list.as_slice();
            if changed {
                *cur = Arc::new(list);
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

/// The simulation loop: steps the vehicle on simulated time paced by `speed`.
fn sim_loop(
    mut v: Vehicle,
    mut params: ParamState,
    rx: mpsc::Receiver<Request>,
    out: Outputs,
    ev_tx: broadcast::Sender<Event>,
    speed: f64,
) {
    let dt = v.dt();
    let mut start = Instant::now();
    let mut base_ticks: u64 = 0;
    let mut done: u64 = 0;
    loop {
        let elapsed = start.elapsed().as_secs_f64();
        let due = base_ticks + (elapsed * speed / dt) as u64;
        let mut n = due.saturating_sub(done).min(MAX_BATCH);
        let stepped = n > 0;
        let mut alive = true;
        while n > 0 {
            v.step();
            done += 1;
            n -= 1;
            // a long catch-up batch still answers requests promptly
            if n % POLL_EVERY == 0 && n > 0 {
                while alive {
                    match rx.try_recv() {
                        Ok(r) => alive = handle_request(&mut v, &mut params, &out, r),
                        Err(_) => break,
                    }
                }
                if !alive {
                    return;
                }
            }
        }
        // further behind than a second of simulated time and a quarter of a
        // second of wall time: drop the backlog (at high speed factors one
        // simulated second is a few milliseconds, which a busy machine loses
        // in one scheduling hiccup)
        if due > done + (1.0f64.max(BACKLOG_WALL_S * speed) / dt) as u64 {
            start = Instant::now();
            base_ticks = done;
        }
        let had_events = flush_events(&mut v, &ev_tx);
        if stepped || had_events {
            out.publish(&v, &params);
        }
        let now = start.elapsed().as_secs_f64();
        let next = (done + 1 - base_ticks) as f64 * dt / speed;
        // wake at most every WAKE_S: the physics runs in batches, requests
        // interrupt the wait at once; behind schedule, only poll
        let wait = if next <= now {
            0.0
        } else {
            (next - now).clamp(WAKE_S, 0.5)
        };
        let got = if wait == 0.0 {
            rx.try_recv().map_err(|e| match e {
                mpsc::TryRecvError::Empty => RecvTimeoutError::Timeout,
                mpsc::TryRecvError::Disconnected => RecvTimeoutError::Disconnected,
            })
        } else {
            rx.recv_timeout(Duration::from_secs_f64(wait))
        };
        match got {
            Ok(r) => {
                let mut alive = handle_request(&mut v, &mut params, &out, r);
                while alive {
                    match rx.try_recv() {
                        Ok(r) => alive = handle_request(&mut v, &mut params, &out, r),
                        Err(_) => break,
                    }
                }
                flush_events(&mut v, &ev_tx);
                out.publish(&v, &params);
                if !alive {
                    break;
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
}

/// The simulation thread, running: its handle and how to stop it.
pub struct Sim {
    pub handle: SimHandle,
    thread: Option<std::thread::JoinHandle<()>>,
    tx: SyncSender<Request>,
}

impl Sim {
    /// Asks the simulation thread to stop; `join` waits for it.
    pub fn stop(&self) {
        let _ = self.tx.send(Request::Shutdown);
    }

    pub fn join(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Builds the vehicle of `cfg` (with initial membership functions `theta`)
/// and starts the thread that steps it; `system_id` is what MAV_SYS_ID
/// reads.
pub fn spawn_sim(cfg: &Config, theta: Option<[f64; N_PARAMS]>, system_id: u8) -> Result<Sim> {
    let mut v = Vehicle::new(cfg, options_from_config(cfg)).context("vehicle design failed")?;
    if let Some(th) = theta {
        v.autopilot.alt.fuzzy.theta = th;
        v.autopilot.alt.tuner.ekf.x = th;
    }
    let params = ParamState::new(cfg, system_id);
    let (tx, rx) = mpsc::sync_channel(256);
    let (snap_tx, snap_rx) = watch::channel(Arc::new(v.snapshot()));
    let (param_tx, param_rx) = watch::channel(Arc::new(params.list(&v)));
    let (ev_tx, _) = broadcast::channel(64);
    let speed = cfg.service.speed;
    let handle = SimHandle {
        tx: tx.clone(),
        snapshots: snap_rx,
        params: param_rx,
        events: ev_tx.clone(),
        speed,
    };
    let thread = std::thread::Builder::new()
        .name("sim".into())
        .spawn(move || {
            let out = Outputs {
                snapshots: snap_tx,
                params: param_tx,
            };
            sim_loop(v, params, rx, out, ev_tx, speed)
        })
        .context("cannot start the simulation thread")?;
    Ok(Sim {
        handle,
        thread: Some(thread),
        tx,
    })
}
