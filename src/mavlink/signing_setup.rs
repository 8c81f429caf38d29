//! SETUP_SIGNING (MAVProxy's `signing setup`, pymavlink's `setup_signing`
//! towards a vehicle): a ground station provisions the signing key.
//!
//! The rule chosen (PX4 since 2025 accepts it on any link when no key is
//! set, a signed one otherwise, and never while armed): accepted while
//! disarmed, over a link that already signs only in a signed frame, and
//! with no key yet only from loopback: a SITL published on a network must
//! not let any host on it claim the vehicle. The key (with the initial
//! timestamp, PX4's 40-byte layout) goes to `signing.key` in the state
//! folder with owner-only permissions and applies to every link of the
//! vehicle at once; an all-zero key switches signing off and removes the
//! file. MAVLink has no ACK for it: a STATUSTEXT says what happened.

use super::*;
use crate::autopilot::Severity;

/// The key file in the state folder.
pub const KEY_FILE: &str = "signing.key";

/// Reads a stored key (32 bytes, then the 8-byte timestamp).
pub fn load_key(dir: &std::path::Path) -> Option<[u8; 32]> {
    let b = std::fs::read(dir.join(KEY_FILE)).ok()?;
    let k: [u8; 32] = b.get(..32)?.try_into().ok()?;
    (k != [0; 32]).then_some(k)
}

fn store_key(dir: &std::path::Path, key: &[u8; 32], ts: u64) -> std::io::Result<()> {
    let mut b = key.to_vec();
    b.extend_from_slice(&ts.to_le_bytes());
    crate::state::write_atomic_mode(&dir.join(KEY_FILE), &b, 0o600)
}

impl Link {
    pub(super) async fn setup_signing(
        &self,
        sim: &SimHandle,
        m: &SETUP_SIGNING_DATA,
        signed: bool,
        from: SocketAddr,
    ) {
        let refuse = |why: &str| format!("Signing setup refused: {why}");
        let text = if sim.snapshot().armed {
            refuse("vehicle is armed")
        } else if self.signer().is_some() && !signed {
            refuse("this link signs, and the request was not signed")
        } else if self.signer().is_none() && !from.ip().is_loopback() {
            refuse("no key is set, and the request is not from this host")
        } else {
            let key = m.secret_key;
            let off = key == [0u8; 32];
            let stored = match &self.state_dir {
                Some(d) if off => match std::fs::remove_file(d.join(KEY_FILE)) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
                    _ => Ok(()),
                },
                Some(d) => store_key(d, &key, m.initial_timestamp),
                None => Ok(()),
            };
            match stored {
                Err(e) => refuse(&format!("cannot store the key: {e}")),
                Ok(()) if off => {
                    self.key_slot.set(None);
                    "Signing disabled".to_string()
                }
                Ok(()) => {
                    self.key_slot.set(Some(key));
                    tracing::info!(link = self.name, %from, "signing key set by SETUP_SIGNING");
                    "Signing key set: every link signs".to_string()
                }
            }
        };
        let sev = if text.starts_with("Signing setup refused") {
            Severity::Warning
        } else {
            Severity::Notice
        };
        for msg in telemetry::statustext(sev, &text) {
            self.reply(&msg, from).await;
        }
    }
}
