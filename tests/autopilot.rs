//! The autopilot flown in-process on simulated time: navigator, commander
//! and failsafe behaviour, asserted on the vehicle's own clock (no
//! network, no wall clock), in the style of PX4's `TakeoffTest`.

use fuzzy_lqr_sitl::autopilot::geofence::{polygon_distance, Zone};
use fuzzy_lqr_sitl::autopilot::mission::{MissionItem, Step};
use fuzzy_lqr_sitl::config::{self, Config};
use fuzzy_lqr_sitl::sim::vehicle::{
    options_from_config, ActuatorFailureAction, Command, FenceAction, FlightMode,
    OffboardLossAction, OrbitYaw, Sticks, Vehicle, XySetpoint,
};
use std::f64::consts::{FRAC_PI_2, TAU};

fn vehicle() -> Vehicle {
    let cfg = Config::default();
    Vehicle::new(&cfg, options_from_config(&cfg)).unwrap()
}

fn run(v: &mut Vehicle, secs: f64) -> Vec<String> {
    let n = (secs / v.dt()).round() as usize;
    let mut texts = Vec::new();
    for _ in 0..n {
        v.step();
        texts.extend(v.events.drain(..).map(|e| e.text));
    }
    texts
}

/// Steps until `done` holds or `secs` of simulated time pass; returns the time taken.
fn run_until(v: &mut Vehicle, secs: f64, mut done: impl FnMut(&Vehicle) -> bool) -> Option<f64> {
    let t0 = v.time_s();
    let n = (secs / v.dt()).round() as usize;
    for _ in 0..n {
        v.step();
        v.events.clear();
        if done(v) {
            return Some(v.time_s() - t0);
        }
    }
    None
}

/// Armed and taken off to `alt` on `cfg`, just in Hold.
fn taken_off(cfg: &Config, alt: f64) -> Vehicle {
    let mut v = Vehicle::new(cfg, options_from_config(cfg)).unwrap();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(alt),
    })
    .unwrap();
    run_until(&mut v, 30.0, |v| v.snapshot().mode == FlightMode::Hold).expect("takeoff completes");
    v
}

fn airborne_at(alt: f64) -> Vehicle {
    let mut v = taken_off(&Config::default(), alt);
    run(&mut v, 2.0);
    v
}

fn xy(v: &Vehicle) -> [f64; 2] {
    let p = v.snapshot().pos;
    [p[0], p[1]]
}

fn item(seq: u16, step: Step) -> MissionItem {
    MissionItem::of_step(seq, step)
}

fn wp(seq: u16, x: f64, y: f64, alt: f64) -> MissionItem {
    item(
        seq,
        Step::Waypoint {
            xy: Some([x, y]),
            alt: Some(alt),
            hold: 0.0,
            radius: None,
            yaw: None,
        },
    )
}

#[test]
fn takeoff_climbs_to_the_altitude_and_never_descends_when_higher() {
    let mut v = vehicle();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(6.0),
    })
    .unwrap();
    let mut max_z: f64 = 0.0;
    let t = run_until(&mut v, 30.0, |v| {
        max_z = max_z.max(v.snapshot().pos[2]);
        v.snapshot().mode == FlightMode::Hold
    })
    .expect("takeoff completes");
    assert!(t < 15.0, "takeoff took {t:.1} s");
    assert!(max_z < 6.0 * 1.1, "overshoot to {max_z:.2} m");
    run(&mut v, 4.0);
    let z = v.snapshot().pos[2];
    assert!((z - 6.0).abs() < 0.1, "settled at {z:.2} m");
    // a second takeoff to a lower altitude holds instead of descending
    v.apply(Command::Takeoff {
        altitude_m: Some(3.0),
    })
    .unwrap();
    run(&mut v, 5.0);
    assert!((v.snapshot().pos[2] - z).abs() < 0.2);
}

#[test]
fn an_orbit_flies_its_turns_on_the_circle_then_holds() {
    let mut v = airborne_at(10.0);
    let center = [20.0, 0.0];
    v.apply(Command::Orbit {
        center: Some(center),
        radius: 15.0,
        speed: Some(3.0),
        turns: Some(2.0),
        altitude_m: None,
        yaw: OrbitYaw::FaceCenter,
    })
    .unwrap();
    assert_eq!(v.snapshot().mode, FlightMode::Orbit);
    // reach the circle, then stay on it
    run_until(&mut v, 60.0, |v| {
        let p = xy(v);
        ((p[0] - center[0]).hypot(p[1] - center[1]) - 15.0).abs() < 1.0
    })
    .expect("reaches the circle");
    let mut worst: f64 = 0.0;
    let mut angle = 0.0;
    let mut last = None::<f64>;
    let t = run_until(&mut v, 120.0, |v| {
        let p = xy(v);
        let d = (p[0] - center[0]).hypot(p[1] - center[1]);
        worst = worst.max((d - 15.0).abs());
        let a = (p[1] - center[1]).atan2(p[0] - center[0]);
        if let Some(l) = last {
            angle += fuzzy_lqr_sitl::model::wrap_pi(a - l);
        }
        last = Some(a);
        v.snapshot().mode == FlightMode::Hold
    })
    .expect("the orbit ends");
    assert!(worst < 1.5, "left the circle by {worst:.2} m");
    // two turns (clockwise from above is negative yaw-sense angle here)
    assert!(angle < 0.0, "turned counter-clockwise: {angle}");
    assert!(
        angle.abs() > 1.8 * TAU,
        "turned {:.2} turns",
        angle.abs() / TAU
    );
    // 2 turns of 94 m at 3 m/s take about 63 s
    assert!((50.0..90.0).contains(&t), "orbit took {t:.1} s");
}

