//! The service over real UDP on loopback (OS-chosen ports), driven by a
//! small MAVLink client built on the mavlink crate.
#![allow(deprecated)]

mod common;

use common::*;
use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::time::{Duration, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identity_heartbeat_and_autopilot_version() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let h = c.heartbeat().await;
    assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(h.custom_mode, 0x0304_0000);
    assert!(h
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
    assert!(!h
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
    assert_eq!(
        c.cmd(512, [148.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    let av = c.wait(2.0, |f| f.id == 148).await.and_then(|f| f.msg);
    match av {
        Some(MavMessage::AUTOPILOT_VERSION(a)) => {
            assert!(a
                .capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
            assert!(a
                .capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT));
            assert!(a
                .capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        c.cmd(512, [242.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    assert!(c.wait(2.0, |f| f.id == 242).await.is_some());
    // unsupported message id
    assert_eq!(
        c.cmd(512, [395.0, 0., 0., 0., 0., 0., 0.]).await.0,
        UNSUPPORTED
    );
    // PING and TIMESYNC
    c.send(&MavMessage::PING(PING_DATA {
        time_usec: 42,
        seq: 7,
        target_system: 0,
        target_component: 0,
    }))
    .await;
    let p = c.wait(2.0, |f| f.id == 4).await.and_then(|f| f.msg);
    assert!(
        matches!(p, Some(MavMessage::PING(p)) if p.seq == 7 && p.target_system == 255 && p.target_component == 190)
    );
    c.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1: 99,
        target_system: 1,
        target_component: 1,
    }))
    .await;
    let t = c.wait(2.0, |f| f.id == 111).await.and_then(|f| f.msg);
    assert!(matches!(t, Some(MavMessage::TIMESYNC(t)) if t.ts1 == 99 && t.tc1 > 0));
    // SET_MESSAGE_INTERVAL: ATTITUDE off, then at 50 Hz
    assert_eq!(
        c.cmd(511, [30.0, -1.0, 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    tokio::time::sleep(Duration::from_millis(200)).await;
    let got = c.wait(1.0, |f| f.id == 30).await;
    assert!(got.is_none(), "ATTITUDE still streaming after disable");
    assert_eq!(
        c.cmd(511, [30.0, 20_000.0, 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    // counted over a second of simulated time (time_boot_ms): streams keep
    // simulated time at any speed factor, as PX4's SITL does
    let boot_ms = |f: &Frame| match &f.msg {
        Some(MavMessage::ATTITUDE(a)) => Some(a.time_boot_ms),
        _ => None,
    };
    let first = c.wait(1.0, |f| f.id == 30).await.and_then(|f| boot_ms(&f));
    let t0 = first.expect("ATTITUDE at 50 Hz");
    let mut n = 0;
    loop {
        let t = c.wait(1.0, |f| f.id == 30).await.and_then(|f| boot_ms(&f));
        let t = t.expect("ATTITUDE at 50 Hz");
        if t >= t0 + 1000 {
            break;
        }
        n += 1;
    }
    assert!(
        (45..=55).contains(&n),
        "{n} ATTITUDE in 1 simulated s at 50 Hz"
    );
    assert_eq!(
        c.cmd(511, [f32::NAN, 1000.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED
    );
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takeoff_altitude_change_fault_land_and_auto_disarm() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    assert_eq!(
        c.landed_state().await,
        MavLandedState::MAV_LANDED_STATE_ON_GROUND
    );
    // a takeoff while disarmed: PX4 takes the mode (any mode may be
    // chosen disarmed) and starts it on arming
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, 3.0]).await.0,
        ACCEPTED,
        "takeoff while disarmed"
    );
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    c.heartbeat_where(|h| {
        h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, 3.0]).await.0,
        ACCEPTED
    );
    c.reach(3.0, 0.05, 10.0).await;
    assert_eq!(
        c.landed_state().await,
        MavLandedState::MAV_LANDED_STATE_IN_AIR
    );
    // disarm in the air refused without force
    assert_eq!(c.cmd(400, [0.0, 0., 0., 0., 0., 0., 0.]).await.0, DENIED);
    // altitude change
    assert_eq!(c.cmd(186, [6.0, 3.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    c.reach(6.0, 0.05, 10.0).await;
    // the paper's fault on all motors: announced, and the vehicle holds
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    let t = c.statustext("Fault injected", 2.0).await;
    assert!(t.contains("80 %"), "{t}");
    let mut worst: f64 = 0.0;
    let until = Instant::now() + Duration::from_secs_f64(3.0);
    while Instant::now() < until {
        worst = worst.max((c.altitude().await - 6.0).abs());
    }
    assert!(worst < 0.3, "deviation {worst} m after the fault");
    c.reach(6.0, 0.03, 5.0).await;
    // clear, then land
    assert_eq!(
        c.cmd(420, [101.0, 0.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    c.statustext("Fault cleared", 2.0).await;
    assert_eq!(c.cmd(21, [NAN; 7]).await.0, ACCEPTED);
    c.heartbeat_where(|h| h.custom_mode == 0x0604_0000).await;
    c.statustext("Landed", 20.0).await;
    c.statustext("Disarmed", 5.0).await;
    c.heartbeat_where(|h| {
        !h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    assert_eq!(
        c.landed_state().await,
        MavLandedState::MAV_LANDED_STATE_ON_GROUND
    );
    assert!(c.fresh_altitude().await.abs() < 0.01);
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setpoints_offboard_and_controller_telemetry() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(22, [0., 0., 0., 0., 0., 0., 2.0]).await.0, ACCEPTED);
    c.reach(2.0, 0.05, 10.0).await;
    // offboard without a setpoint stream is refused
    assert_eq!(c.cmd(176, [1.0, 6.0, 0., 0., 0., 0., 0.]).await.0, DENIED);
    let sp = |z: f32, vz: f32, mask: u16| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: 0.0,
            y: 0.0,
            z,
            vz,
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    };
    c.send(&sp(-4.0, 0.0, 2552)).await;
    assert_eq!(c.cmd(176, [1.0, 6.0, 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    for _ in 0..30 {
        c.send(&sp(-4.0, 0.0, 2552)).await;
        let h = c.heartbeat().await;
        if h.custom_mode == 0x0006_0000 && (c.altitude().await - 4.0).abs() < 0.05 {
            break;
        }
    }
    assert!((c.fresh_altitude().await - 4.0).abs() < 0.1);
    // a setpoint in a frame it cannot use is refused with a reason
    c.send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: 50.0,
            y: 0.0,
            z: -4.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(2552),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL,
            ..Default::default()
        },
    ))
    .await;
    c.statustext("frame 0 not supported", 2.0).await;
    // MAVSDK's set_velocity_body: a climb rate in BODY_NED, then hold 1 m/s down for a while
    let body = |vz: f32| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            vz,
            type_mask: PositionTargetTypemask::from_bits_truncate(0b0000_1111_1100_0111),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
            ..Default::default()
        })
    };
    let a0 = c.fresh_altitude().await;
    for _ in 0..20 {
        c.send(&body(-1.0)).await;
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let a1 = c.fresh_altitude().await;
    assert!(a1 > a0 + 0.5, "climbed {a0} -> {a1} at 1 m/s body-frame vz");
    // global-int altitude setpoint (relative frame), back to hold mode first
    assert_eq!(
        c.cmd(176, [1.0, 4.0, 3.0, 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    c.send(&MavMessage::SET_POSITION_TARGET_GLOBAL_INT(
        SET_POSITION_TARGET_GLOBAL_INT_DATA {
            alt: 5.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(0b1111_1111_1011),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ..Default::default()
        },
    ))
    .await;
    c.reach(5.0, 0.05, 10.0).await;
    // controller internals as NAMED_VALUE_FLOAT
    let t = c
        .wait(
            2.0,
            |f| matches!(&f.msg, Some(MavMessage::NAMED_VALUE_FLOAT(n)) if &n.name[..2] == b"T\0"),
        )
        .await;
    match t.and_then(|f| f.msg) {
        Some(MavMessage::NAMED_VALUE_FLOAT(n)) => assert!((0.0..=1.0).contains(&n.value)),
        _ => panic!("no T"),
    }
    assert!(c
        .wait(
            2.0,
            |f| matches!(&f.msg, Some(MavMessage::NAMED_VALUE_FLOAT(n)) if &n.name[..3] == b"K1\0")
        )
        .await
        .is_some());
    // learned MFs on request
    assert_eq!(
        c.cmd(512, [350.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    match c.wait(2.0, |f| f.id == 350).await.and_then(|f| f.msg) {
        Some(MavMessage::DEBUG_FLOAT_ARRAY(d)) => {
            // c of the NL set of e: -4 at the start, moved by the learning
            assert!((d.data[2] + 4.0).abs() < 1.0, "{}", d.data[2]);
            assert!(d.data[..42].iter().all(|v| v.is_finite()));
        }
        other => panic!("{other:?}"),
    }
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameters_list_read_set_and_refuse() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    c.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }))
    .await;
    let mut seen = std::collections::BTreeSet::new();
    let mut count = 0;
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until && (count == 0 || seen.len() < count) {
        for f in c.recv(until).await {
            if let Some(MavMessage::PARAM_VALUE(p)) = f.msg {
                count = p.param_count as usize;
                seen.insert(p.param_index);
            }
        }
    }
    assert!(
        count >= 15 && seen.len() == count,
        "{} of {count}",
        seen.len()
    );
    let name = |s: &str| {
        let mut b = [0u8; 16];
        b[..s.len()].copy_from_slice(s.as_bytes());
        b
    };
    let value_of = |f: &Frame, n: &str| match &f.msg {
        Some(MavMessage::PARAM_VALUE(p)) if p.param_id[..n.len()] == *n.as_bytes() => {
            Some(p.clone())
        }
        _ => None,
    };
    // read by name and by index
    c.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: name("MIS_TAKEOFF_ALT").into(),
    }))
    .await;
    let p = c
        .wait(2.0, |f| value_of(f, "MIS_TAKEOFF_ALT").is_some())
        .await
        .unwrap();
    let p = value_of(&p, "MIS_TAKEOFF_ALT").unwrap();
    assert_eq!(p.param_value, 2.5);
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_REAL32);
    c.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: p.param_index as i16,
        target_system: 1,
        target_component: 1,
        param_id: [0u8; 16].into(),
    }))
    .await;
    assert!(c
        .wait(2.0, |f| value_of(f, "MIS_TAKEOFF_ALT").is_some())
        .await
        .is_some());
    // set with echo
    let set = |n: &str, v: f32, t: MavParamType| {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: v,
            target_system: 1,
            target_component: 1,
            param_id: name(n).into(),
            param_type: t,
        })
    };
    c.send(&set(
        "MIS_TAKEOFF_ALT",
        4.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    let e = c
        .wait(2.0, |f| {
            value_of(f, "MIS_TAKEOFF_ALT").is_some_and(|p| p.param_value == 4.0)
        })
        .await;
    assert!(e.is_some(), "no echo of the new value");
    // out of range: echo of the current value
    c.send(&set(
        "MIS_TAKEOFF_ALT",
        -5.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    let e = c
        .wait(2.0, |f| value_of(f, "MIS_TAKEOFF_ALT").is_some())
        .await
        .unwrap();
    assert_eq!(value_of(&e, "MIS_TAKEOFF_ALT").unwrap().param_value, 4.0);
    c.send(&set(
        "MIS_TAKEOFF_ALT",
        f32::NAN,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    let e = c
        .wait(2.0, |f| value_of(f, "MIS_TAKEOFF_ALT").is_some())
        .await
        .unwrap();
    assert_eq!(value_of(&e, "MIS_TAKEOFF_ALT").unwrap().param_value, 4.0);
    // unknown names get PARAM_ERROR
    c.send(&set(
        "NO_SUCH_PARAM",
        1.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    let is_ours = |f: &Frame| matches!(&f.msg, Some(MavMessage::PARAM_ERROR(e)) if &e.param_id[..13] == b"NO_SUCH_PARAM");
    match c.wait(2.0, is_ours).await.and_then(|f| f.msg) {
        Some(MavMessage::PARAM_ERROR(e)) => {
            assert_eq!(e.error, MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST);
            assert_eq!(&e.param_id[..13], b"NO_SUCH_PARAM");
        }
        other => panic!("{other:?}"),
    }
    // integer parameter, bytewise: switch to the conventional LQR live
    c.send(&set(
        "FLQR_MODE",
        f32::from_bits(0),
        MavParamType::MAV_PARAM_TYPE_INT32,
    ))
    .await;
    let e = c
        .wait(2.0, |f| value_of(f, "FLQR_MODE").is_some())
        .await
        .unwrap();
    let p = value_of(&e, "FLQR_MODE").unwrap();
    assert_eq!(p.param_value.to_bits(), 0);
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    // a takeoff without altitude uses the new MIS_TAKEOFF_ALT, flown by the LQR
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(22, [NAN; 7]).await.0, ACCEPTED);
    c.reach(4.0, 0.1, 15.0).await;
    let t = c
        .wait(
            2.0,
            |f| matches!(&f.msg, Some(MavMessage::NAMED_VALUE_FLOAT(n)) if &n.name[..2] == b"T\0"),
        )
        .await;
    assert!(
        matches!(t.and_then(|f| f.msg), Some(MavMessage::NAMED_VALUE_FLOAT(n)) if n.value == 0.0)
    );
    // per-motor effectiveness as a parameter
    c.send(&set(
        "SIM_MOT2_EFF",
        0.7,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    ))
    .await;
    c.statustext("motor 2 at 70 %", 2.0).await;
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_gets_the_right_ack_and_the_vehicle_keeps_flying() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    // garbage and truncated frames are skipped
    c.send_raw(b"\xfd\x09garbage-not-mavlink").await;
    c.send_raw(&[0xfd; 300]).await;
    c.send_raw(&[]).await;
    c.heartbeat().await;
    assert_eq!(c.cmd(31000, [0.0; 7]).await.0, UNSUPPORTED, "unknown id");
    assert_eq!(
        c.cmd(400, [2.0, 0., 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "arm param1 2"
    );
    assert_eq!(
        c.cmd(400, [NAN, 0., 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "arm NaN"
    );
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, f32::INFINITY])
            .await
            .0,
        DENIED,
        "inf alt"
    );
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, -3.0]).await.0,
        DENIED,
        "negative alt"
    );
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, 1e9]).await.0,
        DENIED,
        "above max alt"
    );
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, 47.5, 8.6, 3.0]).await.0,
        DENIED,
        "takeoff target 11 km away"
    );
    c.statustext("km from home", 2.0).await;
    assert_eq!(
        c.cmd(22, [NAN, NAN, NAN, NAN, NAN, NAN, 3.0]).await.0,
        ACCEPTED
    );
    c.reach(3.0, 0.05, 10.0).await;
    assert_eq!(
        c.cmd(186, [NAN, 3.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "NaN altitude"
    );
    assert_eq!(
        c.cmd(186, [5.0, 1.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "unsupported frame"
    );
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 7.0, NAN, NAN, NAN, NAN]).await.0,
        DENIED,
        "motor 7"
    );
    // param4 outside (0, 1): the SIM_FAULT_FRAC default (20 %)
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 1.0, 1.5, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    c.statustext("motor 1 at 80 %", 2.0).await;
    assert_eq!(
        c.cmd(420, [101.0, 0.0, 1.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 1.0, f32::NEG_INFINITY, NAN, NAN, NAN])
            .await
            .0,
        DENIED
    );
    assert_eq!(
        c.cmd(420, [101.0, 3.0, 1.0, NAN, NAN, NAN, NAN]).await.0,
        UNSUPPORTED,
        "GARBAGE"
    );
    // sensors: GPS off is simulated (and cleared), a wrong gyro (PX4's SITL
    // answers UNSUPPORTED too) and an optical-flow sensor are not
    assert_eq!(
        c.cmd(420, [4.0, 1.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED,
        "GPS off"
    );
    assert_eq!(
        c.cmd(420, [4.0, 0.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED,
        "GPS ok"
    );
    assert_eq!(
        c.cmd(420, [0.0, 4.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        UNSUPPORTED,
        "gyro wrong"
    );
    assert_eq!(
        c.cmd(420, [5.0, 1.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        UNSUPPORTED,
        "optical flow"
    );
    assert_eq!(
        c.cmd(176, [1.0, 9.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "unknown mode"
    );
    assert_eq!(
        c.cmd(176, [1.0, 4.0, 4.0, 0., 0., 0., 0.]).await.0,
        DENIED,
        "mission mode"
    );
    assert_eq!(c.cmd(300, [0.0; 7]).await.0, DENIED, "mission start");
    assert_eq!(
        c.cmd(511, [30.0, -7.0, 0., 0., 0., 0., 0.]).await.0,
        DENIED,
        "bad interval"
    );
    // DO_REPOSITION as COMMAND_INT far away: DENIED
    let mut payload = Vec::new();
    for v in [NAN, NAN, NAN, NAN] {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    payload.extend_from_slice(&(475_000_000i32).to_le_bytes());
    payload.extend_from_slice(&(86_000_000i32).to_le_bytes());
    payload.extend_from_slice(&(5.0f32).to_le_bytes());
    payload.extend_from_slice(&192u16.to_le_bytes());
    payload.extend_from_slice(&[1, 1, 6, 0, 0]);
    let f = raw_v2_frame(
        9,
        255,
        190,
        COMMAND_INT_DATA::ID,
        &payload,
        COMMAND_INT_DATA::EXTRA_CRC,
    );
    c.send_raw(&f).await;
    let ack = c
        .wait(3.0, |f| f.id == 77 && f.payload[0] == 192)
        .await
        .unwrap();
    assert_eq!(ack.payload[2], DENIED);
    // the vehicle is still flying at 3 m, armed
    c.heartbeat_where(|h| {
        h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    assert!((c.fresh_altitude().await - 3.0).abs() < 0.05);
    // commands for another system are ignored
    let mut payload = vec![0u8; 28];
    payload.extend_from_slice(&400u16.to_le_bytes());
    payload.extend_from_slice(&[42, 1, 0]);
    let f = raw_v2_frame(
        10,
        255,
        190,
        COMMAND_LONG_DATA::ID,
        &payload,
        COMMAND_LONG_DATA::EXTRA_CRC,
    );
    c.send_raw(&f).await;
    assert!(c.wait(1.0, |f| f.id == 77).await.is_none());
    // forced disarm in the air is honoured
    assert_eq!(
        c.cmd(400, [0.0, 21196.0, 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn several_clients_at_once_are_answered_at_their_own_address() {
    let svc = start(&[]).await;
    let addr = gcs(&svc);
    let mut a = Client::new(addr, 255, 190).await;
    let mut b = Client::new(addr, 254, 1).await;
    a.heartbeat().await;
    b.heartbeat().await;
    let (r, ts, tc) = a.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await;
    assert_eq!((r, ts, tc), (ACCEPTED, 255, 190));
    assert_eq!(a.cmd(22, [NAN; 7]).await.0, ACCEPTED);
    let (r, ts, tc) = b.cmd(512, [148.0, 0., 0., 0., 0., 0., 0.]).await;
    assert_eq!((r, ts, tc), (ACCEPTED, 254, 1));
    // both keep receiving telemetry
    a.altitude().await;
    b.altitude().await;
    // the API link answers too, with the same system id
    let api = svc.links.iter().find(|(n, _)| n == "api").unwrap().1;
    let mut m = Client::new(api, 245, 190).await;
    let f = m.wait(3.0, |f| f.id == 0).await.unwrap();
    assert_eq!(f.sys, 1);
    m.heartbeat_where(|h| {
        h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn instance_offsets_system_id() {
    let svc = start(&["service.instance=2"]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let f = c.wait(3.0, |f| f.id == 0).await.unwrap();
    assert_eq!(f.sys, 3);
    // commands addressed to the shifted id are answered
    let mut payload = Vec::new();
    for v in [148.0f32, 0., 0., 0., 0., 0., 0.] {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    payload.extend_from_slice(&512u16.to_le_bytes());
    payload.extend_from_slice(&[3, 1, 0]);
    let fr = raw_v2_frame(
        0,
        255,
        190,
        COMMAND_LONG_DATA::ID,
        &payload,
        COMMAND_LONG_DATA::EXTRA_CRC,
    );
    c.send_raw(&fr).await;
    assert!(c.wait(3.0, |f| f.id == 148).await.is_some());
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vertical_mission_upload_download_fly_and_refusals() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let (lat, lon) = (473_977_420, 85_455_940); // home
                                                // a waypoint 22 km from home is refused with a reason
    let far = [mission_item(0, 16, 6, 0.0, lat + 2_000_000, lon, 5.0)];
    assert_eq!(
        upload(&mut c, &far).await,
        MavMissionResult::MAV_MISSION_DENIED
    );
    c.statustext("km from home", 2.0).await;
    // an unsupported command (CONDITION_DELAY, which PX4's feasibility
    // checker rejects too)
    let bad = [mission_item(0, 112, 6, 0.0, lat, lon, 5.0)];
    assert_eq!(
        upload(&mut c, &bad).await,
        MavMissionResult::MAV_MISSION_UNSUPPORTED
    );
    // mission start without a mission
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(176, [1.0, 4.0, 4.0, 0., 0., 0., 0.]).await.0, DENIED);
    // takeoff to 3 m, waypoint at 5 m held 1 s, change speed (skipped), land
    let items = [
        mission_item(0, 22, 6, 0.0, lat, lon, 3.0),
        mission_item(1, 16, 6, 1.0, lat, lon, 5.0),
        mission_item(2, 178, 2, 1.0, 0, 0, 0.0),
        mission_item(3, 21, 6, 0.0, 0, 0, 0.0),
    ];
    assert_eq!(
        upload(&mut c, &items).await,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    // download gives the same items back
    c.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))
    .await;
    let n = match c.wait(2.0, |f| f.id == 44).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_COUNT(m)) => m.count,
        other => panic!("{other:?}"),
    };
    assert_eq!(n, 4);
    c.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq: 1,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }))
    .await;
    match c.wait(2.0, |f| f.id == 73).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_ITEM_INT(m)) => {
            assert_eq!(
                (m.seq, m.command, m.z, m.x),
                (1, MavCmd::MAV_CMD_NAV_WAYPOINT, 5.0, lat)
            );
        }
        other => panic!("{other:?}"),
    }
    // fly it
    assert_eq!(
        c.cmd(176, [1.0, 4.0, 4.0, 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    // items are reached from now on (the heartbeat that shows Mission
    // may come up to a second later: 1 Hz, as PX4's)
    let mut reached = Vec::new();
    let until = Instant::now() + Duration::from_secs(20);
    while reached.len() < 4 && Instant::now() < until {
        if let Some(MavMessage::MISSION_ITEM_REACHED(r)) =
            c.wait(1.0, |f| f.id == 46).await.and_then(|f| f.msg)
        {
            if !reached.contains(&r.seq) {
                reached.push(r.seq);
            }
        }
    }
    assert_eq!(reached, vec![0, 1, 2, 3]);
    c.statustext("Mission complete", 5.0).await;
    c.heartbeat_where(|h| {
        !h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    })
    .await;
    match c.wait(3.0, |f| f.id == 42).await.and_then(|f| f.msg) {
        Some(MavMessage::MISSION_CURRENT(m)) => {
            assert_eq!(m.total, 4);
            assert_eq!(m.mission_state, MissionState::MISSION_STATE_COMPLETE);
        }
        other => panic!("{other:?}"),
    }
    // clear
    c.send(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }))
    .await;
    assert!(matches!(
        c.wait(2.0, |f| f.id == 47).await.and_then(|f| f.msg),
        Some(MavMessage::MISSION_ACK(a)) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED
    ));
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_frames_cannot_break_the_service() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    assert_eq!(c.cmd(400, [1.0, 0., 0., 0., 0., 0., 0.]).await.0, ACCEPTED);
    assert_eq!(c.cmd(22, [NAN; 7]).await.0, ACCEPTED);
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let specials = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        f32::MIN,
        -0.0,
        1e-40,
        21196.0,
        101.0,
    ];
    let cmds = [
        16u16, 17, 20, 21, 22, 176, 178, 185, 186, 192, 300, 400, 410, 420, 511, 512, 519, 520,
    ];
    let msgs = [
        (COMMAND_INT_DATA::ID, COMMAND_INT_DATA::EXTRA_CRC, 35usize),
        (
            SET_POSITION_TARGET_LOCAL_NED_DATA::ID,
            SET_POSITION_TARGET_LOCAL_NED_DATA::EXTRA_CRC,
            53,
        ),
        (
            SET_POSITION_TARGET_GLOBAL_INT_DATA::ID,
            SET_POSITION_TARGET_GLOBAL_INT_DATA::EXTRA_CRC,
            53,
        ),
        (PARAM_SET_DATA::ID, PARAM_SET_DATA::EXTRA_CRC, 23),
        (
            MISSION_ITEM_INT_DATA::ID,
            MISSION_ITEM_INT_DATA::EXTRA_CRC,
            38,
        ),
        (MISSION_COUNT_DATA::ID, MISSION_COUNT_DATA::EXTRA_CRC, 9),
        (SET_MODE_DATA::ID, SET_MODE_DATA::EXTRA_CRC, 6),
        (
            FILE_TRANSFER_PROTOCOL_DATA::ID,
            FILE_TRANSFER_PROTOCOL_DATA::EXTRA_CRC,
            254,
        ),
    ];
    let t0 = Instant::now();
    for i in 0..3000u32 {
        let r = rnd();
        if i % 3 == 0 {
            // COMMAND_LONG with special or random parameters
            let mut p = [0f32; 7];
            for (k, v) in p.iter_mut().enumerate() {
                let x = rnd();
                *v = if x % 3 == 0 {
                    specials[(x >> 8) as usize % specials.len()]
                } else {
                    ((x >> 16) as i32 as f32) / 1000.0 * if k == 0 { 0.001 } else { 1.0 }
                };
            }
            let cmd = if r % 4 == 0 {
                (r >> 20) as u16
            } else {
                cmds[(r >> 8) as usize % cmds.len()]
            };
            c.command(cmd, p).await;
        } else if i % 3 == 1 {
            // a valid frame of another message with random payload bytes
            let (id, crc, len) = msgs[(r >> 8) as usize % msgs.len()];
            let mut payload: Vec<u8> = (0..len).map(|_| rnd() as u8).collect();
            if payload.len() > 6 && r % 2 == 0 {
                payload[..4].copy_from_slice(&f32::NAN.to_le_bytes());
            }
            let f = raw_v2_frame(i as u8, 255, 190, id, &payload, crc);
            c.send_raw(&f).await;
        } else {
            // garbage and corrupted frames
            let n = (r % 300) as usize;
            let mut junk: Vec<u8> = (0..n).map(|_| rnd() as u8).collect();
            if !junk.is_empty() && r % 2 == 0 {
                junk[0] = 0xfd;
            }
            c.send_raw(&junk).await;
        }
        if i % 200 == 0 {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            break;
        }
    }
    // still alive: it answers, streams, and its state is finite
    tokio::time::sleep(Duration::from_millis(300)).await;
    loop {
        // drain replies to the random commands: a 300 ms window without an ACK
        let until = Instant::now() + Duration::from_millis(300);
        let mut acks = 0;
        while Instant::now() < until {
            acks += c.recv(until).await.iter().filter(|f| f.id == 77).count();
        }
        if acks == 0 {
            break;
        }
    }
    assert_eq!(
        c.cmd(512, [148.0, 0., 0., 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    // through the simulation thread, which still steps
    assert_eq!(
        c.cmd(176, [1.0, 4.0, 3.0, 0., 0., 0., 0.]).await.0,
        ACCEPTED
    );
    c.heartbeat().await;
    let t1 = svc.sim.snapshot().tick;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let s = svc.sim.snapshot();
    assert!(s.tick > t1, "simulation stopped");
    assert!(s
        .pos
        .iter()
        .chain(s.vel.iter())
        .chain(s.pwm.iter())
        .all(|v| v.is_finite()));
    assert!(s.pos[2] >= 0.0);
    assert!(s.theta.iter().all(|v| v.is_finite()));
    svc.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sys_failure_en_gates_failure_injection() {
    let svc = start(&[]).await;
    let mut c = Client::new(gcs(&svc), 255, 190).await;
    let set = |v: i32| {
        let mut id = [0u8; 16];
        id[..14].copy_from_slice(b"SYS_FAILURE_EN");
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: f32::from_bits(v as u32),
            target_system: 1,
            target_component: 1,
            param_id: id.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT32,
        })
    };
    c.send(&set(0)).await;
    match c.wait(2.0, |f| f.id == 22).await.and_then(|f| f.msg) {
        Some(MavMessage::PARAM_VALUE(p)) => assert_eq!(p.param_value.to_bits(), 0),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        DENIED
    );
    c.statustext("SYS_FAILURE_EN", 2.0).await;
    c.send(&set(1)).await;
    assert!(c.wait(2.0, |f| f.id == 22).await.is_some());
    assert_eq!(
        c.cmd(420, [101.0, 5.0, 0.0, NAN, NAN, NAN, NAN]).await.0,
        ACCEPTED
    );
    svc.shutdown().await;
}

/// PX4 SITL's links forward (`-f`, `Mavlink::forward_message`): a payload
/// component on the onboard payload link (14280 + instance) is seen by a
/// ground station on the GCS link, a command addressed to that component
/// reaches it, and a command for the autopilot alone is answered, not
/// forwarded. A link that has heard no component gets nothing forwarded.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_are_forwarded_between_links_to_components_seen_there() {
    let svc = start(&[]).await;
    let payload = svc.links.iter().find(|(n, _)| n == "payload").unwrap().1;
    let mut g = Client::new(gcs(&svc), 255, 190).await;
    let mut p = Client::new(payload, 42, 100).await;
    let battery = MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        id: 7,
        battery_remaining: 55,
        ..Default::default()
    });
    let mut got = None;
    for _ in 0..5 {
        p.send(&battery).await;
        got = g
            .wait(1.0, |f| f.id == BATTERY_STATUS_DATA::ID && f.sys == 42)
            .await;
        if got.is_some() {
            break;
        }
    }
    match got.and_then(|f| f.msg) {
        Some(MavMessage::BATTERY_STATUS(b)) => assert_eq!((b.id, b.battery_remaining), (7, 55)),
        other => panic!("the payload's battery never reached the ground station: {other:?}"),
    }
    // the ground station commands the payload component through the vehicle
    let cmd = |ts: u8, tc: u8, c: MavCmd| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            target_system: ts,
            target_component: tc,
            command: c,
            ..Default::default()
        })
    };
    g.send(&cmd(42, 100, MavCmd::MAV_CMD_REQUEST_MESSAGE)).await;
    let f = p
        .wait(3.0, |f| f.id == COMMAND_LONG_DATA::ID && f.sys == 255)
        .await;
    match f.and_then(|f| f.msg) {
        Some(MavMessage::COMMAND_LONG(c)) => {
            assert_eq!((c.target_system, c.target_component), (42, 100))
        }
        other => panic!("the command for the payload was not forwarded: {other:?}"),
    }
    // for the autopilot alone: answered on the GCS link, not forwarded
    g.send(&cmd(1, 1, MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES))
        .await;
    assert!(g
        .wait(3.0, |f| f.id == COMMAND_ACK_DATA::ID)
        .await
        .is_some());
    assert!(
        p.wait(1.0, |f| f.id == COMMAND_LONG_DATA::ID && f.sys == 255)
            .await
            .is_none(),
        "a command for the autopilot was forwarded"
    );
    svc.shutdown().await;
}
