//! MISSION_ITEM_INT / MISSION_ITEM payloads -> validated mission items.
#![no_main]
use fuzzy_lqr_sitl::mavlink::mission;
use fuzzy_lqr_sitl::sim::mission::{Geometry, MissionItem, Step, MAX_HOLD_S};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, payload)) = data.split_first() else {
        return;
    };
    let Some(it) = mission::decode_item(if kind & 1 == 0 { 73 } else { 39 }, payload) else {
        return;
    };
    let dist = |lat: f64, lon: f64| ((lat - 47.4).powi(2) + (lon - 8.5).powi(2)).sqrt() * 1.1e5;
    let g = Geometry {
        home_alt_m: 488.0,
        max_alt_m: 100.0,
        distance_m: &dist,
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
        match m.step {
            Step::Takeoff(a) => assert!(a.is_finite() && (0.0..=100.0).contains(&a)),
            Step::Waypoint(a, hold) => {
                assert!(a.is_none_or(|a| a.is_finite() && (0.0..=100.0).contains(&a)));
                assert!(hold.is_finite() && (0.0..=MAX_HOLD_S).contains(&hold));
            }
            Step::LoiterUnlimited(a) => assert!(a.is_none_or(|a| a.is_finite())),
            Step::Land | Step::Skip => {}
        }
    }
});
