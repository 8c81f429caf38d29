//! The command line: the subcommands (clap), the configuration each runs
//! on, and dispatch to their bodies in [`cli`].

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use fuzzy_lqr_sitl::config::{self, Config};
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
        /// keep the vehicle's state here across restarts: changed parameters,
        /// mission, fence, rally, home, the signing key, and the SD card with
        /// the ULog flight logs (config: service.state_dir; default: a
        /// temporary folder, removed at exit)
        #[arg(long, value_name = "DIR")]
        state: Option<String>,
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
        /// override spec.held_out_fraction (0-1, exclusive)
        #[arg(long, value_name = "FRACTION")]
        held_out: Option<f64>,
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
        state: None,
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

/// The configuration a subcommand runs on: the embedded default under its
/// presets, the file, the `--set`s, then the subcommand's own options.
fn config_for(common: Common, cmd: &Cmd) -> Result<Config> {
    let mut sets = common.sets;
    if let Cmd::Health {
        instance: Some(i), ..
    } = cmd
    {
        sets.push(format!("service.instance={i}"));
    }
    if let Cmd::Serve {
        speed,
        instance,
        tlog,
        state,
        vehicles,
        dashboard,
        ..
    } = cmd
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
        if let Some(d) = state {
            sets.push(format!(
                "service.state_dir={}",
                serde_json::Value::String(d.clone())
            ));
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
    // (a campaign: typical)
    let defaults = match cmd {
        // the parameters are those of the vehicle `serve` flies
        Cmd::Serve { .. }
        | Cmd::Health { .. }
        | Cmd::CheckConfig { params: true, .. }
        | Cmd::CheckConfig {
            params_json: true, ..
        } => config::Defaults::serve(),
        // a campaign compares the controllers on typical sensors unless told
        Cmd::Campaign { .. } => config::Defaults {
            sensors: config::SensorProfile::Typical,
            ..config::Defaults::default()
        },
        _ => config::Defaults::default(),
    };
    Ok(config::load_with(
        defaults,
        common.config.as_deref(),
        &sets,
    )?)
}

/// Dispatches a subcommand to its module in `cli`.
fn run(common: Common, cmd: Cmd) -> Result<()> {
    use cli::check_config::Show;
    use fuzzy_lqr_sitl::sim::experiment::Scenario;
    let cfg = config_for(common, &cmd)?;
    match cmd {
        Cmd::Serve { .. } => cli::serve::run(cfg),
        Cmd::CheckConfig { params: true, .. } => cli::check_config::run(&cfg, Show::Params),
        Cmd::CheckConfig {
            params_json: true, ..
        } => cli::check_config::run(&cfg, Show::ParamsJson),
        Cmd::CheckConfig { .. } => cli::check_config::run(&cfg, Show::Config),
        Cmd::Design { json, .. } => cli::design::run(&cfg, json),
        Cmd::Explore {
            sequences,
            seed,
            shard,
            shards,
            threads,
            steps,
            max_sim_s,
            out,
            replay,
            trace,
            ..
        } => cli::explore::run(cli::explore::Args {
            sequences,
            seed,
            shard,
            shards,
            threads,
            steps,
            max_sim_s,
            out,
            replay,
            trace,
        }),
        Cmd::Campaign {
            action: Some(CampaignCmd::Report { dir }),
            ..
        } => cli::campaign::report(&dir),
        Cmd::Campaign {
            action: Some(CampaignCmd::Merge { out, dirs }),
            ..
        } => cli::campaign::merge(&out, &dirs),
        Cmd::Campaign {
            spec,
            out,
            shard,
            shards,
            threads,
            conditions,
            held_out,
            seed,
            print_spec,
            ..
        } => cli::campaign::run(
            &cfg,
            cli::campaign::Args {
                spec,
                out,
                shard,
                shards,
                threads,
                conditions,
                held_out,
                seed,
                print_spec,
            },
        ),
        Cmd::Health { timeout, .. } => cli::health::run(&cfg, timeout),
        Cmd::Experiment {
            which,
            out,
            csv_every,
            no_plots,
            ..
        } => {
            let scenarios = match which {
                Which::Step => vec![Scenario::Step],
                Which::Fault => vec![Scenario::Fault],
                Which::All => vec![Scenario::Step, Scenario::Fault],
            };
            cli::experiment::run(&cfg, &scenarios, &out, csv_every, no_plots)
        }
    }
}
