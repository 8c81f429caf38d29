//! The explorer as a batch job: `fuzzy-lqr-sitl explore --sequences N
//! --seed S --shard I/N`, on the campaign's sharding, so that it scales out
//! the same way (one process per shard, rayon threads within).

use super::generate::{nth, Shape};
use super::shrink::shrink;
use super::{run, Finding};
use crate::campaign::Shard;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What to explore.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    pub sequences: u64,
    pub seed: u64,
    pub shard: Shard,
    /// worker threads (0: one per core)
    pub threads: usize,
    pub shape: Shape,
    /// replays a shrink may spend on one failing sequence
    pub shrink_budget: usize,
    /// stop starting sequences after this much wall time [s] (None: run all)
    pub max_wall_s: Option<f64>,
    /// where failing sequences are written (None: not written)
    pub out: Option<PathBuf>,
}

impl Default for BatchOptions {
    fn default() -> Self {
        BatchOptions {
            sequences: 100,
            seed: 1,
            shard: Shard::WHOLE,
            threads: 0,
            shape: Shape::default(),
            shrink_budget: 300,
            max_wall_s: None,
            out: None,
        }
    }
}

/// What a batch came to.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BatchReport {
    pub seed: u64,
    pub shard: Shard,
    pub sequences: u64,
    pub sim_s: f64,
    pub ticks: u64,
    pub commands: u64,
    pub refused: u64,
    pub wall_s: f64,
    pub threads: usize,
    /// shrunk failing sequences, with the index they came from
    pub findings: Vec<(u64, Finding)>,
    pub files: Vec<PathBuf>,
}

impl BatchReport {
    /// Sequences per second per core (worker thread).
    pub fn sequences_per_core_s(&self) -> f64 {
        self.sequences as f64 / (self.wall_s.max(1e-9) * self.threads.max(1) as f64)
    }
    /// Simulated seconds flown per wall second per core.
    pub fn speed_per_core(&self) -> f64 {
        self.sim_s / (self.wall_s.max(1e-9) * self.threads.max(1) as f64)
    }
}

/// Runs the shard's sequences in parallel, shrinks and writes the failures.
pub fn run_batch(o: &BatchOptions) -> anyhow::Result<BatchReport> {
    let threads = if o.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        o.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let range = o.shard.range(o.sequences as usize);
    let start = Instant::now();
    let out_of_time = AtomicBool::new(false);
    let results: Vec<(u64, super::Sequence, super::Outcome)> = pool.install(|| {
        range
            .into_par_iter()
            .filter_map(|i| {
                if let Some(limit) = o.max_wall_s {
                    if out_of_time.load(Ordering::Relaxed) || start.elapsed().as_secs_f64() > limit
                    {
                        out_of_time.store(true, Ordering::Relaxed);
                        return None;
                    }
                }
                let seq = nth(o.seed, i as u64, o.shape);
                match run(&seq) {
                    Ok(out) => Some((i as u64, seq, out)),
                    Err(e) => {
                        tracing::error!(sequence = i, error = %e, "explore: sequence not flown");
                        None
                    }
                }
            })
            .collect()
    });
    let wall_s = start.elapsed().as_secs_f64();
    let mut r = BatchReport {
        seed: o.seed,
        shard: o.shard,
        sequences: results.len() as u64,
        sim_s: results.iter().map(|x| x.2.sim_s).sum(),
        ticks: results.iter().map(|x| x.2.ticks).sum(),
        commands: results.iter().map(|x| x.2.commands).sum(),
        refused: results.iter().map(|x| x.2.refused).sum(),
        wall_s,
        threads,
        findings: Vec::new(),
        files: Vec::new(),
    };
    let failing: Vec<_> = results
        .into_iter()
        .filter(|x| !x.2.violations.is_empty())
        .collect();
    let shrunk: Vec<(u64, Finding)> = pool.install(|| {
        failing
            .par_iter()
            .map(|(i, seq, out)| {
                let inv = out.violations[0].invariant;
                let small = shrink(seq, inv, o.shrink_budget);
                let violations = run(&small).map(|x| x.violations).unwrap_or_default();
                (
                    *i,
                    Finding {
                        note: format!(
                            "explore --seed {} sequence {i}: {}",
                            o.seed, out.violations[0]
                        ),
                        sequence: small,
                        violations,
                    },
                )
            })
            .collect()
    });
    if let Some(dir) = &o.out {
        std::fs::create_dir_all(dir)?;
        for (i, f) in &shrunk {
            let path = dir.join(format!("explore-{}-{i}.json", o.seed));
            std::fs::write(&path, serde_json::to_string_pretty(f)? + "\n")?;
            r.files.push(path);
        }
    }
    r.findings = shrunk;
    Ok(r)
}
