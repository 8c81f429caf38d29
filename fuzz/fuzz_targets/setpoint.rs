//! SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT -> commands, applied and
//! flown: no panic, no NaN reaches a motor.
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
    let r = match MavMessage::parse(
        MavlinkVersion::V2,
        if kind & 1 == 0 { 84 } else { 86 },
        payload,
    ) {
        Ok(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) => setpoint::setpoint_local(&m, &snap),
        Ok(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)) => {
            setpoint::setpoint_global(&m, &snap, &HOME)
        }
        _ => return,
    };
    if let Ok(cmd) = r {
        let _ = v.apply(cmd);
    }
    for _ in 0..50 {
        v.step();
    }
    let s = v.snapshot();
    assert!(s
        .pwm
        .iter()
        .all(|x| x.is_finite() && (0.0..=1.0).contains(x)));
    assert!(s.pos.iter().all(|x| x.is_finite()));
});
