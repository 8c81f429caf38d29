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

/// SET_ATTITUDE_TARGET's command: refused when not finite or out of range;
/// in Offboard a thrust above hover lifts off, and an attitude target is
/// held (PX4's offboard attitude mode).
#[test]
fn offboard_attitude_targets_lift_off_hold_a_roll_and_refuse_bad_values() {
    use crate::sim::vehicle::{BodyAim, BodyTarget};
    let mut v = vehicle();
    let dt = v.dt();
    let run = |v: &mut Vehicle, s: f64| {
        for _ in 0..(s / dt).round() as usize {
            v.step();
        }
    };
    let target = |aim, thrust| Command::BodyTarget(BodyTarget { aim, thrust });
    let level = |thrust| target(BodyAim::Attitude([0.0, 0.0, 0.0]), thrust);
    run(&mut v, 2.5);
    v.apply(Command::Arm { force: false }).unwrap();
    assert!(denied(
        v.apply(target(BodyAim::Rates([f64::NAN, 0.0, 0.0]), 0.5))
    ));
    assert!(denied(v.apply(level(1.5))));
    assert!(denied(v.apply(level(f64::INFINITY))));
    assert!(denied(
        v.apply(target(BodyAim::Rates([30.0, 0.0, 0.0]), 0.5))
    ));
    v.apply(level(0.3)).unwrap();
    v.apply(Command::SetMode(FlightMode::Offboard)).unwrap();
    // the paper's airframe hovers at about 0.22 of PX4's normalized thrust
    for _ in 0..40 {
        v.apply(level(0.3)).unwrap();
        run(&mut v, 0.05);
    }
    let s = v.snapshot();
    assert!(s.pos[2] > 1.0 && s.vel[2] > 0.5, "{:?} {:?}", s.pos, s.vel);
    assert_eq!(s.mode, FlightMode::Offboard);
    let roll = target(BodyAim::Attitude([0.35, 0.0, 0.0]), 0.24);
    let mut worst: f64 = 0.0;
    for i in 0..60 {
        v.apply(roll.clone()).unwrap();
        run(&mut v, 0.05);
        if i >= 40 {
            worst = worst.max((v.snapshot().att[0] - 0.35).abs());
        }
    }
    assert!(worst < 0.03, "roll error {worst} rad");
    // the stream stops: the offboard-loss failsafe leaves Offboard, flying
    run(&mut v, 3.0);
    let s = v.snapshot();
    assert_ne!(s.mode, FlightMode::Offboard);
    assert!(s.armed && s.pos[2] > 1.0, "{:?}", s.pos);
}

/// PX4's manual-control-loss failsafe with MANUAL_CONTROL as the RC: sticks
/// heard in flight, then silent for COM_RC_LOSS_T, act on NAV_RCL_ACT
/// (return by default) unless COM_RCL_EXCEPT excepts the mode; an RC lost
/// before arming is ignored; COM_RC_IN_MODE 4 takes no stick input.
#[test]
fn lost_manual_control_returns_unless_excepted_or_never_heard() {
    use crate::sim::vehicle::{RcLossAction, Sticks};
    let centred = Sticks {
        forward: 0.0,
        right: 0.0,
        throttle: 0.5,
        yaw: 0.0,
    };
    // (mode flown with sticks, COM_RCL_EXCEPT, sticks before arming, the mode after the silence)
    let cases = [
        (FlightMode::Posctl, 0, true, FlightMode::Rtl),
        (FlightMode::Hold, 0, true, FlightMode::Rtl),
        (FlightMode::Hold, 2, true, FlightMode::Hold),
        (FlightMode::Posctl, 2, true, FlightMode::Rtl),
        (FlightMode::Hold, 0, false, FlightMode::Hold),
    ];
    for (mode, except, before, after) in cases {
        let mut v = vehicle();
        let dt = v.dt();
        let run = |v: &mut Vehicle, s: f64, sticks: bool| {
            for i in 0..(s / dt).round() as usize {
                if sticks && i % 50 == 0 {
                    v.apply(Command::Sticks(centred)).unwrap();
                }
                v.step();
            }
        };
        v.autopilot.rc_except = except;
        run(&mut v, 2.5, before);
        v.apply(Command::Arm { force: false }).unwrap();
        v.apply(Command::Takeoff {
            altitude_m: Some(5.0),
        })
        .unwrap();
        run(&mut v, 8.0, before);
        v.apply(Command::SetMode(mode)).unwrap();
        run(&mut v, 2.0, before);
        assert_eq!(v.snapshot().mode, mode, "{mode:?} {except} {before}");
        v.events.clear();
        run(&mut v, 1.0, false);
        let s = v.snapshot();
        assert_eq!(s.mode, after, "{mode:?} except {except} sticks {before}");
        let said = v
            .events
            .iter()
            .any(|e| e.text.contains("Manual control lost"));
        assert_eq!(said, after != mode, "{:?}", v.events);
    }
    // NAV_RCL_ACT 3 lands
    let mut v = vehicle();
    v.autopilot.rc_loss_action = RcLossAction::Land;
    let dt = v.dt();
    for i in 0..(2.5 / dt) as usize {
        if i % 50 == 0 {
            v.apply(Command::Sticks(centred)).unwrap();
        }
        v.step();
    }
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(5.0),
    })
    .unwrap();
    for i in 0..(10.0 / dt) as usize {
        if i < 8000 && i % 50 == 0 {
            v.apply(Command::Sticks(centred)).unwrap();
        }
        v.step();
    }
    assert_eq!(v.snapshot().mode, FlightMode::Land);
    // COM_RC_IN_MODE 4 (and 0: RC only, none simulated) take no sticks
    for m in [0, 4] {
        let mut v = vehicle();
        v.autopilot.rc_in_mode = m;
        assert!(denied(v.apply(Command::Sticks(centred))));
    }
}

