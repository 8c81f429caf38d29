//! The live web view of `serve`: an HTTP server on its own thread that
//! streams the simulation's snapshots to a page embedded in the binary
//! (server-sent events), and takes the page's controls through the same
//! request path as MAVLink (INJECT_FAILURE's fault request, PARAM_SET of
//! FLQR_LEARN, FLQR_RESET and FLQR_MODE), so ground stations see the same
//! STATUSTEXT and PARAM_VALUE.
//!
//! Routes:
//! - `GET /` the page (`/app.js`, `/style.css`); `/?v=ID` opens vehicle ID
//! - `GET /api/vehicles` the vehicles flown
//! - `GET /api/v/ID/stream` the event stream ([`messages`])
//! - `GET /api/v/ID/state` one `state` message
//! - `GET /api/v/ID/mf_learned.json` the current membership functions,
//!   loadable with `controller.mf_file`
//! - `POST /api/v/ID/command` a control (JSON, see [`Control`])
//!
//! The simulation never waits for a page: the stream reads the latest
//! snapshot (a `watch` channel) at `dashboard.rate_hz`, so a page that
//! reads slowly gets fewer, fresher samples and one that stops reading is
//! cut off by the kernel ([`STALL_TIMEOUT`]). Connections are bounded
//! ([`max_connections`]) and so are streams (`dashboard.max_clients`).

pub mod messages;

use crate::config::DashboardConfig;
use crate::control::fuzzy::{FuzzySystem, N_PARAMS};
use crate::service::SimHandle;
use anyhow::{Context, Result};
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::convert::Infallible;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context as TaskContext, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::sync::{broadcast, watch, OwnedSemaphorePermit, Semaphore};

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// A connection that has neither taken nor sent a byte for this long is
/// closed (a stream sends at least a keep-alive every 5 s): a vanished or
/// frozen page frees its stream, and an idle or half-sent request its
/// connection. The kernel enforces the same on unacknowledged data
/// (TCP_USER_TIMEOUT).
pub const STALL_TIMEOUT: Duration = Duration::from_secs(10);
/// Send buffer of each connection [bytes]: small, so a page that stops
/// reading is noticed within seconds.
const SEND_BUFFER_BYTES: usize = 64 << 10;
/// Largest request body [bytes] (a control is a few dozen).
const MAX_BODY_BYTES: usize = 4096;
/// Shortest time between two `surface` messages of a stream.
const SURFACE_EVERY: Duration = Duration::from_millis(500);

/// TCP connections served at once: the streams, and as many again for
/// page loads and controls.
pub fn max_connections(cfg: &DashboardConfig) -> usize {
    2 * cfg.max_clients as usize + 8
}

/// One vehicle as the dashboard knows it.
#[derive(Clone)]
pub struct DashVehicle {
    pub system_id: u8,
    pub sim: SimHandle,
    /// the rule base and input ranges (the MFs come with each snapshot)
    pub fuzzy: FuzzySystem,
    /// the MFs the vehicle started with (what FLQR_RESET restores)
    pub initial_theta: [f64; N_PARAMS],
}

struct Shared {
    vehicles: Vec<DashVehicle>,
    rate_hz: f64,
    streams: Arc<Semaphore>,
    max_clients: u32,
}

/// The running dashboard.
pub struct Dashboard {
    pub addr: SocketAddr,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Dashboard {
    /// Waits for the server thread (after the stop signal).
    pub fn join(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Binds `addr` and serves the dashboard of `vehicles` on a thread of its
/// own until `stop` turns true.
pub fn spawn(
    addr: SocketAddr,
    cfg: &DashboardConfig,
    vehicles: Vec<DashVehicle>,
    stop: watch::Receiver<bool>,
) -> Result<Dashboard> {
    let std_listener = std::net::TcpListener::bind(addr)
        .with_context(|| format!("cannot bind the dashboard on {addr}"))?;
    std_listener.set_nonblocking(true)?;
    let local = std_listener.local_addr()?;
    let shared = Arc::new(Shared {
        vehicles,
        rate_hz: cfg.rate_hz,
        streams: Arc::new(Semaphore::new(cfg.max_clients as usize)),
        max_clients: cfg.max_clients,
    });
    let conns = Arc::new(Semaphore::new(max_connections(cfg)));
    let thread = std::thread::Builder::new()
        .name("dashboard".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    tracing::error!(error = %e, "dashboard runtime");
                    return;
                }
            };
            rt.block_on(async move {
                let listener = match tokio::net::TcpListener::from_std(std_listener) {
                    Ok(l) => l,
                    Err(e) => {
                        tracing::error!(error = %e, "dashboard listener");
                        return;
                    }
                };
                let app = router(shared);
                let served = axum::serve(
                    Bounded {
                        inner: listener,
                        conns,
                    },
                    app,
                )
                .with_graceful_shutdown(stopped(stop.clone()));
                // streams never end by themselves: once stopped, the
                // server has a moment to finish answers, then the runtime
                // drops what is left
                tokio::select! {
                    _ = served => {}
                    _ = async {
                        stopped(stop).await;
                        tokio::time::sleep(Duration::from_millis(300)).await;
                    } => {}
                }
            });
        })
        .context("cannot start the dashboard thread")?;
    Ok(Dashboard {
        addr: local,
        thread: Some(thread),
    })
}

