//! The MAVLink FTP server, as PX4's (`mavlink_ftp.cpp`) behaves on the
//! wire: list (with and without times), open for reading or writing,
//! read, burst read, create, write, remove, create and remove
//! directories, truncate, rename and CRC-32, with PX4's NAK codes.
//!
//! - Everything happens inside one sandbox directory, which stands for the
//!   vehicle's `/`: a `..` component is refused (FileProtected), and so is
//!   any path whose real location (symlinks followed) leaves the sandbox.
//!   Writes are confined to `/fs/microsd/`, as PX4 confines them.
//! - Logs lie under `/fs/microsd/log/` as PX4 lays them out; the parameter
//!   metadata under `/etc/extras/` (COMPONENT_METADATA points there);
//!   `@PARAM/param.pck` is PX4's packed parameter list, made at open.
//! - At most [`MAX_SESSIONS`] sessions, each owned by the (system,
//!   component) that opened it, closed after [`IDLE_S`] without a request.
//!   An open takes the session id the request names when it is free (as
//!   ArduPilot does: MAVProxy routes replies by the id it chose), else the
//!   lowest free one; MAVSDK, which always sends 0, gets 0 whenever it is
//!   the only client, and QGroundControl keeps the id the ACK gives.
//! - A reply of at most 4 bytes is kept, and a request repeated with the
//!   same sequence number (a client's retry) gets it again without being
//!   carried out twice, as PX4 does.
//!
//! The server is synchronous and owns no socket: the link hands it decoded
//! requests and sends what it returns (and, every tick, the packets of
//! burst reads in progress).

pub mod proto;

use proto::{errno, op, Header, Nak, DATA_LEN};
use std::fs::{self, File, OpenOptions};
use std::io;
use std::os::unix::fs::FileExt;
use std::path::{Component, Path, PathBuf};
use std::time::{Duration, Instant};

/// Sessions open at once (PX4's newest server keeps 3).
pub const MAX_SESSIONS: usize = 3;
/// A session without a request for this long is closed [s].
pub const IDLE_S: u64 = 30;
/// Bytes a burst sends before it marks `burst_complete` and waits for the
/// client to ask on (PX4's figure).
pub const BURST_BYTES: usize = 35_000;
/// The virtual packed parameter file.
pub const PARAM_PCK: &str = "@PARAM/param.pck";
/// Where the component metadata lie (served as plain JSON).
pub const GENERAL_METADATA: &str = "etc/extras/component_general.json";
pub const PARAMETER_METADATA: &str = "etc/extras/parameters.json";
/// Where flight logs lie, as on PX4's SD card.
pub const LOG_DIR: &str = "fs/microsd/log";
/// The only tree a client may write to.
const WRITABLE: &str = "fs/microsd";
/// The largest file a client may write or truncate to (a full SD card's
/// answer, ENOSPC, beyond it) [bytes].
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// Who sent a request: replies and burst packets go back to them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Requester {
    pub addr: std::net::SocketAddr,
    pub sysid: u8,
    pub compid: u8,
}

enum Content {
    File(File),
    Memory(Vec<u8>),
}

impl Content {
    fn read_at(&self, buf: &mut [u8], ofs: u64) -> io::Result<usize> {
        match self {
            Content::File(f) => f.read_at(buf, ofs),
            Content::Memory(m) => {
                let start = (ofs.min(m.len() as u64)) as usize;
                let n = buf.len().min(m.len() - start);
                buf[..n].copy_from_slice(&m[start..start + n]);
                Ok(n)
            }
        }
    }
}

struct Burst {
    seq: u16,
    offset: u64,
    sent: usize,
    chunk: usize,
}

struct Session {
    owner: Requester,
    content: Content,
    size: u64,
    writable: bool,
    last_used: Instant,
    burst: Option<Burst>,
}

/// One vehicle's FTP server over its sandbox.
pub struct Server {
    root: PathBuf,
    /// open sessions by id (at most MAX_SESSIONS)
    sessions: Vec<(u8, Session)>,
    /// the last short reply, and whom it went to (retries get it again)
    cached: Option<((u8, u8), Header)>,
}

