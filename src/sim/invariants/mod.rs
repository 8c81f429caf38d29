//! The vehicle's promises, written down once: predicates over the history
//! of [`Snapshot`]s, the events announced and the commands given. The
//! random flight explorer checks them at every tick; tests, the campaign
//! and the fuzzers can use the same [`Monitor`].
//!
//! | invariant | promise |
//! |---|---|
//! | [`Invariant::Fence`] | armed and in the air with an acting GF_ACTION, never further outside the fence than the braking distance at the speed it crossed with (plus a reaction time and the estimate's error) |
//! | [`Invariant::Failsafe`] | data-link, offboard-loss, battery, GPS-loss and motor failsafes act within their time plus one control period, and take their action |
//! | [`Invariant::Ground`] | never below the ground while armed, unless a crash is reported |
//! | [`Invariant::Disarm`] | no disarm in the air but a crash, a forced disarm or flight termination |
//! | [`Invariant::Numbers`] | no NaN or infinity in a snapshot (or, checked by the explorer, on the wire) |
//! | [`Invariant::Modes`] | a mode is left only on an accepted command or with an announcement |
//! | [`Invariant::Messages`] | at most one STATUSTEXT per distinct text per second |
//! | [`Invariant::Commands`] | every command answered exactly once, every refusal with a reason |
//! | [`Invariant::Sensors`] | after GPS loss, never further than [`Promises::gps_drift_m`] plus the sensors' dead-reckoning error ([`dead_reckoning_drift`]) from where it was lost before landing |

use crate::autopilot::ins::TIMEOUT_S as GPS_TIMEOUT_S;
use crate::sim::vehicle::{
    BatteryLevel, Command, DataLinkLossAction, Event, FenceAction, FlightMode, LandedState,
    LowBatteryAction, Reject, Snapshot, EVENT_REPEAT_S,
};
use std::collections::VecDeque;
use std::fmt;

/// Which promise a violation breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariant {
    Fence,
    Failsafe,
    Ground,
    Disarm,
    Numbers,
    Modes,
    Messages,
    Commands,
    Sensors,
}

/// A broken promise: which, when (simulated time) and how.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Violation {
    pub invariant: Invariant,
    pub time_s: f64,
    pub detail: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:?} at {:.3} s: {}",
            self.invariant, self.time_s, self.detail
        )
    }
}

/// The stated margins of the promises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Promises {
    /// fence: allowance for the estimate's error and the breach detection,
    /// horizontal and vertical [m]
    pub fence_tolerance_m: [f64; 2],
    /// fence: time from the crossing until braking starts [s]
    pub fence_reaction_s: f64,
    /// ground: how far the truth may sink below the ground (contact model) [m]
    pub ground_tolerance_m: f64,
    /// sensors: furthest horizontal drift after the position is lost, on
    /// top of what dead reckoning on the vehicle's sensors allows
    /// ([`dead_reckoning_drift`]) [m]
    pub gps_drift_m: f64,
}

impl Default for Promises {
    fn default() -> Self {
        Promises {
            fence_tolerance_m: [3.0, 2.0],
            fence_reaction_s: 1.0,
            ground_tolerance_m: 0.05,
            gps_drift_m: 30.0,
        }
    }
}

/// The answer a command got, as the monitor records it.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    Accepted,
    /// refused: DENIED, FAILED or TEMPORARILY_REJECTED, and why
    Refused(String),
    /// UNSUPPORTED: the result is the reason (PX4 sends no text with it)
    Unsupported,
}

impl Answer {
    pub fn of(r: &Result<(), Reject>) -> Answer {
        match r {
            Ok(()) => Answer::Accepted,
            Err(e) => Answer::Refused(e.text().to_string()),
        }
    }
}

/// What a command was, as far as the promises care.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CommandKind {
    /// a forced disarm (or flight termination)
    pub forced_disarm: bool,
    /// a ground-station heartbeat
    pub gcs_alive: bool,
    /// an offboard setpoint
    pub setpoint: bool,
    /// a GPS fault that stops the position fixes
    pub gps_lost: bool,
    /// a GPS fault cleared
    pub gps_back: bool,
    /// a fault that leaves the attitude unbounded, on the gyro (0: any
    /// fault) or the accelerometer (1: lost, OFF or STUCK, which stops the
    /// whole estimate), injected (true) or cleared (false)
    pub attitude_fault: Option<(usize, bool)>,
}