/// Resolves once `stop` turns true (or its sender is gone).
async fn stopped(mut stop: watch::Receiver<bool>) {
    while !*stop.borrow_and_update() {
        if stop.changed().await.is_err() {
            return;
        }
    }
}

fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/app.js", get(app_js))
        .route("/style.css", get(style_css))
        .route("/api/vehicles", get(vehicles))
        .route("/api/v/{id}/stream", get(stream))
        .route("/api/v/{id}/state", get(state_once))
        .route("/api/v/{id}/mf_learned.json", get(mf_learned))
        .route("/api/v/{id}/command", post(command))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such page") })
        .layer(axum::extract::DefaultBodyLimit::max(MAX_BODY_BYTES))
        .with_state(shared)
}

fn error(code: StatusCode, msg: impl Into<String>) -> Response {
    (code, axum::Json(json!({"ok": false, "error": msg.into()}))).into_response()
}

fn typed(ct: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(ct)),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        body,
    )
        .into_response()
}

async fn index() -> Response {
    typed("text/html; charset=utf-8", INDEX_HTML)
}

async fn app_js() -> Response {
    typed("text/javascript; charset=utf-8", APP_JS)
}

async fn style_css() -> Response {
    typed("text/css; charset=utf-8", STYLE_CSS)
}

fn vehicle<'a>(sh: &'a Shared, id: &str) -> Result<&'a DashVehicle, Response> {
    let n: u8 = id.parse().map_err(|_| {
        error(
            StatusCode::NOT_FOUND,
            format!("vehicle {id:?}: not a system id"),
        )
    })?;
    sh.vehicles
        .iter()
        .find(|v| v.system_id == n)
        .ok_or_else(|| {
            error(
                StatusCode::NOT_FOUND,
                format!("no vehicle with system id {n}"),
            )
        })
}

async fn vehicles(State(sh): State<Arc<Shared>>) -> Response {
    let list: Vec<Value> = sh
        .vehicles
        .iter()
        .map(|v| {
            let s = v.sim.snapshot();
            json!({
                "system_id": v.system_id,
                "mode": messages::mode_name(s.mode),
                "armed": s.armed,
                "altitude_m": s.pos[2],
                "t": s.time_s,
            })
        })
        .collect();
    axum::Json(json!({ "vehicles": list, "max_clients": sh.max_clients })).into_response()
}

async fn state_once(State(sh): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    match vehicle(&sh, &id) {
        Ok(v) => axum::Json(messages::state(&v.sim.snapshot())).into_response(),
        Err(r) => r,
    }
}

async fn mf_learned(State(sh): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    let v = match vehicle(&sh, &id) {
        Ok(v) => v,
        Err(r) => return r,
    };
    let body = serde_json::to_string_pretty(&crate::report::mf_json(&v.sim.snapshot().theta))
        .unwrap_or_default();
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            ),
            (
                header::CONTENT_DISPOSITION,
                HeaderValue::from_static("attachment; filename=\"mf_learned.json\""),
            ),
        ],
        body,
    )
        .into_response()
}

/// A control from the page.
#[derive(Debug, PartialEq)]
pub enum Control {
    /// a motor fault: motor 0 = all, 1-4 one; `fraction` of thrust lost
    /// (INJECT_FAILURE)
    Fault { motor: u8, fraction: f64 },
    /// the motor(s) healthy again
    ClearFault { motor: u8 },
    /// FLQR_LEARN
    Learning(bool),
    /// FLQR_RESET
    ResetMf,
    /// FLQR_MODE's value: 0 LQR, 1 fuzzy-LQR, 2 PX4, 3 INDI, 4 ArduCopter, 5 L1
    Controller(u8),
}

