//! State that survives a restart (`serve --state DIR`): the parameters
//! changed from their defaults, the mission, fence and rally lists, home
//! when it was moved, and (opt-in, `service.persist_learning`) the learned
//! membership functions, in `DIR/vehicle-state.json`.
//!
//! - Written within [`SAVE_EVERY`] of a change, atomically: a temporary
//!   file, fsync, rename, fsync of the folder. A kill -9 at any moment
//!   leaves the old state or the new, never a torn file.
//! - A file that cannot be read or parsed is reported (a warning naming it
//!   and why) and set aside as `vehicle-state.json.corrupt-<unix s>`; the
//!   vehicle starts on its defaults. It is never ignored silently.
//! - MAV_CMD_PREFLIGHT_STORAGE: 0 reads the file again, 1 writes it now,
//!   2 resets the parameters to their defaults (and the file with them).
//! - The signing key lives beside it (`signing.key`, mode 0600), outside
//!   the FTP tree.

use crate::autopilot::mission::MissionItem;
use crate::mavlink::geo::Home;
use crate::mavlink::items::{Geometry, ListKind};
use crate::mavlink::mission::{list_command, read_item, ItemIn};
use crate::service::params::ParamValue;
use crate::service::SimHandle;
use crate::sim::vehicle::{Command, Snapshot};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The state file in the state folder.
pub const FILE: &str = "vehicle-state.json";
/// How often the saver looks for a change.
pub const SAVE_EVERY: Duration = Duration::from_millis(250);

/// One mission, fence or rally item as it was uploaded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireItem {
    pub command: u16,
    pub frame: u8,
    pub params: [f32; 4],
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub autocontinue: bool,
}

/// What is kept.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Saved {
    pub version: u32,
    /// parameters that differ from their defaults
    pub params: BTreeMap<String, f64>,
    pub mission: Vec<WireItem>,
    pub fence: Vec<WireItem>,
    pub rally: Vec<WireItem>,
    /// home moved by DO_SET_HOME (world x, y [m]; None: where it booted)
    pub home_xy: Option<[f64; 2]>,
    /// the learned membership functions (persist_learning only)
    pub theta: Option<Vec<f64>>,
}

fn wire(items: &[MissionItem]) -> Vec<WireItem> {
    items
        .iter()
        .map(|i| WireItem {
            command: i.command,
            frame: i.frame,
            params: i.params,
            x: i.x,
            y: i.y,
            z: i.z,
            autocontinue: i.autocontinue,
        })
        .collect()
}

/// The state of a vehicle now (`defaults`: each parameter's default).
pub fn capture(
    s: &Snapshot,
    params: &[ParamValue],
    defaults: &[(&'static str, f64)],
    learning: bool,
) -> Saved {
    let params = params
        .iter()
        .filter(|p| p.value.is_finite())
        .filter(|p| {
            defaults
                .iter()
                .find(|(n, _)| *n == p.name)
                .is_none_or(|(_, d)| (*d as f32) != (p.value as f32))
        })
        .map(|p| (p.name.to_string(), p.value))
        .collect();
    Saved {
        version: 1,
        params,
        mission: wire(&s.mission),
        fence: wire(&s.fence_items),
        rally: wire(&s.rally_items),
        home_xy: (s.home_xy != [0.0, 0.0] && s.home_xy.iter().all(|v| v.is_finite()))
            .then_some(s.home_xy),
        theta: learning.then(|| s.theta.to_vec()),
    }
}

/// Writes `bytes` to `path` so that a crash leaves the old file or the new.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_mode(path, bytes, 0o644)
}

/// [`write_atomic`] with the file's permission bits (`0o600`: owner only).
pub fn write_atomic_mode(path: &Path, bytes: &[u8], mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("state"),
        std::process::id()
    ));
    {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(mode)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Reads the state of `dir`. Ok(None): there is none. Err: it was corrupt
/// or unreadable, and has been set aside (the message says where).
pub fn load(dir: &Path) -> Result<Option<Saved>, String> {
    let p = dir.join(FILE);
    let text = match std::fs::read(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(set_aside(&p, &format!("cannot read it: {e}"))),
    };
    match serde_json::from_slice::<Saved>(&text) {
        Ok(s) if s.version == 1 => Ok(Some(s)),
        Ok(s) => Err(set_aside(&p, &format!("version {} is not 1", s.version))),
        Err(e) => Err(set_aside(&p, &format!("not a state file: {e}"))),
    }
}

fn set_aside(p: &Path, why: &str) -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let aside = PathBuf::from(format!("{}.corrupt-{t}", p.display()));
    match std::fs::rename(p, &aside) {
        Ok(()) => format!(
            "state file {} {why}; set aside as {} (starting on the defaults)",
            p.display(),
            aside.display()
        ),
        Err(e) => format!(
            "state file {} {why}; it could not be set aside: {e}",
            p.display()
        ),
    }
}

