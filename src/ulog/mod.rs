//! Flight logs in PX4's ULog format ([`format`]), of PX4's topics and this
//! project's own ([`topics`]), on simulated time, into the vehicle's SD
//! card as PX4 lays it out (`/fs/microsd/log/YYYY-MM-DD/HH_MM_SS.ulg`),
//! where MAVLink FTP and the LOG_* protocol serve them.
//!
//! - When (SDLOG_MODE): from arming to disarming (PX4's default, `armed`),
//!   the whole run (`run`), or never (`off`).
//! - Records at [`RECORD_HZ`] of simulated time, a sync every half second,
//!   the vehicle's announcements as logged strings, the parameters at the
//!   start and each change. Whole messages reach the file at least every
//!   [`FLUSH_EVERY`]: a kill -9 loses at most that, and leaves a file that
//!   readers take up to its last whole message.
//! - A file reaching `max_file_mb` continues in a new one; beyond
//!   `max_files` the oldest are deleted.

pub mod format;
pub mod topics;

use crate::config::{UlogConfig, UlogMode};
use crate::mavlink::geo::Home;
use crate::service::params::{ParamKind, ParamValue};
use crate::sim::vehicle::Snapshot;
use crate::tlog::LogInfo;
use format::Writer;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Records per simulated second of every topic.
pub const RECORD_HZ: f64 = 50.0;
/// Longest time written messages may wait in the buffer.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);

