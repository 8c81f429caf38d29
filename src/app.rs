//! The application: wires the simulation thread ([`crate::service`]) to
//! the MAVLink links ([`crate::mavlink`]), one UDP socket and thread each,
//! and runs until a signal. The only module that knows both.

use crate::config::Config;
use crate::control::fuzzy::N_PARAMS;
use crate::service::{spawn_sim, Clock, Sim, SimHandle, VehicleSpec};
use anyhow::{Context, Result};
use std::net::SocketAddr;
use tokio::sync::watch;

/// Receive buffer asked for on each link [bytes]; the kernel caps it at
/// `net.core.rmem_max`. A deep queue absorbs floods and bursts that the
/// default (about 200 kB, a few hundred datagrams) would drop.
pub const RECV_BUFFER_BYTES: usize = 4 << 20;

/// Binds a link's UDP socket (non-blocking) with a deep receive buffer.
fn bind_udp(addr: SocketAddr) -> Result<std::net::UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let s = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    if let Err(e) = s.set_recv_buffer_size(RECV_BUFFER_BYTES) {
        tracing::warn!(error = %e, "cannot enlarge the receive buffer");
    }
    s.set_nonblocking(true)?;
    s.bind(&addr.into())?;
    Ok(s.into())
}

/// A running service: the simulation and its links.
pub struct Service {
    /// the first vehicle
    pub sim: SimHandle,
    /// bound local address of each link of the first vehicle (ground
    /// station, API)
    pub links: Vec<(String, SocketAddr)>,
    /// every vehicle (the first included): its handle, system id and links
    pub vehicles: Vec<VehicleLinks>,
    /// where the dashboard listens (None: off, or its port was taken)
    pub dashboard: Option<SocketAddr>,
    dashboard_server: Option<crate::dashboard::Dashboard>,
    link_threads: Vec<std::thread::JoinHandle<()>>,
    stop: watch::Sender<bool>,
    core: Sim,
    /// temporary storage folders (no `state_dir`), removed at shutdown
    temp_dirs: Vec<std::path::PathBuf>,
}

/// One vehicle of a running service.
pub struct VehicleLinks {
    pub sim: SimHandle,
    pub system_id: u8,
    pub links: Vec<(String, SocketAddr)>,
}

/// Most vehicles one process flies (`serve --vehicles N`).
pub const MAX_VEHICLES: usize = 250;

fn shift_port(addr: &str, by: u8) -> Result<Option<SocketAddr>> {
    if addr.is_empty() {
        return Ok(None);
    }
    let mut a: SocketAddr = addr
        .parse()
        .with_context(|| format!("bad address {addr}"))?;
    if a.port() != 0 {
        a.set_port(a.port().saturating_add(by as u16));
    }
    Ok(Some(a))
}

/// The configuration of vehicle `i` of a fleet: PX4's multi-instance
/// scheme, instance + i (ports and system id shifted by it); its own seed
/// (`sensors.seed` + i) and, when there are several, flight-log folder.
fn fleet_member(cfg: &Config, i: usize, n: usize) -> Result<Config> {
    let mut c = cfg.clone();
    let inst = cfg.service.instance as usize + i;
    let last = cfg.service.system_id as usize + cfg.service.instance as usize + n - 1;
    anyhow::ensure!(
        last <= 255,
        "--vehicles {n}: the last vehicle's system id would be {last} (service.system_id {} + service.instance {} + {}), above 255",
        cfg.service.system_id,
        cfg.service.instance,
        n - 1
    );
    c.service.instance = inst as u8;
    // every vehicle its own noise, gusts and biases
    c.sensors.seed = cfg.sensors.seed.wrapping_add(i as u64);
    for (name, a) in [
        ("service.gcs_bind", &cfg.service.gcs_bind),
        ("service.api_bind", &cfg.service.api_bind),
        ("service.gcs_target", &cfg.service.gcs_target),
        ("service.api_target", &cfg.service.api_target),
    ] {
        if let Ok(sa) = a.parse::<SocketAddr>() {
            anyhow::ensure!(
                sa.port() == 0 || sa.port() as usize + inst <= 65_535,
                "--vehicles {n}: {name} port {} + instance {inst} is above 65535",
                sa.port()
            );
        }
    }
    if n > 1 {
        if let Some(d) = &cfg.service.state_dir {
            c.service.state_dir = Some(
                std::path::Path::new(d)
                    .join(format!("vehicle{}", c.service.system_id as usize + inst))
                    .display()
                    .to_string(),
            );
        }
        if let Some(d) = &cfg.tlog.dir {
            c.tlog.dir = Some(
                std::path::Path::new(d)
                    .join(format!("vehicle{}", c.service.system_id as usize + inst))
                    .display()
                    .to_string(),
            );
        }
    }
    Ok(c)
}

