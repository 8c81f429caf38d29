//! The subcommands' bodies, one module each; `main` parses the command
//! line, builds the configuration and dispatches here.

pub mod campaign;
pub mod check_config;
pub mod design;
pub mod experiment;
pub mod explore;
pub mod health;
pub mod serve;

use anyhow::Result;
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::control::fuzzy::{FuzzySystem, N_PARAMS};

/// The membership functions of `controller.mf_file`, if one is named.
pub fn load_theta(cfg: &Config) -> Result<Option<[f64; N_PARAMS]>> {
    match &cfg.controller.mf_file {
        None => Ok(None),
        Some(path) => {
            let base = FuzzySystem::from_config(&cfg.fuzzy);
            Ok(Some(fuzzy_lqr_sitl::report::read_mf_file(path, &base)?))
        }
    }
}

/// Writes `text` to standard output; a closed pipe (`| head`) ends the
/// output quietly instead of panicking.
pub fn out(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

/// The slice a batch job runs: `--shard I/N`, or `--shards N` with the
/// index from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID, or everything.
pub fn resolve_shard(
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
