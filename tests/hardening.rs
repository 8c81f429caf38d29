//! Regression tests for the hardening issue, over real UDP on loopback:
//! each reproduces one defect the way it was found and checks the fix.
#![allow(deprecated)]

mod common;

use common::*;
use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use fuzzy_lqr_sitl::mavlink::signing::{wall_timestamp, Signer, MINUTE, TIMESTAMP_MAX};
use mavlink::dialects::common::*;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MessageData};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

const KEY_HEX: &str = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";

fn key() -> [u8; 32] {
    fuzzy_lqr_sitl::config::parse_key(KEY_HEX).unwrap()
}

/// A frame signed with `key` by a sender whose clock reads `ts`.
fn signed_frame(m: &MavMessage, sys: u8, comp: u8, ts: u64, key: [u8; 32]) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    let h = MavHeader {
        system_id: sys as u32,
        component_id: comp,
        sequence: 0,
    };
    raw.serialize_message_for_signing(h, m);
    Signer::new(key, 0, false).sign(&mut raw, ts);
    raw.raw_bytes().to_vec()
}

fn frame_len(raw: &MAVLinkMessageRaw) -> usize {
    match raw {
        MAVLinkMessageRaw::V1(m) => m.raw_bytes().len(),
        MAVLinkMessageRaw::V2(m) => m.raw_bytes().len(),
    }
}

fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..Default::default()
    })
}

fn command_long(cmd: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: cmd,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// Waits for a COMMAND_ACK of `cmd` on a bare socket; its result.
async fn ack_on(sock: &UdpSocket, cmd: u16, secs: f64) -> Option<u8> {
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let mut buf = vec![0u8; 4096];
    while Instant::now() < until {
        let left = until.saturating_duration_since(Instant::now());
        let Ok(Ok((n, _))) = tokio::time::timeout(left, sock.recv_from(&mut buf)).await else {
            break;
        };
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok(raw) = r.read_any_raw_message::<MavMessage>() {
            if raw.message_id() == COMMAND_ACK_DATA::ID {
                let mut p = raw.payload().to_vec();
                p.resize(10, 0);
                if u16::from_le_bytes([p[0], p[1]]) == cmd {
                    return Some(p[2]);
                }
            }
        }
    }
    None
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signing_refuses_future_timestamps_and_keeps_its_own_clock() {
    let svc = start(&[&format!("service.signing.gcs_key_hex={KEY_HEX}")]).await;
    let to = gcs(&svc);
    let now = wall_timestamp();
    let year = 365 * 24 * 60 * MINUTE;
    // an attacker with the key but a clock a year ahead, then one at 2^48 - 1
    let rogue = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    for (sys, ts) in [(200u8, now + year), (201, TIMESTAMP_MAX)] {
        let f = signed_frame(
            &command_long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [148.0, 0., 0., 0., 0., 0., 0.],
            ),
            sys,
            190,
            ts,
            key(),
        );
        rogue.send_to(&f, to).await.unwrap();
        assert_eq!(
            ack_on(&rogue, 512, 1.0).await,
            None,
            "a frame dated {ts} was obeyed"
        );
    }
    // a new ground station with the correct time is still accepted
    let good = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let f = signed_frame(&gcs_heartbeat(), 255, 190, wall_timestamp(), key());
    good.send_to(&f, to).await.unwrap();
    let f = signed_frame(
        &command_long(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0., 0., 0., 0., 0., 0.],
        ),
        255,
        190,
        wall_timestamp() + 1,
        key(),
    );
    good.send_to(&f, to).await.unwrap();
    assert_eq!(ack_on(&good, 512, 3.0).await, Some(0));
    // and the vehicle's own signing timestamps still follow the host clock
    let mut buf = vec![0u8; 4096];
    let (n, _) = tokio::time::timeout(Duration::from_secs(3), good.recv_from(&mut buf))
        .await
        .unwrap()
        .unwrap();
    let mut r = mavlink::MavlinkReader::new(&buf[..n]);
    let raw = r.read_any_raw_message::<MavMessage>().unwrap();
    let MAVLinkMessageRaw::V2(v2) = raw else {
        panic!("MAVLink 1 from a signed link")
    };
    let ts = v2.signature_timestamp();
    let wall = wall_timestamp();
    assert!(
        ts <= wall + 100_000 && ts + 10 * MINUTE > wall,
        "vehicle signs with {ts}, host clock {wall}"
    );
    // an unsigned sender is ignored
    let mut plain = Client::new(to, 255, 190).await;
    plain.command(512, [148.0, 0., 0., 0., 0., 0., 0.]).await;
    assert!(plain.wait(1.0, |f| f.id == 77).await.is_none());
    svc.shutdown().await;
}

