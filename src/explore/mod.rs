//! The random flight explorer: sequences of inputs drawn from what clients
//! really send (COMMAND_LONG / COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED
//! streams of any type mask and frame, MANUAL_CONTROL, mission, fence and
//! rally uploads, parameter writes, ground-station silence), flown
//! in-process on simulated time through the same pure translations the
//! MAVLink links use, with every promise of [`crate::sim::invariants`]
//! checked at every tick and the telemetry checked on the wire. A failing
//! sequence is shrunk to a minimal one and kept as replayable JSON.
#![allow(deprecated)]

pub mod batch;
pub mod generate;
pub mod shrink;

use crate::config::{self, Config, Defaults};
use crate::mavlink::command::{command_action, AckResult, Action, CommandIn};
use crate::mavlink::geo::Home;
use crate::mavlink::items::{Geometry, ListKind};
use crate::mavlink::mission::{item_refusal, list_command, read_item, ItemIn};
use crate::mavlink::setpoint::{setpoint_local, sticks};
use crate::mavlink::telemetry::{telemetry, Identity, STREAMS};
use crate::service::params::ParamState;
use crate::service::{apply_command, apply_fault};
use crate::sim::invariants::{Answer, CommandKind, Invariant, Monitor, Promises, Violation};
use crate::sim::vehicle::{
    options_from_config, Command, Event, FlightMode, Reject, Snapshot, Vehicle,
};
use serde::{Deserialize, Serialize};

/// One input of a sequence. Streams and waits last `secs` of simulated
/// time; the ground station's heartbeat (1 Hz) goes on throughout unless
/// it is [`Input::Silence`]d.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "input", rename_all = "snake_case")]
pub enum Input {
    /// COMMAND_LONG (`int` None) or COMMAND_INT (`int` = x, y degE7 and frame)
    Command {
        id: u16,
        #[serde(with = "num::arr")]
        params: [f32; 7],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        int: Option<(i32, i32, u8)>,
    },
    /// SET_POSITION_TARGET_LOCAL_NED at `hz` for `secs`
    Setpoint {
        frame: u8,
        mask: u16,
        #[serde(with = "num::arr")]
        pos: [f32; 3],
        #[serde(with = "num::arr")]
        vel: [f32; 3],
        #[serde(with = "num::one")]
        yaw: f32,
        #[serde(with = "num::one")]
        yaw_rate: f32,
        hz: f64,
        secs: f64,
    },
    /// MANUAL_CONTROL at `hz` for `secs` (x, y, r in [-1000, 1000], z in [0, 1000])
    Sticks {
        x: i16,
        y: i16,
        z: i16,
        r: i16,
        hz: f64,
        secs: f64,
    },
    /// a whole list upload: MISSION_COUNT then each MISSION_ITEM_INT
    Upload { kind: UploadKind, items: Vec<Item> },
    /// PARAM_SET
    Param { name: String, value: f64 },
    /// no ground-station heartbeat for `secs`
    Silence { secs: f64 },
    /// nothing new for `secs`
    Wait { secs: f64 },
}

/// Which list an upload replaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UploadKind {
    Mission,
    Fence,
    Rally,
}

/// One MISSION_ITEM_INT as a client sends it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Item {
    pub command: u16,
    pub frame: u8,
    #[serde(with = "num::arr")]
    pub params: [f32; 4],
    pub x: i32,
    pub y: i32,
    #[serde(with = "num::one")]
    pub z: f32,
}

/// Floats as JSON keeps them: finite ones as numbers, NaN and the
/// infinities as the strings "NaN", "inf" and "-inf" (null reads as NaN).
mod num {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum F {
        N(f32),
        S(String),
        Null(()),
    }

    fn to(v: f32) -> F {
        if v.is_finite() {
            F::N(v)
        } else if v.is_nan() {
            F::S("NaN".into())
        } else if v > 0.0 {
            F::S("inf".into())
        } else {
            F::S("-inf".into())
        }
    }

    fn from<E: Error>(f: F) -> Result<f32, E> {
        match f {
            F::N(v) => Ok(v),
            F::Null(()) => Ok(f32::NAN),
            F::S(s) => match s.as_str() {
                "NaN" | "nan" => Ok(f32::NAN),
                "inf" | "+inf" => Ok(f32::INFINITY),
                "-inf" => Ok(f32::NEG_INFINITY),
                other => Err(E::custom(format!(
                    "`{other}` is not a number, NaN, inf or -inf"
                ))),
            },
        }
    }