/// PX4's FlightTaskOrbit entry, from outside the circle and from its centre:
/// a straight flight to the nearest point of the circle, facing the centre,
/// at no more than MPC_XY_CRUISE, the altitude on the way; then the speed
/// along the circle ramps from rest at MPC_ACC_HOR.
#[test]
fn an_orbit_is_entered_at_the_nearest_point_of_the_circle_then_ramps_up() {
    for (start_in, center, radius) in [(false, [30.0, 10.0], 10.0), (true, [0.0, 0.0], 8.0)] {
        let mut v = airborne_at(10.0);
        let p0 = xy(&v);
        let c = center;
        v.apply(Command::Orbit {
            center: Some(c),
            radius,
            speed: Some(3.0),
            turns: None,
            altitude_m: Some(14.0),
            yaw: OrbitYaw::Tangent,
        })
        .unwrap();
        // the nearest point of the circle from where the orbit began
        let d0 = (p0[0] - c[0]).hypot(p0[1] - c[1]);
        let nearest = if d0 > 1e-3 {
            [
                c[0] + (p0[0] - c[0]) / d0 * radius,
                c[1] + (p0[1] - c[1]) / d0 * radius,
            ]
        } else {
            [c[0] + radius, c[1]]
        };
        let (mut cross, mut fastest, mut worst_yaw): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let line = [nearest[0] - p0[0], nearest[1] - p0[1]];
        let len = line[0].hypot(line[1]);
        let t_start = v.time_s();
        let t = run_until(&mut v, 40.0, |v| {
            let s = v.snapshot();
            let p = [s.pos[0], s.pos[1]];
            let off = ((p[0] - p0[0]) * line[1] - (p[1] - p0[1]) * line[0]) / len;
            cross = cross.max(off.abs());
            fastest = fastest.max(s.vel[0].hypot(s.vel[1]));
            let face = (c[1] - p[1]).atan2(c[0] - p[0]);
            // after a second's turn at MPC_YAWRAUTO_MAX, facing the centre
            if v.time_s() > t_start + 1.0 && (p[0] - c[0]).hypot(p[1] - c[1]) > 1.0 {
                worst_yaw = worst_yaw.max(fuzzy_lqr_sitl::model::wrap_pi(s.att[2] - face).abs());
            }
            !v.autopilot.orbit().unwrap().approach
        })
        .expect("reaches the circle");
        let s = v.snapshot();
        let at = [s.pos[0], s.pos[1]];
        let miss = (at[0] - nearest[0]).hypot(at[1] - nearest[1]);
        println!(
            "from {}: on the circle after {t:.1} s, {miss:.2} m from the nearest point, \
             {cross:.2} m off the line, {fastest:.2} m/s at most, z {:.2}, heading within {:.1} deg of the centre",
            if start_in { "the centre" } else { "outside" },
            s.pos[2],
            worst_yaw.to_degrees()
        );
        assert!(miss < 2.5, "arrived {miss:.2} m from the nearest point");
        assert!(cross < 1.0, "left the straight line by {cross:.2} m");
        assert!(fastest < 5.0 * 1.03, "approach at {fastest:.2} m/s");
        assert!(
            (s.pos[2] - 14.0).abs() < NAV_ALT_RAD,
            "altitude {:.2}",
            s.pos[2]
        );
        // (from the centre the turn to face it, 180 deg at 45 deg/s, takes
        // longer than the approach: PX4 flies out backwards)
        assert!(
            start_in || worst_yaw < 5f64.to_radians(),
            "heading {:.1} deg off the centre",
            worst_yaw.to_degrees()
        );
        // the tangential speed starts from rest and ramps at MPC_ACC_HOR
        let o = *v.autopilot.orbit().unwrap();
        assert!(o.along < 0.1, "along {}", o.along);
        let ramp = run_until(&mut v, 10.0, |v| v.autopilot.orbit().unwrap().along >= 2.99)
            .expect("ramps to the asked speed");
        assert!((0.9..1.3).contains(&ramp), "ramped in {ramp:.2} s");
        run(&mut v, 10.0);
        let mut worst: f64 = 0.0;
        run_until(&mut v, 20.0, |v| {
            let p = xy(v);
            worst = worst.max(((p[0] - c[0]).hypot(p[1] - c[1]) - radius).abs());
            false
        });
        assert!(worst < 1.0, "off the circle by {worst:.2} m");
    }
}

const NAV_ALT_RAD: f64 = 0.8;

/// PX4's parameter rules: a mode switch alone orbits 1 m at 1 m/s around
/// where the vehicle is; NaN keeps the radius and speed flown; a negative
/// speed reverses the direction; the speed is held within sqrt(2 r).
#[test]
fn an_orbit_keeps_what_a_nan_leaves_and_a_negative_speed_turns_it_around() {
    let mut v = airborne_at(10.0);
    let here = xy(&v);
    v.apply(Command::SetMode(FlightMode::Orbit)).unwrap();
    let o = *v.autopilot.orbit().unwrap();
    assert_eq!((o.radius, o.speed), (1.0, 1.0));
    assert!((o.center[0] - here[0]).hypot(o.center[1] - here[1]) < 0.2);
    let c = [10.0, 0.0];
    let orbit = |radius: f64, speed: Option<f64>| Command::Orbit {
        center: Some(c),
        radius,
        speed,
        turns: None,
        altitude_m: None,
        yaw: OrbitYaw::FaceCenter,
    };
    // 3 m/s is more than sqrt(2 r) on a 4 m circle
    v.apply(orbit(4.0, Some(3.0))).unwrap();
    assert!((v.autopilot.orbit().unwrap().speed - 8f64.sqrt()).abs() < 1e-9);
    v.apply(orbit(12.0, Some(3.0))).unwrap();
    run_until(&mut v, 40.0, |v| v.autopilot.orbit().unwrap().along > 2.9).expect("orbiting");
    v.apply(orbit(f64::NAN, None)).unwrap();
    let o = *v.autopilot.orbit().unwrap();
    assert_eq!((o.radius, o.speed), (12.0, 3.0));
    assert!(
        !o.approach && o.along > 2.9,
        "still on the same circle: flown on"
    );
    // reversed: the speed along the circle passes through zero
    v.apply(orbit(12.0, Some(-3.0))).unwrap();
    let o = *v.autopilot.orbit().unwrap();
    assert_eq!(o.radius, -12.0);
    assert!(o.along < -2.9, "{}", o.along);
    let mut angle = 0.0;
    let mut last = None::<f64>;
    run(&mut v, 3.0);
    run_until(&mut v, 15.0, |v| {
        let p = xy(v);
        let a = (p[1] - c[1]).atan2(p[0] - c[0]);
        if let Some(l) = last {
            angle += fuzzy_lqr_sitl::model::wrap_pi(a - l);
        }
        last = Some(a);
        false
    });
    // clockwise is a negative angle here: now counter-clockwise
    assert!(angle > 0.5, "turned {angle:.2} rad");
}

#[test]
fn a_jump_repeats_its_leg_the_asked_number_of_times() {
    let mut v = airborne_at(5.0);
    let items = vec![
        wp(0, 10.0, 0.0, 5.0),
        wp(1, 0.0, 0.0, 5.0),
        item(
            2,
            Step::Jump {
                target: 0,
                repeat: 2,
            },
        ),
        wp(3, 0.0, 10.0, 5.0),
    ];
    v.apply(Command::SetMission(items)).unwrap();
    v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
    let mut reached = Vec::new();
    let n = (200.0 / v.dt()) as usize;
    for _ in 0..n {
        v.step();
        for e in v.events.drain(..) {
            if let Some(r) = e.reached {
                reached.push(r);
            }
        }
        if v.snapshot().mode == FlightMode::Hold {
            break;
        }
    }
    // the out-and-back leg three times (once plus two repeats), then the last item
    assert_eq!(reached, vec![0, 1, 0, 1, 0, 1, 2, 3], "{reached:?}");
    let p = xy(&v);
    assert!(
        p[0].abs() < 2.5 && (p[1] - 10.0).abs() < 2.5,
        "ended at {p:?}"
    );
}

#[test]
fn a_jump_outside_the_mission_is_refused() {
    let mut v = vehicle();
    let r = v.apply(Command::SetMission(vec![
        wp(0, 10.0, 0.0, 5.0),
        item(
            1,
            Step::Jump {
                target: 7,
                repeat: 1,
            },
        ),
    ]));
    assert!(r.is_err());
    assert!(v.snapshot().mission.is_empty());
}

