//! Campaign throughput: `cargo bench --bench campaign`. The built-in default
//! spec (every controller and the sweep, 20 s runs at 1 kHz, ideal sensors)
//! at enough conditions for 10,000 runs on every core, and a tenth of that
//! on one thread; prints wall time, runs per second, runs per second per
//! core and the process's peak resident memory (VmHWM). FLQR_BENCH_RUNS
//! changes the 10,000.

use fuzzy_lqr_sitl::campaign::{self, spec::Spec, Shard};
use fuzzy_lqr_sitl::config;
use std::time::Instant;

fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() {
    let target: u64 = std::env::var("FLQR_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let cfg = config::load(None, &[]).expect("default config");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per = Spec::default().row_controllers().len() as u64;
    println!("campaign benchmark: {per} runs per condition (every controller and the sweep), 20 s at 1 kHz each, {cores} cores");
    println!(
        "{:>8} {:>8} {:>8} {:>10} {:>10} {:>14} {:>12}",
        "threads", "conds", "runs", "wall_s", "runs/s", "runs/s/core", "peak_MiB"
    );
    for (threads, runs) in [(1usize, target / 10), (cores, target)] {
        let conditions = runs.div_ceil(per).max(2) as u32;
        let spec = Spec {
            conditions,
            ..Spec::default()
        };
        let dir = std::env::temp_dir().join(format!(
            "flqr-bench-campaign-{}-{threads}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let t0 = Instant::now();
        campaign::run(&spec, &cfg, &dir, Shard::WHOLE, threads, |_, _| {}).expect("campaign");
        let wall = t0.elapsed().as_secs_f64();
        let n = conditions as u64 * per;
        let _ = std::fs::remove_dir_all(&dir);
        println!(
            "{:>8} {:>8} {:>8} {:>10.1} {:>10.1} {:>14.1} {:>12.1}",
            threads,
            conditions,
            n,
            wall,
            n as f64 / wall,
            n as f64 / wall / threads as f64,
            peak_rss_mib().unwrap_or(f64::NAN)
        );
    }
}