/// A mission waypoint below home (accepted at upload, as PX4 does) is
/// flown down to the ground: the vehicle lands there, it does not crash.
#[test]
fn a_waypoint_below_home_descends_to_a_landing_not_a_crash() {
    use crate::autopilot::mission::MissionItem;
    use crate::mavlink::items::Geometry;
    let flat = |lat: f64, lon: f64| [lat * 1e5, -lon * 1e5];
    let g = Geometry {
        home_alt_m: 0.0,
        max_alt_m: 100.0,
        to_world: &flat,
    };
    let nan = f32::NAN;
    let items = vec![
        MissionItem::new(0, 22, 3, [nan; 4], 0, 0, 5.0, true, &g).unwrap(),
        MissionItem::new(1, 16, 3, [0.0, 0.0, 0.0, nan], 1000, 0, -5.0, true, &g).unwrap(),
    ];
    let mut v = vehicle();
    let dt = v.dt();
    for _ in 0..(2.5 / dt) as usize {
        v.step();
    }
    v.apply(Command::SetMission(items)).unwrap();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
    let mut top: f64 = 0.0;
    for _ in 0..(40.0 / dt) as usize {
        v.step();
        top = top.max(v.snapshot().pos[2]);
    }
    let s = v.snapshot();
    assert!(top > 4.0, "never took off ({top} m)");
    assert!(s.crashed.is_none(), "{:?}", s.crashed);
    assert!(!s.armed, "still armed at {:?}", s.pos);
    assert!(s.pos[2].abs() < 0.1, "{:?}", s.pos);
}

/// PX4's land-pattern rules at upload (one DO_LAND_START, a landing after
/// it, no RTL item after it) and the DO_LAND_START command: CANCELLED
/// without a mission landing, else the mission from its land start.
#[test]
fn land_start_patterns_are_checked_and_the_command_starts_the_landing() {
    use crate::autopilot::mission::{MissionItem, Step};
    let it = MissionItem::of_step;
    let wp = |seq: u16, x: f64| {
        it(
            seq,
            Step::Waypoint {
                xy: Some([x, 0.0]),
                alt: Some(5.0),
                hold: 0.0,
                radius: None,
                yaw: None,
            },
        )
    };
    let mut v = vehicle();
    let why = |r: Result<(), Reject>| match r {
        Err(Reject::Denied(m)) => m,
        other => panic!("{other:?}"),
    };
    let two = vec![
        it(0, Step::LandStart),
        it(1, Step::LandStart),
        it(2, Step::Land(None)),
    ];
    assert!(why(v.apply(Command::SetMission(two))).contains("more than one land start"));
    let no_land = vec![wp(0, 5.0), it(1, Step::LandStart), wp(2, 10.0)];
    assert!(why(v.apply(Command::SetMission(no_land))).contains("invalid land start"));
    let rtl_after = vec![
        it(0, Step::LandStart),
        it(1, Step::ReturnToLaunch),
        it(2, Step::Land(None)),
    ];
    assert!(why(v.apply(Command::SetMission(rtl_after))).contains("before RTL item"));
    // no landing planned: CANCELLED, and nothing changes
    v.apply(Command::SetMission(vec![wp(0, 5.0)])).unwrap();
    assert!(matches!(
        v.apply(Command::MissionLanding),
        Err(Reject::Cancelled(_))
    ));
    assert_eq!(v.snapshot().mode, FlightMode::Hold);
    let good = vec![
        wp(0, 5.0),
        wp(1, 10.0),
        it(2, Step::LandStart),
        wp(3, 20.0),
        it(4, Step::Land(None)),
    ];
    v.apply(Command::SetMission(good)).unwrap();
    v.apply(Command::MissionLanding).unwrap();
    let s = v.snapshot();
    assert_eq!((s.mode, s.mission_seq), (FlightMode::Mission, 2));
}
