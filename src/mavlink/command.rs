//! COMMAND_LONG / COMMAND_INT: decoding, the MAV_CMD table (command ->
//! vehicle action), COMMAND_ACK frames, and which messages change state.
#![allow(deprecated)]

use super::ids::{cmd::*, failure::*, frame::*};
use super::{frame::*, geo::*, modes::*};
use crate::sim::vehicle::{Command, FlightMode, OrbitYaw, Snapshot};
use mavlink::dialects::common::*;
use mavlink::MessageData;

/// Parsed COMMAND_LONG or COMMAND_INT, with the raw command id (so ids
/// unknown to the dialect can still be answered UNSUPPORTED).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandIn {
    pub command: u16,
    pub params: [f32; 7],
    /// COMMAND_INT: x, y as degE7 and frame; COMMAND_LONG: None
    pub int: Option<(i32, i32, u8)>,
    pub target_system: u8,
    pub target_component: u8,
}

/// Decodes a COMMAND_LONG (76) or COMMAND_INT (75) payload (zero-extended
/// where MAVLink 2 truncated it).
pub fn decode_command(msgid: u32, payload: &[u8]) -> Option<CommandIn> {
    let mut p = [0u8; 40];
    let n = payload.len().min(40);
    p[..n].copy_from_slice(&payload[..n]);
    // shared layout: param1-4 at 0..16, command at 28, targets at 30, 31
    let head = [f32_at(&p, 0), f32_at(&p, 4), f32_at(&p, 8), f32_at(&p, 12)];
    let (p5, p6, int) = match msgid {
        COMMAND_LONG_DATA::ID => (f32_at(&p, 16), f32_at(&p, 20), None),
        // COMMAND_INT: x, y are integers (degE7) and the frame follows the targets
        COMMAND_INT_DATA::ID => (
            f32::NAN,
            f32::NAN,
            Some((i32_at(&p, 16), i32_at(&p, 20), p[32])),
        ),
        _ => return None,
    };
    Some(CommandIn {
        params: [head[0], head[1], head[2], head[3], p5, p6, f32_at(&p, 24)],
        int,
        command: u16::from_le_bytes([p[28], p[29]]),
        target_system: p[30],
        target_component: p[31],
    })
}

/// MAV_RESULT values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum AckResult {
    Accepted = 0,
    TemporarilyRejected = 1,
    Denied = 2,
    Unsupported = 3,
    Failed = 4,
    Cancelled = 6,
}

/// Serialises a COMMAND_ACK frame by hand so any command id can be echoed.
#[allow(clippy::too_many_arguments)]
pub fn command_ack_frame(
    seq: u8,
    sysid: u8,
    compid: u8,
    command: u16,
    result: AckResult,
    target_system: u8,
    target_component: u8,
    signed: bool,
) -> Vec<u8> {
    let mut payload = Vec::with_capacity(10);
    payload.extend_from_slice(&command.to_le_bytes());
    payload.push(result as u8);
    payload.push(0); // progress
    payload.extend_from_slice(&0i32.to_le_bytes()); // result_param2
    payload.push(target_system);
    payload.push(target_component);
    raw_v2_frame_flags(
        seq,
        sysid,
        compid,
        COMMAND_ACK_DATA::ID,
        &payload,
        COMMAND_ACK_DATA::EXTRA_CRC,
        signed,
    )
}

/// What to do with a command.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// answer at once
    Ack(AckResult, Option<String>),
    /// apply to the vehicle; ACK from the result
    Vehicle(Command),
    /// apply in order, stopping at the first refusal; ACK from the results
    Vehicles(Vec<Command>),
    /// motor fault (motor 0 = all; lost fraction None = parameter default)
    Fault { motor: u8, lost: Option<f64> },
    /// send a message once (REQUEST_MESSAGE)
    Request(u32),
    /// set a stream interval: None = default, Some(None) = disable
    Interval(u32, Option<Option<f64>>),
    /// start the mission at an item
    Mission(u16),
    /// MAV_CMD_PREFLIGHT_STORAGE: 0 read, 1 write, 2 reset to defaults
    Storage(u8),
}

/// Reads the (lat, lon) of a command if one is set (NaN, 0 and INT32_MAX mean "here").
pub(crate) fn target_latlon(c: &CommandIn) -> Option<(f64, f64)> {
    match c.int {
        Some((x, y, _)) => {
            if (x == 0 && y == 0) || x == i32::MAX || y == i32::MAX {
                None
            } else {
                Some((x as f64 * 1e-7, y as f64 * 1e-7))
            }
        }
        None => {
            let (a, b) = (c.params[4], c.params[5]);
            if !a.is_finite() || !b.is_finite() || (a == 0.0 && b == 0.0) {
                None
            } else {
                Some((a as f64, b as f64))
            }
        }
    }
}

