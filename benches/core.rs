//! Criterion benchmarks of the control core: `cargo bench --bench core`.

use criterion::{criterion_group, criterion_main, Criterion};
use fuzzy_lqr_sitl::config::{Config, ControllerMode};
use fuzzy_lqr_sitl::control::altitude::{AltInput, AltOptions, AltitudeController};
use fuzzy_lqr_sitl::control::fuzzy::{FuzzySystem, N_PARAMS};
use fuzzy_lqr_sitl::control::tuner::Tuner;
use fuzzy_lqr_sitl::model::{Plant, PlantParams};
use fuzzy_lqr_sitl::sim::experiment::{run_episode, Scenario};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Command, Vehicle};
use mavlink::Message;
use std::hint::black_box;

fn learning() -> AltOptions {
    let cfg = Config::default();
    AltOptions {
        mode: ControllerMode::FuzzyLqr,
        learning: true,
        ..options_from_config(&cfg)
    }
}

fn benches(c: &mut Criterion) {
    let cfg = Config::default();
    let f = FuzzySystem::from_config(&cfg.fuzzy);
    let inputs = [(0.5, -2.0), (2.37, 7.05), (-0.87, -6.69), (1.33, -16.1)];

    c.bench_function("fuzzy_output_eq9", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) & 3;
            let (e, ed) = inputs[i];
            black_box(f.output(black_box(e), black_box(ed)))
        })
    });

    c.bench_function("fuzzy_output_with_gradient", |b| {
        let mut g = [0.0; N_PARAMS];
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) & 3;
            let (e, ed) = inputs[i];
            black_box(f.output_with_grad(black_box(e), black_box(ed), &mut g))
        })
    });

    c.bench_function("ekf_update_42_params", |b| {
        let t0 = {
            let mut t = Tuner::new(&cfg.ekf, &f);
            t.sens = [0.01, 0.02, 0.0, 0.001];
            t
        };
        let (mut t, mut fz) = (t0.clone(), f.clone());
        let mut k = 0u32;
        // hot cache as in the control loop; restored every 64 updates
        // (amortised copy included) so every call applies an update
        b.iter(|| {
            k += 1;
            if k == 64 {
                t.clone_from(&t0);
                fz.clone_from(&f);
                k = 0;
            }
            let eps = if k & 1 == 0 { 0.01 } else { -0.01 };
            black_box(t.learn(&mut fz, 0.5, -2.0, black_box(eps)))
        })
    });

    c.bench_function("plant_rk4_step", |b| {
        let mut p = Plant::new(PlantParams::from_config(&cfg.plant));
        p.set_hover(1.0);
        b.iter(|| {
            p.set_pwm(black_box([0.0287, 0.0286, 0.0285, 0.0286]));
            p.step();
            black_box(p.state.pos[2])
        })
    });

    // A vehicle 20 ms after the paper's fault, while the EKF is learning:
    // each measured step runs plant + attitude + fuzzy-LQR + one EKF update.
    let v0 = {
        let mut v = Vehicle::new_airborne(&cfg, learning(), 1.0).unwrap();
        v.autopilot.setpoint_z = 1.0;
        for _ in 0..2000 {
            v.step();
        }
        v.apply(Command::SetEffectiveness {
            motor: 0,
            effectiveness: 0.8,
        })
        .unwrap();
        for _ in 0..20 {
            v.step();
        }
        let before = v.autopilot.alt.tuner.updates;
        let mut probe = v.clone();
        probe.step();
        assert_eq!(
            probe.autopilot.alt.tuner.updates,
            before + 1,
            "EKF must update in the benchmarked step"
        );
        v
    };
    // The serve default: the x500 on typical sensors with the inertial
    // filter, hovering with the learning EKF on: one step is the sensor
    // models, the filter, the autopilot and the plant.
    let vs = {
        let cfg =
            fuzzy_lqr_sitl::config::load_with(fuzzy_lqr_sitl::config::Defaults::serve(), None, &[])
                .unwrap();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        // the attitude estimate aligns for 2 s before arming is allowed
        for _ in 0..2_500 {
            v.step();
        }
        v.apply(Command::Arm { force: false }).unwrap();
        v.apply(Command::Takeoff {
            altitude_m: Some(5.0),
        })
        .unwrap();
        for _ in 0..15_000 {
            v.step();
        }
        v.events.clear();
        assert_eq!(v.autopilot.estimator_name(), "ins");
        v
    };
    c.bench_function("full_step_typical_sensors_and_ins", |b| {
        let mut v = vs.clone();
        let mut k = 0u32;
        b.iter(|| {
            k += 1;
            if k == 1000 {
                v.clone_from(&vs);
                k = 0;
            }
            v.step();
            v.events.clear();
            black_box(v.world.plant().state.pos[2])
        })
    });
    c.bench_function("full_control_step_with_ekf", |b| {
        let mut v = v0.clone();
        let mut k = 0u32;
        // restored every 32 steps (amortised copy included), so the EKF
        // updates in every measured step as it does just after the fault
        b.iter(|| {
            k += 1;
            if k == 32 {
                v.clone_from(&v0);
                k = 0;
            }
            v.step();
            black_box(v.world.plant().state.pos[2])
        })
    });

    let mut g = c.benchmark_group("scenario");
    g.sample_size(20);
    g.bench_function("fault_20s_1khz_learning", |b| {
        b.iter(|| {
            let (v, _) = run_episode(&cfg, Scenario::Fault, learning(), None, false).unwrap();
            black_box(v.world.plant().state.pos[2])
        })
    });
    g.bench_function("step_20s_1khz_learning", |b| {
        b.iter(|| {
            let (v, _) = run_episode(&cfg, Scenario::Step, learning(), None, false).unwrap();
            black_box(v.world.plant().state.pos[2])
        })
    });
    g.finish();
}

