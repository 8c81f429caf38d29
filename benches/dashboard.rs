//! What the dashboard's stream costs the simulation: `cargo bench --bench
//! dashboard`. The real binary at the highest speed factor (1000) flies a
//! hover with no page, with `dashboard.max_clients` (8) pages reading the
//! stream, and with 8 pages that connected and stopped reading. Prints, per
//! case, the speed factor achieved (simulated seconds per wall second, read
//! from the dashboard's own state endpoint), the service's CPU use and what
//! each reading page received.

use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use mavlink::dialects::common::COMMAND_LONG_DATA;
use mavlink::MessageData;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const SPEED: f64 = 1000.0;
const PAGES: usize = 8;
const WINDOW: Duration = Duration::from_secs(4);
const ROUNDS: usize = 3;

struct Svc {
    child: Child,
    gcs: SocketAddr,
    web: SocketAddr,
}

impl Drop for Svc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start() -> Svc {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
        .args(["serve", "--log", "warn", "--speed", &SPEED.to_string()])
        .args(["--dashboard", "127.0.0.1:0"])
        .args(["--set", "service.gcs_bind=127.0.0.1:0"])
        .args(["--set", "service.api_bind=", "--set", "service.gcs_target="])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the service binary");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    let gcs = v["links"]["gcs"].as_str().unwrap().parse().unwrap();
    let web = v["dashboard"]
        .as_str()
        .unwrap()
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .parse()
        .unwrap();
    Svc { child, gcs, web }
}

fn command(cmd: u16, p: [f32; 7], seq: u8) -> Vec<u8> {
    let mut payload = Vec::new();
    for v in p {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    payload.extend_from_slice(&cmd.to_le_bytes());
    payload.extend_from_slice(&[1, 1, 0]);
    raw_v2_frame(
        seq,
        255,
        190,
        COMMAND_LONG_DATA::ID,
        &payload,
        COMMAND_LONG_DATA::EXTRA_CRC,
    )
}

/// Simulated time and armed state from the dashboard's state endpoint.
fn sim_state(web: SocketAddr) -> (f64, bool) {
    let mut s = TcpStream::connect(web).unwrap();
    write!(
        s,
        "GET /api/v/1/state HTTP/1.1\r\nHost: {web}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let body = out.split_once("\r\n\r\n").map(|(_, b)| b).unwrap_or("");
    let v: serde_json::Value = serde_json::from_str(body).unwrap_or_default();
    (v["t"].as_f64().unwrap_or(f64::NAN), v["armed"] == true)
}

fn cpu_ticks(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    f.get(11).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
        + f.get(12).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
}

/// Opens a stream; a reading page counts the bytes and events it gets.
fn page(
    web: SocketAddr,
    read: bool,
    stop: Arc<AtomicBool>,
    bytes: Arc<AtomicU64>,
    events: Arc<AtomicU64>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut s = TcpStream::connect(web).unwrap();
        write!(
            s,
            "GET /api/v/1/stream HTTP/1.1\r\nHost: {web}\r\nAccept: text/event-stream\r\n\r\n"
        )
        .unwrap();
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut buf = vec![0u8; 64 << 10];
        while !stop.load(Ordering::Relaxed) {
            if !read {
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
            if let Ok(n) = s.read(&mut buf) {
                if n == 0 {
                    return;
                }
                bytes.fetch_add(n as u64, Ordering::Relaxed);
                let ev = buf[..n].windows(7).filter(|w| w == b"event: ").count();
                events.fetch_add(ev as u64, Ordering::Relaxed);
            }
        }
    })
}

struct Case {
    speed: Vec<f64>,
    cpu: Vec<f64>,
    bytes_s: Vec<f64>,
    events_s: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        println!("dashboard: benchmark");
        return;
    }
    let svc = start();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.connect(svc.gcs).unwrap();
    let nan = f32::NAN;
    sock.send(&command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1))
        .unwrap();
    sock.send(&command(22, [nan, nan, nan, nan, nan, nan, 5.0], 2))
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let (_, armed) = sim_state(svc.web);
    println!("dashboard cost at speed {SPEED} (asked), vehicle armed: {armed}");
    let tick_s = 0.01; // USER_HZ = 100
    let names = ["no page", "8 pages reading", "8 pages stalled"];
    let mut cases: Vec<Case> = (0..3)
        .map(|_| Case {
            speed: vec![],
            cpu: vec![],
            bytes_s: vec![],
            events_s: vec![],
        })
        .collect();
    for _ in 0..ROUNDS {
        for (k, case) in cases.iter_mut().enumerate() {
            let stop = Arc::new(AtomicBool::new(false));
            let bytes = Arc::new(AtomicU64::new(0));
            let events = Arc::new(AtomicU64::new(0));
            let pages: Vec<_> = (0..if k == 0 { 0 } else { PAGES })
                .map(|_| page(svc.web, k == 1, stop.clone(), bytes.clone(), events.clone()))
                .collect();
            std::thread::sleep(Duration::from_millis(300));
            bytes.store(0, Ordering::Relaxed);
            events.store(0, Ordering::Relaxed);
            let (a, _) = sim_state(svc.web);
            let (c0, w0) = (cpu_ticks(svc.child.id()), Instant::now());
            std::thread::sleep(WINDOW);
            let (b, _) = sim_state(svc.web);
            let wall = w0.elapsed().as_secs_f64();
            let cpu = (cpu_ticks(svc.child.id()) - c0) as f64 * tick_s / wall;
            case.speed.push((b - a) / wall);
            case.cpu.push(cpu * 100.0);
            case.bytes_s
                .push(bytes.load(Ordering::Relaxed) as f64 / wall / PAGES as f64);
            case.events_s
                .push(events.load(Ordering::Relaxed) as f64 / wall / PAGES as f64);
            stop.store(true, Ordering::Relaxed);
            for p in pages {
                let _ = p.join();
            }
            // the stalled pages' places are freed when they close
            std::thread::sleep(Duration::from_millis(300));
        }
    }
    for (name, c) in names.iter().zip(cases.iter_mut()) {
        println!(
            "{name:<16}: speed achieved {:>7.1} (median of {ROUNDS}, {:.1}-{:.1}), service CPU {:>5.1} % of one core, per page {:>6.0} B/s, {:>5.1} events/s",
            median(&mut c.speed.clone()),
            c.speed.iter().cloned().fold(f64::INFINITY, f64::min),
            c.speed.iter().cloned().fold(0.0, f64::max),
            median(&mut c.cpu),
            median(&mut c.bytes_s),
            median(&mut c.events_s),
        );
    }
}