struct Open {
    path: PathBuf,
    w: Writer<BufWriter<File>>,
    last_rec_s: f64,
    last_sync_s: f64,
    last_flush: Instant,
    armed_us: u64,
    takeoff_us: u64,
    params: Vec<(&'static str, f64)>,
}

struct Inner {
    open: Option<Open>,
    /// write errors so far (logged, logging goes on with the next file)
    errors: u64,
}

/// One vehicle's ULog logger.
pub struct Ulog {
    dir: PathBuf,
    mode: UlogMode,
    max_file_bytes: u64,
    max_files: usize,
    home: Home,
    /// each parameter's default ('Q' for the ones changed)
    defaults: std::sync::Arc<Vec<(&'static str, f64)>>,
    inner: Mutex<Inner>,
}

/// `YYYY-MM-DD`, `HH_MM_SS` (UTC) of Unix seconds `t`.
fn date_time(t: u64) -> (String, String) {
    let s = crate::tlog::stamp(t);
    let (d, hms) = s.split_once('_').unwrap_or((&s, "00-00-00"));
    (d.to_string(), hms.replace('-', "_"))
}

fn unix_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// MAVLink's severity number (0 emergency .. 7 debug) of an announcement.
pub fn severity(s: crate::autopilot::Severity) -> u8 {
    use crate::autopilot::Severity as S;
    match s {
        S::Critical => 2,
        S::Warning => 4,
        S::Notice => 5,
        S::Info => 6,
    }
}

impl Ulog {
    /// A logger writing under `dir` (created).
    pub fn new(
        dir: &Path,
        cfg: &UlogConfig,
        home: Home,
        defaults: std::sync::Arc<Vec<(&'static str, f64)>>,
    ) -> std::io::Result<Ulog> {
        std::fs::create_dir_all(dir)?;
        Ok(Ulog {
            dir: dir.to_path_buf(),
            mode: cfg.mode,
            max_file_bytes: (cfg.max_file_mb * 1e6).max(4096.0) as u64,
            max_files: cfg.max_files.max(1) as usize,
            home,
            defaults,
            inner: Mutex::new(Inner {
                open: None,
                errors: 0,
            }),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        }
    }

    fn start(&self, s: &Snapshot, params: &[ParamValue]) -> std::io::Result<Open> {
        let (day, hms) = date_time(unix_s());
        let folder = self.dir.join(&day);
        std::fs::create_dir_all(&folder)?;
        let mut path = folder.join(format!("{hms}.ulg"));
        let mut k = 1;
        while path.exists() {
            path = folder.join(format!("{hms}_{k}.ulg"));
            k += 1;
        }
        let ts = (s.time_s.max(0.0) * 1e6) as u64;
        let mut w = Writer::new(BufWriter::new(File::create(&path)?), ts, true)?;
        w.info_str("sys_name", "PX4")?;
        w.info_str("ver_hw", "PX4_SITL")?;
        w.info_str(
            "ver_sw",
            concat!("fuzzy-lqr-sitl-", env!("CARGO_PKG_VERSION")),
        )?;
        w.info_u32("ver_sw_release", crate::mavlink::telemetry::sw_version())?;
        w.info_str("sys_os_name", "Linux")?;
        w.info_str("sys_toolchain", "rustc")?;
        w.info_u32("ver_data_format", 2)?;
        w.info_i32("time_ref_utc", 0)?;
        for t in topics::TOPICS {
            w.format(t)?;
        }
        for p in params {
            w.param(p.name, p.kind == ParamKind::Int, p.value)?;
        }
        // the defaults of the parameters changed from them, as PX4 writes
        for p in params {
            if let Some((_, d)) = self.defaults.iter().find(|(n, _)| *n == p.name) {
                if (*d as f32) != (p.value as f32) {
                    w.param_default(0b11, p.name, p.kind == ParamKind::Int, *d)?;
                }
            }
        }
        w.info_multi(
            "boot_console_output",
            false,
            concat!(
                "fuzzy-lqr-sitl ",
                env!("CARGO_PKG_VERSION"),
                ": PX4 SITL-compatible vehicle\n"
            ),
        )?;
        w.info_multi(
            "boot_console_output",
            true,
            &format!("logging at {RECORD_HZ} Hz of simulated time\n"),
        )?;
        for (id, t) in topics::TOPICS.iter().enumerate() {
            w.subscribe(id as u16, 0, t.name)?;
        }
        w.log(6, ts, "logging started")?;
        tracing::info!(path = %path.display(), "ULog started");
        Ok(Open {
            path,
            w,
            last_rec_s: f64::NEG_INFINITY,
            last_sync_s: s.time_s,
            last_flush: Instant::now(),
            armed_us: if s.armed { ts } else { 0 },
            takeoff_us: 0,
            params: params.iter().map(|p| (p.name, p.value)).collect(),
        })
    }

    fn finish(&self, g: &mut Inner) {
        if let Some(mut o) = g.open.take() {
            let _ = o.w.flush();
            tracing::info!(path = %o.path.display(), bytes = o.w.bytes, "ULog closed");
        }
        self.prune();
    }

    fn prune(&self) {
        let files = self.files();
        if files.len() > self.max_files {
            for p in &files[..files.len() - self.max_files] {
                let _ = std::fs::remove_file(p);
                if let Some(d) = p.parent() {
                    let _ = std::fs::remove_dir(d);
                }
            }
        }
    }

    /// Logs `s` (call it often: records go in at [`RECORD_HZ`] of its
    /// time), with the parameters as they are and the announcements since
    /// the last call (severity 0-7, text).
    pub fn tick(&self, s: &Snapshot, params: &[ParamValue], texts: &[(u8, String)]) {
        let mut g = self.lock();
        let want = match self.mode {
            UlogMode::Off => false,
            UlogMode::Run => true,
            UlogMode::Armed => s.armed,
        };
        if !want {
            if g.open.is_some() {
                self.finish(&mut g);
            }
            return;
        }
        if g.open.is_none() {
            match self.start(s, params) {
                Ok(o) => g.open = Some(o),
                Err(e) => {
                    g.errors += 1;
                    if g.errors < 5 {
                        tracing::warn!(dir = %self.dir.display(), error = %e, "cannot start a ULog");
                    }
                    return;
                }
            }
        }
        let r = self.write(&mut g, s, params, texts);
        if let Err(e) = r {
            g.errors += 1;
            tracing::warn!(error = %e, "ULog write failed: the log goes on in a new file");
            g.open = None;
        }
        let full = g
            .open
            .as_ref()
            .is_some_and(|o| o.w.bytes >= self.max_file_bytes);
        if full {
            self.finish(&mut g);
        }
    }

    fn write(
        &self,
        g: &mut Inner,
        s: &Snapshot,
        params: &[ParamValue],
        texts: &[(u8, String)],
    ) -> std::io::Result<()> {
        let Some(o) = g.open.as_mut() else {
            return Ok(());
        };
        let ts = (s.time_s.max(0.0) * 1e6) as u64;
        if s.armed && o.armed_us == 0 {
            o.armed_us = ts;
        }
        if o.takeoff_us == 0 && s.landed != crate::sim::vehicle::LandedState::OnGround {
            o.takeoff_us = ts;
        }
        for (sev, text) in texts {
            o.w.log(*sev, ts, text)?;
        }
        for p in params {
            if let Some(seen) = o.params.iter_mut().find(|(n, _)| *n == p.name) {
                if seen.1 != p.value && !(seen.1.is_nan() && p.value.is_nan()) {
                    seen.1 = p.value;
                    o.w.param(p.name, p.kind == ParamKind::Int, p.value)?;
                }
            }
        }
        if s.time_s - o.last_rec_s >= 1.0 / RECORD_HZ - 1e-9 {
            o.last_rec_s = s.time_s;
            for (id, rec) in topics::records(s, &self.home, o.armed_us, o.takeoff_us)
                .iter()
                .enumerate()
            {
                o.w.data(id as u16, rec)?;
            }
        }
        if s.time_s - o.last_sync_s >= 0.5 {
            o.last_sync_s = s.time_s;
            o.w.sync()?;
        }
        if o.last_flush.elapsed() >= FLUSH_EVERY {
            o.w.flush()?;
            o.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Flushes and closes the log being written (at shutdown).
    pub fn close(&self) {
        let mut g = self.lock();
        self.finish(&mut g);
    }

    /// The folder of the logs (`.../fs/microsd/log`).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn files(&self) -> Vec<PathBuf> {
        let mut v = Vec::new();
        if let Ok(days) = std::fs::read_dir(&self.dir) {
            for d in days.flatten() {
                if let Ok(rd) = std::fs::read_dir(d.path()) {
                    v.extend(
                        rd.flatten()
                            .map(|e| e.path())
                            .filter(|p| p.extension().is_some_and(|x| x == "ulg")),
                    );
                }
            }
        }
        v.sort();
        v
    }

    /// The logs, oldest first (the log protocol's ids are the positions).
    pub fn list(&self) -> Vec<LogInfo> {
        let open = self.lock().open.as_ref().map(|o| o.path.clone());
        self.files()
            .into_iter()
            .map(|p| {
                let meta = std::fs::metadata(&p).ok();
                let time_utc = meta
                    .as_ref()
                    .and_then(|m| m.modified().ok())
                    .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
                    .map_or(0, |d| d.as_secs().min(u32::MAX as u64) as u32);
                LogInfo {
                    open: Some(&p) == open.as_ref(),
                    size: meta.map_or(0, |m| m.len()),
                    time_utc,
                    path: p,
                }
            })
            .collect()
    }

    /// The file of log `id`.
    pub fn path(&self, id: usize) -> Option<PathBuf> {
        self.files().into_iter().nth(id)
    }

    /// Deletes every log but the one being written; how many went.
    pub fn erase(&self) -> usize {
        let open = self.lock().open.as_ref().map(|o| o.path.clone());
        let mut n = 0;
        for p in self.files() {
            if Some(&p) != open.as_ref() && std::fs::remove_file(&p).is_ok() {
                n += 1;
            }
        }
        n
    }
}

#[cfg(test)]
mod tests;
