//! The dashboard over real TCP: the page and its assets, the stream's
//! schema, the controls (through the same path as MAVLink: a ground station
//! on the UDP link sees their STATUSTEXT and PARAM_VALUE), and that stalled
//! or vanished pages neither hold the simulation back nor take more than
//! their bounded places. The simulation runs on a lockstep clock: every
//! wait is a number of simulated ticks.

mod common;

use fuzzy_lqr_sitl::app::Service;
use fuzzy_lqr_sitl::config::{self, Defaults};
use fuzzy_lqr_sitl::service::{Clock, Lockstep};
use mavlink::dialects::common::MavMessage;
use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

const TICK_TIMEOUT: Duration = Duration::from_secs(60);

async fn start(extra: &[&str]) -> (Service, Lockstep, SocketAddr) {
    let mut sets: Vec<String> = vec![
        "service.gcs_bind=127.0.0.1:0".into(),
        "service.api_bind=".into(),
        "service.payload_bind=".into(),
        "service.gcs_target=".into(),
        "dashboard.bind=127.0.0.1:0".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let cfg = config::load_with(Defaults::serve(), None, &sets).unwrap();
    let clock = Lockstep::new();
    let svc = Service::start_with(cfg, None, 1, Clock::Lockstep(clock.clone()))
        .await
        .unwrap();
    let addr = svc.dashboard.expect("dashboard bound");
    (svc, clock, addr)
}

/// Advances simulated time by `s` seconds (1 kHz ticks) off the runtime.
async fn advance(clock: &Lockstep, s: f64) {
    let c = clock.clone();
    let ok = tokio::task::spawn_blocking(move || c.advance((s * 1000.0) as u64, TICK_TIMEOUT))
        .await
        .unwrap();
    assert!(ok, "the simulation did not reach the advanced clock");
}

/// One HTTP/1.1 request; (status, content type, body).
fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[&str],
    body: &str,
) -> (u16, String, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let text = String::from_utf8_lossy(&out).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let ct = head
        .lines()
        .find_map(|l| l.strip_prefix("content-type: "))
        .unwrap_or("")
        .to_string();
    (status, ct, body.to_string())
}

fn post(addr: SocketAddr, body: &str) -> (u16, Value) {
    let (code, _, b) = http(
        addr,
        "POST",
        "/api/v/1/command",
        &["Content-Type: application/json"],
        body,
    );
    (code, serde_json::from_str(&b).unwrap_or(Value::Null))
}

/// Every frame the link has sent so far: after an advance of the lockstep
/// clock the links have sent all that is due, so this only reads the
/// socket until it is empty.
async fn sent(c: &mut common::Client) -> Vec<common::Frame> {
    let mut all = Vec::new();
    loop {
        let got = c.recv(Instant::now() + Duration::from_millis(300)).await;
        if got.is_empty() {
            return all;
        }
        all.extend(got);
    }
}

fn texts(f: &[common::Frame]) -> Vec<String> {
    f.iter()
        .filter_map(|f| match &f.msg {
            Some(MavMessage::STATUSTEXT(s)) => Some(
                String::from_utf8_lossy(&s.text[..])
                    .trim_end_matches('\0')
                    .to_string(),
            ),
            _ => None,
        })
        .collect()
}

/// The last PARAM_VALUE of `name` among `f`.
fn param(f: &[common::Frame], name: &str) -> Option<f64> {
    f.iter()
        .filter_map(|f| match &f.msg {
            Some(MavMessage::PARAM_VALUE(p)) if p.param_id.to_str().ok() == Some(name) => {
                Some(p.param_value as f64)
            }
            _ => None,
        })
        .next_back()
}

/// A reader of the event stream: (event name, JSON data).
struct Stream {
    r: BufReader<TcpStream>,
}

