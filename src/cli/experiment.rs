//! `experiment`: the paper's step and fault tests with every controller;
//! CSV, JSON and SVG figures.

use anyhow::{Context, Result};
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::control::fuzzy::FuzzySystem;
use fuzzy_lqr_sitl::report;
use fuzzy_lqr_sitl::sim::experiment::{run_scenario, Scenario};
use std::io::IsTerminal;
use std::path::Path;

pub fn run(
    cfg: &Config,
    scenarios: &[Scenario],
    out: &Path,
    csv_every: usize,
    no_plots: bool,
) -> Result<()> {
    let theta = super::load_theta(cfg)?;
    if scenarios.contains(&Scenario::Fault) && cfg.scenario.fault.time_s >= cfg.scenario.duration_s
    {
        anyhow::bail!(
            "config field `scenario.fault.time_s` = {}: must be below scenario.duration_s = {} for the fault test",
            cfg.scenario.fault.time_s,
            cfg.scenario.duration_s
        );
    }
    let fuzzy = FuzzySystem::from_config(&cfg.fuzzy);
    let tty = std::io::stdout().is_terminal();
    for sc in scenarios {
        let dir = if scenarios.len() > 1 {
            out.join(sc.name())
        } else {
            out.to_path_buf()
        };
        let bar = if tty {
            let seeds = if cfg.is_random() {
                cfg.scenario.seeds.max(1) as u64
            } else {
                1
            };
            let b = indicatif::ProgressBar::new(
                (fuzzy_lqr_sitl::sim::experiment::variants_with(cfg, 1.0).len() as u64 + 3) * seeds,
            );
            b.set_style(
                indicatif::ProgressStyle::with_template("{prefix:>6} [{bar:30}] {pos}/{len} {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            b.set_prefix(sc.name());
            Some(b)
        } else {
            None
        };
        let runs = run_scenario(cfg, *sc, theta.as_ref(), |name| {
            if let Some(b) = &bar {
                b.set_message(name.to_string());
                b.inc(1);
            }
        })
        .context("experiment failed")?;
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let files = report::write_scenario(&dir, *sc, &runs, &fuzzy, csv_every, !no_plots)?;
        println!("{}", report::metrics_table(*sc, &runs));
        if let Some(s) = runs.iter().find_map(|r| r.metrics.q_scale) {
            println!(
                "lqr_best: the LQR with the mechanisms at Q x {s}: the lowest IAE (step + fault) among Q scales {:?} whose peak PWM stays within the fuzzy-LQR's, on the training conditions (design mass, the paper's 1 m step and 20 % fault)",
                fuzzy_lqr_sitl::sim::experiment::LQR_SWEEP
            );
        }
        for (name, base) in [
            ("px4_best", "px4"),
            ("indi_best", "indi"),
            ("ardupilot_best", "ardupilot"),
            ("l1_best", "l1"),
        ] {
            if let Some(r) = runs.iter().find(|r| r.name == name) {
                let s = r.metrics.baseline_gain_scale.unwrap_or(1.0);
                let what = if base == "l1" {
                    "its filter cutoff"
                } else {
                    "its closed-loop poles"
                };
                println!(
                    "{name}: {base} with {what} x {s}: the lowest IAE (step + fault) among scales {:?} whose step peak PWM stays within the fuzzy-LQR's (if none does, within 1 % of the sweep's lowest), on the same training conditions",
                    fuzzy_lqr_sitl::sim::experiment::baseline_sweep(match base {
                        "px4" => fuzzy_lqr_sitl::config::ControllerMode::Px4,
                        "indi" => fuzzy_lqr_sitl::config::ControllerMode::Indi,
                        "l1" => fuzzy_lqr_sitl::config::ControllerMode::L1,
                        _ => fuzzy_lqr_sitl::config::ControllerMode::Ardupilot,
                    })
                );
            }
        }
        println!("wrote {} files to {}\n", files.len(), dir.display());
    }
    Ok(())
}