#[test]
fn forward_stick_in_position_mode_flies_forward_and_centred_holds() {
    let mut v = airborne_at(10.0);
    v.apply(Command::SetMode(FlightMode::Posctl)).unwrap();
    let yaw = v.snapshot().att[2];
    let start = xy(&v);
    let stick = Sticks {
        forward: 0.5,
        right: 0.0,
        throttle: 0.5,
        yaw: 0.0,
    };
    // sticks arrive at 50 Hz, as QGroundControl sends them
    for _ in 0..(6.0 / 0.02) as usize {
        v.apply(Command::Sticks(stick)).unwrap();
        run(&mut v, 0.02);
    }
    let s = v.snapshot();
    let speed = s.vel[0].hypot(s.vel[1]);
    // half stick: about half of MPC_VEL_MANUAL (10 m/s) after the deadzone
    assert!((4.0..5.5).contains(&speed), "speed {speed:.2}");
    let p = xy(&v);
    let along = (p[0] - start[0]) * yaw.cos() + (p[1] - start[1]) * yaw.sin();
    assert!(along > 15.0, "moved {along:.1} m forward");
    assert!((s.pos[2] - 10.0).abs() < 0.5, "altitude {:.2}", s.pos[2]);
    // centred: brakes and holds where it stops
    for _ in 0..(8.0 / 0.02) as usize {
        v.apply(Command::Sticks(Sticks {
            throttle: 0.5,
            ..Default::default()
        }))
        .unwrap();
        run(&mut v, 0.02);
    }
    let held = xy(&v);
    run(&mut v, 5.0);
    let p = xy(&v);
    assert!(
        (p[0] - held[0]).hypot(p[1] - held[1]) < 0.3,
        "drifted while held"
    );
    assert!(v.snapshot().vel[0].hypot(v.snapshot().vel[1]) < 0.1);
}

#[test]
fn throttle_stick_climbs_and_stops_at_the_altitude_limit() {
    let mut v = airborne_at(10.0);
    v.apply(Command::SetMode(FlightMode::Altctl)).unwrap();
    let full_up = Sticks {
        throttle: 1.0,
        ..Default::default()
    };
    let limit = v.autopilot.max_alt();
    let mut top: f64 = 0.0;
    for _ in 0..(60.0 / 0.02) as usize {
        v.apply(Command::Sticks(full_up)).unwrap();
        run(&mut v, 0.02);
        top = top.max(v.snapshot().pos[2]);
    }
    assert!(top <= limit + 0.5, "climbed to {top:.1} m over {limit} m");
    assert!(top > limit - 2.0, "stopped at {top:.1} m");
    // out-of-range sticks are refused and change nothing
    assert!(v
        .apply(Command::Sticks(Sticks {
            forward: f64::NAN,
            ..Default::default()
        }))
        .is_err());
}

#[test]
fn stale_sticks_count_as_centred() {
    let mut v = airborne_at(10.0);
    v.apply(Command::SetMode(FlightMode::Posctl)).unwrap();
    v.apply(Command::Sticks(Sticks {
        forward: 1.0,
        throttle: 0.5,
        ..Default::default()
    }))
    .unwrap();
    // one packet, then silence: the vehicle stops within a few seconds
    run(&mut v, 8.0);
    let s = v.snapshot();
    assert!(s.vel[0].hypot(s.vel[1]) < 0.2, "still moving: {:?}", s.vel);
}

#[test]
fn an_inclusion_polygon_breach_triggers_the_fence_action() {
    let mut v = airborne_at(5.0);
    v.autopilot.fence.action = FenceAction::ReturnToLaunch;
    let square = vec![[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]];
    v.apply(Command::SetFence {
        zones: vec![Zone::InclusionPolygon(square)],
        items: Vec::new(),
    })
    .unwrap();
    // a target outside is refused up front
    assert!(v
        .apply(Command::Goto {
            xy: Some([50.0, 0.0]),
            altitude_m: None,
            yaw: None
        })
        .is_err());
    // an offboard velocity pushes it out: the breach returns it
    v.apply(Command::Setpoint {
        altitude_m: None,
        climb_rate: None,
        xy: Some(XySetpoint::Velocity([4.0, 0.0])),
        yaw: None,
        yaw_rate: None,
    })
    .unwrap();
    v.apply(Command::SetMode(FlightMode::Offboard)).unwrap();
    let mut texts = Vec::new();
    for _ in 0..(30.0 / 0.05) as usize {
        if v.snapshot().mode == FlightMode::Offboard {
            v.apply(Command::Setpoint {
                altitude_m: None,
                climb_rate: None,
                xy: Some(XySetpoint::Velocity([4.0, 0.0])),
                yaw: None,
                yaw_rate: None,
            })
            .unwrap();
        }
        texts.extend(run(&mut v, 0.05));
    }
    assert!(
        texts
            .iter()
            .any(|t| t.starts_with("Geofence breached: returning")),
        "{texts:?}"
    );
    assert_eq!(v.snapshot().mode, FlightMode::Rtl);
    assert!(xy(&v)[0] < 34.0, "flew on to {:?}", xy(&v));
}

#[test]
fn rtl_goes_to_the_nearest_rally_point() {
    let mut v = airborne_at(5.0);
    v.autopilot.nav.rtl_return_alt_m = 8.0;
    v.apply(Command::SetRally {
        points: vec![[60.0, 0.0], [-200.0, 0.0]],
        items: Vec::new(),
    })
    .unwrap();
    v.apply(Command::Goto {
        xy: Some([70.0, 0.0]),
        altitude_m: None,
        yaw: None,
    })
    .unwrap();
    run_until(&mut v, 60.0, |v| (xy(v)[0] - 70.0).abs() < 0.5).expect("arrives");
    v.apply(Command::ReturnToLaunch).unwrap();
    run_until(&mut v, 120.0, |v| !v.snapshot().armed).expect("lands and disarms");
    let p = xy(&v);
    assert!((p[0] - 60.0).hypot(p[1]) < 1.0, "landed at {p:?}");
    assert!(v.snapshot().crashed.is_none());
}

#[test]
fn a_moved_home_is_where_rtl_lands() {
    let mut v = airborne_at(5.0);
    v.apply(Command::SetHome(Some([-25.0, 15.0]))).unwrap();
    v.apply(Command::ReturnToLaunch).unwrap();
    run_until(&mut v, 120.0, |v| !v.snapshot().armed).expect("lands and disarms");
    let p = xy(&v);
    assert!((p[0] + 25.0).hypot(p[1] - 15.0) < 1.0, "landed at {p:?}");
}

#[test]
fn rtl_descends_to_rtl_descend_alt_before_landing() {
    let mut v = airborne_at(5.0);
    v.autopilot.nav.rtl_return_alt_m = 25.0;
    v.autopilot.nav.rtl_descend_alt_m = 12.0;
    v.apply(Command::Goto {
        xy: Some([40.0, 0.0]),
        altitude_m: None,
        yaw: None,
    })
    .unwrap();
    run_until(&mut v, 60.0, |v| (xy(v)[0] - 40.0).abs() < 0.5).expect("arrives");
    v.apply(Command::ReturnToLaunch).unwrap();
    let mut texts = Vec::new();
    let mut top: f64 = 0.0;
    let mut z_at_land = None;
    for _ in 0..(150.0 / 0.1) as usize {
        let t = run(&mut v, 0.1);
        top = top.max(v.snapshot().pos[2]);
        if z_at_land.is_none() && t.iter().any(|s| s == "RTL: landing") {
            z_at_land = Some(v.snapshot().pos[2]);
        }
        texts.extend(t);
        if !v.snapshot().armed {
            break;
        }
    }
    assert!(top > 24.0, "climbed only to {top:.1} m");
    let z = z_at_land.expect("landing phase");
    assert!((z - 12.0).abs() < 0.6, "landing began at {z:.1} m");
    assert!(texts.iter().any(|t| t == "RTL: descending"), "{texts:?}");
    assert!(xy(&v)[0].hypot(xy(&v)[1]) < 1.0);
}

