//! Horizontal flight over real UDP: goto, missions, RTL, offboard body
//! velocity, the altitude limit. Distances and speeds are read from the
//! vehicle's own telemetry (LOCAL_POSITION_NED, GLOBAL_POSITION_INT).
#![allow(deprecated)]

mod common;

use common::*;
use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::time::{Duration, Instant};

const HOME_LAT: f64 = 47.397742;
const HOME_LON: f64 = 8.545594;
const CRUISE: f64 = 5.0;
const HOME_ALT: f64 = 488.0;

/// degE7 of a point `n`, `e` metres from home.
fn latlon_e7(n: f64, e: f64) -> (i32, i32) {
    let r = 6_371_000.0f64;
    let lat = HOME_LAT + (n / r).to_degrees();
    let lon = HOME_LON + (e / (r * HOME_LAT.to_radians().cos())).to_degrees();
    ((lat * 1e7).round() as i32, (lon * 1e7).round() as i32)
}

/// COMMAND_INT frame (global frame `frame`).
fn command_int(cmd: u16, frame: u8, p: [f32; 4], x: i32, y: i32, z: f32) -> Vec<u8> {
    let mut payload = Vec::new();
    for v in p {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    payload.extend_from_slice(&x.to_le_bytes());
    payload.extend_from_slice(&y.to_le_bytes());
    payload.extend_from_slice(&z.to_le_bytes());
    payload.extend_from_slice(&cmd.to_le_bytes());
    payload.extend_from_slice(&[1, 1, frame, 0, 0]);
    raw_v2_frame(
        0,
        255,
        190,
        COMMAND_INT_DATA::ID,
        &payload,
        COMMAND_INT_DATA::EXTRA_CRC,
    )
}

/// The next LOCAL_POSITION_NED: (n, e, d, vn, ve, vd).
async fn local(c: &mut Client) -> [f64; 6] {
    match c.wait(3.0, |f| f.id == 32).await.and_then(|f| f.msg) {
        Some(MavMessage::LOCAL_POSITION_NED(p)) => {
            [p.x, p.y, p.z, p.vx, p.vy, p.vz].map(|v| v as f64)
        }
        other => panic!("no LOCAL_POSITION_NED: {other:?}"),
    }
}

async fn take_off(c: &mut Client, alt: f32) {
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, alt]).await.0,
        ACCEPTED
    );
    c.reach(alt as f64, 0.1, 20.0).await;
}

