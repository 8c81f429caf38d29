//! Shared by the UDP integration tests: start a service on loopback with
//! OS-chosen ports and talk to it with a small MAVLink client built on the
//! mavlink crate.
#![allow(deprecated, dead_code)]

use fuzzy_lqr_sitl::app::Service;
use fuzzy_lqr_sitl::config;
use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion, Message, MessageData};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

pub const SPEED: &str = "8";

pub async fn start(extra: &[&str]) -> Service {
    let mut sets: Vec<String> = vec![
        "service.gcs_bind=127.0.0.1:0".into(),
        "service.api_bind=127.0.0.1:0".into(),
        "service.gcs_target=".into(),
        "service.api_target=".into(),
        "service.payload_bind=127.0.0.1:0".into(),
        "service.payload_target=".into(),
        format!("service.speed={SPEED}"),
        "dashboard.bind=".into(),
        // a test bench: failure injection on (SYS_FAILURE_EN 1, as PX4
        // SITL's rcS sets it); the parameter's own tests switch it off
        "service.failure_injection=true".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let cfg = config::load(None, &sets).unwrap();
    SPEED_HINT.with(|s| s.set(cfg.service.speed));
    Service::start(cfg, None).await.unwrap()
}

thread_local! {
    /// The speed factor of the service this test thread started last: a
    /// client's waits are budgets of simulated time, `secs` x this.
    static SPEED_HINT: std::cell::Cell<f64> = const { std::cell::Cell::new(8.0) };
}

/// Simulated time of a frame that carries time_boot_ms first (ATTITUDE,
/// LOCAL_POSITION_NED, GLOBAL_POSITION_INT) [ms].
fn sim_ms(f: &Frame) -> Option<u32> {
    matches!(f.id, 30 | 32 | 33)
        .then(|| {
            f.payload
                .get(..4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        })
        .flatten()
}

pub fn gcs(svc: &Service) -> SocketAddr {
    svc.links.iter().find(|(n, _)| n == "gcs").unwrap().1
}

pub struct Client {
    pub sock: UdpSocket,
    pub to: SocketAddr,
    pub sysid: u8,
    pub compid: u8,
    pub seq: u8,
    pub buf: Vec<u8>,
    /// STATUSTEXTs seen while waiting for something else (events can
    /// overtake the ACK of the command that caused them)
    pub texts: std::collections::VecDeque<Frame>,
    /// speed factor of the service: `secs` of a wait at this speed is its
    /// budget of simulated time
    pub speed: f64,
}

/// A received frame: id, payload, and the typed message if the dialect parses it.
pub struct Frame {
    pub id: u32,
    pub payload: Vec<u8>,
    pub sys: u8,
    pub msg: Option<MavMessage>,
}

impl Client {
    pub async fn new(to: SocketAddr, sysid: u8, compid: u8) -> Client {
        // a receive buffer for seconds of telemetry: streams keep simulated
        // time, so at speed 8 a test that sleeps a wall second finds some
        // 800 datagrams queued, more than the default buffer holds (an ACK
        // behind them would be dropped); the kernel caps the size at
        // net.core.rmem_max
        let s = socket2::Socket::new(
            socket2::Domain::IPV4,
            socket2::Type::DGRAM,
            Some(socket2::Protocol::UDP),
        )
        .unwrap();
        let _ = s.set_recv_buffer_size(8 << 20);
        s.bind(&SocketAddr::from(([127, 0, 0, 1], 0)).into())
            .unwrap();
        s.set_nonblocking(true).unwrap();
        let sock = UdpSocket::from_std(s.into()).unwrap();
        let mut c = Client {
            sock,
            to,
            sysid,
            compid,
            seq: 0,
            buf: vec![0; 65536],
            texts: Default::default(),
            speed: SPEED_HINT.with(|s| s.get()),
        };
        c.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            ..Default::default()
        }))
        .await;
        c
    }

    pub async fn send(&mut self, m: &MavMessage) {
        let mut out = Vec::new();
        let h = MavHeader {
            system_id: self.sysid as u32,
            component_id: self.compid,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        mavlink::write_v2_msg(&mut out, h, m).unwrap();
        self.sock.send_to(&out, self.to).await.unwrap();
    }

    pub async fn send_raw(&mut self, bytes: &[u8]) {
        self.sock.send_to(bytes, self.to).await.unwrap();
    }

    pub async fn command(&mut self, cmd: u16, p: [f32; 7]) {
        let mut payload = Vec::with_capacity(33);
        for v in p {
            payload.extend_from_slice(&v.to_le_bytes());
        }
        payload.extend_from_slice(&cmd.to_le_bytes());
        payload.extend_from_slice(&[1, 1, 0]);
        let f = raw_v2_frame(
            self.seq,
            self.sysid,
            self.compid,
            COMMAND_LONG_DATA::ID,
            &payload,
            COMMAND_LONG_DATA::EXTRA_CRC,
        );
        self.seq = self.seq.wrapping_add(1);
        self.send_raw(&f).await;
    }

    pub async fn recv(&mut self, until: Instant) -> Vec<Frame> {
        let left = until.saturating_duration_since(Instant::now());
        let Ok(Ok((n, _))) = tokio::time::timeout(left, self.sock.recv_from(&mut self.buf)).await
        else {
            return Vec::new();
        };
        let mut r = mavlink::MavlinkReader::new(&self.buf[..n]);
        let mut v = Vec::new();
        while let Ok(raw) = r.read_any_raw_message::<MavMessage>() {
            let msg = MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload()).ok();
            v.push(Frame {
                id: raw.message_id(),
                payload: raw.payload().to_vec(),
                sys: raw.system_id() as u8,
                msg,
            });
        }
        v
    }

    /// Waits for a frame matching `f` for `secs` at the service's speed,
    /// counted in simulated time (the telemetry's time_boot_ms), so a busy
    /// machine that slows the simulation does not shorten the wait. Without
    /// telemetry to time it by, `secs` of wall time; never more than
    /// 10 x `secs` + 30 s of wall time.
    pub async fn wait(&mut self, secs: f64, f: impl Fn(&Frame) -> bool) -> Option<Frame> {
        if let Some(i) = self.texts.iter().position(&f) {
            return self.texts.remove(i);
        }
        let t0 = Instant::now();
        let guard = t0 + Duration::from_secs_f64(secs * 10.0 + 30.0);
        let budget_ms = secs * self.speed * 1000.0;
        let mut sim0: Option<u32> = None;
        loop {
            let now = Instant::now();
            let untimed = sim0.is_none() && now.duration_since(t0).as_secs_f64() >= secs;
            if now >= guard || untimed {
                return None;
            }
            let until = (now + Duration::from_millis(100)).min(guard);
            for fr in self.recv(until).await {
                if let Some(ms) = sim_ms(&fr) {
                    let s0 = *sim0.get_or_insert(ms);
                    if ms.saturating_sub(s0) as f64 > budget_ms {
                        return None;
                    }
                }
                if f(&fr) {
                    return Some(fr);
                }
                if fr.id == 253 {
                    self.texts.push_back(fr);
                    if self.texts.len() > 64 {
                        self.texts.pop_front();
                    }
                }
            }
        }
    }

    /// Sends a COMMAND_LONG and returns (result, ack target system, ack target component).
    pub async fn cmd(&mut self, cmd: u16, p: [f32; 7]) -> (u8, u8, u8) {
        self.command(cmd, p).await;
        let fr = self
            .wait(3.0, |f| {
                f.id == 77
                    && u16::from_le_bytes([f.payload[0], *f.payload.get(1).unwrap_or(&0)]) == cmd
            })
            .await
            .unwrap_or_else(|| panic!("no ACK for command {cmd}"));
        let mut p = fr.payload.clone();
        p.resize(10, 0);
        (p[2], p[8], p[9])
    }

    /// Waits for a heartbeat that satisfies `f` (older ones may still be
    /// queued): up to 300 of them, 300 simulated seconds (heartbeats are
    /// sent on the vehicle's clock: a return and landing from a survey's far
    /// end takes about a minute of it).
    pub async fn heartbeat_where(&mut self, f: impl Fn(&HEARTBEAT_DATA) -> bool) -> HEARTBEAT_DATA {
        for _ in 0..300 {
            let h = self.heartbeat().await;
            if f(&h) {
                return h;
            }
        }
        panic!("no matching heartbeat");
    }

    pub async fn heartbeat(&mut self) -> HEARTBEAT_DATA {
        match self.wait(3.0, |f| f.id == 0).await.and_then(|f| f.msg) {
            Some(MavMessage::HEARTBEAT(h)) => h,
            _ => panic!("no heartbeat"),
        }
    }

    /// The altitude of a position message sent after this call (drops what is queued).
    pub async fn fresh_altitude(&mut self) -> f64 {
        while self.sock.try_recv_from(&mut self.buf).is_ok() {}
        self.altitude().await
    }

    pub async fn altitude(&mut self) -> f64 {
        match self.wait(3.0, |f| f.id == 33).await.and_then(|f| f.msg) {
            Some(MavMessage::GLOBAL_POSITION_INT(g)) => g.relative_alt as f64 / 1000.0,
            _ => panic!("no GLOBAL_POSITION_INT"),
        }
    }

    /// Waits until the altitude is within `tol` of `target`: at most `secs`
    /// at the service's speed, in simulated time (with a wall-clock guard of
    /// 10 x `secs` + 30 s).
    pub async fn reach(&mut self, target: f64, tol: f64, secs: f64) -> f64 {
        let guard = Instant::now() + Duration::from_secs_f64(secs * 10.0 + 30.0);
        let budget_ms = secs * self.speed * 1000.0;
        let mut t0: Option<u32> = None;
        let mut last = f64::NAN;
        while Instant::now() < guard {
            let Some(fr) = self.wait(3.0, |f| f.id == 33).await else {
                continue;
            };
            let Some(MavMessage::GLOBAL_POSITION_INT(g)) = fr.msg else {
                continue;
            };
            last = g.relative_alt as f64 / 1000.0;
            if (last - target).abs() < tol {
                return last;
            }
            let s0 = *t0.get_or_insert(g.time_boot_ms);
            if g.time_boot_ms.saturating_sub(s0) as f64 > budget_ms {
                break;
            }
        }
        panic!(
            "altitude {last} did not reach {target} within {secs} s at speed {}",
            self.speed
        );
    }

    pub async fn statustext(&mut self, needle: &str, secs: f64) -> String {
        let fr = self
            .wait(secs, |f| {
                matches!(&f.msg, Some(MavMessage::STATUSTEXT(s)) if String::from_utf8_lossy(&s.text[..]).contains(needle))
            })
            .await
            .unwrap_or_else(|| panic!("no STATUSTEXT containing {needle:?}"));
        match fr.msg {
            Some(MavMessage::STATUSTEXT(s)) => String::from_utf8_lossy(&s.text[..])
                .trim_end_matches('\0')
                .to_string(),
            _ => unreachable!(),
        }
    }

    pub async fn landed_state(&mut self) -> MavLandedState {
        match self.wait(3.0, |f| f.id == 245).await.and_then(|f| f.msg) {
            Some(MavMessage::EXTENDED_SYS_STATE(e)) => e.landed_state,
            _ => panic!("no EXTENDED_SYS_STATE"),
        }
    }
}

