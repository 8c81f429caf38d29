use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use fuzzy_lqr_sitl::config::{self, Config};
use fuzzy_lqr_sitl::control::fuzzy::{FuzzySystem, N_PARAMS};
use fuzzy_lqr_sitl::control::lqr::closed_loop_poles;
use fuzzy_lqr_sitl::report;
use fuzzy_lqr_sitl::sim::experiment::{run_scenario, Scenario};
use fuzzy_lqr_sitl::sim::vehicle::gains_from_config;
use nalgebra::DMatrix;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Software-in-the-loop quadrotor with a learning fuzzy-LQR altitude loop.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(flatten)]
    common: Common,
    #[command(subcommand)]
    cmd: Option<Cmd>,
}

/// Options accepted before and after the subcommand. They are not clap
/// `global` arguments: with those, a `--set` after the subcommand silently
/// replaced every `--set` before it. Here both lists apply, in order.
#[derive(clap::Args, Debug, Default, Clone)]
struct Common {
    /// JSON file merged over the embedded default configuration
    #[arg(long, value_name = "FILE")]
    config: Option<String>,
    /// override one value, e.g. --set plant.mass_kg=1.6 (repeatable)
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// log filter (error, warn, info, debug, trace or an EnvFilter string) [default: info]
    #[arg(long)]
    log: Option<String>,
}

impl Common {
    /// The options given before the subcommand, then those after it.
    fn merge(self, after: Common) -> Result<Common> {
        let one = |what: &str, a: Option<String>, b: Option<String>| match (a, b) {
            (Some(x), Some(y)) if x != y => Err(anyhow::anyhow!(
                "--{what} given twice (`{x}` before the subcommand, `{y}` after it)"
            )),
            (a, b) => Ok(b.or(a)),
        };
        let mut sets = self.sets;
        sets.extend(after.sets);
        Ok(Common {
            config: one("config", self.config, after.config)?,
            sets,
            log: one("log", self.log, after.log)?,
        })
    }
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run the MAVLink SITL service (the default command)
    Serve {
        #[command(flatten)]
        common: Common,
        /// simulated seconds per wall second
        #[arg(long)]
        speed: Option<f64>,
        /// PX4-style instance: ports and system id shifted by N
        #[arg(long)]
        instance: Option<u8>,
        /// write flight logs (.tlog) into this folder (config: tlog.dir)
        #[arg(long)]
        tlog: Option<String>,
        /// fly N vehicles in one process, in lockstep on one clock (PX4's
        /// multi-instance ports and system ids: vehicle i is instance + i)
        #[arg(long)]
        vehicles: Option<u32>,
        /// the live web view: an IP:port (config: dashboard.bind, default
        /// 127.0.0.1:8080, shifted by the instance) or `off`
        #[arg(long, value_name = "ADDR|off")]
        dashboard: Option<String>,
    },
    /// Run the paper's experiments for every controller
    Experiment {
        #[command(flatten)]
        common: Common,
        #[arg(value_enum)]
        which: Which,
        /// output folder
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// write every Nth tick to the CSV traces
        #[arg(long, default_value_t = 10)]
        csv_every: usize,
        /// skip the SVG plots
        #[arg(long)]
        no_plots: bool,
    },
    /// Paired Monte-Carlo campaign of every controller over sampled
    /// conditions (a spec file or the built-in default); `campaign merge`
    /// joins shards
    #[command(args_conflicts_with_subcommands = true)]
    Campaign {
        #[command(flatten)]
        common: Common,
        #[command(subcommand)]
        action: Option<CampaignCmd>,
        /// spec file (JSON) over the built-in default spec
        #[arg(long, value_name = "FILE")]
        spec: Option<PathBuf>,
        /// output folder
        #[arg(long, default_value = "campaign")]
        out: PathBuf,
        /// run only slice I of N (0-based), e.g. --shard 3/8
        #[arg(long, value_name = "I/N", conflicts_with = "shards")]
        shard: Option<String>,
        /// run one slice of N; the index comes from JOB_COMPLETION_INDEX
        /// (Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID (0-based arrays)
        #[arg(long, value_name = "N")]
        shards: Option<u32>,
        /// worker threads (0: one per core)
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// override spec.conditions
        #[arg(long)]
        conditions: Option<u32>,
        /// override spec.seed
        #[arg(long)]
        seed: Option<u64>,
        /// print the resolved spec as JSON and exit
        #[arg(long)]
        print_spec: bool,
    },
    /// Fly random command sequences and check every promise of the vehicle
    /// (fence, failsafes, ground, disarm, numbers, modes, messages,
    /// commands, GPS loss) at every tick; shrink and write what breaks one
    Explore {
        #[command(flatten)]
        common: Common,
        /// sequences in the whole run (all shards)
        #[arg(long, default_value_t = 200)]
        sequences: u64,
        /// the run's seed (sequence i is the same whatever the sharding)
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// run only slice I of N (0-based), e.g. --shard 3/8
        #[arg(long, value_name = "I/N", conflicts_with = "shards")]
        shard: Option<String>,
        /// run one slice of N; the index from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID
        #[arg(long, value_name = "N")]
        shards: Option<u32>,
        /// worker threads (0: one per core)
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// inputs per sequence after the prologue
        #[arg(long, default_value_t = 14)]
        steps: usize,
        /// simulated seconds a sequence may last
        #[arg(long, default_value_t = 300.0)]
        max_sim_s: f64,
        /// folder for shrunk failing sequences (JSON)
        #[arg(long, default_value = "explore")]
        out: PathBuf,
        /// fly one recorded sequence (JSON) instead
        #[arg(long, value_name = "FILE")]
        replay: Option<PathBuf>,
        /// with --replay: print the state every half simulated second
        #[arg(long, requires = "replay")]
        trace: bool,
    },
    /// Print the LQR design: model, K0, Kmin, Kmax, closed-loop poles
    Design {
        #[command(flatten)]
        common: Common,
        #[arg(long)]
        json: bool,
    },
    /// Validate the configuration and print it (or its parameters)
    CheckConfig {
        #[command(flatten)]
        common: Common,
        /// list the MAVLink parameters instead: name, type, default, range, unit
        #[arg(long, conflicts_with = "params_json")]
        params: bool,
        /// print the parameters' metadata as PX4's parameters.json
        #[arg(long)]
        params_json: bool,
    },
    /// Exit 0 if the service of this configuration answers on its own link
    /// on this machine (a HEARTBEAT within the timeout), else 1: the
    /// container's health check
    Health {
        #[command(flatten)]
        common: Common,
        /// PX4-style instance of the service to ask
        #[arg(long)]
        instance: Option<u8>,
        /// seconds to wait for the answer
        #[arg(long, default_value_t = 3.0)]
        timeout: f64,
    },
}

