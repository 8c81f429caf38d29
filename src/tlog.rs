//! Flight logs in the telemetry-log (.tlog) format QGroundControl and
//! MAVProxy write: every MAVLink frame sent or received, each preceded by
//! its wall-clock time as an 8-byte big-endian count of microseconds since
//! the Unix epoch. pymavlink (`mavutil.mavlink_connection(file)`,
//! `mavlogdump.py`) and MAVExplorer read them.
//!
//! One file per flight (arming to disarming) or per run, a size limit per
//! file (a full file continues in the next) and a limit on the number of
//! files kept (the oldest go). Writes are buffered and flushed at least every
//! [`FLUSH_EVERY`] by [`Tlog::tick`], so a `kill -9` loses at most that
//! much and leaves a file that parses to its last complete frame (a frame
//! and its timestamp are written in one piece, and the buffer is flushed
//! only between records).
//!
//! Knows no MAVLink beyond the frames' bytes: the links record, the
//! MAVLink log protocol (LOG_REQUEST_*) reads back through [`Tlog::list`]
//! and [`Tlog::read`].

use crate::config::{TlogConfig, TlogSplit};
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Longest time a recorded frame may wait in the buffer.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);

/// One log as the log protocol lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogInfo {
    pub path: PathBuf,
    /// bytes on disk (what a download gets)
    pub size: u64,
    /// the first record's time, Unix seconds (0: empty)
    pub time_utc: u32,
    /// the file being written
    pub open: bool,
}

struct Open {
    path: PathBuf,
    w: BufWriter<File>,
    bytes: u64,
}

struct Inner {
    open: Option<Open>,
    /// records since the last flush
    dirty: bool,
    last_flush: Instant,
    armed: bool,
    /// files started by this process (for unique names within a second)
    started: u32,
    /// write errors so far (logged once each, recording goes on)
    errors: u64,
}

/// The log writer of one vehicle, shared by its links.
pub struct Tlog {
    dir: PathBuf,
    split: TlogSplit,
    max_file_bytes: u64,
    max_files: usize,
    inner: Mutex<Inner>,
}

fn now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// `YYYY-MM-DD_HH-MM-SS` (UTC) of Unix seconds `t` (the civil calendar from
/// days since 1970, Howard Hinnant's algorithm).
pub(crate) fn stamp(t: u64) -> String {
    let days = (t / 86_400) as i64;
    let secs = t % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}_{:02}-{:02}-{:02}",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

