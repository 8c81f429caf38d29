//! Pure translation between MAVLink and the vehicle: frames in and out,
#![allow(deprecated)] // SET_MODE and PING are deprecated but clients still send them
//! commands -> actions, snapshots -> telemetry. No sockets here.

use crate::sim::vehicle::{
    Command, FlightMode, LandedState, OrbitYaw, Severity, Snapshot, Sticks, XySetpoint,
};
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MessageData};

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

pub(crate) fn f32_at(p: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]])
}
pub(crate) fn i32_at(p: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]])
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
        76 => (f32_at(&p, 16), f32_at(&p, 20), None),
        // COMMAND_INT: x, y are integers (degE7) and the frame follows the targets
        75 => (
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
}

/// Serialises a COMMAND_ACK frame by hand so any command id can be echoed.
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

/// Builds a MAVLink 2 frame from a payload (trailing zeros truncated).
pub fn raw_v2_frame(
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    payload: &[u8],
    extra: u8,
) -> Vec<u8> {
    raw_v2_frame_flags(seq, sysid, compid, msgid, payload, extra, false)
}

/// As [`raw_v2_frame`]; with `signed` the frame carries the signed flag and
/// 13 zero bytes for the signature, to be filled by
/// [`super::signing::Signer::sign_bytes`].
pub fn raw_v2_frame_flags(
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    payload: &[u8],
    extra: u8,
    signed: bool,
) -> Vec<u8> {
    let mut len = payload.len();
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let mut f = Vec::with_capacity(25 + len);
    f.push(0xFD);
    f.push(len as u8);
    f.push(u8::from(signed));
    f.push(0);
    f.push(seq);
    f.push(sysid);
    f.push(compid);
    f.extend_from_slice(&msgid.to_le_bytes()[..3]);
    f.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&f[1..], extra);
    f.extend_from_slice(&crc.to_le_bytes());
    if signed {
        f.extend_from_slice(&[0u8; 13]);
    }
    f
}

/// Serialises a typed message as MAVLink 2, signed when `signing` is given.
pub fn encode_signed(
    seq: u8,
    sysid: u8,
    compid: u8,
    msg: &MavMessage,
    signing: Option<&super::signing::Signer>,
) -> Vec<u8> {
    let header = MavHeader {
        system_id: sysid as u32,
        component_id: compid,
        sequence: seq,
    };
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    match signing {
        Some(s) => {
            raw.serialize_message_for_signing(header, msg);
            s.sign(&mut raw, super::signing::wall_timestamp());
        }
        None => raw.serialize_message(header, msg),
    }
    raw.raw_bytes().to_vec()
}

/// PX4 custom mode of a flight mode: main mode in bits 16-23, sub mode 24-31.
pub fn custom_mode(m: FlightMode) -> u32 {
    let (main, sub) = match m {
        FlightMode::Hold => (4u32, 3u32),
        FlightMode::Takeoff => (4, 2),
        FlightMode::Land => (4, 6),
        FlightMode::Offboard => (6, 0),
        FlightMode::Altctl => (2, 0),
        FlightMode::Posctl => (3, 0),
        FlightMode::Orbit => (3, 1),
        FlightMode::Mission => (4, 4),
        FlightMode::Rtl => (4, 5),
    };
    (main << 16) | (sub << 24)
}

/// Flight mode for a PX4 (main, sub) pair; None if not supported.
pub fn mode_from_px4(main: u32, sub: u32) -> Option<FlightMode> {
    match (main, sub) {
        (2, _) => Some(FlightMode::Altctl),
        (3, 1) => Some(FlightMode::Orbit),
        (3, _) => Some(FlightMode::Posctl),
        (4, 3) => Some(FlightMode::Hold),
        (4, 4) => Some(FlightMode::Mission),
        (4, 2) => Some(FlightMode::Takeoff),
        (4, 5) => Some(FlightMode::Rtl),
        (4, 6) => Some(FlightMode::Land),
        (6, _) => Some(FlightMode::Offboard),
        _ => None,
    }
}

