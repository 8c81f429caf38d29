//! The random flight explorer: recorded regression sequences, the fence
//! and message fixes they came from, a bounded random exploration with
//! every promise checked at every tick, and a vehicle broken on purpose
//! that the explorer must catch.

use fuzzy_lqr_sitl::explore::batch::{run_batch, BatchOptions};
use fuzzy_lqr_sitl::explore::generate::{nth, Shape};
use fuzzy_lqr_sitl::explore::shrink::shrink;
use fuzzy_lqr_sitl::explore::{run, run_observed, Finding, Sequence};
use fuzzy_lqr_sitl::sim::invariants::{Invariant, Promises};
use fuzzy_lqr_sitl::sim::vehicle::FlightMode;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/explore")
}

fn load(name: &str) -> Finding {
    let p = data_dir().join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn every_recorded_sequence_keeps_every_promise() {
    let mut n = 0;
    for entry in std::fs::read_dir(data_dir()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let f = load(&name);
        assert!(!f.sequence.steps.is_empty(), "{name}: no inputs");
        let out = run(&f.sequence).unwrap();
        assert!(
            out.violations.is_empty(),
            "{name} ({}) breaks: {:?}",
            f.note,
            out.violations
        );
        assert!(out.sim_s > 1.0, "{name}: flew {} s", out.sim_s);
        n += 1;
    }
    assert!(n >= 2, "only {n} recorded sequences");
}

/// Flies a recorded sequence, returning the highest true altitude while
/// armed, the texts announced and the final mode.
fn fly(f: &Finding) -> (f64, Vec<String>, FlightMode) {
    let mut top = f64::NEG_INFINITY;
    let mut texts = Vec::new();
    let mut mode = FlightMode::Hold;
    let out = run_observed(&f.sequence, Promises::default(), &mut |s, ev| {
        if s.armed {
            top = top.max(s.truth.state.pos[2]);
        }
        mode = s.mode;
        texts.extend(
            ev.iter()
                .filter(|e| !e.text.is_empty())
                .map(|e| e.text.clone()),
        );
    })
    .unwrap();
    assert!(out.violations.is_empty(), "{:?}", out.violations);
    (top, texts, mode)
}

#[test]
fn a_climb_rate_stream_stops_within_a_braking_distance_of_the_fence_ceiling() {
    let f = load("fence-climb-rate.json");
    let (top, texts, mode) = fly(&f);
    let breaches = texts
        .iter()
        .filter(|t| t.starts_with("Geofence breached"))
        .count();
    assert_eq!(breaches, 1, "breach announcements: {texts:?}");
    assert!(
        !texts.iter().any(|t| t.starts_with("Altitude limit")),
        "reached the service limit: {texts:?}"
    );
    // 5 m/s up: braking at the vertical loop's deceleration (at least
    // 1 m/s^2 here) plus a second's reaction and the estimate's error
    let brake = 2.0 + 5.0 * 1.0 + 5.0 * 5.0 / (2.0 * 1.0);
    assert!(top > 20.0, "never reached the ceiling: {top:.2} m");
    assert!(
        top <= 20.0 + brake,
        "climbed to {top:.2} m past a 20 m ceiling"
    );
    assert_eq!(mode, FlightMode::Hold, "GF_ACTION (hold) not carried out");
}

#[test]
fn the_altitude_limit_is_announced_once_per_climb() {
    let f = load("altitude-limit-climb-rate.json");
    let (top, texts, _) = fly(&f);
    let n = texts
        .iter()
        .filter(|t| t.starts_with("Altitude limit"))
        .count();
    assert_eq!(n, 1, "announcements: {texts:?}");
    assert!(top > 95.0 && top < 103.0, "top {top:.2} m");
}

fn sequences() -> u64 {
    std::env::var("FLQR_EXPLORE_SEQUENCES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(240)
}

fn seed() -> u64 {
    std::env::var("FLQR_EXPLORE_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(17)
}

#[test]
fn random_flights_keep_every_promise() {
    let o = BatchOptions {
        sequences: sequences(),
        seed: seed(),
        threads: 2,
        ..Default::default()
    };
    let r = run_batch(&o).unwrap();
    assert_eq!(r.sequences, o.sequences, "not every sequence flew");
    // the sequences really fly: enough simulated time and commands
    assert!(r.sim_s > 30.0 * r.sequences as f64, "{} s in all", r.sim_s);
    // (heartbeats are not counted: these are the commands and uploads given)
    assert!(r.commands > 5 * r.sequences, "{} commands", r.commands);
    assert!(r.refused > 0, "nothing refused: the alphabet is too tame");
    let shown: Vec<String> = r
        .findings
        .iter()
        .map(|(i, f)| {
            format!(
                "#{i}: {}\n{}",
                f.note,
                serde_json::to_string(&f.sequence).unwrap()
            )
        })
        .collect();
    assert!(shown.is_empty(), "promises broken:\n{}", shown.join("\n"));
    println!(
        "explore: {} sequences, {:.0} simulated s, {:.2} sequences/s per core",
        r.sequences,
        r.sim_s,
        r.sequences_per_core_s()
    );
}

#[test]
fn a_vehicle_without_its_fence_is_caught_and_shrunk_to_a_few_inputs() {
    let shape = Shape::default();
    let mut found: Option<Sequence> = None;
    for i in 0..400 {
        let mut seq = nth(99, i, shape);
        seq.sabotage_fence = true;
        let out = run(&seq).unwrap();
        if out.broke(Invariant::Fence) {
            println!("fence switched off: sequence {i} of seed 99 breaks the fence promise");
            found = Some(seq);
            break;
        }
    }
    let seq = found.expect("400 random flights never crossed a disabled fence");
    let small = shrink(&seq, Invariant::Fence, 400);
    println!(
        "fence switched off: caught, {} inputs shrunk to {}",
        seq.steps.len(),
        small.steps.len()
    );
    let out = run(&small).unwrap();
    assert!(
        out.broke(Invariant::Fence),
        "the shrunk sequence no longer breaks it"
    );
    assert!(
        small.steps.len() <= 6,
        "shrunk to {} inputs: {}",
        small.steps.len(),
        serde_json::to_string(&small).unwrap()
    );
    // and the same inputs with the fence in force keep the promise
    let mut fixed = small.clone();
    fixed.sabotage_fence = false;
    assert!(run(&fixed).unwrap().violations.is_empty());
}

#[test]
fn sequences_do_not_depend_on_sharding() {
    let shape = Shape::default();
    let a = nth(5, 7, shape);
    let json = |s: &Sequence| serde_json::to_string(s).unwrap();
    assert_eq!(json(&nth(5, 7, shape)), json(&a));
    assert_ne!(json(&nth(5, 8, shape)), json(&a));
    // JSON round trip keeps NaN and the infinities
    let text = serde_json::to_string(&a).unwrap();
    let back: Sequence = serde_json::from_str(&text).unwrap();
    assert_eq!(
        serde_json::to_string(&back).unwrap(),
        text,
        "JSON does not round-trip"
    );
    let ra = run(&a).unwrap();
    let rb = run(&back).unwrap();
    assert_eq!(ra.snapshot, rb.snapshot, "a replay flies differently");
}
