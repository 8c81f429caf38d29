//! `explore`: random flights checked against every promise of the vehicle,
//! as a batch job on the campaign's sharding, or one recorded sequence
//! replayed.

use anyhow::{Context, Result};
use fuzzy_lqr_sitl::explore::batch::{run_batch, BatchOptions};
use fuzzy_lqr_sitl::explore::generate::Shape;
use std::path::PathBuf;

/// The command line of `explore`.
pub struct Args {
    pub sequences: u64,
    pub seed: u64,
    pub shard: Option<String>,
    pub shards: Option<u32>,
    pub threads: usize,
    pub steps: usize,
    pub max_sim_s: f64,
    pub out: PathBuf,
    pub replay: Option<PathBuf>,
    pub trace: bool,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(f) = a.replay {
        return replay(&f, a.trace);
    }
    let max_sim_s = a.max_sim_s;
    if !(max_sim_s.is_finite() && (1.0..=86_400.0).contains(&max_sim_s)) {
        anyhow::bail!("--max-sim-s {max_sim_s}: must be in [1, 86400]");
    }
    if a.threads > 1024 || a.steps > 10_000 {
        anyhow::bail!("--threads at most 1024, --steps at most 10000");
    }
    batch(BatchOptions {
        sequences: a.sequences,
        seed: a.seed,
        shard: super::resolve_shard(a.shard, a.shards)?,
        threads: a.threads,
        shape: Shape {
            steps: a.steps,
            max_sim_s,
        },
        out: Some(a.out),
        ..Default::default()
    })
}

/// `explore`: random flights checked against every promise.
fn batch(o: BatchOptions) -> Result<()> {
    let r = run_batch(&o)?;
    println!(
        "explore: {} sequences (seed {}, shard {}/{}), {:.0} simulated s, {} commands ({} refused), {:.1} s on {} threads",
        r.sequences, r.seed, r.shard.index, r.shard.count, r.sim_s, r.commands, r.refused, r.wall_s, r.threads
    );
    println!(
        "explore: {:.2} sequences/s per core, {:.0} simulated s per second per core",
        r.sequences_per_core_s(),
        r.speed_per_core()
    );
    for (i, f) in &r.findings {
        println!("explore: sequence {i} broke a promise: {}", f.note);
    }
    for p in &r.files {
        println!("explore: wrote {}", p.display());
    }
    if r.findings.is_empty() {
        println!("explore: no promise broken");
        Ok(())
    } else {
        anyhow::bail!(
            "{} of {} sequences broke a promise",
            r.findings.len(),
            r.sequences
        )
    }
}

/// `explore --replay FILE`: flies one recorded sequence and reports.
pub fn replay(path: &std::path::Path, trace: bool) -> Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let f: fuzzy_lqr_sitl::explore::Finding = serde_json::from_str(&text)
        .with_context(|| format!("{}: not an explorer sequence", path.display()))?;
    let mut next = 0.0;
    let mut show = |s: &fuzzy_lqr_sitl::sim::vehicle::Snapshot,
                    ev: &[fuzzy_lqr_sitl::sim::vehicle::Event]| {
        if trace {
            for e in ev.iter().filter(|e| !e.text.is_empty()) {
                println!("t {:7.2} STATUSTEXT {}", s.time_s, e.text);
            }
        }
        if trace && s.time_s >= next {
            next += 0.5;
            let p = s.truth.state.pos;
            let v = s.truth.state.vel;
            let ex = s.fence.excess([p[0], p[1]], p[2]);
            let (ev, ea, ta) = (s.estimate.vel, s.estimate.att, s.truth.state.att);
            let deg = |a: f64| a.to_degrees();
            println!(
                "t {:7.2} {:?} armed {} pos [{:.1} {:.1} {:.1}] vel [{:.1} {:.1} {:.1}] outside [{:.2} {:.2}] \
                 | est vel [{:.1} {:.1} {:.1}] att err [{:.1} {:.1} {:.1}] deg | sp z {:.1} c {:.2} pwm [{:.2} {:.2} {:.2} {:.2}] att [{:.0} {:.0}] deg",
                s.time_s, s.mode, s.armed, p[0], p[1], p[2], v[0], v[1], v[2], ex[0], ex[1],
                ev[0], ev[1], ev[2],
                deg(ea[0] - ta[0]), deg(ea[1] - ta[1]), deg(fuzzy_lqr_sitl::model::wrap_pi(ea[2] - ta[2])),
                s.setpoint_z, s.alt.pwm, s.pwm[0], s.pwm[1], s.pwm[2], s.pwm[3], deg(ta[0]), deg(ta[1])
            );
        }
    };
    let out = fuzzy_lqr_sitl::explore::run_observed(&f.sequence, Default::default(), &mut show)?;
    println!(
        "replay {}: {} inputs, {:.1} simulated s, {} commands ({} refused)",
        path.display(),
        f.sequence.steps.len(),
        out.sim_s,
        out.commands,
        out.refused
    );
    for v in &out.violations {
        println!("replay: {v}");
    }
    if out.violations.is_empty() {
        println!("replay: no promise broken");
        Ok(())
    } else {
        anyhow::bail!("{} promise(s) broken", out.violations.len())
    }
}