/// Geodetic conversion around home.
#[derive(Debug, Clone, Copy)]
pub struct Home {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

const EARTH_R: f64 = 6_371_000.0;

impl Home {
    /// World (x north, y west, z up) -> (lat, lon, alt AMSL).
    pub fn to_global(&self, pos: [f64; 3]) -> (f64, f64, f64) {
        let north = pos[0];
        let east = -pos[1];
        let lat = self.lat_deg + (north / EARTH_R).to_degrees();
        let lon = self.lon_deg + (east / (EARTH_R * self.lat_deg.to_radians().cos())).to_degrees();
        (lat, lon, self.alt_m + pos[2])
    }
    /// (lat, lon) -> world (x north, y west) from home [m].
    pub fn to_world(&self, lat: f64, lon: f64) -> [f64; 2] {
        let (n, e) = self.to_local(lat, lon);
        [n, -e]
    }
    /// (lat, lon) -> (north, east) from home [m].
    pub fn to_local(&self, lat: f64, lon: f64) -> (f64, f64) {
        let n = (lat - self.lat_deg).to_radians() * EARTH_R;
        let e = (lon - self.lon_deg).to_radians() * EARTH_R * self.lat_deg.to_radians().cos();
        (n, e)
    }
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
}

/// A latitude/longitude [deg] as a world position, if it is valid and
/// within [`crate::mavlink::items::MAX_DISTANCE_M`] of home.
fn world_target(home: &Home, lat: f64, lon: f64) -> Result<[f64; 2], String> {
    if !lat.is_finite() || !lon.is_finite() || lat.abs() > 90.0 || lon.abs() > 180.0 {
        return Err(format!("invalid latitude/longitude {lat}, {lon}"));
    }
    let p = home.to_world(lat, lon);
    let d = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let max = crate::mavlink::items::MAX_DISTANCE_M;
    if !d.is_finite() || d > max {
        return Err(format!(
            "target {:.1} km from home (limit {} km)",
            d / 1000.0,
            max / 1000.0
        ));
    }
    Ok(p)
}

/// A MAVLink heading [deg, NED: 0 north, clockwise] as the plant's yaw [rad].
pub fn plant_yaw(deg: f64) -> f64 {
    crate::model::wrap_pi(-deg.to_radians())
}

/// Body (forward, right) in the frame turned by the plant yaw `psi` ->
/// world (x north, y west).
fn body_to_world(f: f64, r: f64, psi: f64) -> [f64; 2] {
    // NED heading is -psi
    let (s, c) = (-psi).sin_cos();
    let n = c * f - s * r;
    let e = s * f + c * r;
    [n, -e]
}

/// Reads the (lat, lon) of a command if one is set (NaN, 0 and INT32_MAX mean "here").
fn target_latlon(c: &CommandIn) -> Option<(f64, f64)> {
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
fn rel_alt(home: &Home, alt: f64, frame: u8) -> Result<f64, String> {
    match frame {
        3 | 6 | 10 | 11 => Ok(alt), // relative (terrain treated as home: flat ground)
        0 | 5 => Ok(alt - home.alt_m), // AMSL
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
        // COMPONENT_ARM_DISARM
        400 => {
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
        22 => {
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
        21 => match target_xy() {
            Ok(Some(xy)) => Action::Vehicle(Command::LandAt(xy)),
            Ok(None) => Action::Vehicle(Command::Land),
            Err(e) => deny(e),
        },
        // NAV_RETURN_TO_LAUNCH (home is straight below)
        20 => Action::Vehicle(Command::ReturnToLaunch),
        // DO_LAND_START (MAVProxy's `land`): a vertical flight's landing
        // sequence is to land where it is
        189 => Action::Vehicle(Command::Land),
        // NAV_LOITER_UNLIM (at a lat/lon when one is given)
        17 => match target_xy() {
            Ok(Some(xy)) => Action::Vehicle(Command::Goto {
                xy: Some(xy),
                altitude_m: None,
                yaw: None,
            }),
            Ok(None) => Action::Vehicle(Command::SetMode(FlightMode::Hold)),
            Err(e) => deny(e),
        },
        // DO_CHANGE_SPEED: p2 speed [m/s], -1 (or NaN) no change
        178 => {
            let v = p[1];
            if v == -1.0 || v.is_nan() {
                Action::Ack(Accepted, None)
            } else {
                Action::Vehicle(Command::SetSpeed(v as f64))
            }
        }
        // CONDITION_YAW: p1 angle [deg], p2 rate [deg/s] (0: default),
        // p3 direction (-1 counter-clockwise, 1 clockwise), p4 1 relative
        115 => {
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
        // DO_SET_MODE
        176 => {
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
        300 => {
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
        // DO_CHANGE_ALTITUDE
        186 => {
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
        192 => {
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
        // DO_ORBIT: p1 radius [m] (NaN: 10, negative counter-clockwise),
        // p2 tangential speed [m/s] (NaN: default), p3 yaw behaviour (0 or
        // NaN face the centre, 1 keep the heading (2 and 4 too), 3 along the
        // circle), p4 orbits (NaN or 0: forever),
        // x/y centre (NaN/0/INT32_MAX: here), z altitude (NaN: keep)
        34 => {
            let xy = match target_xy() {
                Ok(xy) => xy,
                Err(e) => return deny(e),
            };
            let radius = if p[0].is_nan() { 10.0 } else { p[0] as f64 };
            let speed = p[1];
            let speed = if speed.is_nan() {
                None
            } else if speed.is_finite() && speed > 0.0 {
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
                match rel_alt(home, alt as f64, if c.int.is_some() { frame } else { 0 }) {
                    Ok(a) => Some(a),
                    Err(e) => return deny(e),
                }
            };
            let yaw = match p[2] {
                y if y == 3.0 => OrbitYaw::Tangent,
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
        179 => {
            if p[0] == 1.0 {
                return Action::Vehicle(Command::SetHome(None));
            }
            match target_xy() {
                Ok(Some(xy)) => Action::Vehicle(Command::SetHome(Some(xy))),
                Ok(None) => deny("set home: no position given (param1 0 needs lat/lon)".into()),
                Err(e) => deny(e),
            }
        }
        // INJECT_FAILURE
        420 => {
            let (unit, kind, inst, frac) = (p[0], p[1], p[2], p[3]);
            if !unit.is_finite() || !kind.is_finite() || !inst.is_finite() {
                return deny("failure parameters are not finite".into());
            }
            if unit != 101.0 {
                return Action::Ack(
                    Unsupported,
                    Some(format!(
                        "failure unit {unit} not simulated (motors only: 101)"
                    )),
                );
            }
            if inst.fract() != 0.0 || !(0.0..=4.0).contains(&inst) {
                return deny(format!("motor instance {inst} outside 0 (all) .. 4"));
            }
            let motor = inst as u8;
            match kind as i32 {
                0 if kind == 0.0 => Action::Fault {
                    motor,
                    lost: Some(0.0),
                },
                1 if kind == 1.0 => Action::Fault {
                    motor,
                    lost: Some(1.0),
                },
                5 if kind == 5.0 => {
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
        // SET_MESSAGE_INTERVAL
        511 => {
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
        // REQUEST_MESSAGE
        512 => {
            let id = p[0];
            if !id.is_finite() || id < 0.0 || id.fract() != 0.0 {
                return deny("bad message id".into());
            }
            Action::Request(id as u32)
        }
        // REQUEST_AUTOPILOT_CAPABILITIES
        520 => Action::Request(AUTOPILOT_VERSION_DATA::ID),
        // GET_HOME_POSITION
        410 => Action::Request(HOME_POSITION_DATA::ID),
        // REQUEST_PROTOCOL_VERSION
        519 => Action::Request(PROTOCOL_VERSION_DATA::ID),
        // DO_FLIGHTTERMINATION: param1 is 0 or 1 (common.xml: minValue 0,
        // maxValue 1, increment 1); 0 is answered FAILED as the spec says,
        // anything else (9.91, NaN) is not a valid request
        185 => {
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

/// MANUAL_CONTROL as stick deflections: x pitch (forward), y roll
/// (right), r yaw in [-1000, 1000]; z throttle in [0, 1000] with 500 the
/// centre (PX4's convention, MAVSDK's and QGroundControl's virtual joystick).
/// The int16 value -32768 marks an axis as unused (centred).
pub fn sticks(m: &MANUAL_CONTROL_DATA) -> Sticks {
    let axis = |v: i16, centre: f64| {
        if v == i16::MIN {
            centre
        } else {
            (v as f64 / 1000.0).clamp(-1.0, 1.0)
        }
    };
    Sticks {
        forward: axis(m.x, 0.0),
        right: axis(m.y, 0.0),
        throttle: axis(m.z, 0.5).clamp(0.0, 1.0),
        yaw: axis(m.r, 0.0),
    }
}

/// SET_POSITION_TARGET_LOCAL_NED as a setpoint, with the full type mask:
/// bits 1, 2, 4 ignore x, y, z; 8, 16, 32 vx, vy, vz; 64-256 the
/// accelerations; 1024 yaw; 2048 yaw rate. Frames: LOCAL_NED (positions
/// from home), LOCAL_OFFSET_NED (offsets from the vehicle), BODY_NED and
/// BODY_FRD (velocities, and offsets, turned by the vehicle's heading, as
/// MAVSDK's `set_velocity_body` sends), BODY_OFFSET_NED.
pub fn setpoint_local(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    snap: &Snapshot,
) -> Result<Command, String> {
    let mask = m.type_mask.bits();
    let used = |bit: u16| mask & bit == 0;
    // (positions are offsets, horizontal vectors are turned by heading)
    let (offset, body) = match m.coordinate_frame as u8 {
        1 => (false, false),
        7 => (true, false),
        8 | 12 => (true, true),
        9 => (true, true),
        f => {
            return Err(format!(
                "setpoint frame {f} not supported (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED, BODY_FRD)"
            ))
        }
    };
    let psi = snap.att[2];
    let to_world = |a: f64, b: f64| {
        if body {
            body_to_world(a, b, psi)
        } else {
            [a, -b]
        }
    };
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
    let xy = if used(1) || used(2) {
        if !(used(1) && used(2)) {
            return Err("setpoint x and y must be used together".into());
        }
        if !finite(&[m.x, m.y]) {
            return Err("setpoint x/y not finite".into());
        }
        let d = to_world(m.x as f64, m.y as f64);
        Some(XySetpoint::Position(if offset {
            [snap.pos[0] + d[0], snap.pos[1] + d[1]]
        } else {
            d
        }))
    } else if used(8) || used(16) {
        if !(used(8) && used(16)) {
            return Err("setpoint vx and vy must be used together".into());
        }
        if !finite(&[m.vx, m.vy]) {
            return Err("setpoint vx/vy not finite".into());
        }
        Some(XySetpoint::Velocity(to_world(m.vx as f64, m.vy as f64)))
    } else {
        None
    };
    let (altitude_m, climb_rate) = vertical_part(mask, m.vz, || {
        let z = m.z as f64;
        if !z.is_finite() {
            return Err("setpoint z not finite".into());
        }
        Ok(if offset { snap.pos[2] - z } else { -z })
    })?;
    finish_setpoint(mask, xy, altitude_m, climb_rate, m.yaw, m.yaw_rate)
}

/// SET_POSITION_TARGET_GLOBAL_INT: lat/lon (degE7), altitude in the
/// message's frame, NED velocities, yaw and yaw rate, with the type mask.
pub fn setpoint_global(
    m: &SET_POSITION_TARGET_GLOBAL_INT_DATA,
    _snap: &Snapshot,
    home: &Home,
) -> Result<Command, String> {
    let mask = m.type_mask.bits();
    let used = |bit: u16| mask & bit == 0;
    let xy = if used(1) || used(2) {
        let (lat, lon) = (m.lat_int as f64 * 1e-7, m.lon_int as f64 * 1e-7);
        Some(XySetpoint::Position(world_target(home, lat, lon)?))
    } else if used(8) || used(16) {
        if !m.vx.is_finite() || !m.vy.is_finite() {
            return Err("setpoint vx/vy not finite".into());
        }
        Some(XySetpoint::Velocity([m.vx as f64, -(m.vy as f64)]))
    } else {
        None
    };
    let (altitude_m, climb_rate) = vertical_part(mask, m.vz, || {
        let alt = m.alt as f64;
        if !alt.is_finite() {
            return Err("setpoint altitude not finite".into());
        }
        rel_alt(home, alt, m.coordinate_frame as u8)
    })?;
    finish_setpoint(mask, xy, altitude_m, climb_rate, m.yaw, m.yaw_rate)
}

/// Altitude if z is used, else climb rate if vz is used, else neither.
fn vertical_part(
    mask: u16,
    vz: f32,
    altitude: impl FnOnce() -> Result<f64, String>,
) -> Result<(Option<f64>, Option<f64>), String> {
    if mask & 4 == 0 {
        return Ok((Some(altitude()?), None));
    }
    if mask & 32 == 0 {
        if !vz.is_finite() {
            return Err("setpoint vz not finite".into());
        }
        return Ok((None, Some(-(vz as f64))));
    }
    Ok((None, None))
}

/// Adds yaw and checks that the setpoint asks for something.
fn finish_setpoint(
    mask: u16,
    xy: Option<XySetpoint>,
    altitude_m: Option<f64>,
    climb_rate: Option<f64>,
    yaw: f32,
    yaw_rate: f32,
) -> Result<Command, String> {
    let used = |bit: u16| mask & bit == 0;
    let yaw = if used(1024) {
        if !yaw.is_finite() {
            return Err("setpoint yaw not finite".into());
        }
        Some(crate::model::wrap_pi(-(yaw as f64)))
    } else {
        None
    };
    let yaw_rate = if used(2048) && yaw.is_none() {
        if !yaw_rate.is_finite() {
            return Err("setpoint yaw rate not finite".into());
        }
        Some(-(yaw_rate as f64))
    } else {
        None
    };
    if xy.is_none()
        && altitude_m.is_none()
        && climb_rate.is_none()
        && yaw.is_none()
        && yaw_rate.is_none()
    {
        if mask & (64 | 128 | 256) != (64 | 128 | 256) {
            return Err(
                "acceleration setpoints are not supported (use position or velocity)".into(),
            );
        }
        return Err("setpoint uses no field (every bit of the type mask is set)".into());
    }
    Ok(Command::Setpoint {
        altitude_m,
        climb_rate,
        xy,
        yaw,
        yaw_rate,
    })
}

/// Streamed messages and their default rates [Hz] (0 = only on request).
pub const STREAMS: &[(u32, f64)] = &[
    (HEARTBEAT_DATA::ID, 1.0),
    (SYSTEM_TIME_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 1.0),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (ATTITUDE_DATA::ID, 20.0),
    (GLOBAL_POSITION_INT_DATA::ID, 10.0),
    (LOCAL_POSITION_NED_DATA::ID, 10.0),
    (ALTITUDE_DATA::ID, 10.0),
    (VFR_HUD_DATA::ID, 4.0),
    (GPS_RAW_INT_DATA::ID, 2.0),
    (BATTERY_STATUS_DATA::ID, 0.5),
    (SERVO_OUTPUT_RAW_DATA::ID, 10.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (MISSION_CURRENT_DATA::ID, 1.0),
    (NAMED_VALUE_FLOAT_DATA::ID, 10.0),
    (DEBUG_FLOAT_ARRAY_DATA::ID, 0.0),
    (AUTOPILOT_VERSION_DATA::ID, 0.0),
    (PROTOCOL_VERSION_DATA::ID, 0.0),
];

fn ms(s: &Snapshot) -> u32 {
    (s.time_s * 1000.0) as u32
}
fn us(s: &Snapshot) -> u64 {
    (s.time_s * 1e6) as u64
}

/// Plant attitude (FLU body, z-up world) -> MAVLink FRD roll, pitch, yaw.
pub fn frd_attitude(s: &Snapshot) -> ([f32; 3], [f32; 3]) {
    let yaw = crate::model::wrap_pi(-s.att[2]);
    (
        [s.att[0] as f32, -s.att[1] as f32, yaw as f32],
        [s.rate[0] as f32, -s.rate[1] as f32, -s.rate[2] as f32],
    )
}

fn heading_cdeg(s: &Snapshot) -> u16 {
    let y = frd_attitude(s).0[2] as f64;
    (y.to_degrees().rem_euclid(360.0) * 100.0) as u16 % 36000
}

/// Sensor bits reported present/enabled/healthy in SYS_STATUS.
fn sensors() -> MavSysStatusSensor {
    MavSysStatusSensor::from_bits_truncate(
        1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | 2_097_152,
    )
}

/// PX4 version of this software in AUTOPILOT_VERSION (major.minor.patch, release).
fn sw_version() -> u32 {
    let v: Vec<u32> = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|x| x.parse().unwrap_or(0))
        .collect();
    (v.first().copied().unwrap_or(0) << 24)
        | (v.get(1).copied().unwrap_or(0) << 16)
        | (v.get(2).copied().unwrap_or(0) << 8)
        | 255
}

fn name10(s: &str) -> mavlink::types::CharArray<10> {
    s.into()
}

/// How the vehicle presents itself on the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Identity {
    pub sysid: u8,
    /// the HEARTBEAT's autopilot field: PX4 (pymavlink, MAVProxy and
    /// QGroundControl then use PX4's mode names and parameter encoding) or
    /// GENERIC
    pub autopilot: MavAutopilot,
}

/// Builds one telemetry message (or several for NAMED_VALUE_FLOAT).
pub fn telemetry(id: u32, s: &Snapshot, home: &Home, ident: &Identity) -> Vec<MavMessage> {
    let sysid = ident.sysid;
    let (att, rates) = frd_attitude(s);
    let (lat, lon, amsl) = home.to_global(s.pos);
    let vn = s.vel[0];
    let ve = -s.vel[1];
    let vd = -s.vel[2];
    let one = |m: MavMessage| vec![m];
    match id {
        HEARTBEAT_DATA::ID => {
            let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
            if matches!(
                s.mode,
                FlightMode::Hold
                    | FlightMode::Takeoff
                    | FlightMode::Land
                    | FlightMode::Rtl
                    | FlightMode::Mission
            ) {
                base |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
            if s.mode == FlightMode::Offboard {
                base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
            if s.armed {
                base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
            }
            let faulted = s.effectiveness.iter().any(|e| *e < 1.0);
            let status = if s.crashed.is_some() {
                MavState::MAV_STATE_EMERGENCY
            } else if !s.armed {
                MavState::MAV_STATE_STANDBY
            } else if faulted && s.landed != LandedState::OnGround {
                MavState::MAV_STATE_CRITICAL
            } else {
                MavState::MAV_STATE_ACTIVE
            };
            one(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: custom_mode(s.mode),
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: ident.autopilot,
                base_mode: base,
                system_status: status,
                mavlink_version: 3,
            }))
        }
        SYS_STATUS_DATA::ID => {
            // geofence reported healthy (there is none to breach): MAVProxy
            // otherwise announces "fence breach"
            let mut health = sensors() | MavSysStatusSensor::from_bits_truncate(0x10_0000);
            // bit 28: pre-arm checks pass
            let mut present = sensors();
            present |= MavSysStatusSensor::from_bits_truncate(0x1000_0000);
            if s.flyable {
                health |= MavSysStatusSensor::from_bits_truncate(0x1000_0000);
            } else {
                health.remove(MavSysStatusSensor::from_bits_truncate(32768));
            }
            one(MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: health,
                load: 100,
                voltage_battery: (s.battery.voltage * 1000.0).round().clamp(0.0, 65_534.0) as u16,
                current_battery: (s.battery.current * 100.0).round().clamp(0.0, 32_767.0) as i16,
                battery_remaining: (s.battery.remaining * 100.0).round() as i8,
                ..Default::default()
            }))
        }
        EXTENDED_SYS_STATE_DATA::ID => {
            one(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: match s.landed {
                    LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                    LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                    LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
                },
            }))
        }
        ATTITUDE_DATA::ID => one(MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms(s),
            roll: att[0],
            pitch: att[1],
            yaw: att[2],
            rollspeed: rates[0],
            pitchspeed: rates[1],
            yawspeed: rates[2],
        })),
        GLOBAL_POSITION_INT_DATA::ID => {
            one(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms(s),
                lat: (lat * 1e7).round() as i32,
                lon: (lon * 1e7).round() as i32,
                alt: (amsl * 1000.0).round() as i32,
                relative_alt: (s.pos[2] * 1000.0).round() as i32,
                vx: (vn * 100.0).round() as i16,
                vy: (ve * 100.0).round() as i16,
                vz: (vd * 100.0).round() as i16,
                hdg: heading_cdeg(s),
            }))
        }
        LOCAL_POSITION_NED_DATA::ID => {
            one(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms(s),
                x: s.pos[0] as f32,
                y: -s.pos[1] as f32,
                z: -s.pos[2] as f32,
                vx: vn as f32,
                vy: ve as f32,
                vz: vd as f32,
            }))
        }
        ALTITUDE_DATA::ID => one(MavMessage::ALTITUDE(ALTITUDE_DATA {
            time_usec: us(s),
            altitude_monotonic: amsl as f32,
            altitude_amsl: amsl as f32,
            altitude_local: s.pos[2] as f32,
            altitude_relative: s.pos[2] as f32,
            altitude_terrain: s.pos[2] as f32,
            bottom_clearance: s.pos[2] as f32,
        })),
        VFR_HUD_DATA::ID => {
            let thr = s.pwm.iter().sum::<f64>() / 4.0;
            one(MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: 0.0,
                groundspeed: (vn.hypot(ve)) as f32,
                alt: amsl as f32,
                climb: s.vel[2] as f32,
                heading: (heading_cdeg(s) / 100) as i16,
                throttle: (thr * 100.0).round().clamp(0.0, 100.0) as u16,
            }))
        }
        GPS_RAW_INT_DATA::ID => one(MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            time_usec: us(s),
            lat: (lat * 1e7).round() as i32,
            lon: (lon * 1e7).round() as i32,
            alt: (amsl * 1000.0).round() as i32,
            eph: 80,
            epv: 120,
            vel: (vn.hypot(ve) * 100.0) as u16,
            cog: u16::MAX,
            fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
            satellites_visible: 12,
            ..Default::default()
        })),
        BATTERY_STATUS_DATA::ID => {
            let b = &s.battery;
            let mut v = [u16::MAX; 10];
            let cell = b.voltage / b.cells.max(1) as f64;
            for c in v.iter_mut().take((b.cells as usize).min(10)) {
                *c = (cell * 1000.0).round().clamp(0.0, 65_534.0) as u16;
            }
            use crate::autopilot::BatteryLevel;
            one(MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: b.consumed_mah.round() as i32,
                energy_consumed: (b.consumed_j / 100.0).round() as i32,
                temperature: i16::MAX,
                voltages: v,
                current_battery: (b.current * 100.0).round().clamp(0.0, 32_767.0) as i16,
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining: (b.remaining * 100.0).round() as i8,
                time_remaining: b.time_remaining_s.map(|t| t.round() as i32).unwrap_or(0),
                charge_state: match b.level {
                    BatteryLevel::Ok => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                    BatteryLevel::Low => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
                    BatteryLevel::Critical => {
                        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL
                    }
                    BatteryLevel::Emergency => {
                        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY
                    }
                },
                ..Default::default()
            }))
        }
        SERVO_OUTPUT_RAW_DATA::ID => {
            let pw = |p: f64| (1000.0 + 1000.0 * p).round() as u16;
            one(MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
                time_usec: us(s) as u32,
                servo1_raw: pw(s.pwm[0]),
                servo2_raw: pw(s.pwm[1]),
                servo3_raw: pw(s.pwm[2]),
                servo4_raw: pw(s.pwm[3]),
                ..Default::default()
            }))
        }
        HOME_POSITION_DATA::ID => {
            let (lat, lon, alt) = home.to_global([s.home_xy[0], s.home_xy[1], 0.0]);
            let ned = [s.home_xy[0] as f32, -s.home_xy[1] as f32, 0.0];
            one(MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: (lat * 1e7).round() as i32,
                longitude: (lon * 1e7).round() as i32,
                altitude: (alt * 1000.0).round() as i32,
                x: ned[0],
                y: ned[1],
                z: ned[2],
                q: [1.0, 0.0, 0.0, 0.0],
                time_usec: us(s),
                ..Default::default()
            }))
        }
        NAMED_VALUE_FLOAT_DATA::ID => {
            let a = &s.alt;
            let vals: [(&str, f64); 10] = [
                ("T", a.t),
                ("e", a.e),
                ("e_dot", a.e_dot),
                ("K1", a.k[0]),
                ("K2", a.k[1]),
                ("K3", a.k[2]),
                ("K4", a.k[3]),
                ("z_m", a.z_m),
                ("eff_hat", a.eff_hat),
                ("ekf_eps", a.eps),
            ];
            vals.iter()
                .map(|(n, v)| {
                    MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                        time_boot_ms: ms(s),
                        value: *v as f32,
                        name: name10(n),
                    })
                })
                .collect()
        }
        DEBUG_FLOAT_ARRAY_DATA::ID => {
            let mut data = [0f32; 58];
            for (d, t) in data.iter_mut().zip(s.theta.iter()) {
                *d = *t as f32;
            }
            one(MavMessage::DEBUG_FLOAT_ARRAY(DEBUG_FLOAT_ARRAY_DATA {
                time_usec: us(s),
                array_id: 1,
                name: name10("mf_theta"),
                data,
            }))
        }
        AUTOPILOT_VERSION_DATA::ID => one(MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
            uid: 0x464c_5152_0000_0000 | sysid as u64,
            flight_sw_version: sw_version(),
            ..Default::default()
        })),
        MISSION_CURRENT_DATA::ID => {
            use crate::sim::mission::MissionState as S;
            one(MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
                seq: s.mission_seq,
                total: s.mission.len() as u16,
                mission_state: match s.mission_state {
                    S::NoMission => MissionState::MISSION_STATE_NO_MISSION,
                    S::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
                    S::Active => MissionState::MISSION_STATE_ACTIVE,
                    S::Paused => MissionState::MISSION_STATE_PAUSED,
                    S::Complete => MissionState::MISSION_STATE_COMPLETE,
                },
                mission_mode: u8::from(s.mode == FlightMode::Mission),
                ..Default::default()
            }))
        }
        PROTOCOL_VERSION_DATA::ID => one(MavMessage::PROTOCOL_VERSION(PROTOCOL_VERSION_DATA {
            version: 200,
            min_version: 100,
            max_version: 200,
            ..Default::default()
        })),
        _ => Vec::new(),
    }
}