/// ATTITUDE messages received in `secs` of wall time. Stream rates are
/// link rates (per wall second, as on a real link), so this one check is
/// against the wall clock, with a wide margin: 20 Hz nominal, starvation
/// showed 3 per second.
async fn attitude_rate(c: &mut Client, secs: f64) -> f64 {
    let t0 = Instant::now();
    let mut n = 0;
    while t0.elapsed().as_secs_f64() < secs {
        if c.wait(0.5, |f| f.id == 30).await.is_some() {
            n += 1;
        }
    }
    n as f64 / t0.elapsed().as_secs_f64()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_crowd_of_senders_cannot_starve_an_identified_client() {
    let svc = start(&[]).await;
    let to = gcs(&svc);
    let mut c = Client::new(to, 255, 190).await;
    // 200 source ports, each sending a heartbeat (half of them as ground
    // stations) while the client heartbeats too
    let mut crowd = Vec::new();
    for _ in 0..200 {
        crowd.push(UdpSocket::bind("127.0.0.1:0").await.unwrap());
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flood = {
        let stop = stop.clone();
        tokio::spawn(async move {
            let mut seq = 0u8;
            for _ in 0..30 {
                if stop.load(std::sync::atomic::Ordering::Relaxed) {
                    break;
                }
                for (i, s) in crowd.iter().enumerate() {
                    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                        mavtype: if i % 2 == 0 {
                            MavType::MAV_TYPE_GCS
                        } else {
                            MavType::MAV_TYPE_GENERIC
                        },
                        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
                        ..Default::default()
                    });
                    let mut out = Vec::new();
                    let h = MavHeader {
                        system_id: 10 + (i % 200) as u32,
                        component_id: 1,
                        sequence: seq,
                    };
                    mavlink::write_v2_msg(&mut out, h, &hb).unwrap();
                    let _ = s.send_to(&out, to).await;
                }
                seq = seq.wrapping_add(1);
                // one heartbeat per sender per second
                tokio::time::sleep(Duration::from_millis(1000)).await;
            }
        })
    };
    // ATTITUDE streams at 20 Hz while the crowd sends (the client heartbeats at 1 Hz)
    for _ in 0..5 {
        c.send(&gcs_heartbeat()).await;
        let hz = attitude_rate(&mut c, 1.0).await;
        assert!(hz >= 10.0, "{hz:.1} ATTITUDE per second (20 expected)");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    flood.await.unwrap();
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_client_cannot_hijack_a_mission_upload() {
    let svc = start(&[]).await;
    let to = gcs(&svc);
    let mut a = Client::new(to, 255, 190).await;
    let mut b = Client::new(to, 254, 190).await;
    let (lat, lon) = (473_977_420, 85_455_940);
    let items = [
        mission_item(0, 22, 6, 0.0, lat, lon, 3.0),
        mission_item(1, 16, 6, 1.0, lat, lon, 5.0),
        mission_item(2, 21, 6, 0.0, 0, 0, 0.0),
    ];
    let count = |n: u16| {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    };
    a.send(&count(3)).await;
    let r = a.wait(3.0, |f| f.id == 51).await.expect("request 0");
    assert!(matches!(r.msg, Some(MavMessage::MISSION_REQUEST_INT(r)) if r.seq == 0));
    a.send_raw(&items[0]).await;
    // B starts its own upload in the middle of A's
    b.send(&count(1)).await;
    match b.wait(3.0, |f| f.id == 47).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_ACK(ack)) => {
            assert_eq!(ack.mavtype, MavMissionResult::MAV_MISSION_DENIED)
        }
        other => panic!("B got {other:?}"),
    }
    b.statustext("another client is uploading", 2.0).await;
    // A completes its upload and gets its ACK
    loop {
        let f = a
            .wait(3.0, |f| f.id == 51 || f.id == 47)
            .await
            .expect("request or ack");
        match f.msg {
            Some(MavMessage::MISSION_REQUEST_INT(r)) => a.send_raw(&items[r.seq as usize]).await,
            Some(MavMessage::MISSION_ACK(ack)) => {
                assert_eq!(ack.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED);
                break;
            }
            _ => unreachable!(),
        }
    }
    // the stored mission is A's
    b.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))
    .await;
    match b.wait(2.0, |f| f.id == 44).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_COUNT(m)) => assert_eq!(m.count, 3),
        other => panic!("{other:?}"),
    }
    // now B may upload
    assert_eq!(
        upload(&mut b, &[mission_item(0, 22, 6, 0.0, lat, lon, 4.0)]).await,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    svc.shutdown().await;
}

