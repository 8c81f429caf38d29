//! `serve` (the default command): the MAVLink SITL service.

use anyhow::Result;
use fuzzy_lqr_sitl::config::Config;

pub fn run(cfg: Config) -> Result<()> {
    let theta = super::load_theta(&cfg)?;
    fuzzy_lqr_sitl::app::run_blocking(cfg, theta)
}