#[test]
fn offboard_loss_takes_the_configured_action_after_com_of_loss_t() {
    let mut v = airborne_at(5.0);
    v.autopilot.offboard_loss_s = 2.0;
    v.autopilot.offboard_loss_action = OffboardLossAction::Land;
    let sp = Command::Setpoint {
        altitude_m: Some(5.0),
        climb_rate: None,
        xy: None,
        yaw: None,
        yaw_rate: None,
    };
    v.apply(sp.clone()).unwrap();
    v.apply(Command::SetMode(FlightMode::Offboard)).unwrap();
    let t0 = v.time_s();
    let t = run_until(&mut v, 10.0, |v| v.snapshot().mode != FlightMode::Offboard)
        .expect("offboard loss acts");
    assert!((t - 2.0).abs() < 0.05, "acted after {t:.3} s");
    assert_eq!(v.snapshot().mode, FlightMode::Land);
    assert!(v.time_s() > t0);
}

#[test]
fn a_waypoint_heading_is_turned_to_before_the_item_counts() {
    let mut v = airborne_at(5.0);
    let mut it = wp(0, 15.0, 0.0, 5.0);
    if let Step::Waypoint { ref mut yaw, .. } = it.step {
        *yaw = Some(FRAC_PI_2);
    }
    v.apply(Command::SetMission(vec![it, wp(1, 15.0, 0.0, 5.0)]))
        .unwrap();
    v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
    let mut yaw_when_reached = None;
    for _ in 0..(60.0 / v.dt()) as usize {
        v.step();
        let reached = v.events.drain(..).any(|e| e.reached == Some(0));
        if reached {
            yaw_when_reached = Some(v.snapshot().att[2]);
        }
        if yaw_when_reached.is_some() {
            break;
        }
    }
    let y = yaw_when_reached.expect("item 0 reached");
    assert!((y - FRAC_PI_2).abs() < 6f64.to_radians(), "yaw {y:.2}");
}

#[test]
fn the_default_config_gives_the_same_vehicle_as_the_embedded_one() {
    // guard for the tests above: they fly the embedded default
    let c = config::load(None, &[]).unwrap();
    assert_eq!(c, Config::default());
}

#[test]
fn rtl_after_an_orbit_and_sticks_returns_and_lands_at_home() {
    let mut v = airborne_at(5.0);
    v.autopilot.nav.rtl_return_alt_m = 8.0;
    v.apply(Command::Orbit {
        center: Some([24.0, 0.0]),
        radius: 10.0,
        speed: Some(2.0),
        turns: None,
        altitude_m: None,
        yaw: OrbitYaw::FaceCenter,
    })
    .unwrap();
    run(&mut v, 20.0);
    assert!(v.autopilot.orbit().is_some());
    // a refused command leaves the orbit flying
    assert!(v
        .apply(Command::Goto {
            xy: Some([f64::NAN, 0.0]),
            altitude_m: None,
            yaw: None
        })
        .is_err());
    assert!(v.autopilot.orbit().is_some());
    v.apply(Command::SetMode(FlightMode::Posctl)).unwrap();
    assert!(
        v.autopilot.orbit().is_none(),
        "a mode change ends the orbit"
    );
    for _ in 0..100 {
        v.apply(Command::Sticks(Sticks {
            forward: 0.6,
            throttle: 0.5,
            ..Default::default()
        }))
        .unwrap();
        run(&mut v, 0.08);
    }
    v.apply(Command::ReturnToLaunch).unwrap();
    run_until(&mut v, 150.0, |v| !v.snapshot().armed).expect("lands and disarms");
    let p = xy(&v);
    assert!(p[0].hypot(p[1]) < 1.0, "landed at {p:?}");
}

#[test]
fn on_the_x500_a_lost_motor_is_announced_and_a_partial_loss_lands_softly() {
    let cfg = config::load(None, &["airframe=x500".into()]).unwrap();
    // one motor off: announced; a quad cannot fly on three, so it ends in
    // a crash that is never reported as a landing
    let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(10.0),
    })
    .unwrap();
    run_until(&mut v, 30.0, |v| v.snapshot().mode == FlightMode::Hold).expect("takeoff");
    v.apply(Command::SetEffectiveness {
        motor: 1,
        effectiveness: 0.0,
    })
    .unwrap();
    let texts = run(&mut v, 30.0);
    assert!(
        texts
            .iter()
            .any(|t| t.contains("Motor failure in flight (motor 1)")),
        "{texts:?}"
    );
    assert!(texts.iter().any(|t| t.starts_with("Crash")), "{texts:?}");
    assert!(!texts.iter().any(|t| t == "Landed"), "{texts:?}");
    assert!(!v.snapshot().armed);
    // 45 % lost on all four: thrust-to-weight 1.1 is below the 1.2 margin,
    // so it is announced and lands, and touches down softly
    let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(10.0),
    })
    .unwrap();
    run_until(&mut v, 30.0, |v| v.snapshot().mode == FlightMode::Hold).expect("takeoff");
    v.apply(Command::SetEffectiveness {
        motor: 0,
        effectiveness: 0.55,
    })
    .unwrap();
    let texts = run(&mut v, 60.0);
    assert!(
        texts
            .iter()
            .any(|t| t.contains("Motor failure in flight (all motors)")),
        "{texts:?}"
    );
    assert!(texts.iter().any(|t| t == "Landed"), "{texts:?}");
    assert!(!texts.iter().any(|t| t.starts_with("Crash")), "{texts:?}");
    assert!(v.snapshot().crashed.is_none());
}