/// SYSTEM_TIME: host Unix time and simulated time since boot.
pub fn system_time(s: &Snapshot, unix_us: u64) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: unix_us,
        time_boot_ms: ms(s),
    })
}

/// STATUSTEXT for an event; texts over 50 bytes go out in chunks sharing
/// a non-zero id (MAVLink 2 chunking).
pub fn statustext(sev: Severity, text: &str) -> Vec<MavMessage> {
    use std::sync::atomic::{AtomicU16, Ordering};
    static NEXT_ID: AtomicU16 = AtomicU16::new(1);
    let severity = match sev {
        Severity::Critical => MavSeverity::MAV_SEVERITY_CRITICAL,
        Severity::Warning => MavSeverity::MAV_SEVERITY_WARNING,
        Severity::Notice => MavSeverity::MAV_SEVERITY_NOTICE,
        Severity::Info => MavSeverity::MAV_SEVERITY_INFO,
    };
    let t = text.as_bytes();
    let chunks: Vec<&[u8]> = if t.is_empty() {
        vec![t]
    } else {
        t.chunks(50).collect()
    };
    let id = if chunks.len() > 1 {
        NEXT_ID.fetch_add(1, Ordering::Relaxed).max(1)
    } else {
        0
    };
    chunks
        .iter()
        .enumerate()
        .map(|(i, ch)| {
            let mut bytes = [0u8; 50];
            bytes[..ch.len()].copy_from_slice(ch);
            MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: bytes.into(),
                id,
                chunk_seq: i as u8,
            })
        })
        .collect()
}