/// Applies saved state to a running vehicle; what could not be applied.
pub async fn restore(sim: &SimHandle, s: &Saved, home: Home, max_alt_m: f64) -> Vec<String> {
    let mut problems = Vec::new();
    for (name, v) in &s.params {
        if let Err(e) = sim.param_set(name, *v).await {
            problems.push(format!("parameter {name} = {v}: {e:?}"));
        }
    }
    if let Some(xy) = s.home_xy {
        if let Err(e) = sim.command(Command::SetHome(Some(xy))).await {
            problems.push(format!("home: {e:?}"));
        }
    }
    let to_world = move |lat: f64, lon: f64| home.to_world(lat, lon);
    let g = Geometry {
        home_alt_m: home.alt_m,
        max_alt_m,
        to_world: &to_world,
    };
    for (kind, list, what) in [
        (ListKind::Mission, &s.mission, "mission"),
        (ListKind::Fence, &s.fence, "fence"),
        (ListKind::Rally, &s.rally, "rally points"),
    ] {
        if list.is_empty() {
            continue;
        }
        let items: Result<Vec<MissionItem>, _> = list
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let it = ItemIn {
                    params: w.params,
                    x: w.x,
                    y: w.y,
                    z: w.z,
                    seq: k as u16,
                    command: w.command,
                    target_system: 0,
                    target_component: 0,
                    frame: w.frame,
                    current: false,
                    autocontinue: w.autocontinue,
                    mission_type: kind.wire(),
                };
                read_item(kind, &it, &g)
            })
            .collect();
        let cmd = items
            .map_err(|e| format!("{e:?}"))
            .and_then(|items| list_command(kind, items, &g));
        match cmd {
            Ok(c) => {
                if let Err(e) = sim.command(c).await {
                    problems.push(format!("{what}: {e:?}"));
                }
            }
            Err(e) => problems.push(format!("{what}: {e}")),
        }
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flqr-state-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_state_round_trips_and_a_corrupt_one_is_set_aside() {
        let d = tmp("rt");
        assert_eq!(load(&d), Ok(None));
        let mut s = Saved {
            version: 1,
            ..Default::default()
        };
        s.params.insert("MPC_XY_CRUISE".into(), 7.5);
        s.home_xy = Some([3.0, -4.0]);
        write_atomic(&d.join(FILE), &serde_json::to_vec(&s).unwrap()).unwrap();
        assert_eq!(load(&d), Ok(Some(s)));
        // no temporary file is left behind
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::write(d.join(FILE), b"{\"version\": 1, \"params\": {\"A\": ").unwrap();
        let e = load(&d).unwrap_err();
        assert!(e.contains("set aside as") && e.contains("corrupt-"), "{e}");
        assert!(!d.join(FILE).exists());
        assert_eq!(load(&d), Ok(None));
        let _ = std::fs::remove_dir_all(&d);
    }
}