/// Altitude above home from a command's altitude field and frame.
pub(crate) fn rel_alt(home: &Home, alt: f64, frame: u8) -> Result<f64, String> {
    match frame {
        // relative (terrain treated as home: flat ground)
        MAV_FRAME_GLOBAL_RELATIVE_ALT
        | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        | MAV_FRAME_GLOBAL_TERRAIN_ALT
        | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => Ok(alt),
        MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT => Ok(alt - home.alt_m), // AMSL
        f => Err(format!("frame {f} not supported for altitude")),
    }
}

/// Maps a command to an action (pure).
pub fn command_action(c: &CommandIn, snap: &Snapshot, home: &Home) -> Action {
    use AckResult::*;
    let p = c.params;
    let frame = c.int.map(|(_, _, f)| f).unwrap_or(3);
    let deny = |s: String| Action::Ack(Denied, Some(s));
    // the command's horizontal target, if it names one
    let target_xy = || -> Result<Option<[f64; 2]>, String> {
        match target_latlon(c) {
            Some((lat, lon)) => world_target(home, lat, lon).map(Some),
            None => Ok(None),
        }
    };
    match c.command {
        MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = p[1] == 21196.0;
            if p[0] == 1.0 {
                Action::Vehicle(Command::Arm { force })
            } else if p[0] == 0.0 {
                Action::Vehicle(Command::Disarm { force })
            } else {
                deny(format!("arm: param1 {} is neither 0 nor 1", p[0]))
            }
        }
        // NAV_TAKEOFF (a vertical climb where the vehicle is; a lat/lon must be valid)
        MAV_CMD_NAV_TAKEOFF => {
            if let Err(e) = target_xy() {
                return deny(e);
            }
            let alt = p[6];
            if alt.is_nan() {
                Action::Vehicle(Command::Takeoff { altitude_m: None })
            } else if !alt.is_finite() {
                deny("takeoff altitude is not finite".into())
            } else {
                match rel_alt(home, alt as f64, frame) {
                    Ok(a) => Action::Vehicle(Command::Takeoff {
                        altitude_m: Some(a),
                    }),
                    Err(e) => deny(e),
                }
            }
        }
        // NAV_LAND (at a lat/lon when one is given)
        MAV_CMD_NAV_LAND => match target_xy() {
            Ok(Some(xy)) => Action::Vehicle(Command::LandAt(xy)),
            Ok(None) => Action::Vehicle(Command::Land),
            Err(e) => deny(e),
        },
        // return to the nearest of home and the rally points, then land
        MAV_CMD_NAV_RETURN_TO_LAUNCH => Action::Vehicle(Command::ReturnToLaunch),
        // DO_LAND_START (MAVProxy's `land`): the mission from its
        // DO_LAND_START item; CANCELLED without one, as PX4's navigator
        MAV_CMD_DO_LAND_START => Action::Vehicle(Command::MissionLanding),
        // NAV_LOITER_UNLIM (at a lat/lon when one is given)
        MAV_CMD_NAV_LOITER_UNLIM => match target_xy() {
            Ok(Some(xy)) => Action::Vehicle(Command::Goto {
                xy: Some(xy),
                altitude_m: None,
                yaw: None,
            }),
            Ok(None) => Action::Vehicle(Command::SetMode(FlightMode::Hold)),
            Err(e) => deny(e),
        },
        // DO_CHANGE_SPEED: p2 speed [m/s]; as PX4's navigator, any other
        // value (-1, 0, NaN) is back to the cruise speed
        MAV_CMD_DO_CHANGE_SPEED => {
            let v = p[1];
            if v > 0.0 && v.is_finite() {
                Action::Vehicle(Command::SetSpeed(v as f64))
            } else {
                Action::Vehicle(Command::ResetSpeed)
            }
        }
        // CONDITION_YAW: p1 angle [deg], p2 rate [deg/s] (0: default),
        // p3 direction (-1 counter-clockwise, 1 clockwise), p4 1 relative
        MAV_CMD_CONDITION_YAW => {
            let (angle, rate, dir, rel) = (p[0] as f64, p[1] as f64, p[2], p[3]);
            if !angle.is_finite() || !(rate.is_finite() || rate.is_nan()) {
                return deny("yaw angle or rate is not finite".into());
            }
            let rate = (rate.is_finite() && rate > 0.0).then(|| rate.to_radians());
            let ned_now = -snap.att[2].to_degrees();
            let heading = if rel == 1.0 {
                ned_now + if dir == -1.0 { -angle } else { angle }
            } else {
                angle
            };
            Action::Vehicle(Command::SetYaw {
                yaw: plant_yaw(heading),
                rate,
            })
        }
        MAV_CMD_DO_SET_MODE => {
            let (base, main, sub) = (p[0], p[1], p[2]);
            if !base.is_finite() || !main.is_finite() {
                return deny("mode parameters are not finite".into());
            }
            if (base as u32) & 1 == 0 {
                return deny("only custom modes (base mode bit 1) are supported".into());
            }
            let sub = if sub.is_finite() { sub as u32 } else { 0 };
            match mode_from_px4(main as u32, sub) {
                Some(m) => Action::Vehicle(Command::SetMode(m)),
                None => deny(format!("mode {}/{} not supported", main as u32, sub)),
            }
        }
        // MISSION_START (p1 first item; the last item is the mission's end)
        MAV_CMD_MISSION_START => {
            let first = p[0];
            if first.is_finite() && first >= 1.0 {
                if first.fract() != 0.0 {
                    return deny("mission start item is not an integer".into());
                }
                Action::Mission(first as u16)
            } else {
                Action::Vehicle(Command::SetMode(FlightMode::Mission))
            }
        }
        MAV_CMD_DO_CHANGE_ALTITUDE => {
            let alt = p[0];
            if !alt.is_finite() {
                return deny("altitude is not finite".into());
            }
            let fr = if p[1].is_finite() { p[1] as u8 } else { 3 };
            match rel_alt(home, alt as f64, fr) {
                Ok(a) => Action::Vehicle(Command::SetAltitude(a)),
                Err(e) => deny(e),
            }
        }
        // DO_REPOSITION (MAVSDK goto_location): p1 ground speed (-1 or NaN:
        // default), p4 yaw [rad] (NaN: face the target), x/y lat/lon (0 or
        // NaN: here), z altitude (NaN: keep) in the command's frame
        MAV_CMD_DO_REPOSITION => {
            let xy = match target_xy() {
                Ok(xy) => xy,
                Err(e) => return deny(e),
            };
            let alt = p[6];
            let altitude_m = if alt.is_nan() {
                None
            } else if !alt.is_finite() {
                return deny("altitude is not finite".into());
            } else {
                match rel_alt(home, alt as f64, if c.int.is_some() { frame } else { 0 }) {
                    Ok(a) => Some(a),
                    Err(e) => return deny(e),
                }
            };
            let yaw = p[3];
            if yaw.is_infinite() {
                return deny("yaw is not finite".into());
            }
            let speed = p[0];
            if speed.is_infinite() || (speed.is_finite() && speed != -1.0 && speed <= 0.0) {
                return deny(format!("ground speed {speed} is not valid"));
            }
            // p4 is read in radians, as PX4 reads it and MAVSDK's goto_location
            // sends it (measured: yaw 90 deg arrives as 1.5707964), although
            // common.xml documents degrees
            let yaw = yaw
                .is_finite()
                .then(|| crate::model::wrap_pi(-(yaw as f64)));
            let goto = Command::Goto {
                xy,
                altitude_m,
                yaw,
            };
            if speed.is_finite() && speed > 0.0 {
                Action::Vehicles(vec![Command::SetSpeed(speed as f64), goto])
            } else {
                Action::Vehicle(goto)
            }
        }
        // DO_ORBIT: p1 radius [m] (NaN: the orbit's, else 1; negative
        // counter-clockwise), p2 tangential speed [m/s] (NaN: the orbit's,
        // else 1; negative reverses the direction), p3 yaw behaviour (0 or
        // NaN face the centre, 1 keep the heading (2 and 4 too), 3 along the
        // circle), p4 orbits (NaN or 0: forever),
        // x/y centre (NaN/0/INT32_MAX: here), z altitude (NaN: keep)
        MAV_CMD_DO_ORBIT => {
            let xy = match target_xy() {
                Ok(xy) => xy,
                Err(e) => return deny(e),
            };
            let radius = p[0] as f64;
            let speed = p[1];
            let speed = if speed.is_nan() {
                None
            } else if speed.is_finite() {
                Some(speed as f64)
            } else {
                return deny(format!("orbit speed {speed} is not valid"));
            };
            let turns = p[3];
            let turns = if turns.is_nan() || turns == 0.0 {
                None
            } else if turns.is_finite() && turns > 0.0 {
                Some(turns as f64)
            } else {
                return deny(format!("orbit count {turns} is not valid"));
            };
            let alt = p[6];
            let altitude_m = if alt.is_nan() {
                None
            } else if !alt.is_finite() {
                return deny("altitude is not finite".into());
            } else {
                // AMSL whatever the frame: PX4's receiver passes COMMAND_INT's
                // z on as param7 and FlightTaskOrbit takes it as AMSL
                // (MAVSDK's do_orbit sends an AMSL altitude in frame 3)
                let _ = frame;
                match rel_alt(home, alt as f64, 0) {
                    Ok(a) => Some(a),
                    Err(e) => return deny(e),
                }
            };
            let yaw = match p[2] {
                3.0 => OrbitYaw::Tangent,
                y if y == 1.0 || y == 2.0 || y == 4.0 => OrbitYaw::Initial,
                _ => OrbitYaw::FaceCenter,
            };
            Action::Vehicle(Command::Orbit {
                center: xy,
                radius,
                speed,
                turns,
                altitude_m,
                yaw,
            })
        }
        // DO_SET_HOME: p1 1 = where the vehicle is, else x/y lat/lon
        // (the altitude reference stays the launch point's)
        MAV_CMD_DO_SET_HOME => {
            if p[0] == 1.0 {
                return Action::Vehicle(Command::SetHome(None));
            }
            match target_xy() {
                Ok(Some(xy)) => Action::Vehicle(Command::SetHome(Some(xy))),
                Ok(None) => deny("set home: no position given (param1 0 needs lat/lon)".into()),
                Err(e) => deny(e),
            }
        }
        MAV_CMD_INJECT_FAILURE => {
            let (unit, kind, inst, frac) = (p[0], p[1], p[2], p[3]);
            if !unit.is_finite() || !kind.is_finite() || !inst.is_finite() {
                return deny("failure parameters are not finite".into());
            }
            // sensors: FAILURE_UNIT_SENSOR_GYRO 0, ACCEL 1, MAG 2, BARO 3, GPS 4
            if (0.0..=4.0).contains(&unit) && unit.fract() == 0.0 {
                use crate::world::{Sensor, SensorFault};
                let sensor = [
                    Sensor::Gyro,
                    Sensor::Accel,
                    Sensor::Mag,
                    Sensor::Baro,
                    Sensor::Gps,
                ][unit as usize];
                let fault = match SensorFault::from_code(kind) {
                    Some(f) if sensor.supports(f) => f,
                    _ => {
                        return Action::Ack(
                            Unsupported,
                            Some(format!(
                                "failure type {kind} not simulated for the {} ({})",
                                sensor.name(),
                                sensor.supported_list()
                            )),
                        )
                    }
                };
                return Action::Vehicle(Command::SensorFault { sensor, fault });
            }
            if unit != FAILURE_UNIT_SYSTEM_MOTOR as f32 {
                return Action::Ack(
                    Unsupported,
                    Some(format!(
                        "failure unit {unit} not simulated (sensors 0-4, motors 101)"
                    )),
                );
            }
            if inst.fract() != 0.0 || !(0.0..=4.0).contains(&inst) {
                return deny(format!("motor instance {inst} outside 0 (all) .. 4"));
            }
            let motor = inst as u8;
            match kind as i32 {
                FAILURE_TYPE_OK if kind == 0.0 => Action::Fault {
                    motor,
                    lost: Some(0.0),
                },
                FAILURE_TYPE_OFF if kind == 1.0 => Action::Fault {
                    motor,
                    lost: Some(1.0),
                },
                FAILURE_TYPE_SLOW if kind == 5.0 => {
                    // param4 in (0, 1) is the lost fraction; unused (NaN) or any
                    // other finite value selects SIM_FAULT_FRAC; infinite is refused
                    if frac.is_infinite() {
                        deny("lost fraction is infinite".into())
                    } else if frac > 0.0 && frac < 1.0 {
                        Action::Fault {
                            motor,
                            lost: Some(frac as f64),
                        }
                    } else {
                        Action::Fault { motor, lost: None }
                    }
                }
                _ => Action::Ack(
                    Unsupported,
                    Some(format!(
                        "failure type {kind} not simulated (OK 0, OFF 1, SLOW 5)"
                    )),
                ),
            }
        }
        MAV_CMD_SET_MESSAGE_INTERVAL => {
            let (id, us) = (p[0], p[1]);
            if !id.is_finite() || id < 0.0 || id.fract() != 0.0 || !us.is_finite() || us < -1.0 {
                return deny("bad message id or interval".into());
            }
            let iv = if us == -1.0 {
                Some(None)
            } else if us == 0.0 {
                None
            } else {
                Some(Some(us as f64 * 1e-6))
            };
            Action::Interval(id as u32, iv)
        }
        MAV_CMD_PREFLIGHT_STORAGE => {
            // PX4: busy while armed; 0 read, 1 write, 2 (and 4) reset
            if snap.armed {
                return Action::Ack(
                    AckResult::TemporarilyRejected,
                    Some("storage refused while armed".into()),
                );
            }
            match p[0] {
                0.0 => Action::Storage(0),
                1.0 => Action::Storage(1),
                2.0 | 4.0 => Action::Storage(2),
                _ => deny("param1 must be 0 (read), 1 (write), 2 or 4 (reset)".into()),
            }
        }
        MAV_CMD_REQUEST_MESSAGE => {
            let id = p[0];
            if !id.is_finite() || id < 0.0 || id.fract() != 0.0 {
                return deny("bad message id".into());
            }
            Action::Request(id as u32)
        }
        MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Action::Request(AUTOPILOT_VERSION_DATA::ID),
        MAV_CMD_GET_HOME_POSITION => Action::Request(HOME_POSITION_DATA::ID),
        MAV_CMD_REQUEST_PROTOCOL_VERSION => Action::Request(PROTOCOL_VERSION_DATA::ID),
        // DO_SET_ACTUATOR: PX4's commander ACCEPTS it in every state;
        // param1-6 go to the actuator-set functions 301-306 (NaN: no
        // change), param7 is the index (only 0 sets anything). PX4's
        // receiver DENIES a COMMAND_LONG whose param5 and param6 are both
        // INT32_MAX, and reads COMMAND_INT's x, y as degE7 (both INT32_MAX:
        // unchanged)
        MAV_CMD_DO_SET_ACTUATOR => {
            let (p5, p6) = match c.int {
                Some((x, y, _)) if x == i32::MAX && y == i32::MAX => (f64::NAN, f64::NAN),
                Some((x, y, _)) => (x as f64 * 1e-7, y as f64 * 1e-7),
                None => (p[4] as f64, p[5] as f64),
            };
            let max = i32::MAX as f64;
            if c.int.is_none() && (p5 - max).abs() < 1.0 && (p6 - max).abs() < 1.0 {
                return deny("actuator set: param5 and param6 are INT32_MAX".into());
            }
            if (p[6] + 0.5).floor() as i64 != 0 {
                // another index: accepted, nothing set (PX4)
                return Action::Ack(Accepted, None);
            }
            let v = |x: f32| x as f64;
            Action::Vehicle(Command::SetActuators([
                v(p[0]),
                v(p[1]),
                v(p[2]),
                v(p[3]),
                p5,
                p6,
            ]))
        }
        // DO_FLIGHTTERMINATION: param1 is 0 or 1 (common.xml: minValue 0,
        // maxValue 1, increment 1); 0 is answered FAILED as the spec says,
        // anything else (9.91, NaN) is not a valid request
        MAV_CMD_DO_FLIGHTTERMINATION => {
            if p[0] == 1.0 {
                Action::Vehicle(Command::Disarm { force: true })
            } else if p[0] == 0.0 {
                Action::Ack(
                    Failed,
                    Some("flight termination not activated (param1 = 0)".into()),
                )
            } else {
                deny(format!(
                    "flight termination: param1 {} is neither 0 nor 1",
                    p[0]
                ))
            }
        }
        _ => Action::Ack(Unsupported, None),
    }
}

/// Commands that only read (answered for every sender, whatever
/// `command_sysids` says): message requests and stream rates.
pub fn is_read_only_command(cmd: u16) -> bool {
    matches!(cmd, 410 | 511 | 512 | 519 | 520)
}

/// Messages that change the vehicle's state (filtered by `command_sysids`;
/// COMMAND_LONG / COMMAND_INT are filtered by command).
pub fn is_state_changing(msgid: u32) -> bool {
    matches!(
        msgid,
        PARAM_SET_DATA::ID
            | SET_MODE_DATA::ID
            | SET_POSITION_TARGET_LOCAL_NED_DATA::ID
            | SET_POSITION_TARGET_GLOBAL_INT_DATA::ID
            | MISSION_COUNT_DATA::ID
            | MISSION_ITEM_DATA::ID
            | MISSION_ITEM_INT_DATA::ID
            | MISSION_CLEAR_ALL_DATA::ID
            | MISSION_SET_CURRENT_DATA::ID
            | MANUAL_CONTROL_DATA::ID
            | SETUP_SIGNING_DATA::ID
    )
}
