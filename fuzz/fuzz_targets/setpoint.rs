//! SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT -> commands, applied and
//! flown: no panic, no NaN reaches a motor.
#![no_main]
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::mavlink::codec::{self, Home};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Vehicle};
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkVersion, Message};
use std::sync::OnceLock;

fn vehicle() -> &'static Vehicle {
    static V: OnceLock<Vehicle> = OnceLock::new();
    V.get_or_init(|| {
        let cfg = Config::default();
        Vehicle::new_airborne(&cfg, options_from_config(&cfg), 3.0).unwrap()
    })
}

const HOME: Home = Home {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_m: 488.0,
};

fuzz_target!(|data: &[u8]| {
    let Some((&kind, payload)) = data.split_first() else {
        return;
    };
    let mut v = vehicle().clone();
    let snap = v.snapshot();
    let r = match MavMessage::parse(MavlinkVersion::V2, if kind & 1 == 0 { 84 } else { 86 }, payload) {
        Ok(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) => codec::setpoint_local(&m, &snap),
        Ok(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)) => codec::setpoint_global(&m, &snap, &HOME),
        _ => return,
    };
    if let Ok(cmd) = r {
        let _ = v.apply(cmd);
    }
    for _ in 0..50 {
        v.step();
    }
    let s = v.snapshot();
    assert!(s.pwm.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)));
    assert!(s.pos.iter().all(|x| x.is_finite()));
});