impl Service {
    /// Binds the links and starts the simulation thread and link tasks.
    pub async fn start(cfg: Config, theta: Option<[f64; N_PARAMS]>) -> Result<Service> {
        Service::start_with(cfg, theta, 1, Clock::Wall).await
    }

    /// `vehicles` vehicles stepped in lockstep on one `clock` (PX4's
    /// multi-instance scheme: vehicle i is instance + i), each with its
    /// links; one vehicle's links have a thread each, a fleet's share one.
    pub async fn start_with(
        cfg: Config,
        theta: Option<[f64; N_PARAMS]>,
        vehicles: usize,
        clock: Clock,
    ) -> Result<Service> {
        anyhow::ensure!(
            (1..=MAX_VEHICLES).contains(&vehicles),
            "--vehicles {vehicles}: must be within 1-{MAX_VEHICLES}"
        );
        let members: Vec<Config> = (0..vehicles)
            .map(|i| fleet_member(&cfg, i, vehicles))
            .collect::<Result<_>>()?;
        let specs = members
            .iter()
            .map(|c| VehicleSpec {
                cfg: c.clone(),
                // validated: system_id + instance <= 255
                system_id: c.service.system_id.saturating_add(c.service.instance),
            })
            .collect::<Vec<_>>();
        let sysids: Vec<u8> = specs.iter().map(|s| s.system_id).collect();
        // saved state, from explicit state folders only (a temporary one
        // starts clean); a corrupt file is reported and set aside
        let saved: Vec<Option<crate::state::Saved>> = members
            .iter()
            .map(|c| {
                let d = c.service.state_dir.as_ref()?;
                match crate::state::load(std::path::Path::new(d)) {
                    Ok(s) => s,
                    Err(e) => {
                        tracing::warn!("{e}");
                        None
                    }
                }
            })
            .collect();
        let theta = match saved.first() {
            Some(Some(s)) if vehicles == 1 && members[0].service.persist_learning => s
                .theta
                .as_ref()
                .and_then(|t| <[f64; N_PARAMS]>::try_from(t.as_slice()).ok())
                .or(theta),
            _ => theta,
        };
        let core = spawn_sim(specs, theta, clock.clone())?;
        let (stop, stop_rx) = watch::channel(false);
        let mut link_threads = Vec::new();
        let mut temp_dirs = Vec::new();
        let mut group = Vec::new();
        let mut out = Vec::new();
        for (k, ((c, sim), sysid)) in members
            .iter()
            .zip(core.handles.iter())
            .zip(sysids)
            .enumerate()
        {
            let s = &c.service;
            let inst = s.instance;
            let tlog = match &c.tlog.dir {
                Some(d) => Some(std::sync::Arc::new(
                    crate::tlog::Tlog::open(&c.tlog)
                        .with_context(|| format!("cannot open the flight log folder {d}"))?,
                )),
                None => None,
            };
            if let Some(t) = &tlog {
                // flushes the log often enough that a kill loses at most
                // tlog::FLUSH_EVERY, and splits it at arming and disarming
                let (t, sim, mut stop) = (t.clone(), sim.clone(), stop_rx.clone());
                link_threads.push(std::thread::Builder::new().name("tlog".into()).spawn(
                    move || loop {
                        t.tick(sim.snapshot().armed);
                        if stop.has_changed().unwrap_or(true) && *stop.borrow_and_update() {
                            t.close();
                            return;
                        }
                        std::thread::sleep(crate::tlog::FLUSH_EVERY / 2);
                    },
                )?);
            }
            // the vehicle's storage: its FTP tree with the parameter
            // metadata (COMPONENT_METADATA points at it) and the logs
            let state = match &s.state_dir {
                Some(d) => std::path::PathBuf::from(d),
                None => {
                    let t = temp_state_dir(sysid);
                    temp_dirs.push(t.clone());
                    t
                }
            };
            let ftp_root = state.join("rootfs");
            let meta = crate::service::params::metadata(c)
                .map_err(|e| anyhow::anyhow!("parameter metadata: {e}"))?;
            let defaults: std::sync::Arc<Vec<(&'static str, f64)>> =
                std::sync::Arc::new(meta.iter().map(|m| (m.name, m.default)).collect());
            std::fs::create_dir_all(ftp_root.join(crate::mavlink::ftp::LOG_DIR))
                .and_then(|_| {
                    crate::mavlink::ftp_link::write_component_metadata(
                        &ftp_root,
                        &crate::service::params::px4_json(&meta),
                    )
                })
                .with_context(|| {
                    format!("cannot set up the vehicle's storage in {}", state.display())
                })?;
            let home = crate::mavlink::geo::Home {
                lat_deg: s.home_lat_deg,
                lon_deg: s.home_lon_deg,
                alt_m: s.home_alt_m,
            };
            if let Some(sv) = &saved[k] {
                let problems = crate::state::restore(sim, sv, home, s.max_alt_m).await;
                for p in &problems {
                    tracing::warn!(state = %state.display(), "not restored: {p}");
                }
                tracing::info!(
                    state = %state.display(),
                    params = sv.params.len(),
                    mission = sv.mission.len(),
                    fence = sv.fence.len(),
                    rally = sv.rally.len(),
                    "state restored"
                );
            }
            {
                // the saver: the state file follows every change
                let (sim, dir, defaults, learn, mut stop) = (
                    sim.clone(),
                    state.clone(),
                    defaults.clone(),
                    s.persist_learning,
                    stop_rx.clone(),
                );
                link_threads.push(std::thread::Builder::new().name("state".into()).spawn(
                    move || {
                        let mut last: Option<Vec<u8>> = None;
                        loop {
                            let params = sim.params.borrow().clone();
                            let st = crate::state::capture(&sim.snapshot(), &params, &defaults, learn);
                            if let Ok(b) = serde_json::to_vec_pretty(&st) {
                                if last.as_ref() != Some(&b) {
                                    match crate::state::write_atomic(&dir.join(crate::state::FILE), &b) {
                                        Ok(()) => last = Some(b),
                                        Err(e) => tracing::warn!(dir = %dir.display(), error = %e, "cannot save the state"),
                                    }
                                }
                            }
                            if stop.has_changed().unwrap_or(true) && *stop.borrow_and_update() {
                                return;
                            }
                            std::thread::sleep(crate::state::SAVE_EVERY);
                        }
                    },
                )?);
            }
            let ulog = match c.ulog.mode {
                crate::config::UlogMode::Off => None,
                _ => {
                    let u = crate::ulog::Ulog::new(
                        &ftp_root.join(crate::mavlink::ftp::LOG_DIR),
                        &c.ulog,
                        home,
                        defaults.clone(),
                    )
                    .context("cannot open the ULog folder")?;
                    Some(std::sync::Arc::new(u))
                }
            };
            if let Some(u) = &ulog {
                // records on simulated time: the simulation thread keeps a
                // snapshot every 1 / RECORD_HZ simulated seconds; each is
                // logged, with the parameters and the announcements since
                let (u, sim, mut stop) = (u.clone(), sim.clone(), stop_rx.clone());
                let mut events = sim.events.subscribe();
                sim.recorder.start();
                link_threads.push(std::thread::Builder::new().name("ulog".into()).spawn(
                    move || {
                        let mut dropped = 0;
                        // announcements wait for the next recorded snapshot
                        let mut texts = Vec::new();
                        loop {
                            while let Ok(e) = events.try_recv() {
                                texts.push((crate::ulog::severity(e.severity), e.text));
                            }
                            let params = sim.params.borrow().clone();
                            for s in sim.recorder.drain() {
                                u.tick(&s, &params, &texts);
                                texts.clear();
                            }
                            if sim.recorder.dropped() > dropped {
                                dropped = sim.recorder.dropped();
                                tracing::warn!(
                                    dropped,
                                    "the ULog logger fell behind: snapshots dropped"
                                );
                            }
                            if stop.has_changed().unwrap_or(true) && *stop.borrow_and_update() {
                                u.close();
                                return;
                            }
                            std::thread::sleep(std::time::Duration::from_millis(4));
                        }
                    },
                )?);
            }
            // the signing key SETUP_SIGNING stored, for every link (it wins
            // over the configured keys: it was set later)
            let key_slot = std::sync::Arc::new(crate::mavlink::signing::KeySlot::default());
            if let Some(k) = crate::mavlink::signing_setup::load_key(&state) {
                key_slot.set(Some(k));
                tracing::info!(state = %state.display(), "signing key from the state folder");
            }
            let mut links = Vec::new();
            // PX4 SITL starts every link with forwarding (-f)
            let router = crate::mavlink::forward::Router::new();
            let no_key: Option<String> = None;
            for (link_id, (name, bind, target, key)) in [
                ("gcs", &s.gcs_bind, &s.gcs_target, &s.signing.gcs_key_hex),
                ("api", &s.api_bind, &s.api_target, &s.signing.api_key_hex),
                ("payload", &s.payload_bind, &s.payload_target, &no_key),
            ]
            .into_iter()
            .enumerate()
            {
                let signing = key.as_deref().and_then(crate::config::parse_key).map(|k| {
                    crate::mavlink::signing::Signer::new(k, link_id as u8, s.signing.allow_unsigned)
                });
                let Some(bind) = shift_port(bind, inst)? else {
                    continue;
                };
                // PX4's multi-instance SITL: every instance's ground-station
                // link sends to the same port (14550, where one QGroundControl
                // sees the fleet); the API link to 14540 + i
                let target = shift_port(target, if name == "gcs" { 0 } else { inst })?;
                let sock = match bind_udp(bind) {
                    Ok(s) => s,
                    // PX4's onboard payload link is optional: another
                    // vehicle on this host may hold its port
                    Err(e) if name == "payload" => {
                        tracing::warn!(%bind, error = %e, "payload link not opened");
                        continue;
                    }
                    Err(e) => {
                        return Err(e).with_context(|| format!("cannot bind {name} link on {bind}"))
                    }
                };
                let local = sock.local_addr()?;
                links.push((name.to_string(), local));
                let lc = crate::mavlink::LinkConfig {
                    name,
                    default_target: target,
                    sysid,
                    compid: s.component_id,
                    home: crate::mavlink::geo::Home {
                        lat_deg: s.home_lat_deg,
                        lon_deg: s.home_lon_deg,
                        alt_m: s.home_alt_m,
                    },
                    max_alt_m: s.max_alt_m,
                    signing,
                    key_slot: key_slot.clone(),
                    link_id: link_id as u8,
                    allow_unsigned: s.signing.allow_unsigned,
                    command_sysids: s.command_sysids.clone(),
                    autopilot: s.autopilot,
                    tlog: tlog.clone(),
                    ulog: ulog.clone(),
                    lockstep: match &clock {
                        Clock::Lockstep(l) => Some(crate::mavlink::LinkLockstep::new(l)),
                        Clock::Wall => None,
                    },
                    ftp_root: Some(ftp_root.clone()),
                    param_defaults: defaults.clone(),
                    state_dir: Some(state.clone()),
                    persist_learning: s.persist_learning,
                    router: Some(router.clone()),
                };
                if vehicles == 1 {
                    link_threads.push(
                        crate::mavlink::Link::spawn_thread(sock, lc, sim.clone(), stop_rx.clone())
                            .with_context(|| format!("cannot start the {name} link thread"))?,
                    );
                } else {
                    group.push((sock, lc, sim.clone()));
                }
            }
            out.push(VehicleLinks {
                sim: sim.clone(),
                system_id: sysid,
                links,
            });
        }
        if !group.is_empty() {
            link_threads.push(
                crate::mavlink::Link::spawn_group(group, stop_rx.clone())
                    .context("cannot start the links thread")?,
            );
        }
        let dashboard_server = match shift_port(&cfg.dashboard.bind, cfg.service.instance)? {
            None => None,
            Some(addr) => {
                let fuzzy = crate::control::fuzzy::FuzzySystem::from_config(&cfg.fuzzy);
                let initial_theta = theta.unwrap_or(fuzzy.theta);
                let list = out
                    .iter()
                    .map(|v| crate::dashboard::DashVehicle {
                        system_id: v.system_id,
                        sim: v.sim.clone(),
                        fuzzy: fuzzy.clone(),
                        initial_theta,
                    })
                    .collect();
                // the vehicle flies without its viewer: a taken port is
                // reported, not fatal
                match crate::dashboard::spawn(addr, &cfg.dashboard, list, stop_rx.clone()) {
                    Ok(d) => Some(d),
                    Err(e) => {
                        tracing::warn!(
                            "dashboard off: {e:#} (set dashboard.bind or --dashboard ADDR, or --dashboard off)"
                        );
                        None
                    }
                }
            }
        };
        Ok(Service {
            sim: out[0].sim.clone(),
            links: out[0].links.clone(),
            dashboard: dashboard_server.as_ref().map(|d| d.addr),
            dashboard_server,
            vehicles: out,
            link_threads,
            stop,
            core,
            temp_dirs,
        })
    }

    /// Stops the link threads and the simulation thread.
    pub async fn shutdown(mut self) {
        let _ = self.stop.send(true);
        self.core.stop();
        let threads: Vec<_> = self.link_threads.drain(..).collect();
        let core = self.core;
        let dash = self.dashboard_server.take();
        let _ = tokio::task::spawn_blocking(move || {
            for th in threads {
                let _ = th.join();
            }
            if let Some(d) = dash {
                d.join();
            }
            core.join();
        })
        .await;
        for d in self.temp_dirs.drain(..) {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// A fresh temporary storage folder for a vehicle of this process.
fn temp_state_dir(sysid: u8) -> std::path::PathBuf {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "fuzzy-lqr-sitl-{}-{n}-sys{sysid}",
        std::process::id()
    ))
}

/// Runs the service until SIGINT or SIGTERM.
pub fn run_blocking(cfg: Config, theta: Option<[f64; N_PARAMS]>) -> Result<()> {
    // the links and the simulation have threads of their own: this runtime
    // only waits for signals
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let signals = Signals::register();
        let svc = Service::start_with(
            cfg.clone(),
            theta,
            cfg.service.vehicles as usize,
            Clock::Wall,
        )
        .await?;
        let links_of = |l: &[(String, SocketAddr)]| -> serde_json::Map<String, serde_json::Value> {
            l.iter()
                .map(|(n, a)| (n.clone(), serde_json::Value::String(a.to_string())))
                .collect()
        };
        // one machine-readable line so scripts can find OS-chosen ports
        let mut listening = serde_json::json!({
            "event": "listening",
            "links": links_of(&svc.links),
            "speed": cfg.service.speed
        });
        if let Some(d) = svc.dashboard {
            listening["dashboard"] = serde_json::Value::String(format!("http://{d}/"));
        }
        if svc.vehicles.len() > 1 {
            listening["vehicles"] = svc
                .vehicles
                .iter()
                .map(|v| serde_json::json!({"system_id": v.system_id, "links": links_of(&v.links)}))
                .collect();
        }
        println!("{listening}");
        // and, where asked (the image does), the same in a file for `health`
        if let Some(path) = std::env::var_os(LINKS_FILE_ENV) {
            if let Err(e) = std::fs::write(&path, listening.to_string()) {
                tracing::warn!(error = %e, path = ?path, "cannot write the links file");
            }
        }
        tracing::info!(?svc.links, dashboard = ?svc.dashboard, speed = cfg.service.speed, "fuzzy-lqr-sitl serving");
        signals.wait().await;
        tracing::info!("shutting down");
        svc.shutdown().await;
        Ok(())
    })
}