/// The controllers the page can choose, in FLQR_MODE's order.
pub const CONTROLLERS: [&str; 6] = ["lqr", "fuzzy_lqr", "px4", "indi", "ardupilot", "l1"];

/// Reads a control: `{"action": "fault", "motor": 0-4, "fraction": (0, 1]}`,
/// `{"action": "clear_fault", "motor": 0-4}`, `{"action": "learning", "on":
/// bool}`, `{"action": "reset_mf"}`, `{"action": "controller", "mode":
/// "lqr" | "fuzzy_lqr" | "px4" | "indi" | "ardupilot" | "l1"}`. The error names
/// the field and what it allows.
pub fn parse_control(body: &[u8]) -> Result<Control, String> {
    let v: Value = serde_json::from_slice(body).map_err(|e| format!("not JSON: {e}"))?;
    let action = v.get("action").and_then(Value::as_str).ok_or(
        "field `action`: missing; one of fault, clear_fault, learning, reset_mf, controller",
    )?;
    let motor = || -> Result<u8, String> {
        match v.get("motor") {
            None => Ok(0),
            Some(m) => m
                .as_u64()
                .filter(|m| *m <= 4)
                .map(|m| m as u8)
                .ok_or_else(|| format!("field `motor`: {m} is not 0 (all) or 1-4")),
        }
    };
    match action {
        "fault" => {
            let motor = motor()?;
            let fr = v.get("fraction").cloned().unwrap_or(Value::Null);
            let fraction = fr
                .as_f64()
                .filter(|x| x.is_finite() && *x > 0.0 && *x <= 1.0)
                .ok_or_else(|| format!("field `fraction`: {fr} is not in (0, 1]"))?;
            Ok(Control::Fault { motor, fraction })
        }
        "clear_fault" => Ok(Control::ClearFault { motor: motor()? }),
        "learning" => v
            .get("on")
            .and_then(Value::as_bool)
            .map(Control::Learning)
            .ok_or_else(|| "field `on`: must be true or false".to_string()),
        "reset_mf" => Ok(Control::ResetMf),
        "controller" => {
            let mode = v.get("mode").and_then(Value::as_str);
            CONTROLLERS
                .iter()
                .position(|c| Some(*c) == mode)
                .map(|i| Control::Controller(i as u8))
                .ok_or_else(|| {
                    format!(
                        "field `mode`: {} is not one of {}",
                        v.get("mode").cloned().unwrap_or(Value::Null),
                        CONTROLLERS.join(", ")
                    )
                })
        }
        other => Err(format!(
            "field `action`: {other:?} is not one of fault, clear_fault, learning, reset_mf, controller"
        )),
    }
}

/// A state-changing request must be JSON and, when a browser says where it
/// comes from, come from this page: no other site can drive the vehicle
/// through a visitor's browser (a cross-site form cannot send JSON, and a
/// cross-site script gets no CORS permission).
fn same_origin(h: &HeaderMap) -> Result<(), Response> {
    let json_ct = h
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.trim_start().starts_with("application/json"));
    if !json_ct {
        return Err(error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "a control must be sent as Content-Type: application/json",
        ));
    }
    if let Some(origin) = h.get(header::ORIGIN) {
        let host = h.get(header::HOST).and_then(|v| v.to_str().ok());
        let ok = match (origin.to_str().ok(), host) {
            (Some(o), Some(host)) => o == format!("http://{host}"),
            _ => false,
        };
        if !ok {
            return Err(error(
                StatusCode::FORBIDDEN,
                "controls are accepted from the dashboard's own page only",
            ));
        }
    }
    Ok(())
}

