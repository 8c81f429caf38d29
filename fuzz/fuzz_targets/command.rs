//! COMMAND_LONG / COMMAND_INT payloads -> actions, applied to a vehicle:
//! no panic, and no command makes the vehicle's state non-finite.
#![no_main]
use fuzz_common::{flying_vehicle, HOME};
use fuzzy_lqr_sitl::mavlink::command::{self, Action};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, payload)) = data.split_first() else {
        return;
    };
    let msgid = if kind & 1 == 0 { 76 } else { 75 };
    let Some(c) = command::decode_command(msgid, payload) else {
        return;
    };
    let mut v = flying_vehicle().clone();
    let action = command::command_action(&c, &v.snapshot(), &HOME);
    match action {
        Action::Vehicle(cmd) => {
            let _ = v.apply(cmd);
        }
        Action::Vehicles(cmds) => {
            for cmd in cmds {
                let _ = v.apply(cmd);
            }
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