impl Stream {
    /// Opens the stream; Err(status) when refused.
    fn open(addr: SocketAddr) -> Result<Stream, u16> {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        write!(
            s,
            "GET /api/v/1/stream HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n"
        )
        .unwrap();
        let mut r = BufReader::new(s);
        let mut status = String::new();
        r.read_line(&mut status).unwrap();
        let code: u16 = status
            .split(' ')
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or(0);
        if code != 200 {
            return Err(code);
        }
        loop {
            let mut l = String::new();
            r.read_line(&mut l).unwrap();
            if l == "\r\n" || l.is_empty() {
                break;
            }
        }
        Ok(Stream { r })
    }

    /// The next event (chunked transfer framing lines are skipped).
    fn next(&mut self) -> (String, Value) {
        let (mut name, mut data) = (String::new(), String::new());
        loop {
            let mut l = String::new();
            if self.r.read_line(&mut l).unwrap() == 0 {
                panic!("stream ended");
            }
            let l = l.trim_end_matches(['\r', '\n']);
            if let Some(n) = l.strip_prefix("event: ") {
                name = n.to_string();
            } else if let Some(d) = l.strip_prefix("data: ") {
                data.push_str(d);
            } else if l.is_empty() && !name.is_empty() {
                return (name, serde_json::from_str(&data).unwrap());
            }
        }
    }

    /// The next event named `kind`.
    fn next_of(&mut self, kind: &str) -> Value {
        for _ in 0..10_000 {
            let (n, v) = self.next();
            if n == kind {
                return v;
            }
        }
        panic!("no {kind} event");
    }

