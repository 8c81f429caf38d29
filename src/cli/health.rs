//! `health`: exit 0 if the service of this configuration answers on its
//! own link (the container's health check), else 1.

use anyhow::Result;
use fuzzy_lqr_sitl::config::Config;

pub fn run(cfg: &Config, timeout: f64) -> Result<()> {
    if !(timeout.is_finite() && (0.1..=60.0).contains(&timeout)) {
        anyhow::bail!("--timeout {timeout}: must be within 0.1-60 s");
    }
    match fuzzy_lqr_sitl::app::health(cfg, std::time::Duration::from_secs_f64(timeout)) {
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
