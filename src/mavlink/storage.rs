//! MAV_CMD_PREFLIGHT_STORAGE on the vehicle's state ([`crate::state`]).

use super::command::AckResult;
use super::*;

impl Link {
    /// 0 reads the state file again, 1 writes it now, 2 resets every
    /// parameter to its default (the saver then writes the file).
    pub(super) async fn storage(&self, sim: &SimHandle, op: u8) -> (AckResult, Option<String>) {
        let Some(dir) = &self.state_dir else {
            return (AckResult::Unsupported, Some("no state folder".into()));
        };
        match op {
            0 => match crate::state::load(dir) {
                Ok(None) => (AckResult::Accepted, None),
                Ok(Some(s)) => {
                    let problems = crate::state::restore(sim, &s, self.home, self.max_alt).await;
                    if problems.is_empty() {
                        (AckResult::Accepted, None)
                    } else {
                        (AckResult::Failed, Some(problems.join("; ")))
                    }
                }
                Err(e) => {
                    tracing::warn!("{e}");
                    (AckResult::Failed, Some(e))
                }
            },
            1 => {
                let params = sim.params.borrow().clone();
                let s = crate::state::capture(
                    &sim.snapshot(),
                    &params,
                    &self.param_defaults,
                    self.persist_learning,
                );
                let r = serde_json::to_vec_pretty(&s)
                    .map_err(std::io::Error::other)
                    .and_then(|b| crate::state::write_atomic(&dir.join(crate::state::FILE), &b));
                match r {
                    Ok(()) => (AckResult::Accepted, None),
                    Err(e) => (
                        AckResult::Failed,
                        Some(format!("cannot write the state: {e}")),
                    ),
                }
            }
            _ => {
                let mut failed = Vec::new();
                for (name, d) in self.param_defaults.iter() {
                    if sim.param_set(name, *d).await.is_err() {
                        failed.push(*name);
                    }
                }
                if failed.is_empty() {
                    (AckResult::Accepted, None)
                } else {
                    (
                        AckResult::Failed,
                        Some(format!("could not reset {}", failed.join(", "))),
                    )
                }
            }
        }
    }
}