async fn command(
    State(sh): State<Arc<Shared>>,
    Path(id): Path<String>,
    headers: HeaderMap,
    body: Bytes,
) -> Response {
    let v = match vehicle(&sh, &id) {
        Ok(v) => v,
        Err(r) => return r,
    };
    if let Err(r) = same_origin(&headers) {
        return r;
    }
    let c = match parse_control(&body) {
        Ok(c) => c,
        Err(e) => return error(StatusCode::BAD_REQUEST, e),
    };
    tracing::info!(system_id = v.system_id, control = ?c, "dashboard control");
    let r: Result<String, String> = match c {
        Control::Fault { motor, fraction } => v
            .sim
            .fault(motor, Some(fraction))
            .await
            .map(|()| "fault injected".into())
            .map_err(|e| e.text().to_string()),
        Control::ClearFault { motor } => v
            .sim
            .fault(motor, Some(0.0))
            .await
            .map(|()| "fault cleared".into())
            .map_err(|e| e.text().to_string()),
        Control::Learning(on) => param(v, "FLQR_LEARN", on as u8 as f64).await,
        Control::ResetMf => param(v, "FLQR_RESET", 1.0).await,
        Control::Controller(m) => param(v, "FLQR_MODE", m as f64).await,
    };
    match r {
        Ok(text) => axum::Json(json!({"ok": true, "text": text})).into_response(),
        Err(e) => error(StatusCode::CONFLICT, e),
    }
}

async fn param(v: &DashVehicle, name: &str, value: f64) -> Result<String, String> {
    match v.sim.param_set(name, value).await {
        Ok(p) => Ok(format!("{} = {}", p.name, p.value)),
        Err(crate::service::params::ParamError::Refused(_, why)) => Err(why),
        Err(crate::service::params::ParamError::Unknown) => {
            Err("the simulation is busy; try again".into())
        }
    }
}

/// What one stream still has to send and where it reads from.
struct StreamState {
    v: DashVehicle,
    pending: VecDeque<Event>,
    tick: tokio::time::Interval,
    events: broadcast::Receiver<crate::sim::vehicle::Event>,
    last_theta: Option<[f64; N_PARAMS]>,
    last_surface: Option<Instant>,
    last_map: Option<(usize, usize, [u64; 3])>,
    /// frees the stream's place when the page goes
    _permit: OwnedSemaphorePermit,
}

fn sse(kind: &str, v: &Value) -> Event {
    Event::default().event(kind).data(v.to_string())
}

impl StreamState {
    /// The messages of one sample: the state, and the surface and map when
    /// they changed.
    fn sample(&mut self) {
        let s = self.v.sim.snapshot();
        self.pending.push_back(sse("state", &messages::state(&s)));
        let due = self
            .last_surface
            .is_none_or(|t| t.elapsed() >= SURFACE_EVERY);
        if due && self.last_theta != Some(s.theta) {
            self.pending
                .push_back(sse("surface", &messages::surface(&self.v.fuzzy, &s.theta)));
            self.last_theta = Some(s.theta);
            self.last_surface = Some(Instant::now());
        }
        let key = (
            Arc::as_ptr(&s.mission) as usize,
            Arc::as_ptr(&s.fence.zones) as usize,
            [
                s.home_xy[0].to_bits(),
                s.home_xy[1].to_bits(),
                s.fence.max_hor_m.to_bits(),
            ],
        );
        if self.last_map != Some(key) {
            self.pending.push_back(sse("map", &messages::map(&s)));
            self.last_map = Some(key);
        }
    }
}

async fn stream(State(sh): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    let v = match vehicle(&sh, &id) {
        Ok(v) => v.clone(),
        Err(r) => return r,
    };
    let Ok(permit) = sh.streams.clone().try_acquire_owned() else {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "{} pages are streaming already (dashboard.max_clients)",
                sh.max_clients
            ),
        );
    };
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / sh.rate_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut st = StreamState {
        events: v.sim.events.subscribe(),
        pending: VecDeque::new(),
        tick,
        last_theta: None,
        last_surface: None,
        last_map: None,
        _permit: permit,
        v,
    };
    st.pending.push_back(sse(
        "hello",
        &messages::hello(st.v.system_id, sh.rate_hz, &st.v.fuzzy, &st.v.initial_theta),
    ));
    let body = futures_util::stream::unfold(st, |mut st| async move {
        loop {
            if let Some(e) = st.pending.pop_front() {
                return Some((Ok::<Event, Infallible>(e), st));
            }
            tokio::select! {
                _ = st.tick.tick() => st.sample(),
                ev = st.events.recv() => match ev {
                    Ok(e) => {
                        let t = st.v.sim.snapshot().time_s;
                        st.pending.push_back(sse("status", &json!({
                            "t": t,
                            "severity": messages::severity_name(e.severity),
                            "text": e.text,
                        })));
                    }
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        st.pending.push_back(sse("status", &json!({
                            "t": st.v.sim.snapshot().time_s,
                            "severity": "warning",
                            "text": format!("dashboard: {n} messages were lost (the page read too slowly)"),
                        })));
                    }
                    Err(broadcast::error::RecvError::Closed) => return None,
                },
            }
        }
    });
    Sse::new(body)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
        .into_response()
}