    pub mod one {
        use super::*;
        pub fn serialize<S: Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
            to(*v).serialize(s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
            from(F::deserialize(d)?)
        }
    }

    pub mod arr {
        use super::*;
        pub fn serialize<S: Serializer, const N: usize>(
            v: &[f32; N],
            s: S,
        ) -> Result<S::Ok, S::Error> {
            v.iter().map(|x| to(*x)).collect::<Vec<F>>().serialize(s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
            d: D,
        ) -> Result<[f32; N], D::Error> {
            let v = Vec::<F>::deserialize(d)?;
            if v.len() != N {
                return Err(D::Error::custom(format!(
                    "{} numbers where {N} belong",
                    v.len()
                )));
            }
            let mut out = [0.0; N];
            for (o, f) in out.iter_mut().zip(v) {
                *o = from(f)?;
            }
            Ok(out)
        }
    }
}

/// A sequence and the vehicle it flies: sensor profile and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// `ideal`, `typical` or `poor`
    pub sensors: String,
    pub seed: u64,
    /// break the fence on purpose (the explorer's self-test)
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub sabotage_fence: bool,
    pub steps: Vec<Input>,
}

/// A sequence with what it broke, as written to `tests/data/explore/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    #[serde(default)]
    pub note: String,
    pub sequence: Sequence,
    #[serde(default)]
    pub violations: Vec<Violation>,
}

/// What a flight of a sequence came to.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub violations: Vec<Violation>,
    pub sim_s: f64,
    pub ticks: u64,
    /// commands given and refused (with a reason)
    pub commands: u64,
    pub refused: u64,
    pub snapshot: Snapshot,
}

impl Outcome {
    pub fn broke(&self, inv: Invariant) -> bool {
        self.violations.iter().any(|v| v.invariant == inv)
    }
}

/// Longest stream or wait of one input [s].
pub const MAX_STEP_S: f64 = 120.0;
/// Telemetry is built and checked for NaN and infinity this often [s].
const WIRE_CHECK_S: f64 = 1.0;
/// The time a command's answer takes to come back, during which the
/// vehicle flies on [s] (one telemetry period).
const AFTER_COMMAND_S: f64 = 0.05;
/// Simulated time on the ground before the first input: the vehicle has
/// booted and its estimator aligned, as a client finds it when it connects
/// (PX4 arms only after EKF2's alignment; here after `ins::ALIGN_S`) [s].
pub const BOOT_S: f64 = crate::autopilot::ins::ALIGN_S + 0.5;

/// The vehicle the explorer flies: `serve`'s (x500) with the sequence's
/// sensor profile and seed, failure injection enabled (SYS_FAILURE_EN 1,
/// as a test bench sets it; a sequence may still switch it off).
pub fn config_for(seq: &Sequence) -> Result<Config, config::ConfigError> {
    let sets = vec![
        format!("sensors.profile=\"{}\"", seq.sensors),
        format!("sensors.seed={}", seq.seed),
        "service.failure_injection=true".to_string(),
    ];
    config::load_with(Defaults::serve(), None, &sets)
}

/// Everything an input needs to reach the vehicle.
struct Rig<'o> {
    observe: &'o mut dyn FnMut(&Snapshot, &[Event]),
    v: Vehicle,
    params: ParamState,
    home: Home,
    ident: Identity,
    max_alt: f64,
    mon: Monitor,
    commands: u64,
    refused: u64,
    silent_until: f64,
    next_heartbeat: f64,
    next_wire: f64,
    /// a number on the wire that is not finite
    wire: Option<Violation>,
}

