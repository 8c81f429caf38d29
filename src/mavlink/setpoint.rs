//! Setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT with the full
//! type mask in every frame PX4 accepts, and MANUAL_CONTROL sticks.
#![allow(deprecated)]

use super::{command::*, geo::*};
use crate::sim::vehicle::{BodyAim, BodyTarget, Command, Snapshot, Sticks, XySetpoint};
use mavlink::dialects::common::*;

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

/// FOLLOW_TARGET as PX4's receiver reads it (`handle_message_follow_target`):
/// latitude, longitude and AMSL altitude, and the NED velocity (NaN
/// anywhere: no velocity); the accelerations, attitude and covariances are
/// not used. PX4 also ignores `est_capabilities`; here a report that says
/// it carries a velocity but no position (bit 1 without bit 0) is taken as
/// the velocity alone, where PX4 would fly to latitude and longitude 0. A
/// position beyond [`crate::mavlink::items::MAX_DISTANCE_M`] of home, or
/// not finite, is not used. None: nothing usable.
pub fn follow_target(m: &FOLLOW_TARGET_DATA, home: &Home) -> Option<Command> {
    let velocity_only = m.est_capabilities & 0b11 == 0b10;
    let pos = if velocity_only {
        None
    } else {
        let xy = world_target(home, m.lat as f64 * 1e-7, m.lon as f64 * 1e-7).ok();
        let z = m.alt as f64 - home.alt_m;
        xy.filter(|_| z.is_finite()).map(|xy| [xy[0], xy[1], z])
    };
    let v = m.vel.map(f64::from);
    let vel = v
        .iter()
        .all(|x| x.is_finite())
        .then_some([v[0], -v[1], -v[2]]);
    (pos.is_some() || vel.is_some()).then_some(Command::FollowTarget { pos, vel })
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
pub(crate) fn vertical_part(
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
pub(crate) fn finish_setpoint(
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

/// SET_ATTITUDE_TARGET as PX4's receiver reads it: an attitude target
/// unless bit 128 ignores the attitude, else a body-rate target when
/// neither roll (1) nor pitch (2) rate is ignored (an ignored yaw rate is
/// zero). The collective is `thrust` unless bit 64 ignores it, or minus
/// `thrust_body[2]` when bit 32 says the thrust is given as a body vector;
/// an ignored thrust is zero, as in PX4. The quaternion is FRD to NED.
pub fn attitude_target(m: &SET_ATTITUDE_TARGET_DATA) -> Result<Command, String> {
    let mask = m.type_mask.bits();
    let attitude = mask & 128 == 0;
    let rates = mask & 1 == 0 && mask & 2 == 0;
    let thrust = if mask & 32 != 0 {
        -(m.thrust_body[2] as f64)
    } else if mask & 64 == 0 {
        m.thrust as f64
    } else {
        0.0
    };
    if !thrust.is_finite() {
        return Err("attitude target thrust not finite".into());
    }
    let aim = if attitude {
        let q = m.q.map(|v| v as f64);
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !n.is_finite() || n < 1e-3 {
            return Err("attitude target quaternion not a rotation".into());
        }
        let [w, x, y, z] = q.map(|v| v / n);
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        BodyAim::Attitude([roll, -pitch, crate::model::wrap_pi(-yaw)])
    } else if rates {
        let r = |v: f32, bit: u8| if mask & bit != 0 { 0.0 } else { v as f64 };
        let (p, q, yr) = (
            m.body_roll_rate as f64,
            m.body_pitch_rate as f64,
            r(m.body_yaw_rate, 4),
        );
        if !(p.is_finite() && q.is_finite() && yr.is_finite()) {
            return Err("attitude target body rates not finite".into());
        }
        BodyAim::Rates([p, -q, -yr])
    } else {
        return Err("attitude target uses neither attitude nor body rates".into());
    };
    Ok(Command::BodyTarget(BodyTarget { aim, thrust }))
}