/// Decodes a parameter name (NUL-padded, up to 16 bytes).
/// A parameter id up to its first NUL, exactly as sent (no trimming: " FLQR_MODE"
/// is not FLQR_MODE).
pub fn param_name(raw: &[u8]) -> String {
    let end = raw.iter().position(|b| *b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

/// A PARAM_SET decoded from its payload without the dialect, so that a
/// param_type outside MAV_PARAM_TYPE still reaches an answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSetIn {
    pub param_value: f32,
    pub target_system: u8,
    pub target_component: u8,
    pub param_id: [u8; 16],
    pub param_type: u8,
}

/// Decodes a PARAM_SET payload (zero-extended where MAVLink 2 truncated it).
pub fn decode_param_set(payload: &[u8]) -> ParamSetIn {
    let mut p = [0u8; 23];
    let n = payload.len().min(23);
    p[..n].copy_from_slice(&payload[..n]);
    let mut param_id = [0u8; 16];
    param_id.copy_from_slice(&p[6..22]);
    ParamSetIn {
        param_value: f32_at(&p, 0),
        target_system: p[4],
        target_component: p[5],
        param_id,
        param_type: p[22],
    }
}

/// MAV_PARAM_TYPE values are 1 (UINT8) to 10 (REAL64).
pub fn valid_param_type(t: u8) -> bool {
    (1..=10).contains(&t)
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
    )
}