/// Flight quality as a PX4 script measures it, on both airframes: a goto
/// reaches MPC_XY_CRUISE without passing it by more than 3 % and holds it
/// steady; a straight mission of fly-through waypoints keeps its speed
/// through them; a right-angle corner is rounded inside NAV_ACC_RAD
/// without stopping.
#[test]
fn gotos_and_missions_fly_at_cruise_speed_through_their_waypoints() {
    for airframe in ["paper", "x500"] {
        let cfg = config::load(None, &[format!("airframe={airframe}")]).unwrap();
        let cruise = 5.0;
        let hover = |cfg: &Config| {
            let mut v = taken_off(cfg, 10.0);
            run(&mut v, 3.0);
            v
        };
        let speed = |v: &Vehicle| {
            let s = v.snapshot();
            s.vel[0].hypot(s.vel[1])
        };
        // a goto of 100 m north
        let mut v = hover(&cfg);
        v.apply(Command::Goto {
            xy: Some([100.0, 0.0]),
            altitude_m: None,
            yaw: None,
        })
        .unwrap();
        let (mut peak, mut cruise_band) = (0.0f64, (f64::MAX, 0.0f64));
        let t0 = v.time_s();
        run_until(&mut v, 40.0, |v| {
            let s = speed(v);
            peak = peak.max(s);
            let x = v.snapshot().pos[0];
            if v.time_s() - t0 > 4.0 && x < 80.0 {
                cruise_band = (cruise_band.0.min(s), cruise_band.1.max(s));
            }
            (xy(v)[0] - 100.0).abs() < 0.2 && s < 0.1
        })
        .expect("arrives");
        assert!(peak <= 1.03 * cruise, "{airframe}: goto peak {peak:.2} m/s");
        assert!(
            cruise_band.0 > 0.97 * cruise && cruise_band.1 < 1.03 * cruise,
            "{airframe}: goto speed band {cruise_band:?}"
        );
        // a straight mission, waypoints every 40 m, then a right angle
        let mut v = hover(&cfg);
        let mut items: Vec<MissionItem> = (1..=4)
            .map(|i| wp(i - 1, 40.0 * i as f64, 0.0, 10.0))
            .collect();
        items.push(wp(4, 160.0, -40.0, 10.0));
        items.push(wp(5, 160.0, -80.0, 10.0));
        v.apply(Command::SetMission(items)).unwrap();
        v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
        let (mut slowest, mut corner_speed, mut wide) = (f64::MAX, f64::MAX, 0.0f64);
        run_until(&mut v, 80.0, |v| {
            let p = xy(v);
            let s = speed(v);
            if p[0] > 45.0 && p[0] < 150.0 {
                slowest = slowest.min(s);
            }
            if (p[0] - 160.0).hypot(p[1]) < 5.0 {
                corner_speed = corner_speed.min(s);
                // distance from the two legs: off the x axis before the
                // corner, off the x = 160 line after it
                wide = wide.max(p[1].abs().min((p[0] - 160.0).abs()));
            }
            (p[0] - 160.0).hypot(p[1] + 80.0) < 0.3 && s < 0.1
        })
        .expect("mission flown");
        assert!(
            slowest > 0.97 * cruise,
            "{airframe}: slowed to {slowest:.2} m/s"
        );
        assert!(
            corner_speed > 1.0 && corner_speed < 0.5 * cruise,
            "{airframe}: corner taken at {corner_speed:.2} m/s"
        );
        assert!(
            wide < 2.0,
            "{airframe}: {wide:.2} m off the legs at the corner"
        );
        // a waypoint with a hold time is stopped at, as PX4 brakes for it
        let mut v = hover(&cfg);
        let mut items: Vec<MissionItem> = (1..=3)
            .map(|i| wp(i - 1, 40.0 * i as f64, 0.0, 10.0))
            .collect();
        if let Step::Waypoint { hold, .. } = &mut items[1].step {
            *hold = 3.0;
        }
        v.apply(Command::SetMission(items)).unwrap();
        v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
        let mut at_hold = f64::MAX;
        run_until(&mut v, 60.0, |v| {
            let p = xy(v);
            if (p[0] - 80.0).abs() < 2.0 {
                at_hold = at_hold.min(speed(v));
            }
            (p[0] - 120.0).abs() < 0.3 && speed(v) < 0.1
        })
        .expect("mission flown");
        assert!(at_hold < 0.2, "{airframe}: {at_hold:.2} m/s at the hold");
    }
}

/// An RTL whose straight line home crosses an exclusion zone flies around
/// it, inside the fence all the way, and lands at home; one started from
/// inside a zone (after a breach) leaves it and then keeps out of it.
#[test]
fn rtl_flies_around_an_exclusion_zone_in_its_way() {
    for start in [[60.0, 0.0], [25.0, 5.0]] {
        let mut v = airborne_at(5.0);
        v.autopilot.nav.rtl_return_alt_m = 8.0;
        v.autopilot.fence.action = FenceAction::Warn;
        v.apply(Command::Goto {
            xy: Some(start),
            altitude_m: None,
            yaw: None,
        })
        .unwrap();
        run_until(&mut v, 60.0, |v| {
            let p = xy(v);
            (p[0] - start[0]).hypot(p[1] - start[1]) < 0.3
        })
        .expect("at the start");
        let wall = vec![[20.0, -30.0], [30.0, -30.0], [30.0, 10.0], [20.0, 10.0]];
        v.apply(Command::SetFence {
            zones: vec![Zone::ExclusionPolygon(wall.clone())],
            items: Vec::new(),
        })
        .unwrap();
        let fence = v.autopilot.fence.clone();
        let began_inside = fence.contains(start, None);
        v.apply(Command::ReturnToLaunch).unwrap();
        let mut texts = Vec::new();
        let mut out_once_in = 0;
        let mut entered = began_inside;
        let mut closest = f64::INFINITY;
        for _ in 0..(90.0 / v.dt()) as usize {
            v.step();
            texts.extend(v.events.drain(..).map(|e| e.text));
            let inside = fence.contains(xy(&v), None);
            if began_inside {
                closest = closest.min(polygon_distance(&wall, xy(&v)));
            }
            entered |= inside;
            if entered && !inside {
                out_once_in += 1;
            }
            if !v.snapshot().armed {
                break;
            }
        }
        assert!(began_inside == (start[0] > 30.0), "{start:?}");
        assert_eq!(out_once_in, 0, "{start:?}: left the fence on the way home");
        // the route keeps clear of the wall (half its 3 m margin at least)
        assert!(closest > 1.5, "{start:?}: {closest:.2} m from the wall");
        // from inside the wall the straight line home leaves it and stays
        // out: nothing to go around
        assert_eq!(
            texts
                .iter()
                .any(|t| t.starts_with("RTL: around the geofence")),
            began_inside,
            "{texts:?}"
        );
        assert!(!v.snapshot().armed, "{start:?}: never landed: {texts:?}");
        let p = xy(&v);
        assert!(p[0].hypot(p[1]) < 1.0, "{start:?}: landed at {p:?}");
    }
}