/// Bytes and frames a socket receives until `secs` pass without traffic of `ids`.
async fn collect(sock: &UdpSocket, ids: &[u32], quiet_secs: f64) -> (usize, usize) {
    let mut buf = vec![0u8; 65536];
    let (mut bytes, mut frames) = (0, 0);
    loop {
        let r = tokio::time::timeout(
            Duration::from_secs_f64(quiet_secs),
            sock.recv_from(&mut buf),
        )
        .await;
        let Ok(Ok((n, _))) = r else { break };
        let mut rd = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok(raw) = rd.read_any_raw_message::<MavMessage>() {
            if ids.contains(&raw.message_id()) {
                frames += 1;
                bytes += frame_len(&raw);
            }
        }
    }
    (bytes, frames)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameter_list_requests_are_coalesced_and_paced() {
    let svc = start(&[]).await;
    let to = gcs(&svc);
    let sock = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    // one datagram of 64 PARAM_REQUEST_LISTs (the 896 bytes)
    let mut dgram = Vec::new();
    for i in 0..64u8 {
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: i,
        };
        let m = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        });
        mavlink::write_v2_msg(&mut dgram, h, &m).unwrap();
    }
    assert_eq!(dgram.len(), 896);
    sock.send_to(&dgram, to).await.unwrap();
    let (bytes, frames) = collect(&sock, &[PARAM_VALUE_DATA::ID], 1.0).await;
    let count = fuzzy_lqr_sitl::service::params::count();
    assert_eq!(frames, count, "one list, not 64");
    // one list's worth of bytes (a PARAM_VALUE is at most 37 bytes), not 64
    assert!(
        bytes <= 37 * count,
        "{bytes} bytes of PARAM_VALUE for a {}-byte request",
        dgram.len()
    );
    // a request after the list completed is served again
    sock.send_to(&dgram[..14], to).await.unwrap();
    let (_, frames) = collect(&sock, &[PARAM_VALUE_DATA::ID], 1.0).await;
    assert_eq!(frames, count);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn termination_needs_param1_one_and_command_sysids_filters_senders() {
    let svc = start(&["service.command_sysids=[255]"]).await;
    let to = gcs(&svc);
    let mut c = Client::new(to, 255, 190).await;
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(22, [NAN; 7]).await.0, ACCEPTED);
    c.reach(2.5, 0.3, 20.0).await;
    // the value the random sender used, NaN and 0: the vehicle flies on
    assert_eq!(c.cmd(185, [9.91, 0., 0., 0., 0., 0., 0.]).await.0, DENIED);
    assert_eq!(c.cmd(185, [NAN; 7]).await.0, DENIED);
    assert_eq!(c.cmd(185, [0.0; 7]).await.0, 4, "FAILED, as the spec says");
    // a sender outside command_sysids is refused, whatever it sends
    let mut x = Client::new(to, 77, 1).await;
    assert_eq!(
        x.cmd(400, [0.0, 21196.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED
    );
    x.statustext("command_sysids", 2.0).await;
    assert_eq!(x.cmd(185, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, DENIED);
    // but it may read
    assert_eq!(
        x.cmd(512, [148.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    let mut id = [0u8; 16];
    id[..14].copy_from_slice(b"MIS_TAKEOFF_AL");
    id[14] = b'T';
    x.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 9.0,
        target_system: 1,
        target_component: 1,
        param_id: id.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }))
    .await;
    match x.wait(2.0, |f| f.id == 345).await.and_then(|f| f.msg) {
        Some(MavMessage::PARAM_ERROR(e)) => {
            assert_eq!(e.error, MavParamError::MAV_PARAM_ERROR_PERMISSION_DENIED)
        }
        other => panic!("{other:?}"),
    }
    // still flying, armed, at altitude
    let h = c
        .heartbeat_where(|h| {
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        })
        .await;
    assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
    let alt = c.fresh_altitude().await;
    assert!((alt - 2.5).abs() < 0.3, "altitude {alt}");
    svc.shutdown().await;
}

fn param_set_frame(name: &[u8], value: f32, ty: u8) -> Vec<u8> {
    let mut p = Vec::new();
    p.extend_from_slice(&value.to_le_bytes());
    p.extend_from_slice(&[1, 1]);
    let mut id = [0u8; 16];
    id[..name.len()].copy_from_slice(name);
    p.extend_from_slice(&id);
    p.push(ty);
    raw_v2_frame(
        0,
        255,
        190,
        PARAM_SET_DATA::ID,
        &p,
        PARAM_SET_DATA::EXTRA_CRC,
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silent_non_answers_now_get_answers() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    // PARAM_SET with param_type 0: the current value and a PARAM_ERROR
    c.send_raw(&param_set_frame(b"MIS_TAKEOFF_ALT", 9.0, 0))
        .await;
    match c.wait(2.0, |f| f.id == 345).await.and_then(|f| f.msg) {
        Some(MavMessage::PARAM_ERROR(e)) => {
            assert_eq!(e.error, MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED)
        }
        other => panic!("{other:?}"),
    }
    // the range ends of SIM_FAULT_FRAC, [0.01, 0.99], can be set as float32
    for v in [0.01f32, 0.99] {
        c.send_raw(&param_set_frame(b"SIM_FAULT_FRAC", v, 9)).await;
        match c.wait(2.0, |f| f.id == 22).await.and_then(|f| f.msg) {
            Some(MavMessage::PARAM_VALUE(p)) => assert_eq!(p.param_value, v),
            other => panic!("{other:?}"),
        }
        assert!(c.wait(0.3, |f| f.id == 345).await.is_none(), "{v} refused");
    }
    // names are exact: a leading space is another (unknown) name
    c.send_raw(&param_set_frame(b" FLQR_MODE", 0.0, 6)).await;
    match c.wait(2.0, |f| f.id == 345).await.and_then(|f| f.msg) {
        Some(MavMessage::PARAM_ERROR(e)) => {
            assert_eq!(e.error, MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST)
        }
        other => panic!("{other:?}"),
    }
    // mission messages with an unknown mission_type are answered UNSUPPORTED
    for (id, payload) in [
        (MISSION_REQUEST_LIST_DATA::ID, vec![1u8, 1, 7]),
        (MISSION_COUNT_DATA::ID, vec![2, 0, 1, 1, 7]),
        (MISSION_CLEAR_ALL_DATA::ID, vec![1, 1, 7]),
    ] {
        let extra = match id {
            43 => MISSION_REQUEST_LIST_DATA::EXTRA_CRC,
            44 => MISSION_COUNT_DATA::EXTRA_CRC,
            _ => MISSION_CLEAR_ALL_DATA::EXTRA_CRC,
        };
        c.send_raw(&raw_v2_frame(0, 255, 190, id, &payload, extra))
            .await;
        let f = c
            .wait(2.0, |f| f.id == 47)
            .await
            .unwrap_or_else(|| panic!("no MISSION_ACK for message {id}"));
        let mut p = f.payload.clone();
        p.resize(4, 0);
        assert_eq!(
            (p[2], p[3]),
            (MavMissionResult::MAV_MISSION_UNSUPPORTED as u8, 7),
            "message {id}"
        );
    }
    // a waypoint hold of 3.4e38 s is refused (it would never end)
    let (lat, lon) = (473_977_420, 85_455_940);
    let items = [
        mission_item(0, 22, 6, 0.0, lat, lon, 3.0),
        mission_item(1, 16, 6, 3.4e38, lat, lon, 5.0),
    ];
    assert_eq!(
        upload(&mut c, &items).await,
        MavMissionResult::MAV_MISSION_INVALID_PARAM1
    );
    // MAVLink FTP: a NAK (a directory that is not there: FileNotFound)
    // carries the request's sequence number + 1
    let mut payload = [0u8; 251];
    payload[0..2].copy_from_slice(&41u16.to_le_bytes());
    payload[3] = 3; // ListDirectory
    let path = b"/no/such/dir";
    payload[4] = path.len() as u8;
    payload[12..12 + path.len()].copy_from_slice(path);
    c.send(&MavMessage::FILE_TRANSFER_PROTOCOL(
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        },
    ))
    .await;
    match c.wait(2.0, |f| f.id == 110).await.and_then(|f| f.msg) {
        Some(MavMessage::FILE_TRANSFER_PROTOCOL(f)) => {
            assert_eq!(u16::from_le_bytes([f.payload[0], f.payload[1]]), 42);
            assert_eq!(f.payload[3], 129, "NAK");
            assert_eq!(f.payload[12], 10, "FileNotFound");
        }
        other => panic!("{other:?}"),
    }
    svc.shutdown().await;
}

/// Bytes a fresh source receives in the `window` after one datagram, split
/// into direct answers and telemetry streams.
async fn answer_bytes(
    to: SocketAddr,
    dgram: &[u8],
    answers: &[u32],
    window: Duration,
) -> (usize, usize) {
    let sock = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    sock.send_to(dgram, to).await.unwrap();
    let until = Instant::now() + window;
    let mut buf = vec![0u8; 65536];
    let (mut direct, mut stream) = (0, 0);
    while Instant::now() < until {
        let left = until.saturating_duration_since(Instant::now());
        let Ok(Ok((n, _))) = tokio::time::timeout(left, sock.recv_from(&mut buf)).await else {
            break;
        };
        let mut rd = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok(raw) = rd.read_any_raw_message::<MavMessage>() {
            let id = raw.message_id();
            if answers.contains(&id) {
                direct += frame_len(&raw);
            } else {
                stream += frame_len(&raw);
            }
        }
    }
    (direct, stream)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn amplification_is_bounded_for_every_request_type() {
    let svc = start(&[]).await;
    let to = gcs(&svc);
    let frame = |m: &MavMessage| {
        let mut out = Vec::new();
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        };
        mavlink::write_v2_msg(&mut out, h, m).unwrap();
        out
    };
    // each request with the messages that answer it
    let requests: Vec<(&str, Vec<u8>, Vec<u32>)> = vec![
        (
            "PARAM_REQUEST_LIST",
            frame(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            })),
            vec![PARAM_VALUE_DATA::ID],
        ),
        (
            "REQUEST_MESSAGE(AUTOPILOT_VERSION)",
            frame(&command_long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [148.0, 0., 0., 0., 0., 0., 0.],
            )),
            vec![COMMAND_ACK_DATA::ID, AUTOPILOT_VERSION_DATA::ID],
        ),
        (
            "unsupported command",
            frame(&command_long(MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7])),
            vec![COMMAND_ACK_DATA::ID],
        ),
        (
            "MISSION_REQUEST_LIST",
            frame(&MavMessage::MISSION_REQUEST_LIST(
                MISSION_REQUEST_LIST_DATA {
                    target_system: 1,
                    target_component: 1,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                },
            )),
            vec![MISSION_COUNT_DATA::ID],
        ),
        (
            "PARAM_SET type 0",
            param_set_frame(b"MIS_TAKEOFF_ALT", 1.0, 0),
            vec![
                STATUSTEXT_DATA::ID,
                PARAM_VALUE_DATA::ID,
                PARAM_ERROR_DATA::ID,
            ],
        ),
    ];
    let count = fuzzy_lqr_sitl::service::params::count() as f64;
    let mut worst = (0.0f64, "");
    for (name, d, answers) in &requests {
        let (direct, stream) = answer_bytes(to, d, answers, Duration::from_millis(1500)).await;
        // an unknown source gets heartbeats (21 bytes at 1 Hz of simulated
        // time: at the test's speed factor, that many a wall second), not
        // telemetry
        let speed: f64 = SPEED.parse().unwrap();
        let beats = (1.5 * speed).ceil() + 2.0;
        assert!(
            stream as f64 <= beats * 21.0,
            "{name}: {stream} bytes of telemetry to an unknown source"
        );
        let factor = direct as f64 / d.len() as f64;
        eprintln!(
            "amplification {name}: {}-byte request -> {direct} bytes of answers (x{factor:.1}), {stream} bytes of telemetry in 1.5 s",
            d.len()
        );
        assert!(direct > 0, "{name}: no answer");
        // a parameter list is one PARAM_VALUE (at most 37 bytes) per
        // parameter, however many requests the datagram holds; every other
        // request is answered by a few messages
        let bound = if *name == "PARAM_REQUEST_LIST" {
            count * 37.0 / d.len() as f64
        } else {
            8.0
        };
        assert!(
            factor <= bound,
            "{name}: {direct} bytes answer a {}-byte request (x{factor:.1}, bound x{bound:.1})",
            d.len()
        );
        if factor > worst.0 {
            worst = (factor, name);
        }
    }
    eprintln!("worst direct amplification: x{:.1} ({})", worst.0, worst.1);
    svc.shutdown().await;
}
