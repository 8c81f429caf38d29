//! `check-config`: the validated configuration, or its parameters as the
//! book's table or PX4's `parameters.json`.

use anyhow::Result;
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::service::params;

/// What to print.
pub enum Show {
    Config,
    Params,
    ParamsJson,
}

pub fn run(cfg: &Config, show: Show) -> Result<()> {
    match show {
        Show::Params => {
            let meta = params::metadata(cfg)?;
            super::out(&params::markdown(&meta))
        }
        Show::ParamsJson => {
            let meta = params::metadata(cfg)?;
            super::out(&(serde_json::to_string_pretty(&params::px4_json(&meta))? + "\n"))
        }
        Show::Config => {
            let mut shown = cfg.clone();
            for key in [
                &mut shown.service.signing.gcs_key_hex,
                &mut shown.service.signing.api_key_hex,
            ] {
                if key.is_some() {
                    *key = Some("(set, not shown)".into());
                }
            }
            super::out(&(serde_json::to_string_pretty(&shown)? + "\n"))
        }
    }
}