impl CommandKind {
    pub fn of(c: &Command) -> CommandKind {
        use crate::world::{Sensor, SensorFault};
        let mut k = CommandKind::default();
        match c {
            Command::Disarm { force: true } => k.forced_disarm = true,
            Command::GroundStationAlive => k.gcs_alive = true,
            Command::Setpoint { .. } => k.setpoint = true,
            Command::SensorFault {
                sensor: Sensor::Gps,
                fault,
            } => match fault {
                // no fixes at all; a stuck or wrong receiver still sends them
                SensorFault::Off => k.gps_lost = true,
                // any other fault replaces OFF: fixes come again
                _ => k.gps_back = true,
            },
            Command::SensorFault {
                sensor: Sensor::Gyro,
                fault,
            } => k.attitude_fault = Some((0, *fault != SensorFault::None)),
            Command::SensorFault {
                sensor: Sensor::Accel,
                fault,
            } => {
                let lost = matches!(fault, SensorFault::Off | SensorFault::Stuck);
                k.attitude_fault = Some((1, lost));
            }
            _ => {}
        }
        k
    }
}

/// An excursion outside the fence, horizontally or vertically: the
/// allowed depth was fixed when it began.
#[derive(Debug, Clone, Copy)]
struct Excursion {
    allowed: f64,
    started_s: f64,
}

/// What the transitions need of the previous tick (a copy of the whole
/// snapshot would cost more than the checks).
#[derive(Debug, Clone, Copy)]
struct Prev {
    time_s: f64,
    mode: FlightMode,
    landed: LandedState,
    armed: bool,
    z: f64,
    flyable: bool,
    battery: BatteryLevel,
    position_valid: bool,
}

impl Prev {
    fn of(s: &Snapshot) -> Prev {
        Prev {
            time_s: s.time_s,
            mode: s.mode,
            landed: s.landed,
            armed: s.armed,
            z: s.truth.state.pos[2],
            flyable: s.flyable,
            battery: s.battery.level,
            position_valid: s.estimate.position_valid,
        }
    }
}