fn nak_of(req: &Header, e: &io::Error) -> Header {
    match e.kind() {
        io::ErrorKind::NotFound => req.nak(Nak::FileNotFound, 0),
        io::ErrorKind::AlreadyExists => req.nak(Nak::FileExists, 0),
        io::ErrorKind::PermissionDenied => req.nak(Nak::FileProtected, 0),
        _ => req.nak(
            Nak::FailErrno,
            e.raw_os_error()
                .map(|n| n.clamp(0, 255) as u8)
                .unwrap_or(errno::EINVAL),
        ),
    }
}

impl Server {
    /// A server over `root` (created, with `/fs/microsd/log` inside).
    pub fn new(root: &Path) -> io::Result<Server> {
        fs::create_dir_all(root.join(LOG_DIR))?;
        Ok(Server {
            root: root.canonicalize()?,
            sessions: Vec::new(),
            cached: None,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Sessions open now.
    pub fn open_sessions(&self) -> usize {
        self.sessions.len()
    }

    /// Whether `req` opens (or checksums) the packed parameter file: the
    /// link then passes its bytes to [`Server::handle`].
    pub fn wants_params(req: &Header) -> bool {
        matches!(req.opcode, op::OPEN_FILE_RO | op::CALC_FILE_CRC32)
            && req.path().trim_start_matches('/').starts_with(PARAM_PCK)
    }

    /// The sandbox path of a client's path; `write` confines it to
    /// `/fs/microsd/`. Refused (FileProtected): a `..` component, a path
    /// that leaves the sandbox through a symlink, a write elsewhere.
    fn resolve(&self, raw: &str, write: bool) -> Result<PathBuf, Nak> {
        let mut rel = PathBuf::new();
        for c in Path::new(raw).components() {
            match c {
                Component::Normal(p) => rel.push(p),
                Component::RootDir | Component::CurDir => {}
                Component::ParentDir | Component::Prefix(_) => return Err(Nak::FileProtected),
            }
        }
        if write && !rel.starts_with(WRITABLE) {
            return Err(Nak::FileProtected);
        }
        let full = self.root.join(&rel);
        // the deepest part that exists, with its symlinks followed, must
        // still be inside the sandbox
        let mut probe = full.as_path();
        loop {
            if fs::symlink_metadata(probe).is_ok() {
                match probe.canonicalize() {
                    Ok(real) if real.starts_with(&self.root) => break,
                    // a dangling symlink or one that leads out
                    _ => return Err(Nak::FileProtected),
                }
            }
            match probe.parent() {
                Some(p) => probe = p,
                None => return Err(Nak::FileProtected),
            }
        }
        Ok(full)
    }

    fn expire(&mut self, now: Instant) {
        self.sessions
            .retain(|(_, s)| now.duration_since(s.last_used) <= Duration::from_secs(IDLE_S));
    }

    fn session(&mut self, req: &Header, who: &Requester) -> Option<&mut Session> {
        self.sessions
            .iter_mut()
            .find(|(id, s)| {
                *id == req.session && (s.owner.sysid, s.owner.compid) == (who.sysid, who.compid)
            })
            .map(|(_, s)| s)
    }

    fn close(&mut self, id: u8) {
        self.sessions.retain(|(i, _)| *i != id);
    }

    fn open_session(
        &mut self,
        req: &Header,
        who: Requester,
        content: Content,
        size: u64,
        writable: bool,
        now: Instant,
    ) -> Header {
        if self.sessions.len() >= MAX_SESSIONS {
            return req.nak(Nak::NoSessionsAvailable, 0);
        }
        let used = |id: u8| self.sessions.iter().any(|(i, _)| *i == id);
        let id = if !used(req.session) {
            req.session
        } else {
            (0..=u8::MAX).find(|i| !used(*i)).unwrap_or(0)
        };
        self.sessions.push((
            id,
            Session {
                owner: who,
                content,
                size,
                writable,
                last_used: now,
                burst: None,
            },
        ));
        let mut r = req.ack((size.min(u32::MAX as u64) as u32).to_le_bytes().to_vec());
        r.session = id;
        r
    }

    /// Answers one request. `params` holds `@PARAM/param.pck`'s bytes when
    /// [`Server::wants_params`] said so. None: no reply now (a burst read
    /// started: its packets come from [`Server::burst_tick`]).
    pub fn handle(
        &mut self,
        req: &Header,
        who: Requester,
        now: Instant,
        params: Option<Vec<u8>>,
    ) -> Option<Header> {
        self.expire(now);
        if let Some((by, r)) = &self.cached {
            if *by == (who.sysid, who.compid)
                && req.seq.wrapping_add(1) == r.seq
                && req.opcode == r.req_opcode
            {
                return Some(r.clone());
            }
        }
        self.cached = None;
        let r = self.run(req, who, now, params);
        if let Some(r) = &r {
            let busy =
                r.opcode == op::NAK && r.data.first() == Some(&(Nak::NoSessionsAvailable as u8));
            if r.data.len() <= 4 && !busy {
                self.cached = Some(((who.sysid, who.compid), r.clone()));
            }
        }
        r
    }

    fn run(
        &mut self,
        req: &Header,
        who: Requester,
        now: Instant,
        params: Option<Vec<u8>>,
    ) -> Option<Header> {
        if req.size as usize > DATA_LEN {
            return Some(req.nak(Nak::InvalidDataSize, 0));
        }
        let path = req.path();
        let r = match req.opcode {
            op::NONE => req.ack(req.data.clone()),
            op::TERMINATE_SESSION => match self.session(req, &who) {
                Some(_) => {
                    self.close(req.session);
                    req.ack(Vec::new())
                }
                None => req.nak(Nak::InvalidSession, 0),
            },
            op::RESET_SESSIONS => {
                self.sessions.clear();
                req.ack(Vec::new())
            }
            op::LIST_DIRECTORY | op::LIST_DIRECTORY_WITH_TIME => self.list(req, &path),
            op::OPEN_FILE_RO => {
                if Server::wants_params(req) {
                    let bytes = params.unwrap_or_default();
                    let n = bytes.len() as u64;
                    return Some(self.open_session(
                        req,
                        who,
                        Content::Memory(bytes),
                        n,
                        false,
                        now,
                    ));
                }
                match self.resolve(&path, false) {
                    Err(e) => req.nak(e, 0),
                    Ok(p) if p.is_dir() => req.nak(Nak::FailErrno, errno::EISDIR),
                    Ok(p) => match File::open(&p).and_then(|f| Ok((f.metadata()?.len(), f))) {
                        Ok((n, f)) => self.open_session(req, who, Content::File(f), n, false, now),
                        Err(e) => nak_of(req, &e),
                    },
                }
            }
            op::CREATE_FILE | op::OPEN_FILE_WO => match self.resolve(&path, true) {
                Err(e) => req.nak(e, 0),
                Ok(p) if p.is_dir() => req.nak(Nak::FailErrno, errno::EISDIR),
                Ok(p) => {
                    let truncate = req.opcode == op::CREATE_FILE;
                    let f = OpenOptions::new()
                        .write(true)
                        .read(true)
                        .create(true)
                        .truncate(truncate)
                        .open(&p)
                        .and_then(|f| Ok((f.metadata()?.len(), f)));
                    match f {
                        Ok((n, f)) => self.open_session(req, who, Content::File(f), n, true, now),
                        Err(e) => nak_of(req, &e),
                    }
                }
            },
            op::READ_FILE => {
                let Some(s) = self.session(req, &who) else {
                    return Some(req.nak(Nak::InvalidSession, 0));
                };
                s.last_used = now;
                if req.offset as u64 >= s.size {
                    return Some(req.nak(Nak::Eof, 0));
                }
                let want = if req.size == 0 {
                    DATA_LEN
                } else {
                    req.size as usize
                };
                let n = want
                    .min((s.size - req.offset as u64) as usize)
                    .min(DATA_LEN);
                let mut buf = vec![0u8; n];
                match s.content.read_at(&mut buf, req.offset as u64) {
                    Ok(0) => req.nak(Nak::Eof, 0),
                    Ok(k) => {
                        buf.truncate(k);
                        req.ack(buf)
                    }
                    Err(e) => nak_of(req, &e),
                }
            }
            op::BURST_READ_FILE => {
                let Some(s) = self.session(req, &who) else {
                    return Some(req.nak(Nak::InvalidSession, 0));
                };
                s.last_used = now;
                s.owner = who;
                s.burst = Some(Burst {
                    seq: req.seq.wrapping_add(1),
                    offset: req.offset as u64,
                    sent: 0,
                    chunk: if req.size == 0 {
                        DATA_LEN
                    } else {
                        (req.size as usize).min(DATA_LEN)
                    },
                });
                return None;
            }
            op::WRITE_FILE => {
                let Some(s) = self.session(req, &who) else {
                    return Some(req.nak(Nak::InvalidSession, 0));
                };
                s.last_used = now;
                if !s.writable {
                    return Some(req.nak(Nak::FileProtected, 0));
                }
                let Content::File(f) = &s.content else {
                    return Some(req.nak(Nak::FileProtected, 0));
                };
                if req.offset as u64 + req.data.len() as u64 > MAX_FILE_BYTES {
                    return Some(req.nak(Nak::FailErrno, errno::ENOSPC));
                }
                match f.write_all_at(&req.data, req.offset as u64) {
                    Ok(()) => {
                        s.size = s.size.max(req.offset as u64 + req.data.len() as u64);
                        req.ack((req.data.len() as u32).to_le_bytes().to_vec())
                    }
                    Err(e) => nak_of(req, &e),
                }
            }
            op::REMOVE_FILE => match self.resolve(&path, true) {
                Err(e) => req.nak(e, 0),
                Ok(p) if p.is_dir() => req.nak(Nak::FailErrno, errno::EISDIR),
                Ok(p) => {
                    fs::remove_file(&p).map_or_else(|e| nak_of(req, &e), |_| req.ack(Vec::new()))
                }
            },
            op::CREATE_DIRECTORY => match self.resolve(&path, true) {
                Err(e) => req.nak(e, 0),
                Ok(p) => {
                    fs::create_dir(&p).map_or_else(|e| nak_of(req, &e), |_| req.ack(Vec::new()))
                }
            },
            op::REMOVE_DIRECTORY => match self.resolve(&path, true) {
                Err(e) => req.nak(e, 0),
                Ok(p) if p == self.root.join(WRITABLE) || p == self.root.join(LOG_DIR) => {
                    req.nak(Nak::FileProtected, 0)
                }
                Ok(p) => match fs::remove_dir(&p) {
                    Ok(()) => req.ack(Vec::new()),
                    Err(e) if e.kind() == io::ErrorKind::DirectoryNotEmpty => {
                        req.nak(Nak::FailErrno, errno::ENOTEMPTY)
                    }
                    Err(e) => nak_of(req, &e),
                },
            },
            op::TRUNCATE_FILE => match self.resolve(&path, true) {
                Err(e) => req.nak(e, 0),
                Ok(_) if req.offset as u64 > MAX_FILE_BYTES => {
                    req.nak(Nak::FailErrno, errno::ENOSPC)
                }
                Ok(p) if p.is_dir() => req.nak(Nak::FailErrno, errno::EISDIR),
                Ok(p) => OpenOptions::new()
                    .write(true)
                    .open(&p)
                    .and_then(|f| f.set_len(req.offset as u64))
                    .map_or_else(|e| nak_of(req, &e), |_| req.ack(Vec::new())),
            },
            op::RENAME => {
                let mut parts = req.data.split(|b| *b == 0);
                let old = parts
                    .next()
                    .map(|b| String::from_utf8_lossy(b).into_owned());
                let new = parts
                    .next()
                    .filter(|b| !b.is_empty())
                    .map(|b| String::from_utf8_lossy(b).into_owned());
                match (old, new) {
                    (Some(o), Some(n)) => match (self.resolve(&o, true), self.resolve(&n, true)) {
                        (Ok(o), Ok(n)) => fs::rename(&o, &n)
                            .map_or_else(|e| nak_of(req, &e), |_| req.ack(Vec::new())),
                        (Err(e), _) | (_, Err(e)) => req.nak(e, 0),
                    },
                    _ => req.nak(Nak::FailErrno, errno::EINVAL),
                }
            }
            op::CALC_FILE_CRC32 => {
                if Server::wants_params(req) {
                    let crc = proto::crc32(0, &params.unwrap_or_default());
                    return Some(req.ack(crc.to_le_bytes().to_vec()));
                }
                match self.resolve(&path, false) {
                    Err(e) => req.nak(e, 0),
                    Ok(p) if p.is_dir() => req.nak(Nak::FailErrno, errno::EISDIR),
                    Ok(p) => match file_crc(&p) {
                        Ok(c) => req.ack(c.to_le_bytes().to_vec()),
                        Err(e) => nak_of(req, &e),
                    },
                }
            }
            _ => req.nak(Nak::UnknownCommand, 0),
        };
        Some(r)
    }

    /// A directory listing from entry `req.offset`: `F<name>\t<size>`,
    /// `D<name>` and `S` (anything else) entries, NUL-terminated, as many as
    /// fit; with times (opcode 16) each also carries its mtime.
    fn list(&self, req: &Header, path: &str) -> Header {
        let p = match self.resolve(path, false) {
            Ok(p) => p,
            Err(e) => return req.nak(e, 0),
        };
        let rd = match fs::read_dir(&p) {
            Ok(rd) => rd,
            Err(e) => return nak_of(req, &e),
        };
        let mut entries: Vec<(String, Option<fs::Metadata>)> = rd
            .filter_map(|e| e.ok())
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    e.metadata().ok(),
                )
            })
            .collect();
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        let timed = req.opcode == op::LIST_DIRECTORY_WITH_TIME;
        let mut out = Vec::new();
        for (name, meta) in entries.iter().skip(req.offset as usize) {
            let mtime = |m: &fs::Metadata| {
                m.modified()
                    .ok()
                    .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                    .map_or(0, |d| d.as_secs())
            };
            let e = match meta {
                Some(m) if m.is_file() && timed => format!("F{name}\t{}\t{}", m.len(), mtime(m)),
                Some(m) if m.is_file() => format!("F{name}\t{}", m.len()),
                Some(m) if m.is_dir() && timed => format!("D{name}\t0\t{}", mtime(m)),
                Some(m) if m.is_dir() => format!("D{name}"),
                _ => "S".to_string(),
            };
            if out.len() + e.len() + 1 > DATA_LEN {
                break;
            }
            out.extend_from_slice(e.as_bytes());
            out.push(0);
        }
        if out.is_empty() {
            return req.nak(Nak::Eof, 0);
        }
        req.ack(out)
    }