/// PX4's RTL_TYPE with a mission landing (DO_LAND_START, a waypoint, a
/// land item), started from the mission's second waypoint: 0 goes home;
/// 1 and 3 fly straight to the landing pattern (nearer than home) and fly
/// it; 2 flies on along the mission into it; without a landing, 2 goes
/// back along the mission's waypoints and home. The mode stays RTL down to
/// the ground.
#[test]
fn rtl_type_chooses_home_the_mission_landing_or_the_mission_path() {
    let landing = |items: &mut Vec<MissionItem>| {
        items.push(item(2, Step::LandStart));
        items.push(wp(3, 60.0, 40.0, 10.0));
        items.push(item(4, Step::Land(Some([60.0, 60.0]))));
    };
    for airframe in ["paper", "x500"] {
        for (rtl_type, with_landing, lands_at, via) in [
            (0u8, true, [0.0, 0.0], None),
            (1, true, [60.0, 60.0], Some([60.0, 40.0])),
            (3, true, [60.0, 60.0], Some([60.0, 40.0])),
            (2, true, [60.0, 60.0], Some([60.0, 40.0])),
            (2, false, [0.0, 0.0], Some([30.0, 0.0])),
            (4, false, [0.0, 0.0], Some([30.0, 0.0])),
        ] {
            let cfg = config::load(None, &[format!("airframe={airframe}")]).unwrap();
            let mut v = taken_off(&cfg, 10.0);
            v.autopilot.nav.rtl_type = rtl_type;
            v.autopilot.nav.rtl_return_alt_m = 12.0;
            let mut items = vec![wp(0, 30.0, 0.0, 10.0), wp(1, 60.0, 0.0, 10.0)];
            if with_landing {
                landing(&mut items);
            }
            v.apply(Command::SetMission(items)).unwrap();
            v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
            run_until(&mut v, 60.0, |v| {
                let p = xy(v);
                (p[0] - 60.0).hypot(p[1]) < 1.0
            })
            .expect("at the second waypoint");
            v.apply(Command::ReturnToLaunch).unwrap();
            let case = format!("{airframe}: RTL_TYPE {rtl_type}, landing {with_landing}");
            let mut passed_via = via.is_none();
            let mut texts = Vec::new();
            for _ in 0..(150.0 / v.dt()) as usize {
                v.step();
                texts.extend(v.events.drain(..).map(|e| e.text));
                let s = v.snapshot();
                if !s.armed {
                    break;
                }
                if !texts.iter().any(|t| t == "Landed") {
                    assert_eq!(s.mode, FlightMode::Rtl, "{case}: {texts:?}");
                }
                if let Some(p) = via {
                    let q = xy(&v);
                    passed_via |= (q[0] - p[0]).hypot(q[1] - p[1]) < 2.5;
                }
            }
            assert!(!v.snapshot().armed, "{case}: never landed: {texts:?}");
            let p = xy(&v);
            assert!(
                (p[0] - lands_at[0]).hypot(p[1] - lands_at[1]) < 1.5,
                "{case}: landed at {p:?}: {texts:?}"
            );
            assert!(passed_via, "{case}: never passed {via:?}: {texts:?}");
        }
    }
}

/// RTL_LAND_DELAY holds at RTL_DESCEND_ALT before the landing (-1: holds
/// until told otherwise); the cone of RTL_CONE_ANG within RTL_MIN_DIST
/// keeps a return from 8 m away at the altitude it has, where
/// RTL_RETURN_ALT would climb to 30 m.
#[test]
fn rtl_land_delay_holds_and_the_cone_spares_a_climb_near_home() {
    for delay in [5.0, -1.0] {
        let mut v = airborne_at(5.0);
        v.autopilot.nav.rtl_return_alt_m = 15.0;
        v.autopilot.nav.rtl_descend_alt_m = 8.0;
        v.autopilot.nav.rtl_land_delay_s = delay;
        v.apply(Command::Goto {
            xy: Some([40.0, 0.0]),
            altitude_m: None,
            yaw: None,
        })
        .unwrap();
        run_until(&mut v, 40.0, |v| xy(v)[0] > 39.7).expect("there");
        v.apply(Command::ReturnToLaunch).unwrap();
        // home, down to 8 m, then the hold
        run_until(&mut v, 60.0, |v| {
            xy(v)[0].abs() < 0.5 && (v.snapshot().pos[2] - 8.0).abs() < 0.3
        })
        .expect("over home at RTL_DESCEND_ALT");
        run(&mut v, 4.0);
        let z = v.snapshot().pos[2];
        assert!(
            (z - 8.0).abs() < 0.4,
            "delay {delay}: at {z:.2} m during the hold"
        );
        let landed = run_until(&mut v, 40.0, |v| !v.snapshot().armed);
        assert_eq!(landed.is_some(), delay > 0.0, "delay {delay}");
        if delay < 0.0 {
            assert_eq!(v.snapshot().mode, FlightMode::Rtl);
            assert!((v.snapshot().pos[2] - 8.0).abs() < 0.4);
        }
    }
    let mut v = airborne_at(5.0);
    v.apply(Command::Goto {
        xy: Some([8.0, 0.0]),
        altitude_m: None,
        yaw: None,
    })
    .unwrap();
    run_until(&mut v, 30.0, |v| xy(v)[0] > 7.8).expect("there");
    v.apply(Command::ReturnToLaunch).unwrap();
    let mut top: f64 = 0.0;
    run_until(&mut v, 60.0, |v| {
        top = top.max(v.snapshot().pos[2]);
        !v.snapshot().armed
    })
    .expect("lands");
    // the cone at 45 deg asks for 8 m at 8 m from home (above the present
    // 5 m and 2 x NAV_ACC_RAD): the return climbs to 8 m
    assert!(top < 8.6 && top > 7.4, "climbed to {top:.2} m");
}

/// PX4's motor failure detector on the ESC current (FD_ACT_*): a stopped
/// motor is found within FD_ACT_MOT_TOUT plus a few ticks, a motor at 80 %
/// is not, FD_ACT_EN 0 turns it off; COM_ACT_FAIL_ACT takes its action
/// (checked with FD_ACT_MOT_C2T set so high that healthy motors count as
/// failed, so the vehicle can still fly the action).
#[test]
fn the_esc_current_finds_a_stopped_motor_and_com_act_fail_act_acts() {
    let cfg = config::load(None, &["airframe=x500".into()]).unwrap();
    let hover = || taken_off(&cfg, 10.0);
    let detected = |texts: &[String]| {
        texts
            .iter()
            .any(|t| t.starts_with("Motor failure detected (motor 1)"))
    };
    // healthy: the ESCs draw current and nothing is found
    let mut v = hover();
    let texts = run(&mut v, 3.0);
    assert!(!texts.iter().any(|t| t.contains("detected")), "{texts:?}");
    assert!(v.autopilot.sensors().esc.iter().all(|e| e.current_a > 1.0));
    for (eff, enabled, found) in [(0.0, true, true), (0.8, true, false), (0.0, false, false)] {
        let mut v = hover();
        v.autopilot.motor_fd.enabled = enabled;
        v.apply(Command::SetEffectiveness {
            motor: 1,
            effectiveness: eff,
        })
        .unwrap();
        let t0 = v.time_s();
        let mut texts = Vec::new();
        let mut at = None;
        for _ in 0..(2.0 / v.dt()) as usize {
            v.step();
            texts.extend(v.events.drain(..).map(|e| e.text));
            if at.is_none() && detected(&texts) {
                at = Some(v.time_s() - t0);
            }
        }
        assert_eq!(
            at.is_some(),
            found,
            "effectiveness {eff}, FD_ACT_EN {enabled}: {texts:?}"
        );
        if let Some(t) = at {
            assert!(t > 0.1 && t < 0.2, "found after {t:.3} s");
        }
    }
    for (action, mode) in [
        (ActuatorFailureAction::Hold, FlightMode::Hold),
        (ActuatorFailureAction::Land, FlightMode::Land),
        (ActuatorFailureAction::ReturnToLaunch, FlightMode::Rtl),
    ] {
        let mut v = hover();
        v.apply(Command::Goto {
            xy: Some([30.0, 0.0]),
            altitude_m: None,
            yaw: None,
        })
        .unwrap();
        run(&mut v, 2.0);
        v.autopilot.motor_fd.action = action;
        v.autopilot.motor_fd.current_per_throttle = 50.0;
        let texts = run(&mut v, 1.0);
        assert!(
            texts
                .iter()
                .any(|t| t.starts_with("Motor failure detected (motor 1, 2, 3, 4)")),
            "{texts:?}"
        );
        assert_eq!(v.snapshot().mode, mode, "{action:?}: {texts:?}");
        // announced once
        assert!(!run(&mut v, 2.0).iter().any(|t| t.contains("detected")));
    }
    let mut v = hover();
    v.autopilot.motor_fd.action = ActuatorFailureAction::Terminate;
    v.autopilot.motor_fd.current_per_throttle = 50.0;
    run(&mut v, 1.0);
    assert!(!v.snapshot().armed, "terminate stops the motors");
}

