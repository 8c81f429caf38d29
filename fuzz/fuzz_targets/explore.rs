//! Random flights from raw bytes: the bytes choose a sequence of client
//! inputs from the explorer's alphabet (short: a few inputs, at most 40
//! simulated seconds), which is flown with every promise of
//! `sim::invariants` checked at every tick. A broken promise is a crash.
#![no_main]
use fuzzy_lqr_sitl::explore::generate::{sequence, Bytes, Shape};
use fuzzy_lqr_sitl::explore::run;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut src = Bytes::new(data);
    let shape = Shape {
        steps: 6,
        max_sim_s: 40.0,
    };
    let seq = sequence(&mut src, 1, shape);
    let out = run(&seq).expect("the explorer's configuration is valid");
    if !out.violations.is_empty() {
        panic!(
            "promise broken: {:?}\nsequence: {}",
            out.violations,
            serde_json::to_string(&seq).unwrap_or_default()
        );
    }
});