    /// The next packets of every burst read in progress, at most `budget`:
    /// data ACKs, then a NAK EOF at the end of the file, or a packet marked
    /// `burst_complete` after [`BURST_BYTES`] (the client asks on).
    pub fn burst_tick(&mut self, now: Instant, budget: usize) -> Vec<(Requester, Header)> {
        self.expire(now);
        let mut out = Vec::new();
        for (id, s) in self.sessions.iter_mut() {
            let id = *id;
            while out.len() < budget {
                let Some(b) = s.burst.as_mut() else { break };
                let mut h = Header {
                    seq: b.seq,
                    session: id,
                    opcode: op::ACK,
                    size: 0,
                    req_opcode: op::BURST_READ_FILE,
                    burst_complete: 0,
                    offset: b.offset.min(u32::MAX as u64) as u32,
                    data: Vec::new(),
                };
                b.seq = b.seq.wrapping_add(1);
                if b.offset >= s.size {
                    h.opcode = op::NAK;
                    h.data = vec![Nak::Eof as u8];
                    h.burst_complete = 1;
                    s.burst = None;
                    out.push((s.owner, h));
                    break;
                }
                let n = b.chunk.min((s.size - b.offset) as usize);
                let mut buf = vec![0u8; n];
                match s.content.read_at(&mut buf, b.offset) {
                    Ok(k) if k > 0 => {
                        buf.truncate(k);
                        b.offset += k as u64;
                        b.sent += k;
                        h.size = k as u8;
                        h.data = buf;
                        if b.sent >= BURST_BYTES && b.offset < s.size {
                            h.burst_complete = 1;
                            s.burst = None;
                        }
                        s.last_used = now;
                        out.push((s.owner, h));
                    }
                    Ok(_) => {
                        // the file shrank under the reader: its end
                        h.opcode = op::NAK;
                        h.data = vec![Nak::Eof as u8];
                        h.burst_complete = 1;
                        s.burst = None;
                        out.push((s.owner, h));
                    }
                    Err(e) => {
                        h.opcode = op::NAK;
                        h.data = vec![Nak::FailErrno as u8, e.raw_os_error().unwrap_or(5) as u8];
                        s.burst = None;
                        out.push((s.owner, h));
                    }
                }
            }
        }
        for (_, h) in out.iter_mut() {
            h.size = h.data.len() as u8;
        }
        out
    }
}

/// PX4's CRC-32 of a file, read in pieces.
fn file_crc(p: &Path) -> io::Result<u32> {
    let f = File::open(p)?;
    let mut crc = 0;
    let mut buf = vec![0u8; 64 * 1024];
    let mut ofs = 0;
    loop {
        let n = f.read_at(&mut buf, ofs)?;
        if n == 0 {
            return Ok(crc);
        }
        crc = proto::crc32(crc, &buf[..n]);
        ofs += n as u64;
    }
}

#[cfg(test)]
mod tests;
