//! The clock seam: ten vehicles in one process on a lockstep clock that
#![allow(deprecated)] // PING: the echo that proves a heartbeat was read
//! the test advances, flown over real UDP through take-off, the paper's
//! 20 % motor fault and landing. Two runs give byte-identical telemetry,
//! and every assertion is on simulated time.

mod common;

use common::Client;
use fuzzy_lqr_sitl::app::Service;
use fuzzy_lqr_sitl::config::{self, Defaults};
use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use fuzzy_lqr_sitl::service::{Clock, Lockstep};
use mavlink::dialects::common::*;
use mavlink::{MavlinkVersion, Message, MessageData};
use std::time::{Duration, Instant};

const VEHICLES: usize = 10;
/// ticks (1 ms) per advance of the clock
const STEP: u64 = 10;

struct Fleet {
    svc: Service,
    clock: Lockstep,
    clients: Vec<Client>,
    /// every datagram each client received, in order
    record: Vec<Vec<u8>>,
    ping: u32,
}

fn frames(bytes: &[u8]) -> Vec<(u32, Vec<u8>)> {
    let mut r = mavlink::MavlinkReader::new(bytes);
    let mut v = Vec::new();
    while let Ok(raw) = r.read_any_raw_message::<MavMessage>() {
        v.push((raw.message_id(), raw.payload().to_vec()));
    }
    v
}

impl Fleet {
    async fn start(seed: u64) -> Fleet {
        let sets: Vec<String> = vec![
            "service.gcs_bind=127.0.0.1:0".into(),
            "service.api_bind=".into(),
            "service.payload_bind=".into(),
            "service.gcs_target=".into(),
            "dashboard.bind=".into(),
            "service.failure_injection=true".into(),
            format!("sensors.seed={seed}"),
        ];
        let cfg = config::load_with(Defaults::serve(), None, &sets).unwrap();
        let clock = Lockstep::new();
        let svc = Service::start_with(cfg, None, VEHICLES, Clock::Lockstep(clock.clone()))
            .await
            .unwrap();
        let mut clients = Vec::new();
        for v in &svc.vehicles {
            clients.push(Client::new(v.links[0].1, 255, 190).await);
        }
        let mut f = Fleet {
            svc,
            clock,
            clients,
            record: vec![Vec::new(); VEHICLES],
            ping: 0,
        };
        f.sync().await;
        f
    }

    /// Reads what has arrived into the record; returns its frames.
    fn drain(&mut self, i: usize) -> Vec<(u32, Vec<u8>)> {
        let mut out = Vec::new();
        let c = &mut self.clients[i];
        while let Ok((n, _)) = c.sock.try_recv_from(&mut c.buf) {
            self.record[i].extend_from_slice(&c.buf[..n]);
            out.extend(frames(&c.buf[..n]));
        }
        out
    }

    /// Waits (the clock stopped) until vehicle `i` answers with a frame
    /// matching `f`, recording everything.
    async fn answer(&mut self, i: usize, f: impl Fn(u32, &[u8]) -> bool) -> Vec<u8> {
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            let c = &mut self.clients[i];
            let left = end.saturating_duration_since(Instant::now());
            assert!(!left.is_zero(), "vehicle {i}: no answer");
            let Ok(Ok((n, _))) = tokio::time::timeout(left, c.sock.recv_from(&mut c.buf)).await
            else {
                continue;
            };
            self.record[i].extend_from_slice(&c.buf[..n]);
            let c = &self.clients[i];
            if let Some((_, p)) = frames(&c.buf[..n]).into_iter().find(|(id, p)| f(*id, p)) {
                return p;
            }
        }
    }

    /// A ground-station heartbeat to every vehicle, then a PING whose echo
    /// proves the heartbeat was read: the link's state is the same, run
    /// after run, when the clock moves on.
    async fn sync(&mut self) {
        self.ping += 1;
        let seq = self.ping;
        for i in 0..VEHICLES {
            let c = &mut self.clients[i];
            c.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_GCS,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                ..Default::default()
            }))
            .await;
            c.send(&MavMessage::PING(PING_DATA {
                time_usec: seq as u64,
                seq,
                target_system: 0,
                target_component: 0,
            }))
            .await;
        }
        for i in 0..VEHICLES {
            self.answer(i, |id, p| {
                id == PING_DATA::ID
                    && matches!(MavMessage::parse(MavlinkVersion::V2, id, p),
                        Ok(MavMessage::PING(m)) if m.seq == seq)
            })
            .await;
        }
    }

    /// Runs `secs` of simulated time; a heartbeat every simulated second.
    async fn run(&mut self, secs: f64) {
        let steps = (secs * 1000.0 / STEP as f64).round() as u64;
        for k in 1..=steps {
            assert!(
                self.clock.advance(STEP, Duration::from_secs(10)),
                "the fleet did not keep step"
            );
            for i in 0..VEHICLES {
                self.drain(i);
            }
            if (k * STEP).is_multiple_of(1000) {
                self.sync().await;
            }
        }
    }

    /// A command to every vehicle, each answered ACCEPTED.
    async fn command_all(&mut self, cmd: u16, p: [f32; 7]) {
        for i in 0..VEHICLES {
            let target = self.svc.vehicles[i].system_id;
            let mut payload = Vec::with_capacity(33);
            for v in p {
                payload.extend_from_slice(&v.to_le_bytes());
            }
            payload.extend_from_slice(&cmd.to_le_bytes());
            payload.extend_from_slice(&[target, 1, 0]);
            let c = &mut self.clients[i];
            let frame = raw_v2_frame(
                c.seq,
                255,
                190,
                COMMAND_LONG_DATA::ID,
                &payload,
                COMMAND_LONG_DATA::EXTRA_CRC,
            );
            c.seq = c.seq.wrapping_add(1);
            c.send_raw(&frame).await;
            let ack = self
                .answer(i, |id, p| {
                    id == COMMAND_ACK_DATA::ID && u16::from_le_bytes([p[0], p[1]]) == cmd
                })
                .await;
            assert_eq!(
                ack.get(2).copied().unwrap_or(0),
                0,
                "vehicle {i}: command {cmd} refused"
            );
        }
    }
}