impl Rig<'_> {
    fn time(&self) -> f64 {
        self.v.time_s()
    }

    /// Records a command and its answer with the monitor.
    fn answered(&mut self, kind: CommandKind, a: Answer) {
        let t = self.time();
        let slot = self.mon.command(kind);
        self.commands += 1;
        if a != Answer::Accepted {
            self.refused += 1;
        }
        self.mon.answer(slot, t, a);
    }

    fn apply(&mut self, c: Command) -> Result<(), Reject> {
        apply_command(&mut self.v, &self.params, c)
    }

    /// A COMMAND_LONG / COMMAND_INT, acted on as a link acts on it.
    fn command(&mut self, id: u16, params: [f32; 7], int: Option<(i32, i32, u8)>) {
        let c = CommandIn {
            command: id,
            params,
            int,
            target_system: 1,
            target_component: 1,
        };
        let snap = self.v.snapshot();
        let mut kind = CommandKind::default();
        let answer = match command_action(&c, &snap, &self.home) {
            Action::Ack(AckResult::Accepted, _) => Answer::Accepted,
            Action::Ack(AckResult::Unsupported, None) => Answer::Unsupported,
            Action::Ack(_, why) => Answer::Refused(why.unwrap_or_default()),
            Action::Vehicle(cmd) => {
                kind = CommandKind::of(&cmd);
                Answer::of(&self.apply(cmd))
            }
            Action::Vehicles(cmds) => {
                let mut r = Ok(());
                for cmd in cmds {
                    let k = CommandKind::of(&cmd);
                    kind.forced_disarm |= k.forced_disarm;
                    r = self.apply(cmd);
                    if r.is_err() {
                        break;
                    }
                }
                Answer::of(&r)
            }
            Action::Fault { motor, lost } => {
                Answer::of(&apply_fault(&mut self.v, &self.params, motor, lost))
            }
            Action::Mission(seq) => Answer::of(
                &self
                    .apply(Command::SetMissionCurrent(seq))
                    .and_then(|_| self.apply(Command::SetMode(FlightMode::Mission))),
            ),
            // in process there is no state folder: the link's answer then
            Action::Storage(_) => Answer::Unsupported,
            Action::Interval(mid, _) | Action::Request(mid) => {
                if STREAMS.iter().any(|(s, _)| *s == mid) {
                    Answer::Accepted
                } else {
                    Answer::Unsupported
                }
            }
        };
        self.answered(kind, answer);
    }

    fn upload(&mut self, kind: UploadKind, items: &[Item]) {
        let home = self.home;
        let to_world = move |lat: f64, lon: f64| home.to_world(lat, lon);
        let g = Geometry {
            home_alt_m: self.home.alt_m,
            max_alt_m: self.max_alt,
            to_world: &to_world,
        };
        let lk = match kind {
            UploadKind::Mission => ListKind::Mission,
            UploadKind::Fence => ListKind::Fence,
            UploadKind::Rally => ListKind::Rally,
        };
        let mut read = Vec::with_capacity(items.len());
        for (i, it) in items.iter().enumerate() {
            let raw = ItemIn {
                params: it.params,
                x: it.x,
                y: it.y,
                z: it.z,
                seq: i as u16,
                command: it.command,
                target_system: 1,
                target_component: 1,
                frame: it.frame,
                current: false,
                autocontinue: true,
                mission_type: lk.wire(),
            };
            match read_item(lk, &raw, &g) {
                Ok(m) => read.push(m),
                Err(e) => {
                    let why = item_refusal(&e).1.to_string();
                    self.answered(CommandKind::default(), Answer::Refused(why));
                    return;
                }
            }
        }
        let a = match list_command(lk, read, &g) {
            Ok(cmd) => Answer::of(&self.apply(cmd)),
            Err(why) => Answer::Refused(why),
        };
        self.answered(CommandKind::default(), a);
    }

    /// One tick: the ground station's heartbeat when due, the physics and
    /// the autopilot, then every promise and (now and then) the wire.
    fn tick(&mut self) -> bool {
        let t = self.time();
        if t >= self.next_heartbeat {
            self.next_heartbeat += 1.0;
            if t >= self.silent_until {
                // a heartbeat, not a command: the monitor times the data
                // link by it, the statistics do not count it
                let r = self.apply(Command::GroundStationAlive);
                let slot = self
                    .mon
                    .command(CommandKind::of(&Command::GroundStationAlive));
                self.mon.answer(slot, t, Answer::of(&r));
            }
        }
        self.v.step();
        let snap = self.v.snapshot();
        let events = std::mem::take(&mut self.v.events);
        (self.observe)(&snap, &events);
        let n = self.mon.tick(&snap, &events);
        if snap.time_s >= self.next_wire {
            self.next_wire += WIRE_CHECK_S;
            if let Some(why) = wire_nonfinite(&snap, &self.home, &self.ident) {
                self.wire_violation(snap.time_s, why);
            }
        }
        n == 0
    }

    fn wire_violation(&mut self, time_s: f64, detail: String) {
        self.wire.get_or_insert(Violation {
            invariant: Invariant::Numbers,
            time_s,
            detail,
        });
    }

    /// Flies `secs`, calling `each` at the start of every tick with the
    /// time since the start. Stops early on a violation.
    fn fly(&mut self, secs: f64, mut each: impl FnMut(&mut Self, f64)) -> bool {
        let dt = self.v.dt();
        let n = (secs.clamp(0.0, MAX_STEP_S) / dt).round() as u64;
        for k in 0..n {
            each(self, k as f64 * dt);
            if !self.tick() || self.wire.is_some() {
                return false;
            }
        }
        true
    }
}