/// Watches LOCAL_POSITION_NED until `done` or `secs` of wall time; returns
/// the last sample and the largest horizontal speed seen.
async fn watch(c: &mut Client, secs: f64, done: impl Fn(&[f64; 6]) -> bool) -> ([f64; 6], f64) {
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let mut vmax: f64 = 0.0;
    while Instant::now() < until {
        let p = local(c).await;
        vmax = vmax.max(p[3].hypot(p[4]));
        if done(&p) {
            return (p, vmax);
        }
    }
    panic!("condition not met in {secs} s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goto_100_m_arrives_within_the_acceptance_radius_at_cruise_speed() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 5.0).await;
    let (x, y) = latlon_e7(80.0, 60.0);
    // DO_REPOSITION, AMSL altitude 488 + 8 m, yaw NaN (face the target)
    c.send_raw(&command_int(192, 0, [-1.0, 1.0, NAN, NAN], x, y, 496.0))
        .await;
    let (p, vmax) = watch(&mut c, 15.0, |p| {
        (p[0] - 80.0).hypot(p[1] - 60.0) < 2.0 && p[3].hypot(p[4]) < 0.2
    })
    .await;
    assert!((-p[2] - 8.0).abs() < 0.3, "altitude {}", -p[2]);
    assert!(vmax <= 1.1 * CRUISE, "speed {vmax:.2} m/s, cruise {CRUISE}");
    assert!(vmax >= 0.9 * CRUISE, "never reached cruise: {vmax:.2}");
    // it settles on the target and faces the way it flew (north-east, 36.9 deg)
    let (p, _) = watch(&mut c, 5.0, |p| (p[0] - 80.0).hypot(p[1] - 60.0) < 0.2).await;
    assert!((p[0] - 80.0).hypot(p[1] - 60.0) < 0.2);
    match c.wait(2.0, |f| f.id == 33).await.and_then(|f| f.msg) {
        Some(MavMessage::GLOBAL_POSITION_INT(g)) => {
            let hdg = g.hdg as f64 / 100.0;
            assert!((hdg - 36.87).abs() < 3.0, "heading {hdg}");
        }
        other => panic!("{other:?}"),
    }
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_square_mission_flies_and_reports_each_item() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let (lat, lon) = latlon_e7(0.0, 0.0);
    let corner = |n: f64, e: f64| latlon_e7(n, e);
    let (a, b, d) = (corner(20.0, 0.0), corner(20.0, 20.0), corner(0.0, 20.0));
    let items = [
        mission_item(0, 22, 6, 0.0, lat, lon, 5.0),
        mission_item(1, 16, 6, 0.0, a.0, a.1, 5.0),
        mission_item(2, 16, 6, 0.0, b.0, b.1, 5.0),
        mission_item(3, 16, 6, 0.0, d.0, d.1, 5.0),
        mission_item(4, 16, 6, 0.0, lat, lon, 5.0),
        mission_item(5, 21, 6, 0.0, 0, 0, 0.0),
    ];
    assert_eq!(
        upload(&mut c, &items).await,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(300, [0.0; 7]).await.0, ACCEPTED);
    let mut reached = Vec::new();
    let mut far: f64 = 0.0;
    let until = Instant::now() + Duration::from_secs(30);
    while reached.len() < 6 && Instant::now() < until {
        for f in c.recv(Instant::now() + Duration::from_millis(500)).await {
            match f.msg {
                Some(MavMessage::MISSION_ITEM_REACHED(r)) if !reached.contains(&r.seq) => {
                    reached.push(r.seq)
                }
                Some(MavMessage::LOCAL_POSITION_NED(p)) => {
                    far = far.max((p.x as f64).hypot(p.y as f64));
                }
                _ => {}
            }
        }
    }
    assert_eq!(reached, vec![0, 1, 2, 3, 4, 5]);
    // it went round the square (the far corner is 28.3 m from home)
    assert!(far > 26.0, "furthest {far:.1} m");
    c.heartbeat_where(|h| {
        !h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    let p = local(&mut c).await;
    assert!(
        p[0].hypot(p[1]) < 2.5,
        "landed {:.1} m from home",
        p[0].hypot(p[1])
    );
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rtl_from_200_m_climbs_returns_and_lands_at_home() {
    let svc = start(&["service.speed=20"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 10.0).await;
    let (x, y) = latlon_e7(0.0, 200.0);
    c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 10.0))
        .await;
    watch(&mut c, 15.0, |p| {
        (p[1] - 200.0).abs() < 1.0 && p[3].hypot(p[4]) < 0.2
    })
    .await;
    assert_eq!(c.cmd(20, [0.0; 7]).await.0, ACCEPTED);
    c.heartbeat_where(|h| h.custom_mode == 0x0504_0000).await;
    let mut top: f64 = 0.0;
    let mut left_at_altitude = None;
    let until = Instant::now() + Duration::from_secs(20);
    let mut disarmed = false;
    while Instant::now() < until && !disarmed {
        for f in c.recv(Instant::now() + Duration::from_millis(500)).await {
            match f.msg {
                Some(MavMessage::LOCAL_POSITION_NED(p)) => {
                    top = top.max(-p.z as f64);
                    if left_at_altitude.is_none() && (p.y as f64) < 190.0 {
                        left_at_altitude = Some(-p.z as f64);
                    }
                }
                Some(MavMessage::HEARTBEAT(h)) => {
                    disarmed = !h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
                }
                _ => {}
            }
        }
    }
    assert!(disarmed, "not disarmed after RTL");
    assert!(top > 29.0, "climbed only to {top:.1} m (RTL_RETURN_ALT 30)");
    assert!(
        left_at_altitude.is_some_and(|a| a > 29.0),
        "returned at {left_at_altitude:?} m"
    );
    let p = local(&mut c).await;
    assert!(
        p[0].hypot(p[1]) < 2.0,
        "landed {:.2} m from home",
        p[0].hypot(p[1])
    );
    assert!(-p[2] < 0.05);
    svc.shutdown().await;
}

/// SET_POSITION_TARGET_LOCAL_NED as MAVSDK's offboard sends it.
fn setpoint(frame: MavFrame, mask: u16, v: [f32; 3], yaw_rate: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw_rate,
        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
        ..Default::default()
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_body_velocity_2_m_s_for_5_s_moves_10_m() {
    let svc = start(&["service.speed=4"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 5.0).await;
    // face east first (CONDITION_YAW 90 deg absolute), so "forward" is east
    assert_eq!(
        c.cmd(115, [90.0, 0.0, 1.0, 0.0, 0., 0., 0.]).await.0,
        ACCEPTED
    );
    tokio::time::sleep(Duration::from_millis(1000)).await;
    // MAVSDK set_velocity_body: velocities used, yaw rate used (mask 0b0000_0101_1100_0111)
    let body = setpoint(
        MavFrame::MAV_FRAME_BODY_NED,
        0b0000_0101_1100_0111,
        [2.0, 0.0, 0.0],
        0.0,
    );
    c.send(&body).await;
    assert_eq!(c.cmd(176, [1.0, 6.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    let p0 = local(&mut c).await;
    let t0 = match c.wait(2.0, |f| f.id == 30).await.and_then(|f| f.msg) {
        Some(MavMessage::ATTITUDE(a)) => a.time_boot_ms,
        other => panic!("{other:?}"),
    };
    // stream at 20 Hz of simulated time for 5 s of simulated time
    loop {
        c.send(&body).await;
        tokio::time::sleep(Duration::from_millis(12)).await;
        if let Some(MavMessage::ATTITUDE(a)) = c.wait(0.2, |f| f.id == 30).await.and_then(|f| f.msg)
        {
            if a.time_boot_ms - t0 >= 5000 {
                break;
            }
        }
    }
    let p1 = local(&mut c).await;
    let (dn, de) = (p1[0] - p0[0], p1[1] - p0[1]);
    // 2 m/s for 5 s, less the acceleration ramp (3 m/s^2, jerk 4 m/s^3: about 0.9 m)
    assert!((8.5..=10.5).contains(&de), "moved {de:.2} m east");
    assert!(dn.abs() < 0.5, "drifted {dn:.2} m north");
    assert!((-p1[2] - 5.0).abs() < 0.2, "altitude {}", -p1[2]);
    // the stream stops: offboard loss falls back to Hold, braking
    let h = c.heartbeat_where(|h| h.custom_mode == 0x0304_0000).await;
    assert_eq!(h.custom_mode, 0x0304_0000);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_climb_rate_setpoint_stops_at_the_altitude_limit() {
    let svc = start(&["service.max_alt_m=15", "service.speed=8"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 5.0).await;
    // vz = -5 m/s (up), NED, positions ignored
    let up = setpoint(
        MavFrame::MAV_FRAME_LOCAL_NED,
        0b0000_1101_1100_0111,
        [0.0, 0.0, -5.0],
        0.0,
    );
    c.send(&up).await;
    assert_eq!(c.cmd(176, [1.0, 6.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    let mut top: f64 = 0.0;
    let until = Instant::now() + Duration::from_secs(4);
    while Instant::now() < until {
        c.send(&up).await;
        for f in c.recv(Instant::now() + Duration::from_millis(20)).await {
            if let Some(MavMessage::LOCAL_POSITION_NED(p)) = f.msg {
                top = top.max(-p.z as f64);
            } else if f.id == 253 {
                c.texts.push_back(f);
            }
        }
    }
    assert!(top <= 15.3, "climbed to {top:.2} m through the 15 m limit");
    assert!(top >= 14.5, "stopped at {top:.2} m, short of the limit");
    c.statustext("Altitude limit 15 m", 2.0).await;
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_motor_lost_at_10_m_is_announced_and_never_a_normal_landing() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 10.0).await;
    // INJECT_FAILURE motor 1 OFF
    assert_eq!(
        c.cmd(420, [101.0, 1.0, 1.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    c.statustext("Motor failure in flight", 3.0).await;
    let crash = c.statustext("Crash", 10.0).await;
    assert!(
        crash.contains("flipped") || crash.contains("impact"),
        "{crash}"
    );
    let h = c
        .heartbeat_where(|h| h.system_status == MavState::MAV_STATE_EMERGENCY)
        .await;
    assert!(
        !h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "motors stopped"
    );
    assert!(
        c.wait(1.0, |f| matches!(&f.msg, Some(MavMessage::STATUSTEXT(s)) if String::from_utf8_lossy(&s.text[..]).starts_with("Landed")))
            .await
            .is_none(),
        "a crash reported as a landing"
    );
    svc.shutdown().await;
}

/// Simulated time [ms] of an ATTITUDE sent after this call (queued ones dropped).
async fn fresh_time_ms(c: &mut Client) -> u32 {
    while c.sock.try_recv_from(&mut c.buf).is_ok() {}
    match c.wait(2.0, |f| f.id == 30).await.and_then(|f| f.msg) {
        Some(MavMessage::ATTITUDE(a)) => a.time_boot_ms,
        other => panic!("no ATTITUDE: {other:?}"),
    }
}

fn param_set(name: &str, value: f32, ty: MavParamType) -> MavMessage {
    let mut id = [0u8; 16];
    id[..name.len()].copy_from_slice(name.as_bytes());
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 1,
        param_id: id.into(),
        param_type: ty,
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_draining_battery_triggers_the_low_battery_action() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    // a 40 mAh pack lasts about 15 s of hover; COM_LOW_BAT_ACT 2: land at critical
    c.send(&param_set(
        "BAT1_CAPACITY",
        40.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    c.send(&param_set(
        "COM_LOW_BAT_ACT",
        f32::from_bits(2),
        MavParamType::MAV_PARAM_TYPE_INT32,
    ))
    .await;
    assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    take_off(&mut c, 5.0).await;
    // BATTERY_STATUS reports the drain
    let first = match c.wait(3.0, |f| f.id == 147).await.and_then(|f| f.msg) {
        Some(MavMessage::BATTERY_STATUS(b)) => b,
        other => panic!("{other:?}"),
    };
    assert!(
        first.current_battery > 500,
        "current {} cA",
        first.current_battery
    );
    assert!(first.battery_remaining < 100);
    c.statustext("Battery low", 20.0).await;
    let t = c.statustext("Battery critical", 10.0).await;
    assert!(t.contains("landing"), "{t}");
    c.statustext("Landed", 15.0).await;
    c.statustext("Disarmed after landing", 10.0).await;
    // it will not arm again on an empty pack
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, DENIED);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_ground_station_triggers_nav_dll_act_within_the_timeout() {
    let svc = start(&["service.speed=4"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..Default::default()
    });
    for (name, v) in [("COM_DL_LOSS_T", 3i32), ("NAV_DLL_ACT", 3)] {
        c.send(&param_set(
            name,
            f32::from_bits(v as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ))
        .await;
        assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    }
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, 5.0]).await.0,
        ACCEPTED
    );
    // heartbeat at 1 Hz of simulated time (250 ms wall at speed 4) while climbing
    for _ in 0..16 {
        c.send(&hb).await;
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    c.send(&hb).await;
    let last_ms = fresh_time_ms(&mut c).await;
    assert!((c.fresh_altitude().await - 5.0).abs() < 0.2);
    // silence: the vehicle lands within COM_DL_LOSS_T + 1 s of simulated time
    let text = c.statustext("Ground station link lost", 5.0).await;
    assert!(text.contains("landing"), "{text}");
    let now_ms = fresh_time_ms(&mut c).await;
    let silent = (now_ms - last_ms) as f64 / 1000.0;
    assert!(
        silent <= 3.0 + 1.0 + 0.5,
        "acted after {silent:.2} s of silence"
    );
    // heartbeats reach the simulation at most every 0.5 s of wall time
    // (2 s simulated at speed 4), so the last one counted may precede ours
    assert!(silent >= 0.5, "acted after only {silent:.2} s");
    // a heartbeat again: regained
    c.send(&hb).await;
    c.statustext("link regained", 3.0).await;
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_geofence_refuses_targets_outside_and_acts_on_a_breach() {
    let svc = start(&["service.speed=8"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    c.send(&param_set(
        "GF_MAX_HOR_DIST",
        50.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    c.send(&param_set(
        "GF_ACTION",
        f32::from_bits(3),
        MavParamType::MAV_PARAM_TYPE_INT32,
    ))
    .await;
    assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    take_off(&mut c, 5.0).await;
    // a goto 80 m away is refused up front, one 40 m away flies
    let (x, y) = latlon_e7(80.0, 0.0);
    c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 5.0))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], DENIED);
    c.statustext("outside the geofence", 2.0).await;
    let (x, y) = latlon_e7(40.0, 0.0);
    c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 5.0))
        .await;
    watch(&mut c, 10.0, |p| {
        (p[0] - 40.0).abs() < 1.0 && p[3].hypot(p[4]) < 0.2
    })
    .await;
    // offboard north at 3 m/s: crossing 50 m breaches, and GF_ACTION 3 returns
    let north = setpoint(
        MavFrame::MAV_FRAME_LOCAL_NED,
        0b0000_1101_1100_0111,
        [3.0, 0.0, 0.0],
        0.0,
    );
    c.send(&north).await;
    assert_eq!(c.cmd(176, [1.0, 6.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    let until = Instant::now() + Duration::from_secs(5);
    let mut breached = false;
    while Instant::now() < until && !breached {
        c.send(&north).await;
        for f in c.recv(Instant::now() + Duration::from_millis(30)).await {
            if let Some(MavMessage::STATUSTEXT(s)) = &f.msg {
                breached |= String::from_utf8_lossy(&s.text[..]).contains("Geofence breached");
            }
        }
    }
    assert!(breached, "no breach announced");
    c.heartbeat_where(|h| h.custom_mode == 0x0504_0000).await;
    let p = local(&mut c).await;
    assert!(p[0] < 60.0, "flew on to {:.1} m", p[0]);
    svc.shutdown().await;
}

async fn list_count(c: &mut Client, t: MavMissionType) -> u16 {
    c.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: t,
        },
    ))
    .await;
    match c.wait(3.0, |f| f.id == 44).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_COUNT(m)) => {
            assert_eq!(m.mission_type, t);
            m.count
        }
        other => panic!("no MISSION_COUNT: {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_uploaded_fence_polygon_binds_targets_and_downloads_as_sent() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let corners = [(-40.0, -40.0), (40.0, -40.0), (40.0, 40.0), (-40.0, 40.0)];
    let mut items: Vec<Vec<u8>> = corners
        .iter()
        .enumerate()
        .map(|(i, (n, e))| {
            let (x, y) = latlon_e7(*n, *e);
            list_item(i as u16, 5001, 4.0, x, y, 1)
        })
        .collect();
    let (x, y) = latlon_e7(20.0, 20.0);
    items.push(list_item(4, 5004, 5.0, x, y, 1));
    assert_eq!(
        upload_typed(&mut c, &items, fence).await,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(list_count(&mut c, fence).await, 5);
    assert_eq!(
        list_count(&mut c, MavMissionType::MAV_MISSION_TYPE_MISSION).await,
        0
    );
    // item 2 comes back as uploaded
    c.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq: 2,
        target_system: 1,
        target_component: 1,
        mission_type: fence,
    }))
    .await;
    match c.wait(3.0, |f| f.id == 73).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_ITEM_INT(it)) => {
            let (x, y) = latlon_e7(40.0, 40.0);
            assert_eq!(
                (it.x, it.y, it.command as u16, it.mission_type),
                (x, y, 5001, fence)
            );
        }
        other => panic!("{other:?}"),
    }
    take_off(&mut c, 5.0).await;
    // outside the polygon, and inside the exclusion circle: refused
    for (n, e) in [(60.0, 0.0), (20.0, 21.0)] {
        let (x, y) = latlon_e7(n, e);
        c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 5.0))
            .await;
        let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
        assert_eq!(ack.payload[2], DENIED, "goto {n} N {e} E accepted");
    }
    let (x, y) = latlon_e7(30.0, -10.0);
    c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 5.0))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], ACCEPTED);
    // a polygon with a missing vertex is refused and the stored fence kept
    assert_eq!(
        upload_typed(&mut c, &items[..3], fence).await,
        MavMissionResult::MAV_MISSION_INVALID
    );
    assert_eq!(list_count(&mut c, fence).await, 5);
    // clearing the fence list
    c.send(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: fence,
    }))
    .await;
    assert!(c.wait(3.0, |f| f.id == 47).await.is_some());
    assert_eq!(list_count(&mut c, fence).await, 0);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn do_orbit_circles_the_point_in_the_orbit_mode() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 8.0).await;
    let (x, y) = latlon_e7(0.0, 0.0);
    c.send_raw(&command_int(34, 6, [12.0, 2.0, 0.0, NAN], x, y, NAN))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], ACCEPTED);
    // PX4's POSCTL main mode with the ORBIT sub mode
    c.heartbeat_where(|h| h.custom_mode == 0x0103_0000).await;
    let (p, _) = watch(&mut c, 20.0, |p| (p[0].hypot(p[1]) - 12.0).abs() < 0.5).await;
    assert!((-p[2] - 8.0).abs() < 0.5);
    // on the circle, moving along it at about the asked speed
    let mut worst: f64 = 0.0;
    let mut speed: f64 = 0.0;
    for _ in 0..20 {
        let p = local(&mut c).await;
        worst = worst.max((p[0].hypot(p[1]) - 12.0).abs());
        speed = p[3].hypot(p[4]);
    }
    assert!(worst < 1.0, "off the circle by {worst:.2} m");
    assert!((speed - 2.0).abs() < 0.5, "speed {speed:.2}");
    // ORBIT_EXECUTION_STATUS at 2 Hz, as PX4 streams it: the centre, the
    // radius (positive clockwise) and the setpoint's AMSL altitude
    match c.wait(2.0, |f| f.id == 360).await.and_then(|f| f.msg) {
        Some(MavMessage::ORBIT_EXECUTION_STATUS(o)) => {
            assert_eq!((o.x, o.y, o.radius), (x, y, 12.0), "{o:?}");
            assert!((o.z - (HOME_ALT as f32 + 8.0)).abs() < 0.5, "{o:?}");
            assert_eq!(o.frame, MavFrame::MAV_FRAME_GLOBAL);
        }
        other => panic!("no ORBIT_EXECUTION_STATUS: {other:?}"),
    }
    // a radius below 1 m is accepted into the mode, as PX4 does, whose
    // orbit task then refuses it and holds where the vehicle is
    c.send_raw(&command_int(34, 6, [0.5, 2.0, 0.0, NAN], x, y, NAN))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], ACCEPTED);
    c.statustext("Orbit radius limit exceeded", 3.0).await;
    let h = c.heartbeat_where(|_| true).await;
    assert_eq!(h.custom_mode, 0x0103_0000, "still in Orbit");
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn do_set_home_moves_home_position() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let (x, y) = latlon_e7(30.0, -20.0);
    c.send_raw(&command_int(179, 0, [0.0, NAN, NAN, NAN], x, y, 488.0))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], ACCEPTED);
    assert_eq!(
        c.cmd(512, [242.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    match c.wait(3.0, |f| f.id == 242).await.and_then(|f| f.msg) {
        Some(MavMessage::HOME_POSITION(h)) => {
            assert!((h.latitude - x).abs() <= 1 && (h.longitude - y).abs() <= 1);
            assert!((h.x - 30.0).abs() < 0.01 && (h.y + 20.0).abs() < 0.01);
        }
        other => panic!("{other:?}"),
    }
    // param1 0 without a position is refused
    c.send_raw(&command_int(179, 0, [0.0, NAN, NAN, NAN], 0, 0, 0.0))
        .await;
    let ack = c.wait(3.0, |f| f.id == 77).await.expect("ACK");
    assert_eq!(ack.payload[2], DENIED);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn manual_control_sticks_fly_the_vehicle_in_position_mode() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 6.0).await;
    assert_eq!(c.cmd(176, [1.0, 3.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    c.heartbeat_where(|h| h.custom_mode == 0x0003_0000).await;
    let stick = |x: i16| {
        MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
            x,
            y: 0,
            z: 500,
            r: 0,
            buttons: 0,
            target: 1,
            ..Default::default()
        })
    };
    let start = local(&mut c).await;
    // full forward at 50 Hz: north (the vehicle faces north)
    let until = Instant::now() + Duration::from_millis(800);
    let mut last = start;
    while Instant::now() < until {
        c.send(&stick(1000)).await;
        for f in c.recv(Instant::now() + Duration::from_millis(20)).await {
            if let Some(MavMessage::LOCAL_POSITION_NED(p)) = f.msg {
                last = [p.x, p.y, p.z, p.vx, p.vy, p.vz].map(|v| v as f64);
            }
        }
    }
    assert!(
        last[0] - start[0] > 3.0,
        "moved {:.1} m north",
        last[0] - start[0]
    );
    assert!((-last[2] - 6.0).abs() < 0.5, "altitude {:.2}", -last[2]);
    // centred sticks: it brakes to a stop (from 10 m/s at 1.2 m/s^2, about
    // 10 s simulated) and then holds the position
    let until = Instant::now() + Duration::from_secs(20);
    let mut stopped = None;
    while Instant::now() < until && stopped.is_none() {
        c.send(&stick(0)).await;
        for f in c.recv(Instant::now() + Duration::from_millis(20)).await {
            if let Some(MavMessage::LOCAL_POSITION_NED(p)) = f.msg {
                if (p.vx as f64).hypot(p.vy as f64) < 0.05 {
                    stopped = Some([p.x as f64, p.y as f64]);
                }
            }
        }
    }
    let at = stopped.expect("the vehicle stopped");
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        c.send(&stick(0)).await;
        c.recv(Instant::now() + Duration::from_millis(20)).await;
    }
    let p = local(&mut c).await;
    assert!(
        (p[0] - at[0]).hypot(p[1] - at[1]) < 0.5,
        "drifted from the stop point"
    );
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_x500_airframe_hovers_at_half_throttle_and_flies_a_goto() {
    let svc = start(&["airframe=x500"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    take_off(&mut c, 5.0).await;
    // settle, then read the motors: near 1500 us and 50 % throttle
    c.reach(5.0, 0.05, 10.0).await;
    assert_eq!(c.cmd(512, [36.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    match c.wait(3.0, |f| f.id == 36).await.and_then(|f| f.msg) {
        Some(MavMessage::SERVO_OUTPUT_RAW(s)) => {
            for us in [s.servo1_raw, s.servo2_raw, s.servo3_raw, s.servo4_raw] {
                assert!((1450..=1560).contains(&us), "hover at {us} us");
            }
        }
        other => panic!("{other:?}"),
    }
    match c.wait(3.0, |f| f.id == 74).await.and_then(|f| f.msg) {
        Some(MavMessage::VFR_HUD(h)) => assert!((45..=56).contains(&h.throttle), "{}", h.throttle),
        other => panic!("{other:?}"),
    }
    let (x, y) = latlon_e7(50.0, 0.0);
    c.send_raw(&command_int(192, 6, [-1.0, 1.0, NAN, NAN], x, y, 5.0))
        .await;
    let (p, vmax) = watch(&mut c, 20.0, |p| {
        (p[0] - 50.0).hypot(p[1]) < 2.0 && p[3].hypot(p[4]) < 0.2
    })
    .await;
    assert!(vmax <= CRUISE * 1.1, "{vmax:.2} m/s");
    assert!((-p[2] - 5.0).abs() < 0.3, "altitude {:.2}", -p[2]);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_qgc_survey_of_57_items_flies_every_item_and_returns_home() {
    let svc = start(&["service.speed=50"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    // as QGroundControl's survey pattern plans it: takeoff, speed, camera
    // trigger distance, a lawnmower of 26 rows (52 waypoints), trigger off, RTL
    let (lat, lon) = latlon_e7(0.0, 0.0);
    let mut items = vec![
        mission_item(0, 22, 3, 0.0, lat, lon, 6.0),
        mission_item(1, 178, 2, 1.0, 0, 0, 0.0),
        mission_item(2, 206, 2, 5.0, 0, 0, 0.0),
    ];
    for row in 0..26u16 {
        let e = 4.0 * row as f64;
        let (a, b) = if row % 2 == 0 {
            (0.0, 10.0)
        } else {
            (10.0, 0.0)
        };
        for (k, n) in [a, b].into_iter().enumerate() {
            let seq = 3 + 2 * row + k as u16;
            let (x, y) = latlon_e7(n + 5.0, e);
            items.push(mission_item(seq, 16, 3, 0.0, x, y, 6.0));
        }
    }
    let n = items.len() as u16;
    items.push(mission_item(n, 206, 2, 0.0, 0, 0, 0.0));
    items.push(mission_item(n + 1, 20, 2, 0.0, 0, 0, 0.0));
    assert_eq!(items.len(), 57);
    // LOCAL_POSITION_NED at 100 Hz: at speed 50 the default 10 Hz samples
    // every 5 simulated seconds
    assert_eq!(
        c.cmd(511, [32.0, 10_000.0, 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    assert_eq!(
        upload(&mut c, &items).await,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(300, [0.0; 7]).await.0, ACCEPTED);
    let mut reached = Vec::new();
    let mut east: f64 = 0.0;
    let until = Instant::now() + Duration::from_secs(90);
    while reached.len() < items.len() && Instant::now() < until {
        for f in c.recv(Instant::now() + Duration::from_millis(200)).await {
            match f.msg {
                Some(MavMessage::MISSION_ITEM_REACHED(r)) if !reached.contains(&r.seq) => {
                    reached.push(r.seq)
                }
                Some(MavMessage::LOCAL_POSITION_NED(p)) => east = east.max(p.y as f64),
                _ => {}
            }
        }
    }
    let want: Vec<u16> = (0..items.len() as u16).collect();
    assert_eq!(reached, want, "items reached in order");
    // the last row is 100 m east (sampled at 100 Hz of wall time, every
    // half second simulated at speed 50)
    assert!(east > 95.0, "covered {east:.1} m east");
    // the last item returns and lands at home
    c.heartbeat_where(|h| {
        !h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    let p = local(&mut c).await;
    assert!(
        p[0].hypot(p[1]) < 1.5,
        "landed {:.1} m from home",
        p[0].hypot(p[1])
    );
    svc.shutdown().await;
}

/// Each external baseline flies the vehicle as `serve` runs it
/// (`controller.mode`): takeoff, the paper's 20 % loss on every motor held
/// and won back, and a landing to disarm, on simulated time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_baseline_takes_off_holds_the_paper_fault_and_lands() {
    for mode in ["px4", "indi", "ardupilot", "l1"] {
        let m = format!("controller.mode=\"{mode}\"");
        let svc = start(&[&m]).await;
        let mut c = Client::new(gcs(&svc), 255, 190).await;
        take_off(&mut c, 5.0).await;
        c.reach(5.0, 0.05, 20.0).await;
        assert_eq!(
            c.cmd(420, [101.0, 5.0, 0.0, 0.2, NAN, NAN, NAN]).await.0,
            ACCEPTED,
            "{mode}"
        );
        // 8 simulated seconds after the fault: the lowest height, and where
        // it ends
        let (mut t0, mut low) = (None::<u32>, f64::INFINITY);
        let last = loop {
            let Some(MavMessage::GLOBAL_POSITION_INT(g)) =
                c.wait(3.0, |f| f.id == 33).await.and_then(|f| f.msg)
            else {
                continue;
            };
            let t = *t0.get_or_insert(g.time_boot_ms);
            let alt = g.relative_alt as f64 / 1000.0;
            low = low.min(alt);
            if g.time_boot_ms.wrapping_sub(t) > 8000 {
                break alt;
            }
        };
        assert!(low > 4.3, "{mode}: fell to {low:.2} m under the fault");
        assert!((last - 5.0).abs() < 0.1, "{mode}: at {last:.2} m 8 s later");
        assert_eq!(
            c.cmd(21, [NAN, NAN, NAN, NAN, NAN, NAN, NAN]).await.0,
            ACCEPTED
        );
        c.reach(0.0, 0.05, 30.0).await;
        c.statustext("Disarmed", 20.0).await;
        svc.shutdown().await;
    }
}
