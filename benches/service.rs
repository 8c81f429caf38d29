//! Service benchmarks against the real binary over loopback UDP:
//! `cargo bench --bench service`. Prints
//! 1. COMMAND_LONG -> COMMAND_ACK round trip (p50, p99, max) over N commands,
//! 2. the highest speed factor the service holds while streaming telemetry,
//! 3. CPU use of the service process at real time (speed 1) while flying,
//! 4. ingress: a same-link flood of commands at several offered rates, the
//!    share answered, and frames handled per CPU-second of the service.

use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use mavlink::dialects::common::COMMAND_LONG_DATA;
use mavlink::MessageData;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Svc {
    child: Child,
    gcs: SocketAddr,
}

impl Drop for Svc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start(speed: f64) -> Svc {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
        .args(["serve", "--log", "warn", "--speed", &speed.to_string()])
        .args(["--dashboard", "off"])
        .args([
            "--set",
            "service.gcs_bind=127.0.0.1:0",
            "--set",
            "service.api_bind=127.0.0.1:0",
        ])
        .args([
            "--set",
            "service.gcs_target=",
            "--set",
            "service.api_target=",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the service binary");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    let gcs = v["links"]["gcs"].as_str().unwrap().parse().unwrap();
    Svc { child, gcs }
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

fn heartbeat() -> Vec<u8> {
    raw_v2_frame(0, 255, 190, 0, &[0, 0, 0, 0, 6, 8, 0, 0, 3], 50)
}

/// Waits for an ACK of `cmd`; returns false on timeout.
fn wait_ack(sock: &UdpSocket, cmd: u16, buf: &mut [u8]) -> bool {
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        if let Ok(n) = sock.recv(buf) {
            // a datagram may carry one frame; ACK is msg id 77
            let f = &buf[..n];
            if n > 12 && f[0] == 0xfd && f[7] == 77 && f[8] == 0 && f[9] == 0 {
                let c = u16::from_le_bytes([f[10], *f.get(11).unwrap_or(&0)]);
                if c == cmd {
                    return true;
                }
            }
        }
    }
    false
}

/// time_boot_ms of the next fresh ATTITUDE (id 30), after draining what is queued.
fn sim_time_ms(sock: &UdpSocket, buf: &mut [u8]) -> Option<u32> {
    sock.set_nonblocking(true).ok()?;
    while sock.recv(buf).is_ok() {}
    sock.set_nonblocking(false).ok()?;
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        if let Ok(n) = sock.recv(buf) {
            let f = &buf[..n];
            if n > 14 && f[0] == 0xfd && f[7] == 30 && f[8] == 0 && f[9] == 0 {
                return Some(u32::from_le_bytes([f[10], f[11], f[12], f[13]]));
            }
        }
    }
    None
}

fn cpu_ticks(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    // fields 14 and 15 (utime, stime) are at 11 and 12 after the ')'
    f.get(11).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
        + f.get(12).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
}

fn client(svc: &Svc) -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.connect(svc.gcs).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    // a ground-station heartbeat registers us for telemetry
    s.send(&heartbeat()).unwrap();
    s.send(&command(31000, [0.0; 7], 0)).unwrap();
    s
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        println!("service: benchmark");
        return;
    }
    let mut buf = vec![0u8; 4096];
    let n_cmds: usize = std::env::var("FLQR_BENCH_CMDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);

    // 1. round trip, vehicle flying at real time with telemetry streaming
    {
        let svc = start(1.0);
        let sock = client(&svc);
        std::thread::sleep(Duration::from_millis(300));
        assert!(wait_ack(&sock, 31000, &mut buf));
        let nan = f32::NAN;
        sock.send(&command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1))
            .unwrap();
        assert!(wait_ack(&sock, 400, &mut buf));
        sock.send(&command(22, [nan, nan, nan, nan, nan, nan, 2.0], 2))
            .unwrap();
        assert!(wait_ack(&sock, 22, &mut buf));
        let mut rtt = Vec::with_capacity(n_cmds);
        for i in 0..n_cmds {
            // DO_SET_MODE hold: goes through the simulation thread and back
            let f = command(176, [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0], i as u8);
            let t0 = Instant::now();
            sock.send(&f).unwrap();
            if wait_ack(&sock, 176, &mut buf) {
                rtt.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        rtt.sort_by(f64::total_cmp);
        let q = |p: f64| rtt[((rtt.len() as f64 - 1.0) * p).round() as usize];
        println!(
            "command_ack_round_trip: n={} p50={:.0} us p99={:.0} us max={:.0} us (DO_SET_MODE, flying, telemetry on)",
            rtt.len(),
            q(0.5),
            q(0.99),
            rtt[rtt.len() - 1]
        );
    }

    // 2. highest speed factor held: ask for far more than the CPU can give
    for asked in [50.0, 200.0, 500.0, 1000.0] {
        let svc = start(asked);
        let sock = client(&svc);
        let nan = f32::NAN;
        sock.send(&command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1))
            .unwrap();
        sock.send(&command(22, [nan, nan, nan, nan, nan, nan, 5.0], 2))
            .unwrap();
        std::thread::sleep(Duration::from_millis(500));
        let (Some(a), t0) = (sim_time_ms(&sock, &mut buf), Instant::now()) else {
            println!("speed {asked}: no telemetry");
            continue;
        };
        std::thread::sleep(Duration::from_secs(3));
        let Some(b) = sim_time_ms(&sock, &mut buf) else {
            println!("speed {asked}: no telemetry");
            continue;
        };
        let achieved = (b - a) as f64 / 1000.0 / t0.elapsed().as_secs_f64();
        println!(
            "speed_factor: asked {asked:>6} achieved {achieved:>7.1} (flying, telemetry streaming)"
        );
    }

    // 3. CPU at real time while hovering with one client receiving telemetry
    {
        let svc = start(1.0);
        let sock = client(&svc);
        let nan = f32::NAN;
        sock.send(&command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1))
            .unwrap();
        sock.send(&command(22, [nan, nan, nan, nan, nan, nan, 3.0], 2))
            .unwrap();
        std::thread::sleep(Duration::from_secs(2));
        let pid = svc.child.id();
        let hz = 100.0; // USER_HZ on Linux
        let c0 = cpu_ticks(pid);
        let t0 = Instant::now();
        let until = t0 + Duration::from_secs(10);
        while Instant::now() < until {
            let _ = sock.recv(&mut buf);
        }
        let c1 = cpu_ticks(pid);
        let pct = (c1 - c0) as f64 / hz / t0.elapsed().as_secs_f64() * 100.0;
        println!("cpu_at_real_time: {pct:.1} % of one core (10 s hover, 1 kHz physics, telemetry to one client)");
    }

    // 4. ingress: one sender floods the link with commands (an unknown id,
    // answered UNSUPPORTED without the simulation thread); count the ACKs
    for rate in [20_000.0f64, 50_000.0, 100_000.0, f64::INFINITY] {
        let svc = start(1.0);
        let pid = svc.child.id();
        let n: usize = 200_000;
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        tx.connect(svc.gcs).unwrap();
        let rx = tx.try_clone().unwrap();
        // a deep client queue, so the count measures the service, not us
        let _ = socket2::SockRef::from(&rx).set_recv_buffer_size(4 << 20);
        rx.set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let counter = std::thread::spawn(move || {
            let mut buf = vec![0u8; 2048];
            let mut acks = 0usize;
            while let Ok(k) = rx.recv(&mut buf) {
                if k > 12 && buf[7] == 77 && buf[8] == 0 && buf[9] == 0 {
                    acks += 1;
                }
            }
            acks
        });
        let frame = command(31000, [0.0; 7], 0);
        let c0 = cpu_ticks(pid);
        let t0 = Instant::now();
        for i in 0..n {
            if rate.is_finite() {
                let due = Duration::from_secs_f64(i as f64 / rate);
                while t0.elapsed() < due {
                    std::hint::spin_loop();
                }
            }
            let _ = tx.send(&frame);
        }
        let secs = t0.elapsed().as_secs_f64();
        let acks = counter.join().unwrap();
        let cpu_s = (cpu_ticks(pid) - c0) as f64 / 100.0;
        println!(
            "ingress: offered {:>7.0}/s for {n} datagrams: answered {:>5.1} % ({acks}), service CPU {cpu_s:.2} s -> {:.0} frames per CPU-second",
            n as f64 / secs,
            100.0 * acks as f64 / n as f64,
            acks as f64 / cpu_s.max(0.01)
        );
    }
}