/// A telemetry message with a NaN or infinite number, named (MAVLink
/// fields where the protocol defines NaN as "unknown" are allowed).
pub fn wire_nonfinite(s: &Snapshot, home: &Home, ident: &Identity) -> Option<String> {
    for (id, _) in STREAMS {
        for m in telemetry(*id, s, home, ident) {
            let text = format!("{m:?}");
            if let Some(field) = nonfinite_field(&text) {
                let head: String = text.chars().take(160).collect();
                return Some(format!("message {id} field {field}: {head}..."));
            }
        }
    }
    None
}

/// Fields MAVLink documents as NaN when unknown, which PX4 sends so.
const NAN_ALLOWED: &[&str] = &[
    "altitude_terrain",
    "bottom_clearance",
    // "if unknown, assign NaN to the first element" (ODOMETRY)
    "pose_covariance",
    "velocity_covariance",
];

/// The first `field: NaN|inf` in a Debug rendering, outside the allowed fields.
fn nonfinite_field(text: &str) -> Option<String> {
    let mut field = "";
    for tok in text.split([' ', ',', '(', ')', '{', '}', '[', ']']) {
        if let Some(name) = tok.strip_suffix(':') {
            field = name;
            continue;
        }
        if matches!(tok, "NaN" | "inf" | "-inf") && !NAN_ALLOWED.contains(&field) {
            return Some(field.to_string());
        }
    }
    None
}

/// Flies a sequence and checks every promise; stops at the first tick
/// with a violation.
pub fn run(seq: &Sequence) -> Result<Outcome, config::ConfigError> {
    run_with(seq, Promises::default())
}

pub fn run_with(seq: &Sequence, promises: Promises) -> Result<Outcome, config::ConfigError> {
    run_observed(seq, promises, &mut |_, _| {})
}

