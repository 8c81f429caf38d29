//! SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ATTITUDE_TARGET and
//! FOLLOW_TARGET -> commands, applied and flown (in Offboard for an
//! attitude target, in Follow Target for a target report): no panic, no
//! NaN reaches a motor.
#![no_main]
use fuzz_common::{flying_vehicle, HOME};
use fuzzy_lqr_sitl::mavlink::setpoint;
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkVersion, Message};

fuzz_target!(|data: &[u8]| {
    let Some((&kind, payload)) = data.split_first() else {
        return;
    };
    let mut v = flying_vehicle().clone();
    let snap = v.snapshot();
    let id = [84, 86, 82, 144][kind as usize % 4];
    if let Ok(MavMessage::FOLLOW_TARGET(m)) = MavMessage::parse(MavlinkVersion::V2, id, payload) {
        use fuzzy_lqr_sitl::sim::vehicle::{Command, FlightMode};
        let _ = v.apply(Command::SetMode(FlightMode::FollowTarget));
        for _ in 0..3 {
            if let Some(cmd) = setpoint::follow_target(&m, &HOME) {
                let _ = v.apply(cmd);
            }
            for _ in 0..200 {
                v.step();
            }
        }
        assert_sane(&v);
        return;
    }
    let r = match MavMessage::parse(MavlinkVersion::V2, id, payload) {
        Ok(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) => setpoint::setpoint_local(&m, &snap),
        Ok(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)) => {
            setpoint::setpoint_global(&m, &snap, &HOME)
        }
        Ok(MavMessage::SET_ATTITUDE_TARGET(m)) => setpoint::attitude_target(&m),
        _ => return,
    };
    if let Ok(cmd) = r {
        let body = matches!(cmd, fuzzy_lqr_sitl::sim::vehicle::Command::BodyTarget(_));
        if v.apply(cmd).is_ok() && body {
            let _ = v.apply(fuzzy_lqr_sitl::sim::vehicle::Command::SetMode(
                fuzzy_lqr_sitl::sim::vehicle::FlightMode::Offboard,
            ));
        }
    }
    for _ in 0..50 {
        v.step();
    }
    assert_sane(&v);
});

/// No NaN reaches a motor or the estimate, and every motor stays in range.
fn assert_sane(v: &fuzzy_lqr_sitl::sim::vehicle::Vehicle) {
    let s = v.snapshot();
    assert!(s
        .pwm
        .iter()
        .all(|x| x.is_finite() && (0.0..=1.0).contains(x)));
    assert!(s.pos.iter().all(|x| x.is_finite()));
}