impl Tlog {
    /// Creates the folder; in `run` mode opens the run's first file.
    pub fn open(cfg: &TlogConfig) -> std::io::Result<Tlog> {
        let dir = PathBuf::from(cfg.dir.as_deref().unwrap_or("."));
        std::fs::create_dir_all(&dir)?;
        let t = Tlog {
            dir,
            split: cfg.split,
            max_file_bytes: (cfg.max_file_mb * 1e6) as u64,
            max_files: cfg.max_files as usize,
            inner: Mutex::new(Inner {
                open: None,
                dirty: false,
                last_flush: Instant::now(),
                armed: false,
                started: 0,
                errors: 0,
            }),
        };
        if t.split == TlogSplit::Run {
            let mut g = t.lock();
            t.start_file(&mut g)?;
        }
        Ok(t)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        }
    }

    fn start_file(&self, g: &mut Inner) -> std::io::Result<()> {
        Self::finish(g);
        // names sort by time: the second, then a counter of this process
        // (never reused, so a file deleted by the limit is not reborn
        // under an older name)
        let t = now_us() / 1_000_000;
        let mut path;
        loop {
            g.started += 1;
            path = self.dir.join(format!("{}_{:04}.tlog", stamp(t), g.started));
            if !path.exists() {
                break;
            }
        }
        let f = File::create(&path)?;
        g.open = Some(Open {
            path,
            w: BufWriter::with_capacity(64 * 1024, f),
            bytes: 0,
        });
        self.prune(g);
        Ok(())
    }

    /// Deletes the oldest closed logs beyond `max_files`.
    fn prune(&self, g: &Inner) {
        let open = g.open.as_ref().map(|o| o.path.clone());
        let files = self.files();
        let excess = files.len().saturating_sub(self.max_files);
        for p in files
            .iter()
            .filter(|p| Some(*p) != open.as_ref())
            .take(excess)
        {
            let _ = std::fs::remove_file(p);
        }
    }

    fn finish(g: &mut Inner) {
        if let Some(mut o) = g.open.take() {
            let _ = o.w.flush();
        }
        g.dirty = false;
    }

    /// The .tlog files of the folder, oldest first (names sort by time).
    fn files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "tlog") && p.is_file())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }

    /// Records one frame (sent or received) at the current time. In
    /// `flight` mode only while armed.
    pub fn record(&self, frame: &[u8]) {
        let mut g = self.lock();
        if g.open.is_none() {
            return;
        }
        if g.open
            .as_ref()
            .is_some_and(|o| o.bytes >= self.max_file_bytes)
        {
            if let Err(e) = self.start_file(&mut g) {
                self.error(&mut g, &e);
                return;
            }
        }
        let Some(o) = g.open.as_mut() else { return };
        let mut rec = Vec::with_capacity(8 + frame.len());
        rec.extend_from_slice(&now_us().to_be_bytes());
        rec.extend_from_slice(frame);
        match o.w.write_all(&rec) {
            Ok(()) => {
                o.bytes += rec.len() as u64;
                g.dirty = true;
            }
            Err(e) => self.error(&mut g, &e),
        }
    }

    fn error(&self, g: &mut Inner, e: &std::io::Error) {
        g.errors += 1;
        if g.errors == 1 || g.errors.is_power_of_two() {
            tracing::warn!(error = %e, errors = g.errors, dir = ?self.dir, "flight log write failed");
        }
    }

    /// Called at least every [`FLUSH_EVERY`]: flushes what is buffered,
    /// and in `flight` mode starts a file on arming and closes it on
    /// disarming.
    pub fn tick(&self, armed: bool) {
        let mut g = self.lock();
        if self.split == TlogSplit::Flight && armed != g.armed {
            if armed {
                if let Err(e) = self.start_file(&mut g) {
                    self.error(&mut g, &e);
                }
            } else {
                Self::finish(&mut g);
            }
        }
        g.armed = armed;
        if g.dirty && g.last_flush.elapsed() >= FLUSH_EVERY / 2 {
            if let Some(o) = g.open.as_mut() {
                if let Err(e) = o.w.flush() {
                    self.error(&mut g, &e);
                }
            }
            g.dirty = false;
            g.last_flush = Instant::now();
        }
    }

    /// Flushes and closes the file being written (at shutdown).
    pub fn close(&self) {
        let mut g = self.lock();
        Self::finish(&mut g);
    }

    /// The logs, oldest first (the log protocol's ids are the positions).
    pub fn list(&self) -> Vec<LogInfo> {
        let open = self.lock().open.as_ref().map(|o| o.path.clone());
        self.files()
            .into_iter()
            .map(|p| {
                let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
                let mut first = [0u8; 8];
                let time_utc = File::open(&p)
                    .and_then(|mut f| f.read_exact(&mut first))
                    .map(|_| (u64::from_be_bytes(first) / 1_000_000).min(u32::MAX as u64) as u32)
                    .unwrap_or(0);
                LogInfo {
                    open: Some(&p) == open.as_ref(),
                    path: p,
                    size,
                    time_utc,
                }
            })
            .collect()
    }

    /// Up to `count` bytes of log `id` from `ofs` (fewer at its end).
    pub fn read(&self, id: usize, ofs: u64, count: usize) -> std::io::Result<Vec<u8>> {
        let files = self.files();
        let Some(p) = files.get(id) else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("no log {id} ({} logs)", files.len()),
            ));
        };
        read_at(p, ofs, count)
    }

    /// The file of log `id` (ids are positions, oldest first).
    pub fn path(&self, id: usize) -> Option<PathBuf> {
        self.files().into_iter().nth(id)
    }

    /// Deletes every log but the one being written. Returns how many went.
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