/// The listener: at most a fixed number of connections at once (the next
/// waits in the kernel's queue), each with a small send buffer and the
/// stall timeout.
struct Bounded {
    inner: tokio::net::TcpListener,
    conns: Arc<Semaphore>,
}

/// A connection holding its place among the bounded ones, closed once it
/// has stalled for [`STALL_TIMEOUT`].
struct Counted {
    tcp: tokio::net::TcpStream,
    stall: Pin<Box<tokio::time::Sleep>>,
    _permit: OwnedSemaphorePermit,
}

impl Counted {
    fn progressed(&mut self) {
        self.stall
            .as_mut()
            .reset(tokio::time::Instant::now() + STALL_TIMEOUT);
    }

    /// While the socket is not ready: Err once the connection has stalled.
    fn check_stall(&mut self, cx: &mut TaskContext<'_>) -> Poll<std::io::Error> {
        match self.stall.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "dashboard connection stalled",
            )),
            Poll::Pending => Poll::Pending,
        }
    }
}

impl axum::serve::Listener for Bounded {
    type Io = Counted;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Counted, SocketAddr) {
        loop {
            let permit = match self.conns.clone().acquire_owned().await {
                Ok(p) => p,
                // never closed
                Err(_) => std::future::pending().await,
            };
            match self.inner.accept().await {
                Ok((tcp, addr)) => {
                    let sock = socket2::SockRef::from(&tcp);
                    let _ = sock.set_send_buffer_size(SEND_BUFFER_BYTES);
                    #[cfg(target_os = "linux")]
                    let _ = sock.set_tcp_user_timeout(Some(STALL_TIMEOUT));
                    let _ = tcp.set_nodelay(true);
                    return (
                        Counted {
                            tcp,
                            stall: Box::pin(tokio::time::sleep(STALL_TIMEOUT)),
                            _permit: permit,
                        },
                        addr,
                    );
                }
                Err(e) => {
                    // out of descriptors and the like: wait, then retry
                    tracing::warn!(error = %e, "dashboard accept");
                    drop(permit);
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    }

    fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.inner.local_addr()
    }
}

impl AsyncRead for Counted {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.tcp).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                if buf.filled().len() > before {
                    self.progressed();
                }
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => self.check_stall(cx).map(Err),
        }
    }
}

impl AsyncWrite for Counted {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        match Pin::new(&mut self.tcp).poll_write(cx, buf) {
            Poll::Ready(Ok(n)) => {
                self.progressed();
                Poll::Ready(Ok(n))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => self.check_stall(cx).map(Err),
        }
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_flush(cx)
    }

    fn poll_shutdown(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
    ) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_parse_and_errors_name_the_field() {
        assert_eq!(
            parse_control(br#"{"action":"fault","motor":2,"fraction":0.3}"#),
            Ok(Control::Fault {
                motor: 2,
                fraction: 0.3
            })
        );
        assert_eq!(
            parse_control(br#"{"action":"controller","mode":"lqr"}"#),
            Ok(Control::Controller(0))
        );
        // every controller FLQR_MODE names, in its order
        for (i, name) in CONTROLLERS.iter().enumerate() {
            let body = format!(r#"{{"action":"controller","mode":"{name}"}}"#);
            assert_eq!(
                parse_control(body.as_bytes()),
                Ok(Control::Controller(i as u8))
            );
        }
        for (body, field) in [
            (
                &br#"{"action":"fault","motor":5,"fraction":0.3}"#[..],
                "`motor`",
            ),
            (br#"{"action":"fault","fraction":1.5}"#, "`fraction`"),
            (br#"{"action":"fault","fraction":null}"#, "`fraction`"),
            (br#"{"action":"learning","on":"yes"}"#, "`on`"),
            (br#"{"action":"fly"}"#, "`action`"),
            (br#"{"mode":"lqr"}"#, "`action`"),
            (br#"{"action":"controller","mode":"pid"}"#, "`mode`"),
        ] {
            let e = parse_control(body).unwrap_err();
            assert!(e.contains(field), "{e}");
        }
        assert!(parse_control(b"\xff{").unwrap_err().starts_with("not JSON"));
    }
}
