//! `campaign`: paired Monte-Carlo runs of every controller over sampled
//! conditions, and `campaign report` / `campaign merge`.

use anyhow::{Context, Result};
use fuzzy_lqr_sitl::config::Config;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// The command line of a campaign run.
pub struct Args {
    pub spec: Option<PathBuf>,
    pub out: PathBuf,
    pub shard: Option<String>,
    pub shards: Option<u32>,
    pub threads: usize,
    pub conditions: Option<u32>,
    pub held_out: Option<f64>,
    pub seed: Option<u64>,
    pub print_spec: bool,
}

/// `campaign report DIR`: summary and plots again from runs.csv.
pub fn report(dir: &Path) -> Result<()> {
    let files = fuzzy_lqr_sitl::campaign::report(dir)?;
    println!("wrote {} files to {}", files.len(), dir.display());
    print_verdict(dir)
}

/// `campaign merge --out OUT DIRS...`: shards joined byte for byte.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<()> {
    let files = fuzzy_lqr_sitl::campaign::merge(dirs, out)?;
    println!(
        "merged {} shards: wrote {} files to {}",
        dirs.len(),
        files.len(),
        out.display()
    );
    print_verdict(out)
}

/// `campaign`: one run (or one shard of it).
pub fn run(cfg: &Config, a: Args) -> Result<()> {
    use fuzzy_lqr_sitl::campaign::spec::Spec;
    let mut sp = match &a.spec {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read spec {}", p.display()))?;
            Spec::from_json(&p.display().to_string(), &text)?
        }
        None => Spec::default(),
    };
    if let Some(n) = a.conditions {
        sp.conditions = n;
    }
    if let Some(f) = a.held_out {
        sp.held_out_fraction = f;
    }
    if let Some(s) = a.seed {
        sp.seed = s;
    }
    sp.validate()?;
    if a.threads > 1024 {
        anyhow::bail!("--threads {}: must be 0 (one per core) to 1024", a.threads);
    }
    if a.print_spec {
        println!("{}", serde_json::to_string_pretty(&sp)?);
        return Ok(());
    }
    let shard = super::resolve_shard(a.shard, a.shards)?;
    let per = sp.row_controllers().len() as u64;
    let range = shard.range(sp.conditions as usize);
    let total = range.len() as u64 * per;
    eprintln!(
        "campaign: {} conditions x {} controllers = {} runs{}",
        range.len(),
        per,
        total,
        if shard.count > 1 {
            format!(
                " (shard {}/{}: conditions {}..{})",
                shard.index, shard.count, range.start, range.end
            )
        } else {
            String::new()
        }
    );
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "[{elapsed_precise}] [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    });
    let t0 = std::time::Instant::now();
    let files = fuzzy_lqr_sitl::campaign::run(&sp, cfg, &a.out, shard, a.threads, |done, _| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "{} runs in {:.1} s ({:.0} runs/s); wrote {} files to {}",
        total,
        secs,
        total as f64 / secs.max(1e-9),
        files.len(),
        a.out.display()
    );
    if shard.count == 1 {
        print_verdict(&a.out)?;
    }
    Ok(())
}

/// Prints the held-out paired differences of `summary.json` in `dir`.
pub fn print_verdict(dir: &Path) -> Result<()> {
    match write_verdict(dir, &mut std::io::stdout().lock()) {
        // a closed pipe (`| head`) ends the table, not the program
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        r => r,
    }
}

fn write_verdict(dir: &Path, out: &mut impl std::io::Write) -> Result<()> {
    let p = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    let s: serde_json::Value = serde_json::from_str(&text)?;
    let best = &s["lqr_best"];
    writeln!(
        out,
        "lqr_best = {} (Q x {}): {}",
        best["rows"].as_str().unwrap_or("-"),
        best["q_scale"],
        best["rule"].as_str().unwrap_or("")
    )?;
    let empty = Vec::new();
    let paired = s["paired"].as_array().unwrap_or(&empty);
    // one table per baseline, in the summary's order (lqr_best first)
    let mut baselines: Vec<&str> = Vec::new();
    for p in paired {
        let b = p["baseline"].as_str().unwrap_or("lqr_best");
        if !baselines.contains(&b) {
            baselines.push(b);
        }
    }
    let best_rows = best["rows"].as_str().unwrap_or("");
    // the baselines' chosen rows, by the name they are shown under
    let mut chosen: Vec<(String, String)> = Vec::new();
    if let Some(m) = s["baseline_best"].as_object() {
        for (name, b) in m {
            let rows = b["rows"].as_str().unwrap_or("");
            let what = if name == "l1_best" { "cutoff" } else { "gain" };
            writeln!(
                out,
                "{name} = {rows} ({what} x {}): {}",
                b["q_scale"],
                b["rule"].as_str().unwrap_or("")
            )?;
            chosen.push((rows.to_string(), name.clone()));
        }
    }
    for b in baselines {
        writeln!(
            out,
            "held-out conditions: {}; paired differences against {b} (negative is better), 95 % bootstrap interval:",
            s["conditions_held_out"]
        )?;
        writeln!(
            out,
            "{:<20} {:<16} {:>5} {:>12} {:>26} {:>8} {:>14}  verdict",
            "controller", "metric", "n", "mean diff", "95 % CI", "median%", "win/tie/loss"
        )?;
        for p in paired {
            let c = p["controller"].as_str().unwrap_or("");
            if p["split"] != "held_out"
                || p["baseline"].as_str().unwrap_or("lqr_best") != b
                || (c.starts_with("lqr_q") && c != best_rows)
                || (c.contains("_x") && !chosen.iter().any(|(r, _)| r == c))
            {
                continue;
            }
            if ![
                "iae",
                "max_error_pct",
                "recovery_time_s",
                "peak_pwm",
                "pwm_jitter",
            ]
            .contains(&p["metric"].as_str().unwrap_or(""))
            {
                continue;
            }
            let f =
                |v: &serde_json::Value| v.as_f64().map(|x| format!("{x:.4}")).unwrap_or("-".into());
            let ci = match p["ci95"].as_array() {
                Some(a) if a.len() == 2 => format!("[{}, {}]", f(&a[0]), f(&a[1])),
                _ => "-".into(),
            };
            writeln!(
                out,
                "{:<20} {:<16} {:>5} {:>12} {:>26} {:>8} {:>14}  {}",
                if c == best_rows {
                    "lqr_best"
                } else if let Some((_, n)) = chosen.iter().find(|(r, _)| r == c) {
                    n.as_str()
                } else {
                    c
                },
                p["metric"].as_str().unwrap_or(""),
                p["n"],
                f(&p["mean_diff"]),
                ci,
                p["median_rel_pct"]
                    .as_f64()
                    .map(|x| format!("{x:+.1}"))
                    .unwrap_or("-".into()),
                format!("{}/{}/{}", p["wins"], p["ties"], p["losses"]),
                p["verdict"].as_str().unwrap_or("")
            )?;
        }
    }
    Ok(())
}