pub const NAN: f32 = f32::NAN;
pub const ACCEPTED: u8 = 0;
pub const DENIED: u8 = 2;
pub const UNSUPPORTED: u8 = 3;

pub fn mission_item(
    seq: u16,
    cmd: u16,
    frame: u8,
    p1: f32,
    lat_e7: i32,
    lon_e7: i32,
    z: f32,
) -> Vec<u8> {
    let mut p = Vec::new();
    for v in [p1, 0.0, 0.0, NAN] {
        p.extend_from_slice(&v.to_le_bytes());
    }
    p.extend_from_slice(&lat_e7.to_le_bytes());
    p.extend_from_slice(&lon_e7.to_le_bytes());
    p.extend_from_slice(&z.to_le_bytes());
    p.extend_from_slice(&seq.to_le_bytes());
    p.extend_from_slice(&cmd.to_le_bytes());
    p.extend_from_slice(&[1, 1, frame, 0, 1, 0]);
    raw_v2_frame(
        seq as u8,
        255,
        190,
        MISSION_ITEM_INT_DATA::ID,
        &p,
        MISSION_ITEM_INT_DATA::EXTRA_CRC,
    )
}

/// Uploads items (answering each MISSION_REQUEST_INT) and returns the MISSION_ACK result.
pub async fn upload(c: &mut Client, items: &[Vec<u8>]) -> MavMissionResult {
    c.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: items.len() as u16,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }))
    .await;
    loop {
        let f = c
            .wait(3.0, |f| f.id == 51 || f.id == 47)
            .await
            .expect("mission request or ack");
        match f.msg {
            Some(MavMessage::MISSION_REQUEST_INT(r)) => {
                let it = items[r.seq as usize].clone();
                c.send_raw(&it).await;
            }
            Some(MavMessage::MISSION_ACK(a)) => return a.mavtype,
            _ => unreachable!(),
        }
    }
}

