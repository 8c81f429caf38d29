//! MAVLink FTP requests as a client sends them: the bytes are a run of
//! 251-byte payloads decoded and served by one server over a scratch
//! sandbox (every opcode, any path, session, offset and size), with burst
//! packets drawn in between. Nothing may panic or leave the sandbox.
#![no_main]
use fuzzy_lqr_sitl::mavlink::ftp::{proto::Header, Requester, Server};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn sandbox() -> &'static std::path::Path {
    static D: OnceLock<std::path::PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("flqr-fuzz-ftp-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        d
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(mut s) = Server::new(sandbox()) else { return };
    let t0 = Instant::now();
    for (k, chunk) in data.chunks(251).take(32).enumerate() {
        let req = Header::decode(chunk);
        let who = Requester {
            addr: "127.0.0.1:14550".parse().unwrap(),
            sysid: chunk.first().copied().unwrap_or(1) & 3,
            compid: 190,
        };
        let now = t0 + Duration::from_secs(k as u64);
        let params = Server::wants_params(&req).then(Vec::new);
        if let Some(r) = s.handle(&req, who, now, params) {
            assert!(r.data.len() <= 239);
            let _ = r.encode();
        }
        for (_, h) in s.burst_tick(now, 8) {
            assert!(h.data.len() <= 239);
        }
    }
});