/// Ingress decoding without sockets: a 64-frame datagram of COMMAND_LONGs
/// read, decoded and mapped to actions (unsigned), and one signed frame
/// verified. Frames per second per core = 64 / time per datagram.
fn ingress(c: &mut Criterion) {
    use fuzzy_lqr_sitl::mavlink::command;
    use fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame;
    use fuzzy_lqr_sitl::mavlink::geo::Home;
    use fuzzy_lqr_sitl::mavlink::signing::Signer;
    use mavlink::dialects::common::{MavMessage, COMMAND_LONG_DATA};
    use mavlink::MessageData;
    let cfg = Config::default();
    let snap = Vehicle::new(&cfg, options_from_config(&cfg))
        .unwrap()
        .snapshot();
    let home = Home {
        lat_deg: 47.4,
        lon_deg: 8.5,
        alt_m: 488.0,
    };
    let mut payload = Vec::new();
    for v in [1.0f32, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0] {
        payload.extend_from_slice(&v.to_le_bytes());
    }
    payload.extend_from_slice(&176u16.to_le_bytes());
    payload.extend_from_slice(&[1, 1, 0]);
    let one = raw_v2_frame(
        0,
        255,
        190,
        COMMAND_LONG_DATA::ID,
        &payload,
        COMMAND_LONG_DATA::EXTRA_CRC,
    );
    let dgram: Vec<u8> = (0..64).flat_map(|_| one.clone()).collect();
    c.bench_function("ingress_datagram_64_commands", |b| {
        b.iter(|| {
            let mut r = mavlink::MavlinkReader::new(black_box(&dgram[..]));
            let mut n = 0;
            while let Ok(raw) = r.read_any_raw_message::<MavMessage>() {
                if let Some(cmd) = command::decode_command(raw.message_id(), raw.payload()) {
                    black_box(command::command_action(&cmd, &snap, &home));
                    n += 1;
                }
            }
            n
        })
    });
    let key = [9u8; 32];
    let signer = Signer::new(key, 0, false);
    let peer = Signer::new(key, 0, false);
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    let h = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let msg =
        MavMessage::parse(mavlink::MavlinkVersion::V2, COMMAND_LONG_DATA::ID, &payload).unwrap();
    raw.serialize_message_for_signing(h, &msg);
    let mut ts = 37_600_000_000_000u64;
    c.bench_function("ingress_verify_signed_frame", |b| {
        b.iter(|| {
            // a fresh timestamp each time, as a live peer sends
            ts += 1;
            peer.sign(&mut raw, ts);
            let m = mavlink::MAVLinkMessageRaw::V2(raw);
            black_box(signer.verify(&m, ts))
        })
    });
}

/// The flight-log writer: one frame (a 44-byte ATTITUDE frame) recorded,
/// buffered, and flushed as the service flushes it (every 100 ms).
fn tlog(c: &mut Criterion) {
    use fuzzy_lqr_sitl::config::{TlogConfig, TlogSplit};
    let dir = std::env::temp_dir().join(format!("flqr-bench-tlog-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let t = fuzzy_lqr_sitl::tlog::Tlog::open(&TlogConfig {
        dir: Some(dir.display().to_string()),
        split: TlogSplit::Run,
        max_file_mb: 64.0,
        max_files: 4,
    })
    .unwrap();
    let frame = fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame(0, 1, 1, 30, &[7u8; 28], 39);
    let mut n = 0u64;
    c.bench_function("tlog_record_frame", |b| {
        b.iter(|| {
            t.record(black_box(&frame));
            n += 1;
            // the service's flusher ticks every 50 ms; at a few thousand
            // frames a second that is a flush per few hundred frames
            if n.is_multiple_of(256) {
                t.tick(false);
            }
        })
    });
    t.close();
    let _ = std::fs::remove_dir_all(&dir);
}

/// One altitude step of each controller (its own rate inside: PX4's
/// cascade runs every 10th call, INDI every 2nd, ArduCopter's every 2.5th,
/// so their figure is the cost per 1 kHz tick, as the vehicle pays it).
fn controllers(c: &mut Criterion) {
    let cfg = Config::default();
    let gains = fuzzy_lqr_sitl::autopilot::gains_from_config(&cfg).unwrap();
    let base = options_from_config(&cfg);
    let mut g = c.benchmark_group("altitude_step");
    for (name, mode, learning) in [
        ("lqr", ControllerMode::Lqr, false),
        ("fuzzy_lqr_learning", ControllerMode::FuzzyLqr, true),
        ("px4", ControllerMode::Px4, false),
        ("indi", ControllerMode::Indi, false),
        ("l1", ControllerMode::L1, false),
        ("ardupilot", ControllerMode::Ardupilot, false),
    ] {
        let opts = AltOptions {
            mode,
            learning,
            ..base
        };
        let mut a = AltitudeController::new(&cfg, gains.clone(), opts);
        a.reset(0.0);
        let mut k = 0u32;
        g.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let z = 0.01 * (k % 100) as f64;
                let out = a.step(black_box(&AltInput {
                    r: 1.0,
                    rate: None,
                    z,
                    z_dot: 0.1,
                    specific_force: 9.9,
                    tilt: 1.0,
                    pwm_applied: [0.03; 4],
                    z_var: 0.0,
                    force_measured: true,
                }));
                black_box(out.pwm)
            })
        });
    }
    g.finish();
}

criterion_group!(core, benches, ingress, tlog, controllers);
criterion_main!(core);