/// As [`run_with`], showing `observe` every tick's snapshot and the
/// announcements (STATUSTEXT) of that tick.
pub fn run_observed(
    seq: &Sequence,
    promises: Promises,
    observe: &mut dyn FnMut(&Snapshot, &[Event]),
) -> Result<Outcome, config::ConfigError> {
    let cfg = config_for(seq)?;
    let mut v = match Vehicle::new(&cfg, options_from_config(&cfg)) {
        Ok(v) => v,
        Err(e) => {
            return Err(config::ConfigError::Invalid {
                field: "lqr".into(),
                value: String::new(),
                allowed: e.to_string(),
            })
        }
    };
    if seq.sabotage_fence {
        v.autopilot.fence_enforced = false;
    }
    let s = &cfg.service;
    let mut rig = Rig {
        observe,
        params: ParamState::new(&cfg, s.system_id),
        home: Home {
            lat_deg: s.home_lat_deg,
            lon_deg: s.home_lon_deg,
            alt_m: s.home_alt_m,
        },
        ident: Identity {
            sysid: s.system_id,
            autopilot: mavlink::dialects::common::MavAutopilot::MAV_AUTOPILOT_PX4,
        },
        max_alt: s.max_alt_m,
        mon: Monitor::new(promises),
        commands: 0,
        refused: 0,
        silent_until: 0.0,
        next_heartbeat: 0.0,
        next_wire: 0.0,
        wire: None,
        v,
    };
    rig.fly(BOOT_S, |_, _| {});
    for step in &seq.steps {
        let ok = match step {
            Input::Command { id, params, int } => {
                rig.command(*id, *params, *int);
                rig.fly(AFTER_COMMAND_S, |_, _| {})
            }
            Input::Setpoint {
                frame,
                mask,
                pos,
                vel,
                yaw,
                yaw_rate,
                hz,
                secs,
            } => {
                let period = 1.0 / hz.clamp(0.2, 100.0);
                let mut next = 0.0;
                let m = mavlink::dialects::common::SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: 0,
                    x: pos[0],
                    y: pos[1],
                    z: pos[2],
                    vx: vel[0],
                    vy: vel[1],
                    vz: vel[2],
                    afx: 0.0,
                    afy: 0.0,
                    afz: 0.0,
                    yaw: *yaw,
                    yaw_rate: *yaw_rate,
                    type_mask:
                        mavlink::dialects::common::PositionTargetTypemask::from_bits_truncate(*mask),
                    target_system: 1,
                    target_component: 1,
                    coordinate_frame: frame_of(*frame),
                };
                rig.fly(*secs, |r, t| {
                    if t + 1e-9 >= next {
                        next += period;
                        let snap = r.v.snapshot();
                        if let Ok(c) = setpoint_local(&m, &snap) {
                            let k = CommandKind::of(&c);
                            let a = Answer::of(&r.apply(c));
                            // setpoints carry no COMMAND_ACK: only their effect counts
                            if a == Answer::Accepted {
                                let slot = r.mon.command(k);
                                let now = r.time();
                                r.mon.answer(slot, now, a);
                            }
                        }
                    }
                })
            }
            Input::Sticks {
                x,
                y,
                z,
                r: yaw,
                hz,
                secs,
            } => {
                let period = 1.0 / hz.clamp(0.2, 100.0);
                let mut next = 0.0;
                let m = mavlink::dialects::common::MANUAL_CONTROL_DATA {
                    x: *x,
                    y: *y,
                    z: *z,
                    r: *yaw,
                    buttons: 0,
                    target: 1,
                    ..Default::default()
                };
                let st = sticks(&m);
                rig.fly(*secs, |r, t| {
                    if t + 1e-9 >= next {
                        next += period;
                        let _ = r.apply(Command::Sticks(st));
                    }
                })
            }
            Input::Upload { kind, items } => {
                rig.upload(*kind, items);
                rig.fly(AFTER_COMMAND_S, |_, _| {})
            }
            Input::Param { name, value } => {
                let a = match rig.params.set(&mut rig.v, name, *value) {
                    Ok(_) => Answer::Accepted,
                    Err(crate::service::params::ParamError::Unknown) => {
                        Answer::Refused(format!("{name}: no such parameter"))
                    }
                    Err(crate::service::params::ParamError::Refused(_, why)) => {
                        Answer::Refused(why)
                    }
                };
                rig.answered(CommandKind::default(), a);
                rig.fly(AFTER_COMMAND_S, |_, _| {})
            }
            Input::Silence { secs } => {
                rig.silent_until = rig.time() + secs.clamp(0.0, MAX_STEP_S);
                rig.fly(*secs, |_, _| {})
            }
            Input::Wait { secs } => rig.fly(*secs, |_, _| {}),
        };
        if !ok {
            break;
        }
    }
    let mut violations = rig.mon.take_violations();
    violations.extend(rig.wire.take());
    Ok(Outcome {
        violations,
        sim_s: rig.time(),
        ticks: rig.v.tick(),
        commands: rig.commands,
        refused: rig.refused,
        snapshot: rig.v.snapshot(),
    })
}

/// MAV_FRAME from its number (an unknown number reads as a frame the
/// setpoint decoder refuses).
fn frame_of(f: u8) -> mavlink::dialects::common::MavFrame {
    use mavlink::dialects::common::MavFrame;
    known_frame(f).unwrap_or(MavFrame::MAV_FRAME_MISSION)
}

fn known_frame(f: u8) -> Option<mavlink::dialects::common::MavFrame> {
    use crate::mavlink::ids::frame as id;
    use mavlink::dialects::common::MavFrame::*;
    Some(match f {
        id::MAV_FRAME_GLOBAL => MAV_FRAME_GLOBAL,
        id::MAV_FRAME_LOCAL_NED => MAV_FRAME_LOCAL_NED,
        id::MAV_FRAME_GLOBAL_RELATIVE_ALT => MAV_FRAME_GLOBAL_RELATIVE_ALT,
        id::MAV_FRAME_LOCAL_OFFSET_NED => MAV_FRAME_LOCAL_OFFSET_NED,
        id::MAV_FRAME_BODY_NED => MAV_FRAME_BODY_NED,
        id::MAV_FRAME_BODY_OFFSET_NED => MAV_FRAME_BODY_OFFSET_NED,
        id::MAV_FRAME_BODY_FRD => MAV_FRAME_BODY_FRD,
        _ => return None,
    })
}

/// Sequence `i` of a run seeded `seed` (independent of how the run is
/// sharded or threaded).
pub fn sequence_seed(seed: u64, i: u64) -> u64 {
    // splitmix64 of the pair
    let mut z = seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