/// A MISSION_ITEM_INT of list `mission_type` (0 mission, 1 fence, 2 rally).
pub fn list_item(
    seq: u16,
    cmd: u16,
    p1: f32,
    lat_e7: i32,
    lon_e7: i32,
    mission_type: u8,
) -> Vec<u8> {
    let mut p = Vec::new();
    for v in [p1, 0.0, 0.0, 0.0] {
        p.extend_from_slice(&v.to_le_bytes());
    }
    p.extend_from_slice(&lat_e7.to_le_bytes());
    p.extend_from_slice(&lon_e7.to_le_bytes());
    p.extend_from_slice(&0f32.to_le_bytes());
    p.extend_from_slice(&seq.to_le_bytes());
    p.extend_from_slice(&cmd.to_le_bytes());
    p.extend_from_slice(&[1, 1, 0, 0, 1, mission_type]);
    raw_v2_frame(
        seq as u8,
        255,
        190,
        MISSION_ITEM_INT_DATA::ID,
        &p,
        MISSION_ITEM_INT_DATA::EXTRA_CRC,
    )
}

/// Uploads a list of `t`; every MISSION_REQUEST_INT must name `t`.
pub async fn upload_typed(
    c: &mut Client,
    items: &[Vec<u8>],
    t: MavMissionType,
) -> MavMissionResult {
    c.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: items.len() as u16,
        target_system: 1,
        target_component: 1,
        mission_type: t,
        opaque_id: 0,
    }))
    .await;
    loop {
        let f = c
            .wait(3.0, |f| f.id == 51 || f.id == 47)
            .await
            .expect("mission request or ack");
        match f.msg {
            Some(MavMessage::MISSION_REQUEST_INT(r)) => {
                assert_eq!(r.mission_type, t, "request for the wrong list");
                let it = items[r.seq as usize].clone();
                c.send_raw(&it).await;
            }
            Some(MavMessage::MISSION_ACK(a)) => {
                assert_eq!(a.mission_type, t, "ack for the wrong list");
                return a.mavtype;
            }
            _ => unreachable!(),
        }
    }
}