/// Up to `count` bytes of the log file `p` from `ofs` (fewer at its end).
pub fn read_at(p: &Path, ofs: u64, count: usize) -> std::io::Result<Vec<u8>> {
    let mut f = File::open(p)?;
    let len = f.metadata()?.len();
    if ofs >= len {
        return Ok(Vec::new());
    }
    f.seek(SeekFrom::Start(ofs))?;
    let n = count.min((len - ofs) as usize);
    let mut buf = vec![0u8; n];
    f.read_exact(&mut buf)?;
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(dir: &Path, split: TlogSplit, mb: f64, files: u32) -> TlogConfig {
        TlogConfig {
            dir: Some(dir.display().to_string()),
            split,
            max_file_mb: mb,
            max_files: files,
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flqr-tlog-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Splits a .tlog into (timestamp, frame) records, checking each frame's
    /// MAVLink 2 length.
    fn records(bytes: &[u8]) -> Vec<(u64, Vec<u8>)> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let t = u64::from_be_bytes(bytes[i..i + 8].try_into().unwrap());
            let f = &bytes[i + 8..];
            assert_eq!(f[0], 0xFD);
            let n = 12 + f[1] as usize;
            out.push((t, f[..n].to_vec()));
            i += 8 + n;
        }
        out
    }

    fn frame(seq: u8, len: u8) -> Vec<u8> {
        crate::mavlink::frame::raw_v2_frame(seq, 1, 1, 0, &vec![7u8; len as usize], 50)
    }

    #[test]
    fn civil_dates_from_unix_seconds() {
        assert_eq!(stamp(0), "1970-01-01_00-00-00");
        assert_eq!(stamp(951_782_400), "2000-02-29_00-00-00");
        assert_eq!(stamp(1_797_158_096), "2026-12-13_10-34-56");
    }

    #[test]
    fn a_run_log_holds_every_frame_in_order_with_rising_timestamps() {
        let d = tmp("run");
        let t = Tlog::open(&cfg(&d, TlogSplit::Run, 64.0, 10)).unwrap();
        for i in 0..100u8 {
            t.record(&frame(i, 9));
        }
        t.close();
        let logs = t.list();
        assert_eq!(logs.len(), 1);
        let bytes = std::fs::read(&logs[0].path).unwrap();
        let recs = records(&bytes);
        assert_eq!(recs.len(), 100);
        assert!(recs.windows(2).all(|w| w[0].0 <= w[1].0));
        assert!(recs.iter().enumerate().all(|(i, (_, f))| f[4] == i as u8));
        assert_eq!(logs[0].size, bytes.len() as u64);
        assert!(logs[0].time_utc > 1_700_000_000);
        // read back in pieces, as LOG_REQUEST_DATA does
        let mut got = Vec::new();
        let mut ofs = 0;
        loop {
            let c = t.read(0, ofs, 90).unwrap();
            if c.is_empty() {
                break;
            }
            ofs += c.len() as u64;
            got.extend(c);
        }
        assert_eq!(got, bytes);
        assert!(t.read(1, 0, 90).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn full_files_continue_in_the_next_and_the_oldest_go() {
        let d = tmp("rotate");
        // 2 kB files, at most 3 kept
        let t = Tlog::open(&cfg(&d, TlogSplit::Run, 0.002, 3)).unwrap();
        for i in 0..200u8 {
            t.record(&frame(i, 30));
            if i % 40 == 0 {
                // distinct names even within one second
                t.tick(false);
            }
        }
        t.close();
        let logs = t.list();
        assert_eq!(logs.len(), 3, "{logs:?}");
        for l in &logs[..2] {
            assert!(l.size >= 2000 && l.size < 2000 + 50, "{} bytes", l.size);
        }
        // the newest file ends with the last frame
        let last = records(&std::fs::read(&logs[2].path).unwrap());
        assert_eq!(last.last().unwrap().1[4], 199);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_flight_log_runs_from_arming_to_disarming() {
        let d = tmp("flight");
        let t = Tlog::open(&cfg(&d, TlogSplit::Flight, 64.0, 10)).unwrap();
        t.record(&frame(0, 9)); // disarmed: not recorded
        assert!(t.list().is_empty());
        t.tick(true);
        t.record(&frame(1, 9));
        t.record(&frame(2, 9));
        t.tick(false);
        t.record(&frame(3, 9));
        t.tick(true);
        t.record(&frame(4, 9));
        t.tick(true);
        let logs = t.list();
        assert_eq!(logs.len(), 2);
        assert!(!logs[0].open && logs[1].open);
        let first = records(&std::fs::read(&logs[0].path).unwrap());
        assert_eq!(first.iter().map(|r| r.1[4]).collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(t.erase(), 1);
        assert_eq!(t.list().len(), 1);
        t.close();
        let _ = std::fs::remove_dir_all(&d);
    }
}