#[derive(Subcommand, Debug)]
enum CampaignCmd {
    /// Rewrite summary.json and the plots of a campaign folder from its
    /// runs.csv and spec.json
    Report {
        /// the campaign's folder
        dir: PathBuf,
    },
    /// Join shard folders into the files one unsharded run writes
    Merge {
        /// output folder
        #[arg(long)]
        out: PathBuf,
        /// the shard folders (every shard once, any order)
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

impl Cmd {
    fn take_common(&mut self) -> Common {
        match self {
            Cmd::Campaign { common, .. }
            | Cmd::Serve { common, .. }
            | Cmd::Experiment { common, .. }
            | Cmd::Design { common, .. }
            | Cmd::Explore { common, .. }
            | Cmd::CheckConfig { common, .. }
            | Cmd::Health { common, .. } => std::mem::take(common),
        }
    }
}

#[derive(ValueEnum, Clone, Copy, Debug)]
enum Which {
    Step,
    Fault,
    All,
}

fn main() {
    let mut cli = Cli::parse();
    let mut cmd = cli.cmd.take().unwrap_or(Cmd::Serve {
        common: Common::default(),
        speed: None,
        instance: None,
        tlog: None,
        vehicles: None,
        dashboard: None,
    });
    let after = cmd.take_common();
    let result = std::mem::take(&mut cli.common)
        .merge(after)
        .and_then(|common| {
            let log = common.log.as_deref().unwrap_or("info");
            let filter = tracing_subscriber::EnvFilter::try_new(log)
                .map_err(|e| anyhow::anyhow!("--log `{log}`: {e}"))?;
            tracing_subscriber::fmt()
                .with_env_filter(filter)
                .with_writer(std::io::stderr)
                .with_ansi(std::io::stderr().is_terminal())
                .init();
            run(common, cmd)
        });
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn load_theta(cfg: &Config) -> Result<Option<[f64; N_PARAMS]>> {
    match &cfg.controller.mf_file {
        None => Ok(None),
        Some(path) => {
            let base = FuzzySystem::from_config(&cfg.fuzzy);
            Ok(Some(report::read_mf_file(path, &base)?))
        }
    }
}

/// The slice a batch job runs: `--shard I/N`, or `--shards N` with the
/// index from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID, or everything.
fn resolve_shard(
    shard: Option<String>,
    shards: Option<u32>,
) -> Result<fuzzy_lqr_sitl::campaign::Shard> {
    use fuzzy_lqr_sitl::campaign::Shard;
    Ok(match (shard, shards) {
        (Some(s), _) => Shard::parse(&s)?,
        (None, Some(n)) => {
            let (var, val) = ["JOB_COMPLETION_INDEX", "SLURM_ARRAY_TASK_ID"]
                .iter()
                .find_map(|v| std::env::var(v).ok().map(|x| (*v, x)))
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "--shards {n}: the shard index comes from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID, and neither is set (use --shard I/N)"
                    )
                })?;
            let i: u32 = val.trim().parse().map_err(|_| {
                anyhow::anyhow!("{var} = `{val}`: not a shard index (an integer from 0)")
            })?;
            Shard::new(i, n)?
        }
        (None, None) => Shard::WHOLE,
    })
}