    /// The first state at or after simulated time `t`.
    fn state_at(&mut self, t: f64) -> Value {
        loop {
            let s = self.next_of("state");
            if s["t"].as_f64().unwrap() >= t - 1e-9 {
                return s;
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_its_assets_are_served_from_the_binary() {
    let (svc, _clock, addr) = start(&[]).await;
    let (code, ct, body) = http(addr, "GET", "/", &[], "");
    assert_eq!(code, 200);
    assert!(ct.starts_with("text/html"), "{ct}");
    for id in [
        "p-alt",
        "p-gain",
        "p-mf",
        "p-surface",
        "p-pwm",
        "p-eff",
        "p-ekf",
        "p-map",
    ] {
        assert!(body.contains(&format!("<canvas id=\"{id}\"")), "no {id}");
    }
    // no CDN, nothing fetched from elsewhere
    assert!(!body.contains("http://") && !body.contains("https://"));
    let (code, ct, js) = http(addr, "GET", "/app.js", &[], "");
    assert_eq!(code, 200);
    assert!(ct.starts_with("text/javascript"));
    assert!(js.contains("EventSource") && !js.contains("https://"));
    let (code, ct, _) = http(addr, "GET", "/style.css", &[], "");
    assert_eq!((code, ct.starts_with("text/css")), (200, true));
    let (code, _, v) = http(addr, "GET", "/api/vehicles", &[], "");
    assert_eq!(code, 200);
    let v: Value = serde_json::from_str(&v).unwrap();
    assert_eq!(v["vehicles"][0]["system_id"], 1);
    assert_eq!(v["vehicles"].as_array().unwrap().len(), 1);
    let (code, _, e) = http(addr, "GET", "/api/v/7/state", &[], "");
    assert_eq!(code, 404);
    assert!(e.contains("no vehicle with system id 7"), "{e}");
    assert_eq!(http(addr, "GET", "/nowhere", &[], "").0, 404);
    assert_eq!(http(addr, "GET", "/api/v/x/state", &[], "").0, 404);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stream_follows_simulated_time_with_the_documented_schema() {
    let (svc, clock, addr) = start(&[]).await;
    let mut s = tokio::task::spawn_blocking(move || Stream::open(addr).unwrap())
        .await
        .unwrap();
    let (s, hello, first, surface, map) = tokio::task::spawn_blocking(move || {
        let (n, hello) = s.next();
        assert_eq!(n, "hello", "the first event");
        let first = s.next_of("state");
        let surface = s.next_of("surface");
        let map = s.next_of("map");
        (s, hello, first, surface, map)
    })
    .await
    .unwrap();
    assert_eq!(hello["schema"], "fuzzy-lqr-sitl/dashboard-v1");
    assert_eq!(hello["system_id"], 1);
    assert_eq!(hello["initial_theta"].as_array().unwrap().len(), 42);
    assert_eq!(hello["rules"].as_array().unwrap().len(), 5);
    assert_eq!(hello["e_range"][1].as_f64(), Some(4.0));
    for k in [
        "t",
        "armed",
        "mode",
        "landed",
        "controller",
        "learning",
        "pos",
        "setpoint_z",
        "z_m",
        "T",
        "k",
        "e",
        "e_dot",
        "eps",
        "cost",
        "ekf_updates",
        "pwm",
        "pwm_limits",
        "eff_true",
        "eff_hat",
        "theta",
        "battery",
        "home",
        "yaw",
    ] {
        assert!(first.get(k).is_some(), "state has no {k}: {first}");
    }
    assert_eq!(first["mode"], "Hold");
    assert_eq!(first["armed"], false);
    assert_eq!(first["theta"], hello["initial_theta"]);
    let lim = first["pwm_limits"].as_array().unwrap();
    assert!(lim[0].as_f64().unwrap() < lim[1].as_f64().unwrap());
    let grid = surface["T"].as_array().unwrap();
    assert_eq!(grid.len(), 25);
    assert!(grid
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .all(|t| (0.0..=1.0).contains(&t.as_f64().unwrap())));
    assert_eq!(map["home"][0].as_f64(), Some(0.0));
    // nothing moves until the clock does; then the stream shows the new time
    let t0 = first["t"].as_f64().unwrap();
    advance(&clock, 2.5).await;
    let (s, st) = tokio::task::spawn_blocking(move || {
        let mut s = s;
        let st = s.state_at(t0 + 2.5);
        (s, st)
    })
    .await
    .unwrap();
    assert!(
        (st["t"].as_f64().unwrap() - (t0 + 2.5)).abs() < 0.01,
        "{}",
        st["t"]
    );
    // a new fence limit is sent to the map
    svc.sim.param_set("GF_MAX_HOR_DIST", 50.0).await.unwrap();
    advance(&clock, 0.1).await;
    let map = tokio::task::spawn_blocking(move || {
        let mut s = s;
        s.next_of("map")
    })
    .await
    .unwrap();
    assert_eq!(map["fence"]["max_hor_m"].as_f64(), Some(50.0), "{map}");
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn controls_take_the_mavlink_path_and_bad_ones_are_refused_with_the_field() {
    let (svc, clock, addr) = start(&[]).await;
    let mut gcs = common::Client::new(svc.links[0].1, 255, 190).await;
    // the link sends to the ground station once it has read its heartbeat
    let mut known = false;
    for _ in 0..20 {
        advance(&clock, 0.5).await;
        if sent(&mut gcs).await.iter().any(|f| f.id == 0) {
            known = true;
            break;
        }
    }
    assert!(known, "the link never sent to the ground station");
    // failure injection is off by default (SYS_FAILURE_EN 0, PX4's):
    // refused with the parameter named, as INJECT_FAILURE is
    let (code, v) = post(addr, r#"{"action":"fault","motor":3,"fraction":0.25}"#);
    assert_eq!((code, v["ok"].as_bool()), (409, Some(false)), "{v}");
    assert!(
        v["error"].as_str().unwrap().contains("SYS_FAILURE_EN"),
        "{v}"
    );
    svc.sim.param_set("SYS_FAILURE_EN", 1.0).await.unwrap();
    // a fault on motor 3: the ground station sees the same STATUSTEXT as
    // after INJECT_FAILURE, and the parameter it moved
    let (code, v) = post(addr, r#"{"action":"fault","motor":3,"fraction":0.25}"#);
    assert_eq!((code, v["ok"].as_bool()), (200, Some(true)), "{v}");
    advance(&clock, 0.1).await;
    let got = sent(&mut gcs).await;
    let t = texts(&got).join(" | ");
    assert!(t.contains("Fault injected: motor 3 at 75 %"), "{t}");
    assert_eq!(param(&got, "SIM_MOT3_EFF"), Some(0.75));
    assert_eq!(
        param(&got, "SIM_MOT1_EFF"),
        None,
        "an unchanged parameter was announced"
    );
    let st =
        serde_json::from_str::<Value>(&http(addr, "GET", "/api/v/1/state", &[], "").2).unwrap();
    assert_eq!(st["eff_true"][2].as_f64(), Some(0.75));
    assert_eq!(st["eff_true"][0].as_f64(), Some(1.0));
    let (code, _) = post(addr, r#"{"action":"clear_fault","motor":3}"#);
    assert_eq!(code, 200);
    advance(&clock, 0.1).await;
    let got = sent(&mut gcs).await;
    assert!(texts(&got)
        .iter()
        .any(|t| t.contains("Fault cleared: motor 3")));
    assert_eq!(param(&got, "SIM_MOT3_EFF"), Some(1.0));
    // learning off, LQR: the parameters a ground station would set
    for (body, name, value) in [
        (r#"{"action":"learning","on":false}"#, "FLQR_LEARN", 0.0),
        (r#"{"action":"controller","mode":"lqr"}"#, "FLQR_MODE", 0.0),
    ] {
        let (code, v) = post(addr, body);
        assert_eq!(code, 200, "{v}");
        advance(&clock, 0.1).await;
        assert_eq!(param(&sent(&mut gcs).await, name), Some(value), "{name}");
    }
    let st =
        serde_json::from_str::<Value>(&http(addr, "GET", "/api/v/1/state", &[], "").2).unwrap();
    assert_eq!(
        (st["learning"].as_bool(), st["controller"].as_str()),
        (Some(false), Some("lqr"))
    );
    let (code, _) = post(addr, r#"{"action":"reset_mf"}"#);
    assert_eq!(code, 200);
    advance(&clock, 0.1).await;
    let got = sent(&mut gcs).await;
    assert!(texts(&got)
        .iter()
        .any(|t| t.contains("membership functions reset")));
    // refusals: the field and what it allows; the vehicle goes on
    for (body, code, needle) in [
        (
            r#"{"action":"fault","motor":9,"fraction":0.2}"#,
            400,
            "`motor`",
        ),
        (
            r#"{"action":"fault","motor":1,"fraction":-1}"#,
            400,
            "`fraction`",
        ),
        (
            r#"{"action":"fault","motor":1,"fraction":"NaN"}"#,
            400,
            "`fraction`",
        ),
        (r#"{"action":"learning"}"#, 400, "`on`"),
        (r#"{"action":"self_destruct"}"#, 400, "`action`"),
        ("not json", 400, "not JSON"),
    ] {
        let (c, v) = post(addr, body);
        assert_eq!(c, code, "{body}: {v}");
        assert!(v["error"].as_str().unwrap().contains(needle), "{body}: {v}");
    }
    // a form post or another site's script may not drive the vehicle
    let (c, _, b) = http(
        addr,
        "POST",
        "/api/v/1/command",
        &["Content-Type: text/plain"],
        r#"{"action":"reset_mf"}"#,
    );
    assert_eq!(c, 415, "{b}");
    let (c, _, b) = http(
        addr,
        "POST",
        "/api/v/1/command",
        &[
            "Content-Type: application/json",
            "Origin: http://evil.example",
        ],
        r#"{"action":"fault","motor":0,"fraction":1}"#,
    );
    assert_eq!(c, 403, "{b}");
    // an oversized body is refused before it is read
    let big = format!(r#"{{"action":"reset_mf","pad":"{}"}}"#, "x".repeat(10_000));
    assert_eq!(post(addr, &big).0, 413);
    let st =
        serde_json::from_str::<Value>(&http(addr, "GET", "/api/v/1/state", &[], "").2).unwrap();
    assert_eq!(
        st["eff_true"][0].as_f64(),
        Some(1.0),
        "a refused fault changed nothing"
    );
    advance(&clock, 1.0).await;
    // the learned MFs download as a file controller.mf_file loads
    let (code, ct, mf) = http(addr, "GET", "/api/v/1/mf_learned.json", &[], "");
    assert_eq!((code, ct.as_str()), (200, "application/json"));
    let dir = std::env::temp_dir().join(format!("flqr-dash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("mf_learned.json");
    std::fs::write(&p, mf).unwrap();
    let cfg = config::load(None, &[]).unwrap();
    let base = fuzzy_lqr_sitl::control::fuzzy::FuzzySystem::from_config(&cfg.fuzzy);
    fuzzy_lqr_sitl::report::read_mf_file(p.to_str().unwrap(), &base).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stalled_and_vanished_pages_never_hold_the_simulation_and_places_are_bounded() {
    let (svc, clock, addr) = start(&["dashboard.max_clients=3"]).await;
    // three pages that read their headers and then never read again
    let stalled: Vec<Stream> =
        tokio::task::spawn_blocking(move || (0..3).map(|_| Stream::open(addr).unwrap()).collect())
            .await
            .unwrap();
    // a fourth is refused, saying why
    let refused = tokio::task::spawn_blocking(move || Stream::open(addr).err())
        .await
        .unwrap();
    assert_eq!(refused, Some(503));
    let (_, _, why) = http(addr, "GET", "/api/v/1/stream", &[], "");
    assert!(why.contains("dashboard.max_clients"), "{why}");
    // the simulation runs 120 simulated seconds with the stalled pages
    // unread: their data waits in socket buffers, never in the simulation
    let end = Instant::now() + TICK_TIMEOUT;
    for _ in 0..12 {
        advance(&clock, 10.0).await;
    }
    assert!(Instant::now() < end);
    let st =
        serde_json::from_str::<Value>(&http(addr, "GET", "/api/v/1/state", &[], "").2).unwrap();
    assert!(st["t"].as_f64().unwrap() >= 120.0, "{}", st["t"]);
    // a page that goes away frees its place
    drop(stalled);
    let fresh = tokio::task::spawn_blocking(move || {
        let until = Instant::now() + Duration::from_secs(10);
        loop {
            match Stream::open(addr) {
                Ok(s) => return s,
                Err(503) if Instant::now() < until => std::thread::sleep(Duration::from_millis(50)),
                Err(c) => panic!("stream refused with {c} after the pages left"),
            }
        }
    })
    .await
    .unwrap();
    let st = tokio::task::spawn_blocking(move || {
        let mut f = fresh;
        f.next_of("state")
    })
    .await
    .unwrap();
    assert!(st["t"].as_f64().unwrap() >= 120.0);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_are_bounded_and_closed_so_a_page_gets_its_turn() {
    let (svc, _clock, addr) = start(&["dashboard.max_clients=2"]).await;
    let cfg = config::load(None, &["dashboard.max_clients=2".into()]).unwrap();
    let n = fuzzy_lqr_sitl::dashboard::max_connections(&cfg.dashboard);
    let (code, idle_closed) = tokio::task::spawn_blocking(move || {
        // every place taken by a connection that never sends a request
        let mut idle: Vec<TcpStream> = (0..n).map(|_| TcpStream::connect(addr).unwrap()).collect();
        // a page's request waits in the kernel's queue until the idle
        // ones are closed after the stall timeout, then it is answered
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(fuzzy_lqr_sitl::dashboard::STALL_TIMEOUT * 4))
            .unwrap();
        write!(
            s,
            "GET /api/vehicles HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut out = String::new();
        let _ = s.read_to_string(&mut out);
        let code = out
            .split(' ')
            .nth(1)
            .and_then(|c| c.parse::<u16>().ok())
            .unwrap_or(0);
        // the server closed the idle ones (a read sees the end, not a timeout)
        let closed = idle
            .iter_mut()
            .map(|c| {
                c.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
                match c.read(&mut [0u8; 16]) {
                    Ok(0) => true,
                    Err(e) => e.kind() == std::io::ErrorKind::ConnectionReset,
                    Ok(_) => false,
                }
            })
            .filter(|closed| *closed)
            .count();
        (code, closed)
    })
    .await
    .unwrap();
    assert_eq!(code, 200);
    assert_eq!(idle_closed, n);
    svc.shutdown().await;
}