/// The whole flight; returns each vehicle's received bytes.
/// Simulated time on the ground before the first command: the estimators
/// align (`ins::ALIGN_S`), and arming waits for them [ms].
const BOOT_MS: u32 = 2_500;

async fn flight(seed: u64) -> Vec<Vec<u8>> {
    let mut f = Fleet::start(seed).await;
    let nan = f32::NAN;
    // booted: the estimators have aligned, so arming is accepted
    f.run(BOOT_MS as f64 / 1000.0).await;
    f.command_all(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await;
    f.command_all(22, [nan, nan, nan, nan, nan, nan, 5.0]).await;
    f.run(10.0).await;
    // the paper's fault: every motor loses 20 %
    f.command_all(420, [101.0, 5.0, 0.0, 0.2, 0.0, 0.0, 0.0])
        .await;
    f.run(5.0).await;
    f.command_all(21, [nan; 7]).await;
    f.run(15.0).await;
    assert_eq!(f.clock.ticks(), BOOT_MS as u64 + 30_000);
    // what each vehicle did, read from its own telemetry
    for (i, rec) in f.record.iter().enumerate() {
        let fr = frames(rec);
        let alt: Vec<(u32, f64)> = fr
            .iter()
            .filter_map(
                |(id, p)| match MavMessage::parse(MavlinkVersion::V2, *id, p) {
                    Ok(MavMessage::GLOBAL_POSITION_INT(g)) => {
                        Some((g.time_boot_ms, g.relative_alt as f64 / 1000.0))
                    }
                    _ => None,
                },
            )
            .collect();
        // 10 Hz on simulated time: about 325 samples over 32.5 s
        assert!(
            (315..=335).contains(&alt.len()),
            "vehicle {i}: {} positions",
            alt.len()
        );
        let at = |t: u32| {
            alt.iter()
                .find(|(ms, _)| *ms >= t)
                .map(|(_, a)| *a)
                .unwrap()
        };
        let (before, after) = (at(BOOT_MS + 9_500), at(BOOT_MS + 14_500));
        assert!(
            (before - 5.0).abs() < 0.3,
            "vehicle {i}: {before:.2} m before the fault"
        );
        assert!(
            (after - 5.0).abs() < 0.5,
            "vehicle {i}: {after:.2} m after it"
        );
        let last_hb = fr
            .iter()
            .rev()
            .find_map(
                |(id, p)| match MavMessage::parse(MavlinkVersion::V2, *id, p) {
                    Ok(MavMessage::HEARTBEAT(h)) => Some(h),
                    _ => None,
                },
            )
            .unwrap();
        assert!(
            !last_hb
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            "vehicle {i} still armed"
        );
        let texts: Vec<String> = fr
            .iter()
            .filter_map(
                |(id, p)| match MavMessage::parse(MavlinkVersion::V2, *id, p) {
                    Ok(MavMessage::STATUSTEXT(s)) => Some(
                        String::from_utf8_lossy(&s.text[..])
                            .trim_end_matches('\0')
                            .to_string(),
                    ),
                    _ => None,
                },
            )
            .collect();
        assert!(
            texts.iter().any(|t| t == "Landed"),
            "vehicle {i}: {texts:?}"
        );
    }
    f.svc.shutdown().await;
    f.record
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ten_vehicles_on_a_lockstep_clock_fly_the_fault_with_byte_identical_telemetry() {
    let a = flight(1).await;
    let b = flight(1).await;
    for i in 0..VEHICLES {
        assert!(a[i].len() > 100_000, "vehicle {i}: {} bytes", a[i].len());
        assert!(
            a[i] == b[i],
            "vehicle {i}: the two runs differ ({} vs {} bytes)",
            a[i].len(),
            b[i].len()
        );
    }
    // each vehicle has its own noise: their telemetry differs
    assert!(a[0] != a[1]);
    // another seed, another flight
    let c = flight(7).await;
    assert!(c[0] != a[0]);
}
