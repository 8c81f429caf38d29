//! COMMAND_LONG / COMMAND_INT payloads -> actions, applied to a vehicle:
//! no panic, and no command makes the vehicle's state non-finite.
#![no_main]
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::mavlink::codec::{self, Action, Home};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Vehicle};
use libfuzzer_sys::fuzz_target;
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
    let msgid = if kind & 1 == 0 { 76 } else { 75 };
    let Some(c) = codec::decode_command(msgid, payload) else {
        return;
    };
    let mut v = vehicle().clone();
    let action = codec::command_action(&c, &v.snapshot(), &HOME);
    match action {
        Action::Vehicle(cmd) => {
            let _ = v.apply(cmd);
        }
        Action::Fault { lost, .. } => {
            if let Some(l) = lost {
                assert!((0.0..=1.0).contains(&l), "lost fraction {l}");
            }
        }
        _ => {}
    }
    for _ in 0..20 {
        v.step();
    }
    let s = v.snapshot();
    assert!(s.pos.iter().chain(s.pwm.iter()).all(|x| x.is_finite()));
});