/// `explore`: random flights checked against every promise.
fn explore(o: fuzzy_lqr_sitl::explore::batch::BatchOptions) -> Result<()> {
    let r = fuzzy_lqr_sitl::explore::batch::run_batch(&o)?;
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
fn replay(path: &std::path::Path, trace: bool) -> Result<()> {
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
            println!(
                "t {:7.2} {:?} armed {} pos [{:.1} {:.1} {:.1}] vel [{:.1} {:.1} {:.1}] outside [{:.2} {:.2}]",
                s.time_s, s.mode, s.armed, p[0], p[1], p[2], v[0], v[1], v[2], ex[0], ex[1]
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

fn run(common: Common, cmd: Cmd) -> Result<()> {
    let mut sets = common.sets;
    if let Cmd::Health {
        instance: Some(i), ..
    } = &cmd
    {
        sets.push(format!("service.instance={i}"));
    }
    if let Cmd::Serve {
        speed,
        instance,
        tlog,
        vehicles,
        dashboard,
        ..
    } = &cmd
    {
        if let Some(d) = dashboard {
            let bind = if d == "off" { "" } else { d.as_str() };
            sets.push(format!(
                "dashboard.bind={}",
                serde_json::Value::String(bind.into())
            ));
        }
        if let Some(n) = vehicles {
            sets.push(format!("service.vehicles={n}"));
        }
        if let Some(d) = tlog {
            sets.push(format!("tlog.dir={}", serde_json::Value::String(d.clone())));
        }
        if let Some(s) = speed {
            sets.push(format!("service.speed={s}"));
        }
        if let Some(i) = instance {
            sets.push(format!("service.instance={i}"));
        }
    }
    // `serve` flies the x500-class airframe on typical sensors unless told
    // otherwise; every other command starts from the paper's Table I, ideal
    let defaults = match cmd {
        // the parameters are those of the vehicle `serve` flies
        Cmd::Serve { .. }
        | Cmd::Health { .. }
        | Cmd::CheckConfig { params: true, .. }
        | Cmd::CheckConfig {
            params_json: true, ..
        } => config::Defaults::serve(),
        _ => config::Defaults::default(),
    };
    let cfg = config::load_with(defaults, common.config.as_deref(), &sets)?;
    match cmd {
        Cmd::Serve { .. } => {
            let theta = load_theta(&cfg)?;
            fuzzy_lqr_sitl::app::run_blocking(cfg, theta)
        }
        Cmd::CheckConfig { params: true, .. } => {
            let meta = fuzzy_lqr_sitl::service::params::metadata(&cfg)?;
            print!("{}", fuzzy_lqr_sitl::service::params::markdown(&meta));
            Ok(())
        }
        Cmd::CheckConfig {
            params_json: true, ..
        } => {
            let meta = fuzzy_lqr_sitl::service::params::metadata(&cfg)?;
            let j = fuzzy_lqr_sitl::service::params::px4_json(&meta);
            println!("{}", serde_json::to_string_pretty(&j)?);
            Ok(())
        }
        Cmd::CheckConfig { .. } => {
            let mut shown = cfg.clone();
            for key in [
                &mut shown.service.signing.gcs_key_hex,
                &mut shown.service.signing.api_key_hex,
            ] {
                if key.is_some() {
                    *key = Some("(set, not shown)".into());
                }
            }
            println!("{}", serde_json::to_string_pretty(&shown)?);
            Ok(())
        }
        Cmd::Design { json, .. } => design(&cfg, json),
        Cmd::Explore {
            sequences,
            seed,
            shard,
            shards,
            threads,
            steps,
            max_sim_s,
            out,
            replay: file,
            trace,
            ..
        } => {
            if let Some(f) = file {
                return replay(&f, trace);
            }
            if !(max_sim_s.is_finite() && (1.0..=86_400.0).contains(&max_sim_s)) {
                anyhow::bail!("--max-sim-s {max_sim_s}: must be in [1, 86400]");
            }
            if threads > 1024 || steps > 10_000 {
                anyhow::bail!("--threads at most 1024, --steps at most 10000");
            }
            explore(fuzzy_lqr_sitl::explore::batch::BatchOptions {
                sequences,
                seed,
                shard: resolve_shard(shard, shards)?,
                threads,
                shape: fuzzy_lqr_sitl::explore::generate::Shape { steps, max_sim_s },
                out: Some(out),
                ..Default::default()
            })
        }
        Cmd::Campaign {
            action: Some(CampaignCmd::Report { dir }),
            ..
        } => {
            let files = fuzzy_lqr_sitl::campaign::report(&dir)?;
            println!("wrote {} files to {}", files.len(), dir.display());
            print_campaign_verdict(&dir)?;
            Ok(())
        }
        Cmd::Campaign {
            action: Some(CampaignCmd::Merge { out, dirs }),
            ..
        } => {
            let files = fuzzy_lqr_sitl::campaign::merge(&dirs, &out)?;
            println!(
                "merged {} shards: wrote {} files to {}",
                dirs.len(),
                files.len(),
                out.display()
            );
            print_campaign_verdict(&out)?;
            Ok(())
        }
        Cmd::Campaign {
            spec,
            out,
            shard,
            shards,
            threads,
            conditions,
            seed,
            print_spec,
            ..
        } => {
            use fuzzy_lqr_sitl::campaign::spec::Spec;
            let mut sp = match &spec {
                Some(p) => {
                    let text = std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read spec {}", p.display()))?;
                    Spec::from_json(&p.display().to_string(), &text)?
                }
                None => Spec::default(),
            };
            if let Some(n) = conditions {
                sp.conditions = n;
            }
            if let Some(s) = seed {
                sp.seed = s;
            }
            sp.validate()?;
            if threads > 1024 {
                anyhow::bail!("--threads {threads}: must be 0 (one per core) to 1024");
            }
            if print_spec {
                println!("{}", serde_json::to_string_pretty(&sp)?);
                return Ok(());
            }
            let shard = resolve_shard(shard, shards)?;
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
            let files =
                fuzzy_lqr_sitl::campaign::run(&sp, &cfg, &out, shard, threads, |done, _| {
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
                out.display()
            );
            if shard.count == 1 {
                print_campaign_verdict(&out)?;
            }
            Ok(())
        }
        Cmd::Health { timeout, .. } => {
            if !(timeout.is_finite() && (0.1..=60.0).contains(&timeout)) {
                anyhow::bail!("--timeout {timeout}: must be within 0.1-60 s");
            }
            match fuzzy_lqr_sitl::app::health(&cfg, std::time::Duration::from_secs_f64(timeout)) {
                Ok(sysid) => {
                    println!("healthy: system {sysid} answers");
                    Ok(())
                }
                Err(e) => {
                    eprintln!("unhealthy: {e:#}");
                    std::process::exit(1);
                }
            }
        }
        Cmd::Experiment {
            which,
            out,
            csv_every,
            no_plots,
            ..
        } => {
            let theta = load_theta(&cfg)?;
            let scenarios: Vec<Scenario> = match which {
                Which::Step => vec![Scenario::Step],
                Which::Fault => vec![Scenario::Fault],
                Which::All => vec![Scenario::Step, Scenario::Fault],
            };
            if scenarios.contains(&Scenario::Fault)
                && cfg.scenario.fault.time_s >= cfg.scenario.duration_s
            {
                anyhow::bail!(
                    "config field `scenario.fault.time_s` = {}: must be below scenario.duration_s = {} for the fault test",
                    cfg.scenario.fault.time_s,
                    cfg.scenario.duration_s
                );
            }
            let fuzzy = FuzzySystem::from_config(&cfg.fuzzy);
            let tty = std::io::stdout().is_terminal();
            for sc in &scenarios {
                let dir = if scenarios.len() > 1 {
                    out.join(sc.name())
                } else {
                    out.clone()
                };
                let bar = if tty {
                    let seeds = if cfg.is_random() {
                        cfg.scenario.seeds.max(1) as u64
                    } else {
                        1
                    };
                    let b = indicatif::ProgressBar::new(
                        fuzzy_lqr_sitl::sim::experiment::variants_with(&cfg, 1.0).len() as u64
                            * seeds,
                    );
                    b.set_style(
                        indicatif::ProgressStyle::with_template(
                            "{prefix:>6} [{bar:30}] {pos}/{len} {msg}",
                        )
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                        .progress_chars("=> "),
                    );
                    b.set_prefix(sc.name());
                    Some(b)
                } else {
                    None
                };
                let runs = run_scenario(&cfg, *sc, theta.as_ref(), |name| {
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
                println!("wrote {} files to {}\n", files.len(), dir.display());
            }
            Ok(())
        }
    }
}

/// Prints the held-out paired differences of `summary.json` in `dir`.
fn print_campaign_verdict(dir: &std::path::Path) -> Result<()> {
    match write_campaign_verdict(dir, &mut std::io::stdout().lock()) {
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

fn write_campaign_verdict(dir: &std::path::Path, out: &mut impl std::io::Write) -> Result<()> {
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
    writeln!(
        out,
        "held-out conditions: {}; paired differences against lqr_best (negative is better), 95 % bootstrap interval:",
        s["conditions_held_out"]
    )?;
    writeln!(
        out,
        "{:<18} {:<16} {:>5} {:>12} {:>26} {:>8} {:>14}  verdict",
        "controller", "metric", "n", "mean diff", "95 % CI", "median%", "win/tie/loss"
    )?;
    let empty = Vec::new();
    for p in s["paired"].as_array().unwrap_or(&empty) {
        if p["split"] != "held_out"
            || p["controller"]
                .as_str()
                .is_some_and(|c| c.starts_with("lqr_q"))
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
        let f = |v: &serde_json::Value| v.as_f64().map(|x| format!("{x:.4}")).unwrap_or("-".into());
        let ci = match p["ci95"].as_array() {
            Some(a) if a.len() == 2 => format!("[{}, {}]", f(&a[0]), f(&a[1])),
            _ => "-".into(),
        };
        writeln!(
            out,
            "{:<18} {:<16} {:>5} {:>12} {:>26} {:>8} {:>14}  {}",
            p["controller"].as_str().unwrap_or(""),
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
    Ok(())
}

fn design(cfg: &Config, json: bool) -> Result<()> {
    let g = gains_from_config(cfg).context("LQR design failed")?;
    let a = &g.model.a;
    let b = &g.model.b;
    let k0 = DMatrix::from_row_slice(1, 4, &g.k0);
    let poles = closed_loop_poles(a, b, &k0);
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    if json {
        let v = serde_json::json!({
            "state": "[z - r, z_dot, F_tot - m g, int(z - r)]",
            "input": "thrust command per motor [N], deviation from hover",
            "A": rows(a),
            "B": rows(b),
            "Q_diag": cfg.lqr.q_diag,
            "R": cfg.lqr.r,
            "K0": g.k0,
            "Kmin": g.kmin,
            "Kmax": g.kmax,
            "dK": g.dk(),
            "riccati_residuals": g.residuals,
            "closed_loop_poles": poles.iter().map(|(r, i)| [*r, *i]).collect::<Vec<_>>(),
            "pwm_hover": cfg.lqr.design_mass_kg * cfg.plant.gravity_m_s2 / (4.0 * cfg.plant.motor_gain_n),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("design model (PAPER.md): x = [z - r, z_dot, F_tot - m g, int(z - r)], u = per-motor thrust [N]");
        println!("A =");
        for r in rows(a) {
            println!("  {r:?}");
        }
        println!("B' = {:?}", rows(&b.transpose())[0]);
        println!("Q = diag{:?}, R = {}", cfg.lqr.q_diag, cfg.lqr.r);
        println!("K0   = {:?}", g.k0);
        println!("Kmin = {:?}  (Q x {})", g.kmin, cfg.lqr.kmin_q_scale);
        println!("Kmax = {:?}  (Q x {})", g.kmax, cfg.lqr.kmax_q_scale);
        println!("dK   = {:?}", g.dk());
        println!("Riccati residuals: {:?}", g.residuals);
        println!("closed-loop poles of A - B K0:");
        for (r, i) in poles {
            println!("  {r:.9} {i:+.9}i");
        }
    }
    Ok(())
}
