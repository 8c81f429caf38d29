//! MISSION_ITEM_INT / MISSION_ITEM payloads -> validated mission items.
#![no_main]
use fuzzy_lqr_sitl::autopilot::geofence::Zone;
use fuzzy_lqr_sitl::mavlink::items::{
    fence_zones, list_item, rally_points, Geometry, ListKind, MAX_DISTANCE_M, MAX_HOLD_S,
};
use fuzzy_lqr_sitl::mavlink::mission;
use fuzzy_lqr_sitl::autopilot::mission::{Heading, MissionItem, Step};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, payload)) = data.split_first() else {
        return;
    };
    let Some(it) = mission::decode_item(if kind & 1 == 0 { 73 } else { 39 }, payload) else {
        return;
    };
    let to_world = |lat: f64, lon: f64| [(lat - 47.4) * 1.1e5, -(lon - 8.5) * 7.5e4];
    let g = Geometry {
        home_alt_m: 488.0,
        max_alt_m: 100.0,
        to_world: &to_world,
    };
    if let Ok(m) = MissionItem::new(
        it.seq,
        it.command,
        it.frame,
        it.params,
        it.x,
        it.y,
        it.z,
        it.autocontinue,
        &g,
    ) {
        let xy_ok = |xy: Option<[f64; 2]>| {
            xy.is_none_or(|p| p.iter().all(|v| v.is_finite() && v.abs() <= MAX_DISTANCE_M))
        };
        match m.step {
            Step::Takeoff(a) => assert!(a.is_finite() && (0.0..=100.0).contains(&a)),
            Step::Waypoint {
                xy,
                alt,
                hold,
                radius,
                yaw,
            } => {
                assert!(xy_ok(xy));
                assert!(yaw.is_none_or(|y| y.is_finite()));
                assert!(alt.is_none_or(|a| a.is_finite() && (-10_000.0..=100.0).contains(&a)));
                assert!(hold.is_finite() && (0.0..=MAX_HOLD_S).contains(&hold));
                assert!(radius.is_none_or(|r| r.is_finite() && r > 0.0));
            }
            Step::LoiterUnlimited { xy, alt } => {
                assert!(xy_ok(xy));
                assert!(alt.is_none_or(|a| a.is_finite()));
            }
            Step::Land(xy) => assert!(xy_ok(xy)),
            // DO_SET_ACTUATOR: NaN leaves an output as it is; x, y are integers
            Step::Actuators(a) => assert!(a.iter().all(|v| v.is_nan() || v.is_finite())),
            // 0: back to the cruise speed (DO_CHANGE_SPEED without one)
            Step::Speed(v) => assert!(v.is_finite() && v >= 0.0),
            Step::LoiterTurns {
                xy,
                alt,
                turns,
                radius,
            } => {
                assert!(xy_ok(xy));
                assert!(alt.is_none_or(|a| a.is_finite()));
                assert!(turns.is_finite() && turns > 0.0 && turns <= 1000.0);
                assert!(radius.is_finite() && (1.0..=1000.0).contains(&radius.abs()));
            }
            Step::Yaw { heading, rate } => {
                match heading {
                    Heading::Absolute(y) | Heading::Relative(y) => assert!(y.is_finite()),
                }
                assert!(rate.is_none_or(|r| r.is_finite() && r > 0.0));
            }
            Step::SetHome(xy) => assert!(xy_ok(xy)),
            Step::Jump { repeat, .. } => assert!(repeat <= 10_000),
            Step::ReturnToLaunch | Step::LandStart | Step::Skip => {}
        }
    }
    // the same item as a fence or rally item, then a list of copies of it
    for kind in [ListKind::Fence, ListKind::Rally] {
        if let Ok(f) = list_item(
            kind, it.seq, it.command, it.frame, it.params, it.x, it.y, it.z, &g,
        ) {
            let n = (it.params[0].abs() as usize).clamp(1, 8);
            let list: Vec<MissionItem> = (0..n).map(|_| f.clone()).collect();
            if let Ok(zones) = fence_zones(&list, &g) {
                for z in zones {
                    match z {
                        Zone::InclusionPolygon(v) | Zone::ExclusionPolygon(v) => {
                            assert!(v.len() >= 3);
                            assert!(v.iter().flatten().all(|c| c.is_finite()));
                        }
                        Zone::InclusionCircle { center, radius }
                        | Zone::ExclusionCircle { center, radius } => {
                            assert!(center.iter().all(|c| c.is_finite()));
                            assert!(radius.is_finite() && radius > 0.0);
                        }
                    }
                }
            }
            if let Ok(points) = rally_points(&list, &g) {
                assert!(points.iter().flatten().all(|c| c.is_finite()));
            }
        }
    }
});