/// PARAM_VALUE for a parameter; integers bytewise-encoded.
pub fn param_value_msg(p: &crate::service::params::ParamValue) -> MavMessage {
    use crate::service::params::ParamKind;
    let (value, ty) = match p.kind {
        ParamKind::Int => (
            f32::from_bits(p.value as i32 as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ),
        ParamKind::Float => (p.value as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
    };
    let mut id = [0u8; 16];
    let n = p.name.len().min(16);
    id[..n].copy_from_slice(&p.name.as_bytes()[..n]);
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: value,
        param_count: p.count,
        param_index: p.index,
        param_id: id.into(),
        param_type: ty,
    })
}

/// PARAM_ERROR (the protocol's answer to a read or set that failed).
pub fn param_error(index: i16, id: &[u8], error: MavParamError, ts: u8, tc: u8) -> MavMessage {
    let mut name = [0u8; 16];
    let n = id.len().min(16);
    name[..n].copy_from_slice(&id[..n]);
    MavMessage::PARAM_ERROR(PARAM_ERROR_DATA {
        param_index: index,
        target_system: ts,
        target_component: tc,
        param_id: name.into(),
        error,
    })
}

/// The value a PARAM_SET carries for a parameter of `kind`: integers are
/// bytewise-encoded (we declare PARAM_ENCODE_BYTEWISE); a client that casts
/// (value = 2.0) is recognised because its bits decode to an absurd integer.
pub fn param_set_value(raw: f32, ty: u8, kind: crate::service::params::ParamKind) -> f64 {
    use crate::service::params::ParamKind;
    match kind {
        ParamKind::Float => raw as f64,
        ParamKind::Int => {
            if ty == MavParamType::MAV_PARAM_TYPE_REAL32 as u8 {
                return raw as f64;
            }
            let bytewise = raw.to_bits() as i32;
            if bytewise.unsigned_abs() <= 1_000_000 {
                bytewise as f64
            } else {
                raw as f64
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const IDENT: Identity = Identity {
        sysid: 1,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
    };

    #[test]
    fn px4_modes_round_trip() {
        assert_eq!(custom_mode(FlightMode::Hold), 0x0304_0000);
        assert_eq!(custom_mode(FlightMode::Takeoff), 0x0204_0000);
        assert_eq!(custom_mode(FlightMode::Land), 0x0604_0000);
        assert_eq!(custom_mode(FlightMode::Offboard), 0x0006_0000);
        assert_eq!(custom_mode(FlightMode::Rtl), 0x0504_0000);
        for m in [
            FlightMode::Hold,
            FlightMode::Takeoff,
            FlightMode::Land,
            FlightMode::Offboard,
            FlightMode::Altctl,
            FlightMode::Posctl,
            FlightMode::Mission,
            FlightMode::Rtl,
        ] {
            let c = custom_mode(m);
            assert_eq!(mode_from_px4((c >> 16) & 0xff, c >> 24), Some(m));
        }
    }

    #[test]
    fn command_long_decodes_unknown_ids_and_truncation() {
        let mut p = vec![0u8; 33];
        p[0..4].copy_from_slice(&1.0f32.to_le_bytes());
        p[28..30].copy_from_slice(&31000u16.to_le_bytes());
        p[30] = 1;
        p[31] = 1;
        let c = decode_command(76, &p[..32]).unwrap();
        assert_eq!(c.command, 31000);
        assert_eq!(c.params[0], 1.0);
        let short = decode_command(76, &[]).unwrap();
        assert_eq!(short.command, 0);
    }

    #[test]
    fn ack_frame_parses_with_the_crate() {
        let f = command_ack_frame(7, 1, 1, 400, AckResult::Denied, 255, 190, false);
        let mut r = mavlink::MavlinkReader::new(&f[..]);
        let (h, m) = r.read_any_message::<MavMessage>().unwrap();
        assert_eq!(h.sequence, 7);
        match m {
            MavMessage::COMMAND_ACK(a) => {
                assert_eq!(a.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
                assert_eq!(a.result, MavResult::MAV_RESULT_DENIED);
                assert_eq!((a.target_system, a.target_component), (255, 190));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn telemetry_uses_ned_and_frd() {
        use crate::config::Config;
        use crate::sim::vehicle::{options_from_config, Vehicle};
        let cfg = Config::default();
        let v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut s = v.snapshot();
        // 100 m north, 50 m west, 10 m up, climbing, nose down, yawed left
        s.pos = [100.0, 50.0, 10.0];
        s.vel = [1.0, 0.0, 2.0];
        s.att = [0.1, 0.2, 0.3];
        let home = Home {
            lat_deg: 47.0,
            lon_deg: 8.0,
            alt_m: 500.0,
        };
        match &telemetry(GLOBAL_POSITION_INT_DATA::ID, &s, &home, &IDENT)[0] {
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let (n, e) = home.to_local(g.lat as f64 * 1e-7, g.lon as f64 * 1e-7);
                assert!(
                    (n - 100.0).abs() < 0.05 && (e + 50.0).abs() < 0.05,
                    "{n} {e}"
                );
                assert_eq!((g.alt, g.relative_alt), (510_000, 10_000));
                assert_eq!((g.vx, g.vz), (100, -200));
                // yaw 0.3 rad to the left (CCW) is a heading of 360 - 17.2 degrees
                assert!((g.hdg as f64 - (360.0 - 0.3f64.to_degrees()) * 100.0).abs() < 2.0);
            }
            m => panic!("{m:?}"),
        }
        match &telemetry(ATTITUDE_DATA::ID, &s, &home, &IDENT)[0] {
            MavMessage::ATTITUDE(a) => {
                assert!((a.roll - 0.1).abs() < 1e-6);
                assert!(
                    (a.pitch + 0.2).abs() < 1e-6,
                    "nose down is negative FRD pitch"
                );
                assert!((a.yaw + 0.3).abs() < 1e-6);
            }
            m => panic!("{m:?}"),
        }
        match &telemetry(LOCAL_POSITION_NED_DATA::ID, &s, &home, &IDENT)[0] {
            MavMessage::LOCAL_POSITION_NED(l) => {
                assert_eq!((l.x, l.y, l.z, l.vz), (100.0, -50.0, -10.0, -2.0));
            }
            m => panic!("{m:?}"),
        }
    }

    #[test]
    fn int_params_are_bytewise() {
        use crate::service::params::ParamKind;
        let b = f32::from_bits(1);
        assert_eq!(param_set_value(b, 6, ParamKind::Int), 1.0);
        assert_eq!(param_set_value(1.0, 6, ParamKind::Int), 1.0);
        assert_eq!(param_set_value(2.5, 9, ParamKind::Float), 2.5);
    }
}
