//! Tests of the pure wire translations (commands, frames, modes,
//! parameters, setpoints, telemetry) together.
#![allow(deprecated)]
use super::{command::*, geo::*, modes::*, params::*, telemetry::*};
use crate::sim::vehicle::FlightMode;
use mavlink::dialects::common::*;
use mavlink::MessageData;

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
        FlightMode::FollowTarget,
    ] {
        let c = custom_mode(m);
        assert_eq!(mode_from_px4((c >> 16) & 0xff, c >> 24), Some(m));
    }
}

#[test]
fn command_long_decodes_unknown_ids_and_truncation() {
    let mut p = [0u8; 33];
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
