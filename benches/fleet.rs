//! How many vehicles one process keeps at real time with telemetry on:
//! `cargo bench --bench fleet`. For each fleet size, the real binary runs
//! `serve --vehicles N` at speed 1; one client registers with every vehicle
//! (so each streams its full telemetry to it) and counts what arrives. It
//! prints the slowest vehicle's speed factor over 5 s, the service's CPU use
//! (user + system, in cores) and the telemetry rate; then the largest fleet
//! that held real time (>= 0.98) within one core.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn heartbeat() -> Vec<u8> {
    fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame(0, 255, 190, 0, &[0, 0, 0, 0, 6, 8, 0, 0, 3], 50)
}

fn cpu_ticks(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    f.get(11).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
        + f.get(12).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
}

/// (slowest speed factor, CPU in cores, telemetry frames per second)
fn measure(n: usize) -> (f64, f64, f64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
        .args([
            "serve",
            "--dashboard",
            "off",
            "--log",
            "warn",
            "--speed",
            "1",
            "--vehicles",
            &n.to_string(),
        ])
        .args([
            "--set",
            "service.gcs_bind=127.0.0.1:0",
            "--set",
            "service.api_bind=",
        ])
        .args(["--set", "service.gcs_target="])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the service binary");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    let addrs: Vec<SocketAddr> = match v["vehicles"].as_array() {
        Some(vs) => vs
            .iter()
            .map(|x| x["links"]["gcs"].as_str().unwrap().parse().unwrap())
            .collect(),
        None => vec![v["links"]["gcs"].as_str().unwrap().parse().unwrap()],
    };
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let _ = socket2::SockRef::from(&sock).set_recv_buffer_size(8 << 20);
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let rx = sock.try_clone().unwrap();
    let times: Arc<Mutex<HashMap<u8, u32>>> = Default::default();
    let frames = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let reader = {
        let (times, frames, stop) = (times.clone(), frames.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 4096];
            while !stop.load(Ordering::Relaxed) {
                if let Ok(k) = rx.recv(&mut buf) {
                    frames.fetch_add(1, Ordering::Relaxed);
                    // ATTITUDE (id 30): time_boot_ms of its sender
                    let f = &buf[..k];
                    if k > 14 && f[0] == 0xfd && f[7] == 30 && f[8] == 0 && f[9] == 0 {
                        let ms = u32::from_le_bytes([f[10], f[11], f[12], f[13]]);
                        times.lock().unwrap().insert(f[5], ms);
                    }
                }
            }
        })
    };
    let hello = |s: &UdpSocket| {
        for a in &addrs {
            let _ = s.send_to(&heartbeat(), a);
        }
    };
    hello(&sock);
    std::thread::sleep(Duration::from_millis(1500));
    hello(&sock);
    let pid = child.id();
    let (t0, c0, f0) = (
        Instant::now(),
        cpu_ticks(pid),
        frames.load(Ordering::Relaxed),
    );
    let s0 = times.lock().unwrap().clone();
    for _ in 0..5 {
        std::thread::sleep(Duration::from_secs(1));
        hello(&sock);
    }
    let wall = t0.elapsed().as_secs_f64();
    let (c1, f1) = (cpu_ticks(pid), frames.load(Ordering::Relaxed));
    let s1 = times.lock().unwrap().clone();
    stop.store(true, Ordering::Relaxed);
    let _ = reader.join();
    let _ = child.kill();
    let _ = child.wait();
    let slowest = s0
        .iter()
        .filter_map(|(id, a)| s1.get(id).map(|b| (*b as f64 - *a as f64) / 1000.0 / wall))
        .fold(f64::INFINITY, f64::min);
    let seen = s1.len();
    if seen < n {
        println!("fleet {n}: only {seen} vehicles' telemetry arrived");
    }
    (
        slowest,
        (c1 - c0) as f64 / 100.0 / wall,
        (f1 - f0) as f64 / wall,
    )
}

fn main() {
    let mut best = 0;
    for n in [1usize, 10, 50, 100, 150, 200, 250] {
        let (speed, cores, fps) = measure(n);
        println!(
            "fleet: {n:>3} vehicles  speed {speed:.3} (slowest vehicle)  CPU {:>5.1} % of one core  telemetry {fps:>7.0} frames/s",
            cores * 100.0
        );
        if speed >= 0.98 && cores <= 1.0 {
            best = n;
        }
    }
    println!("fleet: largest fleet held at real time within one core: {best} vehicles");
}
