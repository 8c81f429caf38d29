//! The MAVLink log protocol over the flight logs ([`crate::tlog`]):
//! LOG_REQUEST_LIST -> LOG_ENTRY per log, LOG_REQUEST_DATA -> LOG_DATA in
//! 90-byte pieces (paced: a download is a job the telemetry tick advances),
//! LOG_ERASE, LOG_REQUEST_END. Ids are 0-based positions, oldest first, as
//! PX4 numbers them and MAVSDK's `log_files` expects (`id < num_logs`).

use super::Link;
use mavlink::dialects::common::*;
use std::net::SocketAddr;

/// LOG_DATA frames sent per download per 5 ms tick (about 9 MB/s): one
/// MAVSDK chunk (512 x 90 bytes) every 25 ms, in bursts a default UDP
/// receive buffer holds.
pub const LOG_DATA_PER_TICK: usize = 100;

/// Most bytes one LOG_REQUEST_DATA is answered with (a request for more,
/// such as MAVProxy's "all", gets this much; the client asks on from where
/// the data stopped, as MAVProxy and MAVSDK do). Bounds what a 12-byte
/// request sends.
pub const MAX_LOG_REQUEST_BYTES: u64 = 1 << 20;

/// Downloads in flight per link (one per peer).
pub const MAX_LOG_JOBS: usize = 4;

/// A download in progress.
pub(crate) struct LogJob {
    pub to: SocketAddr,
    pub id: u16,
    /// the log's file, found once when the download starts
    pub path: std::path::PathBuf,
    pub next: u64,
    pub end: u64,
}

impl Link {
    /// The logs the protocol serves: the ULogs (PX4's), or the .tlogs when
    /// ULog is off and a .tlog folder is set.
    fn served_logs(&self) -> Vec<crate::tlog::LogInfo> {
        match (&self.ulog, &self.tlog) {
            (Some(u), _) => u.list(),
            (None, Some(t)) => t.list(),
            (None, None) => Vec::new(),
        }
    }

    fn served_path(&self, id: usize) -> Option<std::path::PathBuf> {
        match (&self.ulog, &self.tlog) {
            (Some(u), _) => u.path(id),
            (None, Some(t)) => t.path(id),
            (None, None) => None,
        }
    }

    /// LOG_ENTRY for each log with an id in [start, end] (0xFFFF: the last);
    /// with no logs one LOG_ENTRY with num_logs 0, as PX4 answers.
    pub(crate) async fn log_list(&self, start: u16, end: u16, to: SocketAddr) {
        let logs = self.served_logs();
        let n = logs.len().min(u16::MAX as usize) as u16;
        if n == 0 {
            let m = MavMessage::LOG_ENTRY(LOG_ENTRY_DATA {
                id: 0,
                num_logs: 0,
                last_log_num: 0,
                time_utc: 0,
                size: 0,
            });
            self.reply(&m, to).await;
            return;
        }
        let last = end.min(n - 1);
        if start > last {
            return;
        }
        for id in start..=last {
            let l = &logs[id as usize];
            let m = MavMessage::LOG_ENTRY(LOG_ENTRY_DATA {
                id,
                num_logs: n,
                last_log_num: n - 1,
                time_utc: l.time_utc,
                size: l.size.min(u32::MAX as u64) as u32,
            });
            self.reply(&m, to).await;
        }
    }

    /// Starts sending `count` bytes of log `id` from `ofs` (replacing any
    /// download to the same peer). Past the end, or for a log that does not
    /// exist, one empty LOG_DATA answers.
    pub(crate) async fn log_request_data(&self, id: u16, ofs: u32, count: u32, to: SocketAddr) {
        let file = self.served_path(id as usize).and_then(|p| {
            let size = std::fs::metadata(&p).ok()?.len();
            Some((p, size))
        });
        let Some((path, size)) = file.filter(|(_, s)| (ofs as u64) < *s && count > 0) else {
            let m = MavMessage::LOG_DATA(LOG_DATA_DATA {
                ofs,
                id,
                count: 0,
                data: [0; 90],
            });
            self.reply(&m, to).await;
            return;
        };
        let end = (ofs as u64 + (count as u64).min(MAX_LOG_REQUEST_BYTES)).min(size);
        let mut st = self.lock_state();
        st.log_jobs.retain(|j| j.to != to);
        if st.log_jobs.len() >= MAX_LOG_JOBS {
            tracing::debug!(link = self.name, %to, "LOG_REQUEST_DATA dropped: too many downloads");
            return;
        }
        st.log_jobs.push(LogJob {
            to,
            id,
            path,
            next: ofs as u64,
            end,
        });
    }

    pub(crate) fn log_request_end(&self, to: SocketAddr) {
        self.lock_state().log_jobs.retain(|j| j.to != to);
    }

    pub(crate) fn log_erase(&self) {
        if let Some(u) = &self.ulog {
            let n = u.erase();
            tracing::info!(link = self.name, erased = n, "LOG_ERASE");
        } else if let Some(t) = &self.tlog {
            let n = t.erase();
            tracing::info!(link = self.name, erased = n, "LOG_ERASE");
        }
        self.lock_state().log_jobs.clear();
    }

    /// Sends the next LOG_DATA of every download.
    pub(crate) async fn log_jobs_tick(&self) {
        let jobs: Vec<(SocketAddr, u16, std::path::PathBuf, u64, u64)> = {
            let mut st = self.lock_state();
            if st.log_jobs.is_empty() {
                return;
            }
            let out = st
                .log_jobs
                .iter_mut()
                .map(|j| {
                    let from = j.next;
                    let upto = (from + (LOG_DATA_PER_TICK * 90) as u64).min(j.end);
                    j.next = upto;
                    (j.to, j.id, j.path.clone(), from, upto)
                })
                .collect();
            st.log_jobs.retain(|j| j.next < j.end);
            out
        };
        for (to, id, path, from, upto) in jobs {
            let bytes = match crate::tlog::read_at(&path, from, (upto - from) as usize) {
                Ok(b) => b,
                Err(e) => {
                    tracing::debug!(link = self.name, error = %e, "log read failed");
                    continue;
                }
            };
            for (k, piece) in bytes.chunks(90).enumerate() {
                let mut data = [0u8; 90];
                data[..piece.len()].copy_from_slice(piece);
                let m = MavMessage::LOG_DATA(LOG_DATA_DATA {
                    ofs: (from + 90 * k as u64) as u32,
                    id,
                    count: piece.len() as u8,
                    data,
                });
                self.reply(&m, to).await;
            }
        }
    }
}