/// SIGINT, SIGTERM and SIGHUP, registered before the service announces
/// itself, so no signal can arrive while its default action would still
/// kill the process.
struct Signals {
    #[cfg(unix)]
    term: Option<tokio::signal::unix::Signal>,
    #[cfg(unix)]
    hup: Option<tokio::signal::unix::Signal>,
}

impl Signals {
    fn register() -> Signals {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            Signals {
                term: signal(SignalKind::terminate()).ok(),
                hup: signal(SignalKind::hangup()).ok(),
            }
        }
        #[cfg(not(unix))]
        Signals {}
    }

    /// Waits for SIGINT or SIGTERM. SIGHUP (a closed terminal, `kill -HUP`)
    /// is logged and ignored: the service has no configuration to reload
    /// while flying, and a hang-up must not end a flight.
    async fn wait(mut self) {
        #[cfg(unix)]
        loop {
            let term = async {
                match self.term.as_mut() {
                    Some(t) => {
                        t.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            };
            let hup = async {
                match self.hup.as_mut() {
                    Some(h) => {
                        h.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            };
            tokio::select! {
                _ = tokio::signal::ctrl_c() => return,
                _ = term => return,
                _ = hup => tracing::warn!("SIGHUP ignored (SIGINT or SIGTERM stop the service)"),
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// Environment variable naming a file where `serve` writes its bound links
/// (the `listening` line) and `health` reads them (the image sets it, so the
/// health check finds a service whatever ports it was given).
pub const LINKS_FILE_ENV: &str = "FLQR_LINKS_FILE";

/// Asks the service of `cfg` on this machine whether it answers: sends a
/// ground-station HEARTBEAT to its ground-station link (on loopback, port
/// shifted by the instance) and waits up to `timeout` for the vehicle's
/// HEARTBEAT. Returns the vehicle's system id. The container's health check.
/// With [`LINKS_FILE_ENV`] set and its file written, asks the links there.
pub fn health(cfg: &Config, timeout: std::time::Duration) -> Result<u8> {
    let s = &cfg.service;
    let from_file = std::env::var_os(LINKS_FILE_ENV)
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| {
            let l = &v["links"];
            l["gcs"]
                .as_str()
                .or(l["api"].as_str())?
                .parse::<SocketAddr>()
                .ok()
        });
    let bind = match from_file {
        Some(a) => a,
        None => shift_port(&s.gcs_bind, s.instance)?
            .or(shift_port(&s.api_bind, s.instance)?)
            .context("no link is configured (service.gcs_bind and service.api_bind are empty)")?,
    };
    let ip: std::net::IpAddr = if bind.ip().is_unspecified() {
        if bind.is_ipv4() {
            std::net::Ipv4Addr::LOCALHOST.into()
        } else {
            std::net::Ipv6Addr::LOCALHOST.into()
        }
    } else {
        bind.ip()
    };
    let to = SocketAddr::new(ip, bind.port());
    let local: SocketAddr = if to.is_ipv4() {
        "127.0.0.1:0".parse()?
    } else {
        "[::1]:0".parse()?
    };
    let sock = std::net::UdpSocket::bind(local)?;
    // HEARTBEAT: custom_mode 0, MAV_TYPE_ONBOARD_CONTROLLER (not a ground
    // station: the check must not keep the data-link-loss failsafe from
    // noticing a lost ground station), MAV_AUTOPILOT_INVALID, 0, 0, v3
    let hb = crate::mavlink::frame::raw_v2_frame(0, 255, 191, 0, &[0, 0, 0, 0, 18, 8, 0, 0, 3], 50);
    let end = std::time::Instant::now() + timeout;
    let mut buf = [0u8; 2048];
    sock.send_to(&hb, to)
        .with_context(|| format!("cannot send to {to}"))?;
    let mut last_send = std::time::Instant::now();
    loop {
        let now = std::time::Instant::now();
        if now >= end {
            anyhow::bail!(
                "no HEARTBEAT from {to} within {:.1} s",
                timeout.as_secs_f64()
            );
        }
        if now - last_send > std::time::Duration::from_millis(500) {
            let _ = sock.send_to(&hb, to);
            last_send = now;
        }
        sock.set_read_timeout(Some((end - now).min(std::time::Duration::from_millis(500))))?;
        let Ok((n, from)) = sock.recv_from(&mut buf) else {
            continue;
        };
        // a MAVLink 2 HEARTBEAT (message id 0) from the vehicle's address
        let f = &buf[..n];
        if from.port() == to.port() && n >= 12 && f[0] == 0xFD && f[7..10] == [0, 0, 0] {
            return Ok(f[5]);
        }
    }
}
