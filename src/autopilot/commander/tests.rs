use crate::config::Config;
use crate::sim::vehicle::{options_from_config, Command, FlightMode, Reject, Vehicle};

fn vehicle() -> Vehicle {
    let cfg = Config::default();
    Vehicle::new(&cfg, options_from_config(&cfg)).unwrap()
}

fn denied(r: Result<(), Reject>) -> bool {
    matches!(r, Err(Reject::Denied(_)))
}

#[test]
fn arming_checks_refuse_and_change_nothing() {
    let mut v = vehicle();
    v.apply(Command::SetEffectiveness {
        motor: 2,
        effectiveness: 0.0,
    })
    .unwrap();
    let before = v.snapshot();
    assert!(denied(v.apply(Command::Arm { force: false })));
    assert_eq!(v.snapshot(), before, "a refused arm changed the state");
    // forced arming ignores the checks, as PX4's 21196
    v.apply(Command::Arm { force: true }).unwrap();
    assert!(v.snapshot().armed);
}

#[test]
fn commands_that_need_flight_are_refused_on_the_ground() {
    let mut v = vehicle();
    v.apply(Command::Arm { force: false }).unwrap();
    assert!(denied(v.apply(Command::Goto {
        xy: Some([5.0, 0.0]),
        altitude_m: None,
        yaw: None
    })));
    assert!(denied(v.apply(Command::SetMode(FlightMode::Offboard))));
    assert!(denied(v.apply(Command::SetMode(FlightMode::Orbit))));
    assert!(denied(v.apply(Command::Takeoff {
        altitude_m: Some(0.2)
    })));
    assert!(denied(v.apply(Command::Takeoff {
        altitude_m: Some(f64::NAN)
    })));
    assert_eq!(v.snapshot().mode, FlightMode::Hold);
}

/// PX4's commander: any mode may be chosen while disarmed; arming keeps
/// the mode, and is refused in the modes that prevent it (Land, RTL,
/// Orbit); a takeoff chosen on the ground starts on arming.
#[test]
fn modes_chosen_on_the_ground_are_kept_by_arming_as_px4_does() {
    let mut v = vehicle();
    v.apply(Command::Land).unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Land);
    assert!(!v.snapshot().armed);
    match v.apply(Command::Arm { force: false }) {
        Err(Reject::Temporarily(why)) => assert!(why.contains("not suitable"), "{why}"),
        other => panic!("arming in Land: {other:?}"),
    }
    v.apply(Command::ReturnToLaunch).unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Rtl);
    assert!(v.apply(Command::Arm { force: false }).is_err());
    for m in [FlightMode::Posctl, FlightMode::Altctl, FlightMode::Hold] {
        v.apply(Command::SetMode(m)).unwrap();
        v.apply(Command::Arm { force: false }).unwrap();
        assert_eq!(v.snapshot().mode, m, "arming changed {m:?}");
        v.apply(Command::Disarm { force: false }).unwrap();
    }
    // a takeoff chosen while disarmed waits for the arming, then climbs
    v.apply(Command::Takeoff {
        altitude_m: Some(4.0),
    })
    .unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Takeoff);
    assert!(!v.snapshot().armed);
    v.apply(Command::Arm { force: false }).unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Takeoff);
    for _ in 0..10_000 {
        v.step();
    }
    let s = v.snapshot();
    assert_eq!(s.mode, FlightMode::Hold);
    assert!((s.pos[2] - 4.0).abs() < 0.2, "height {:.2}", s.pos[2]);
}

#[test]
fn in_the_air_disarm_needs_force_and_takeoff_then_holds() {
    let mut v = vehicle();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(3.0),
    })
    .unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Takeoff);
    for _ in 0..10_000 {
        v.step();
    }
    let s = v.snapshot();
    assert_eq!(s.mode, FlightMode::Hold, "takeoff completes into Hold");
    assert!((s.pos[2] - 3.0).abs() < 0.1);
    assert!(denied(v.apply(Command::Disarm { force: false })));
    assert!(v.snapshot().armed);
    // the mode table: RTL and Land are modes of their own
    v.apply(Command::SetMode(FlightMode::Rtl)).unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Rtl);
    v.apply(Command::SetMode(FlightMode::Land)).unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Land);
    v.apply(Command::Disarm { force: true }).unwrap();
    assert!(!v.snapshot().armed);
}

#[test]
fn change_speed_without_a_positive_speed_returns_to_the_cruise_speed_as_px4() {
    let mut v = vehicle();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(3.0),
    })
    .unwrap();
    for _ in 0..10_000 {
        v.step();
    }
    let cruise = 5.0; // MPC_XY_CRUISE's default
    v.apply(Command::SetSpeed(2.0)).unwrap();
    v.apply(Command::Goto {
        xy: Some([400.0, 0.0]),
        altitude_m: None,
        yaw: None,
    })
    .unwrap();
    let speed = |v: &Vehicle| {
        let s = v.snapshot();
        (s.vel[0] * s.vel[0] + s.vel[1] * s.vel[1]).sqrt()
    };
    for _ in 0..15_000 {
        v.step();
    }
    assert!((speed(&v) - 2.0).abs() < 0.2, "at 2 m/s: {}", speed(&v));
    v.apply(Command::ResetSpeed).unwrap();
    for _ in 0..15_000 {
        v.step();
    }
    assert!(
        (speed(&v) - cruise).abs() < 0.3,
        "back at cruise: {}",
        speed(&v)
    );
}