/// Checks every promise tick by tick. Feed it each command's answer with
/// [`Monitor::command`], then each tick's snapshot and the events
/// announced since the previous tick with [`Monitor::tick`].
#[derive(Debug, Clone)]
pub struct Monitor {
    pub promises: Promises,
    prev: Option<Prev>,
    violations: Vec<Violation>,
    /// commands given since the last tick: (kind, answer count, answer)
    pending: Vec<(CommandKind, u32, Option<Answer>)>,
    accepted_since_tick: bool,
    forced_disarm_since_tick: bool,
    /// announcements of the last [`EVENT_REPEAT_S`] (time, text)
    recent: VecDeque<(f64, String)>,
    /// horizontal and vertical excursions, each from its own crossing
    excursion: [Option<Excursion>; 2],
    /// the fence the excursions are measured against (limits, zones)
    fence_key: (f64, f64, usize),
    last_gcs_s: Option<f64>,
    dl_fired_since_gcs: bool,
    last_setpoint_s: Option<f64>,
    /// a GPS fault that stops the fixes, since when
    gps_fault_s: Option<f64>,
    /// a gyro fault and an accelerometer loss: when injected, and when
    /// cleared (None: still on)
    attitude_faults: [Option<(f64, Option<f64>)>; 2],
    /// where the position was lost (truth, x y) while flying
    lost_at: Option<([f64; 2], f64)>,
    /// time of an expected failsafe reaction and what it is
    expect: Vec<(f64, Expect)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    /// the data-link failsafe: announced, then this mode (None: any)
    DataLink(Option<FlightMode>),
    /// leave offboard
    OffboardLoss,
    /// a landing or returning mode
    Landing(&'static str),
    /// the position is marked lost
    PositionLost,
}

fn finite3(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn landing_mode(m: FlightMode) -> bool {
    matches!(m, FlightMode::Land | FlightMode::Rtl)
}

impl Monitor {
    pub fn new(promises: Promises) -> Monitor {
        Monitor {
            promises,
            prev: None,
            violations: Vec::new(),
            pending: Vec::new(),
            accepted_since_tick: false,
            forced_disarm_since_tick: false,
            recent: VecDeque::new(),
            excursion: [None; 2],
            fence_key: (0.0, 0.0, 0),
            last_gcs_s: None,
            dl_fired_since_gcs: false,
            last_setpoint_s: None,
            gps_fault_s: None,
            attitude_faults: [None; 2],
            lost_at: None,
            expect: Vec::new(),
        }
    }

    /// The violations found so far.
    pub fn violations(&self) -> &[Violation] {
        &self.violations
    }

    pub fn take_violations(&mut self) -> Vec<Violation> {
        std::mem::take(&mut self.violations)
    }

    fn violate(&mut self, invariant: Invariant, time_s: f64, detail: String) {
        // one report per invariant is enough to shrink on
        if self.violations.iter().any(|v| v.invariant == invariant) {
            return;
        }
        self.violations.push(Violation {
            invariant,
            time_s,
            detail,
        });
    }

    /// A command was given (`kind`); returns its slot, to be answered with
    /// [`Monitor::answer`] exactly once.
    pub fn command(&mut self, kind: CommandKind) -> usize {
        self.pending.push((kind, 0, None));
        self.pending.len() - 1
    }

    /// The answer to the command in `slot`, at simulated time `time_s`.
    pub fn answer(&mut self, slot: usize, time_s: f64, a: Answer) {
        let Some(p) = self.pending.get_mut(slot) else {
            self.violate(
                Invariant::Commands,
                time_s,
                format!("an answer to command slot {slot}, which was never given"),
            );
            return;
        };
        p.1 += 1;
        let (kind, n) = (p.0, p.1);
        if n == 1 {
            p.2 = Some(a.clone());
        }
        if n > 1 {
            self.violate(
                Invariant::Commands,
                time_s,
                "a command was answered twice".into(),
            );
            return;
        }
        if let Answer::Refused(why) = &a {
            if why.trim().is_empty() {
                self.violate(
                    Invariant::Commands,
                    time_s,
                    "a refusal without a reason".into(),
                );
            }
        }
        if a == Answer::Accepted {
            self.accepted_since_tick = true;
            if kind.forced_disarm {
                self.forced_disarm_since_tick = true;
            }
            if kind.setpoint {
                self.last_setpoint_s = Some(time_s);
            }
            if kind.gps_lost && self.gps_fault_s.is_none() {
                self.gps_fault_s = Some(time_s);
            }
            if kind.gps_back {
                self.gps_fault_s = None;
            }
            match kind.attitude_fault {
                Some((i, true)) => self.attitude_faults[i] = Some((time_s, None)),
                Some((i, false)) => {
                    if let Some((at, None)) = self.attitude_faults[i] {
                        self.attitude_faults[i] = Some((at, Some(time_s)));
                    }
                }
                None => {}
            }
        }
        if kind.gcs_alive {
            self.last_gcs_s = Some(time_s);
            self.dl_fired_since_gcs = false;
        }
    }

    /// Checks one tick: the snapshot after it and the events announced
    /// since the last call. Returns the number of violations so far.
    pub fn tick(&mut self, s: &Snapshot, events: &[Event]) -> usize {
        let t = s.time_s;
        // commands: each answered exactly once
        for (i, (_, n, _)) in self.pending.iter().enumerate() {
            if *n != 1 {
                let d = format!("command {i} of this tick answered {n} times");
                self.violate(Invariant::Commands, t, d);
                break;
            }
        }
        self.pending.clear();
        // messages: one per text per second
        while self
            .recent
            .front()
            .is_some_and(|(t0, _)| t - t0 >= EVENT_REPEAT_S - 1e-9)
        {
            self.recent.pop_front();
        }
        for e in events {
            if e.text.is_empty() {
                continue;
            }
            if self.recent.iter().any(|(_, x)| *x == e.text) {
                let d = format!("\"{}\" announced twice within {EVENT_REPEAT_S} s", e.text);
                self.violate(Invariant::Messages, t, d);
            }
            self.recent.push_back((t, e.text.clone()));
        }
        self.check_numbers(s);
        self.check_ground(s);
        self.check_fence(s);
        if let Some(p) = self.prev {
            self.check_transitions(&p, s, events);
        }
        self.check_failsafes(s, events);
        self.check_sensors(s);
        self.accepted_since_tick = false;
        self.forced_disarm_since_tick = false;
        self.prev = Some(Prev::of(s));
        self.violations.len()
    }

    fn check_numbers(&mut self, s: &Snapshot) {
        let tr = &s.truth;
        let e = &s.estimate;
        let a = &s.alt;
        let b = &s.battery;
        let groups: [(&str, &[f64]); 20] = [
            ("pos", &s.pos),
            ("vel", &s.vel),
            ("accel", &s.accel),
            ("att", &s.att),
            ("rate", &s.rate),
            ("pwm", &s.pwm),
            ("thrust", &s.thrust),
            ("effectiveness", &s.effectiveness),
            ("theta", &s.theta),
            ("hold_xy", &s.hold_xy),
            ("home_xy", &s.home_xy),
            ("truth.pos", &tr.state.pos),
            ("truth.vel", &tr.state.vel),
            ("truth.att", &tr.state.att),
            ("truth.rate", &tr.state.rate),
            ("truth.thrust", &tr.state.thrust),
            ("estimate.pos_var", &e.pos_var),
            ("estimate.vel_var", &e.vel_var),
            ("vibration", &s.vibration),
            ("truth.wind", &tr.wind),
        ];
        for (name, v) in groups {
            if !finite3(v) {
                self.violate(Invariant::Numbers, s.time_s, format!("{name} = {v:?}"));
                return;
            }
        }
        let scalars = [
            ("setpoint_z", s.setpoint_z),
            ("alt.pwm", a.pwm),
            ("alt.t", a.t),
            ("alt.e", a.e),
            ("alt.e_dot", a.e_dot),
            ("alt.eff_hat", a.eff_hat),
            ("alt.z_m", a.z_m),
            ("alt.eps", a.eps),
            ("alt.cost", a.cost),
            ("battery.voltage", b.voltage),
            ("battery.current", b.current),
            ("battery.remaining", b.remaining),
            ("estimate.specific_force_z", e.specific_force_z),
            ("truth.impact_speed", tr.impact_speed),
        ];
        for (name, v) in scalars {
            if !v.is_finite() {
                self.violate(Invariant::Numbers, s.time_s, format!("{name} = {v}"));
                return;
            }
        }
        for (name, v) in [("alt.k", &a.k), ("alt.x", &a.x)] {
            if !finite3(v) {
                self.violate(Invariant::Numbers, s.time_s, format!("{name} = {v:?}"));
                return;
            }
        }
    }

    fn check_ground(&mut self, s: &Snapshot) {
        let z = s.truth.state.pos[2];
        if s.armed && z < -self.promises.ground_tolerance_m && s.crashed.is_none() {
            let d = format!("armed {:.3} m below the ground, no crash reported", -z);
            self.violate(Invariant::Ground, s.time_s, d);
        }
    }

    fn check_fence(&mut self, s: &Snapshot) {
        let acting = !matches!(s.fence.action, FenceAction::None | FenceAction::Warn);
        let flying = s.armed && s.landed != LandedState::OnGround;
        if !acting || !flying || s.fence.is_open() {
            self.excursion = [None; 2];
            return;
        }
        // a new fence (an upload, a new GF_MAX_*_DIST) starts new excursions
        let key = (
            s.fence.max_hor_m,
            s.fence.max_ver_m,
            std::sync::Arc::as_ptr(&s.fence.zones) as usize,
        );
        if key != self.fence_key {
            self.fence_key = key;
            self.excursion = [None; 2];
        }
        let p = s.truth.state.pos;
        let v = s.truth.state.vel;
        let ex = s.fence.excess([p[0], p[1]], p[2]);
        let pr = self.promises;
        // speed toward the outside on each axis, and its braking deceleration
        let speed = [v[0].hypot(v[1]), v[2].max(0.0)];
        // a fence is kept on the position the vehicle knows: without one
        // (GNSS lost: the vehicle lands blind, the drift promise holds it)
        // the horizontal fence cannot be, nor the ceiling without a height;
        // when it is known again, an excursion starts from where it is
        let known = [s.estimate.position_valid, s.estimate.height_valid];
        for (i, what) in [(0, "horizontally"), (1, "above the ceiling")] {
            if ex[i] <= 0.0 || !known[i] {
                self.excursion[i] = None;
                continue;
            }
            // a fence that comes into force (or moves) with the vehicle
            // outside starts the excursion where the vehicle is
            let x = *self.excursion[i].get_or_insert_with(|| {
                let (u, a) = (speed[i], s.failsafe.brake_accel[i].max(0.1));
                Excursion {
                    allowed: ex[i]
                        + pr.fence_tolerance_m[i]
                        + u * (pr.fence_reaction_s + s.failsafe.brake_ramp_s[i].max(0.0))
                        + u * u / (2.0 * a),
                    started_s: s.time_s,
                }
            });
            if ex[i] > x.allowed {
                let d = format!(
                    "{:.2} m outside the fence {what} (allowed {:.2} m from the excursion at {:.2} s)",
                    ex[i], x.allowed, x.started_s
                );
                self.violate(Invariant::Fence, s.time_s, d);
            }
        }
    }

    /// Announced within the last second (this tick's events included).
    fn announced(&self, events: &[Event]) -> bool {
        events.iter().any(|e| !e.text.is_empty()) || !self.recent.is_empty()
    }

    fn check_transitions(&mut self, p: &Prev, s: &Snapshot, events: &[Event]) {
        let t = s.time_s;
        let announced = self.announced(events);
        if p.mode != s.mode && !self.accepted_since_tick && !announced {
            let d = format!(
                "{:?} -> {:?} with no command and no announcement",
                p.mode, s.mode
            );
            self.violate(Invariant::Modes, t, d);
        }
        let in_air = p.landed != LandedState::OnGround && p.z > 0.3;
        if p.armed && !s.armed && in_air {
            let terminated = events
                .iter()
                .any(|e| e.text.contains("terminat") || e.text.contains("forced"));
            if s.crashed.is_none() && !self.forced_disarm_since_tick && !terminated {
                let d = format!(
                    "disarmed {:.2} m up in {:?} without a crash, force or termination",
                    p.z, p.mode
                );
                self.violate(Invariant::Disarm, t, d);
            }
        }
        // failsafe triggers seen on this transition
        let dt = s.time_s - p.time_s;
        let flying = s.armed && s.landed != LandedState::OnGround;
        if flying && p.flyable && !s.flyable {
            self.expect.push((t + dt, Expect::Landing("motor failure")));
        }
        if flying && s.battery.level > p.battery {
            let act = s.failsafe.low_battery_action;
            let lands = match s.battery.level {
                BatteryLevel::Critical => act != LowBatteryAction::Warn,
                BatteryLevel::Emergency => act != LowBatteryAction::Warn,
                _ => false,
            };
            if lands {
                self.expect.push((t + dt, Expect::Landing("battery")));
            }
        }
        if flying && p.position_valid && !s.estimate.position_valid {
            self.expect.push((t + dt, Expect::Landing("position lost")));
            self.lost_at = Some(([s.truth.state.pos[0], s.truth.state.pos[1]], s.time_s));
        }
    }

    fn check_failsafes(&mut self, s: &Snapshot, events: &[Event]) {
        let t = s.time_s;
        let f = s.failsafe;
        let flying = s.armed && s.landed != LandedState::OnGround;
        let dt = self
            .prev
            .as_ref()
            .map_or(0.001, |p| (t - p.time_s).max(1e-6));
        // data link: silence for COM_DL_LOSS_T while flying
        if f.dl_loss_action != DataLinkLossAction::Disabled && !self.dl_fired_since_gcs {
            if let Some(t0) = self.last_gcs_s {
                if events
                    .iter()
                    .any(|e| e.text.starts_with("Ground station link lost"))
                {
                    self.dl_fired_since_gcs = true;
                } else if flying && t - t0 >= f.dl_loss_s + dt + 1e-9 {
                    let mode = match f.dl_loss_action {
                        DataLinkLossAction::Hold => Some(FlightMode::Hold),
                        DataLinkLossAction::ReturnToLaunch => None,
                        _ => Some(FlightMode::Land),
                    };
                    self.dl_fired_since_gcs = true;
                    self.expect.push((t, Expect::DataLink(mode)));
                }
            }
        }
        // offboard: no setpoint for COM_OF_LOSS_T
        if s.mode == FlightMode::Offboard && flying {
            let stale = self
                .last_setpoint_s
                .is_none_or(|t0| t - t0 > f.offboard_loss_s + 2.0 * dt + 1e-9);
            if stale {
                self.expect.push((t, Expect::OffboardLoss));
            }
        }
        // GPS: a fault that stops the fixes marks the position lost in time
        if let Some(t0) = self.gps_fault_s.filter(|_| f.gps_fusion) {
            if flying && s.estimate.position_valid && t - t0 > GPS_TIMEOUT_S + 2.0 * dt + 1e-9 {
                self.expect.push((t, Expect::PositionLost));
            }
        }
        let due: Vec<(f64, Expect)> = self
            .expect
            .iter()
            .copied()
            .filter(|(at, _)| *at <= t + 1e-9)
            .collect();
        self.expect.retain(|(at, _)| *at > t + 1e-9);
        let still_flying = s.armed && s.landed != LandedState::OnGround && s.crashed.is_none();
        for (_, e) in due {
            if !still_flying {
                continue;
            }
            let ok = match e {
                Expect::DataLink(m) => m.is_none_or(|m| s.mode == m) || landing_mode(s.mode),
                Expect::OffboardLoss => s.mode != FlightMode::Offboard,
                Expect::Landing(_) => landing_mode(s.mode) || s.landed == LandedState::Landing,
                Expect::PositionLost => !s.estimate.position_valid,
            };
            // a fresh setpoint since the offboard check counts as kept
            let ok = ok || (e == Expect::OffboardLoss && self.setpoint_fresh(s));
            if !ok {
                let what = match e {
                    Expect::DataLink(_) => "data-link loss".to_string(),
                    Expect::OffboardLoss => "offboard loss".to_string(),
                    Expect::Landing(w) => w.to_string(),
                    Expect::PositionLost => "GPS loss detection".to_string(),
                };
                let d = format!("{what} failsafe did not act in time (mode {:?})", s.mode);
                self.violate(Invariant::Failsafe, t, d);
            }
        }
    }

    fn setpoint_fresh(&self, s: &Snapshot) -> bool {
        self.last_setpoint_s
            .is_some_and(|t0| s.time_s - t0 <= s.failsafe.offboard_loss_s)
    }

    fn check_sensors(&mut self, s: &Snapshot) {
        let flying = s.armed && s.landed != LandedState::OnGround;
        if !flying || s.estimate.position_valid {
            self.lost_at = None;
            return;
        }
        if let Some((a, t0)) = self.lost_at {
            // the bound is dead reckoning's on a healthy gyro: a gyro fault
            // or a lost IMU during the blind flight (or in the attitude's
            // recovery time before it) leaves the tilt, and so the drift,
            // unbounded
            let blind_from = t0 - GPS_TIMEOUT_S - GYRO_RECOVERY_S;
            if self
                .attitude_faults
                .iter()
                .any(|f| f.is_some_and(|(_, cleared)| cleared.is_none_or(|c| c >= blind_from)))
            {
                return;
            }
            let p = s.truth.state.pos;
            let d = (p[0] - a[0]).hypot(p[1] - a[1]);
            // dead reckoning began when the fixes stopped, a timeout earlier
            let blind = s.time_s - t0 + GPS_TIMEOUT_S;
            let allowed = self.promises.gps_drift_m + dead_reckoning_drift(s, blind);
            if d > allowed {
                let d = format!(
                    "drifted {d:.1} m in {blind:.1} s without GNSS (promised {allowed:.1} m)"
                );
                self.violate(Invariant::Sensors, s.time_s, d);
            }
        }
    }
}

/// How long after a gyro fault clears the attitude estimate may still be
/// off [s] (the drift promise counts only blind flight after it).
pub const GYRO_RECOVERY_S: f64 = 10.0;

/// How far dead reckoning can drift in `t` seconds without GNSS on the
/// vehicle's sensors (three sigma): a constant acceleration error `a` and
/// a tilt growing at the residual gyro bias `w`, d = a t^2 / 2 + g w t^3 / 6.
pub fn dead_reckoning_drift(s: &Snapshot, t: f64) -> f64 {
    let [a, w] = s.failsafe.blind_error;
    let t = t.max(0.0);
    0.5 * a * t * t + 9.81 * w * t * t * t / 6.0
}

impl Default for Monitor {
    fn default() -> Self {
        Monitor::new(Promises::default())
    }
}

#[cfg(test)]
mod tests;