/// Follow Target (PX4's FollowTarget task, defaults FLW_TGT_DST 8 m,
/// FLW_TGT_HT 8 m, FLW_TGT_FA 180): a target walking north-east at
/// 2.5 m/s, reported at 1 Hz as MAVSDK's follow_me sends it, with its
/// position only, with position and velocity, and (after one position)
/// with its velocity only. In each the vehicle settles 8 m behind the
/// target's course at 8 m, facing it.
#[test]
fn follow_target_keeps_its_distance_behind_the_course_facing_the_target() {
    // north-east in the world frame (x north, y west)
    let course = std::f64::consts::FRAC_PI_4;
    let vel = [2.5 * course.cos(), -2.5 * course.sin(), 0.0];
    for (name, with_pos, with_vel) in [
        ("position", true, false),
        ("position and velocity", true, true),
        ("velocity", false, true),
    ] {
        let mut v = airborne_at(8.0);
        v.apply(Command::SetMode(FlightMode::FollowTarget)).unwrap();
        let start = [10.0, -10.0, 0.0];
        let report = |v: &mut Vehicle, t: f64, first: bool| {
            let p = [start[0] + vel[0] * t, start[1] + vel[1] * t, 0.0];
            let pos = (with_pos || first).then_some(p);
            let vv = with_vel.then_some(vel);
            v.apply(Command::FollowTarget { pos, vel: vv }).unwrap();
            p
        };
        let mut target = report(&mut v, 0.0, true);
        let (mut worst_late, mut t) = (0.0f64, 0.0);
        while t < 60.0 {
            run(&mut v, 1.0);
            t += 1.0;
            target = report(&mut v, t, false);
            if t > 40.0 {
                let p = v.snapshot().truth.state.pos;
                let d = (p[0] - target[0]).hypot(p[1] - target[1]);
                worst_late = worst_late.max((d - 8.0).abs());
            }
        }
        let s = v.snapshot();
        let p = s.truth.state.pos;
        // behind the course: the target minus 8 m along it
        let behind = [
            target[0] - 8.0 * course.cos(),
            target[1] + 8.0 * course.sin(),
        ];
        let off = (p[0] - behind[0]).hypot(p[1] - behind[1]);
        let facing = (target[1] - p[1]).atan2(target[0] - p[0]);
        let yaw_err = fuzzy_lqr_sitl::model::wrap_pi(s.truth.state.att[2] - facing).abs();
        eprintln!(
            "{name}: {off:.2} m from the follow point, distance within {worst_late:.2} m of 8 \
             over the last 20 s, height {:.2} m, facing within {:.1} deg",
            p[2],
            yaw_err.to_degrees()
        );
        assert_eq!(s.mode, FlightMode::FollowTarget, "{name}");
        assert!(off < 2.0, "{name}: {off:.2} m from the follow point");
        assert!(
            worst_late < 2.0,
            "{name}: the distance strayed {worst_late:.2} m"
        );
        assert!((p[2] - 8.0).abs() < 0.5, "{name}: height {:.2}", p[2]);
        assert!(yaw_err < 10f64.to_radians(), "{name}: yaw off {yaw_err}");
    }
}

/// Follow Target as PX4 has it: arming in it is refused, entering it
/// without a position is refused, a target that falls silent leaves the
/// vehicle holding by its last position (no failsafe, no mode change), and
/// a changed FLW_TGT_DST applies in flight.
#[test]
fn follow_target_refuses_arming_holds_on_a_silent_target_and_takes_new_settings() {
    let mut v = vehicle();
    v.apply(Command::SetMode(FlightMode::FollowTarget)).unwrap();
    assert!(v.apply(Command::Arm { force: false }).is_err());
    let mut v = airborne_at(8.0);
    v.apply(Command::SetMode(FlightMode::FollowTarget)).unwrap();
    // no target yet: it holds where it is
    let p0 = v.snapshot().truth.state.pos;
    run(&mut v, 5.0);
    let p = v.snapshot().truth.state.pos;
    assert!((p[0] - p0[0]).hypot(p[1] - p0[1]) < 0.5, "{p:?} vs {p0:?}");
    // a stationary target 20 m north: with FA 180 and the course north,
    // the vehicle goes 8 m south of it
    for _ in 0..20 {
        v.apply(Command::FollowTarget {
            pos: Some([20.0, 0.0, 0.0]),
            vel: Some([0.0; 3]),
        })
        .unwrap();
        run(&mut v, 1.0);
    }
    let p = v.snapshot().truth.state.pos;
    assert!((p[0] - 12.0).abs() < 1.0 && p[1].abs() < 1.0, "{p:?}");
    // silent for 20 s: still following, still there
    let texts = run(&mut v, 20.0);
    assert_eq!(v.snapshot().mode, FlightMode::FollowTarget, "{texts:?}");
    let p = v.snapshot().truth.state.pos;
    assert!((p[0] - 12.0).abs() < 1.0 && p[1].abs() < 1.0, "{p:?}");
    // FLW_TGT_DST 4 in flight: 4 m south of the target
    let mut c = v.autopilot.follow_cfg;
    let old = c;
    c.distance_m = 4.0;
    v.autopilot.follow_cfg = c;
    v.autopilot.follow_settings_changed(&old, &c);
    run(&mut v, 15.0);
    let p = v.snapshot().truth.state.pos;
    assert!((p[0] - 16.0).abs() < 1.0 && p[1].abs() < 1.0, "{p:?}");
    // the pitch stick forward (MANUAL_CONTROL) moves it away, at up to
    // 2 m/s while it keeps up; centred, it stays at the new distance
    for (forward, ticks) in [(1.0, 20), (0.0, 100)] {
        for _ in 0..ticks {
            v.apply(Command::Sticks(Sticks {
                forward,
                right: 0.0,
                throttle: 0.5,
                yaw: 0.0,
            }))
            .unwrap();
            run(&mut v, 0.1);
        }
    }
    let d = v.autopilot.follow_task().unwrap().distance_m;
    let p = v.snapshot().truth.state.pos;
    assert!(d > 5.0 && d <= 8.0 + 1e-9, "distance {d}");
    assert!((20.0 - p[0] - d).abs() < 1.0, "{p:?} at distance {d}");
    // any other mode ends it
    v.apply(Command::SetMode(FlightMode::Hold)).unwrap();
    run(&mut v, 0.1);
    assert!(v.autopilot.follow_task().is_none());
}

/// MC_AIRMODE changes what the mixer gives up when motors saturate (PX4's
/// sequential desaturation). Motor 1 at 23 % effectiveness needs about
/// four times the others' command, at the top of the input constraint,
/// with the yaw stick full: with airmode 2 (roll, pitch and yaw) the
/// collective moves to keep yaw, and the vehicle turns at the stick's
/// 150 deg/s, level; with 0 (PX4's default) and 1 yaw gives way first, the
/// weak motor's missing reaction torque is not countered, and the vehicle
/// spins up far past the stick's rate.
#[test]
fn mc_airmode_decides_what_gives_way_at_saturation() {
    use fuzzy_lqr_sitl::autopilot::mixer::Airmode;
    for mode in [Airmode::Disabled, Airmode::RollPitch, Airmode::RollPitchYaw] {
        let mut v = airborne_at(30.0);
        v.autopilot.airmode = mode;
        v.apply(Command::SetEffectiveness {
            motor: 1,
            effectiveness: 0.23,
        })
        .unwrap();
        run(&mut v, 3.0);
        v.apply(Command::SetMode(FlightMode::Altctl)).unwrap();
        let (mut rate, mut tilt, mut n) = (0.0, 0.0f64, 0.0);
        for k in 0..(4.0 / 0.02) as usize {
            v.apply(Command::Sticks(Sticks {
                forward: 0.0,
                right: 0.0,
                throttle: 0.5,
                yaw: 1.0,
            }))
            .unwrap();
            run(&mut v, 0.02);
            let s = v.snapshot();
            if k > 100 {
                rate += s.rate[2].abs();
                n += 1.0;
            }
            tilt = tilt.max(s.att[0].abs().max(s.att[1].abs()));
        }
        let rate = (rate / n).to_degrees();
        eprintln!(
            "{mode:?}: mean yaw rate {rate:.0} deg/s, tilt at most {:.1} deg",
            tilt.to_degrees()
        );
        match mode {
            Airmode::RollPitchYaw => {
                assert!((rate - 150.0).abs() < 10.0, "{mode:?}: yaw rate {rate:.0}");
                assert!(tilt < 5f64.to_radians(), "{mode:?}: tilted {tilt}");
            }
            _ => assert!(rate > 500.0, "{mode:?}: yaw held at {rate:.0} deg/s"),
        }
    }
}

/// CA_FAILURE_MODE 1: the first motor the failure detector finds failed
/// leaves the allocation with its opposite (both stop), yaw is given up,
/// and all motors are restored at disarm; 0 (PX4's default) goes on with
/// every motor. Two motors failing at once are not handled (PX4 removes
/// only a single first failure). On this plant (Eq. 17: no coupling
/// between the axes) the removal cannot save a lost rotor, and it costs a
/// partly working one its axis, as stopping the motor does in PX4 on a quad.
#[test]
fn ca_failure_mode_takes_the_failed_motor_and_its_opposite_out_of_the_allocation() {
    for (mode, eff, motors) in [
        (0u8, 0.2, vec![1u8]),
        (1, 0.2, vec![1]),
        (1, 0.0, vec![2]),
        (1, 0.2, vec![1, 2]),
    ] {
        let mut v = airborne_at(30.0);
        v.autopilot.ca_failure_mode = mode;
        for &m in &motors {
            v.apply(Command::SetEffectiveness {
                motor: m,
                effectiveness: eff,
            })
            .unwrap();
        }
        let mut texts = Vec::new();
        let mut removed_at = None;
        let mut stopped = true;
        for k in 0..3000 {
            texts.extend(run(&mut v, 0.001));
            if removed_at.is_none() && texts.iter().any(|t| t.starts_with("Removing motor")) {
                removed_at = Some(k);
            }
            let s = v.snapshot();
            if removed_at.is_some_and(|r| k > r + 1) && s.armed {
                // the removed pair is commanded off
                let m = motors[0] as usize - 1;
                stopped &= s.pwm[m] == 0.0 && s.pwm[(m + 2) % 4] == 0.0;
            }
        }
        let s = v.snapshot();
        let case = format!("mode {mode}, motors {motors:?} at {eff}");
        eprintln!(
            "{case}: removed at {removed_at:?} ms, crashed {:?}",
            s.crashed
        );
        assert!(
            texts
                .iter()
                .any(|t| t.starts_with("Motor failure detected")),
            "{case}: {texts:?}"
        );
        if mode == 1 && motors.len() == 1 {
            let bit = 1 << (motors[0] - 1);
            let want = format!("Removing motor from allocation (0x{bit:x})");
            assert!(
                texts.iter().any(|t| t.starts_with(&want)),
                "{case}: {texts:?}"
            );
            assert!(stopped, "{case}: a removed motor ran");
            // the roll (or pitch) rate the failing motor left cannot be
            // stopped with its axis out of the allocation
            assert!(s.crashed.is_some(), "{case}");
            assert!(!s.armed);
            assert!(
                texts.iter().any(|t| t == "Restoring all motors"),
                "{case}: {texts:?}"
            );
        } else {
            assert!(
                !texts.iter().any(|t| t.starts_with("Removing motor")),
                "{case}: {texts:?}"
            );
        }
        if mode == 0 {
            // every motor stays in the allocation: the weak motor is flown on
            assert!(s.crashed.is_none(), "{case}: {:?}", s.crashed);
            assert!(s.armed, "{case}");
        }
    }
}

/// A DO_ORBIT radius outside [1, MC_ORBIT_RAD_MAX] is accepted into Orbit
/// as PX4 does, which then refuses the radius ("Orbit radius limit
/// exceeded") and holds position and altitude in the mode (its failsafe
/// flight task); an infinite radius is kept as NaN is; a good radius
/// afterwards flies the circle.
#[test]
fn an_orbit_radius_out_of_range_holds_in_orbit_as_px4_does() {
    let mut v = airborne_at(10.0);
    let orbit = |radius: f64| Command::Orbit {
        center: Some([20.0, 0.0]),
        radius,
        speed: Some(2.0),
        turns: None,
        altitude_m: Some(15.0),
        yaw: OrbitYaw::FaceCenter,
    };
    for bad in [0.5, -0.2, 1500.0] {
        let here = xy(&v);
        let z = v.snapshot().pos[2];
        v.apply(orbit(bad)).unwrap();
        let texts = run(&mut v, 10.0);
        let s = v.snapshot();
        assert!(
            texts.iter().any(|t| t == "Orbit radius limit exceeded"),
            "{bad}: {texts:?}"
        );
        assert_eq!(s.mode, FlightMode::Orbit, "{bad}: still in the mode");
        assert!(v.autopilot.orbit().is_none(), "{bad}: no circle flown");
        let moved = (s.pos[0] - here[0]).hypot(s.pos[1] - here[1]);
        assert!(moved < 0.5, "{bad}: moved {moved:.2} m");
        assert!(
            (s.pos[2] - z).abs() < 0.3,
            "{bad}: z {:.2} from {z:.2}",
            s.pos[2]
        );
    }
    // a good radius now flies; an infinite one afterwards keeps it
    v.apply(orbit(5.0)).unwrap();
    v.apply(orbit(f64::INFINITY)).unwrap();
    assert_eq!(v.autopilot.orbit().unwrap().radius, 5.0);
    run_until(&mut v, 60.0, |v| {
        v.autopilot.orbit().is_some_and(|o| !o.approach)
    })
    .expect("on the circle");
    assert_eq!(v.snapshot().mode, FlightMode::Orbit);
}
