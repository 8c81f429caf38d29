//! Configuration errors and property tests of the core's invariants.

use fuzzy_lqr_sitl::config::{self, Config, ConfigError};
use fuzzy_lqr_sitl::control::fuzzy::{FuzzySystem, N_PARAMS};
use fuzzy_lqr_sitl::control::tuner::Tuner;
use fuzzy_lqr_sitl::sim::vehicle::{
    options_from_config, Command, FlightMode, OrbitYaw, Sticks, Vehicle, XySetpoint,
};
use proptest::prelude::*;

fn err(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match config::load(None, &sets) {
        Ok(_) => panic!("{sets:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn embedded_default_is_valid_and_round_trips() {
    let c = Config::default();
    let v = serde_json::to_value(&c).unwrap();
    assert_eq!(config::from_value(v).unwrap(), c);
}

#[test]
fn bad_values_name_field_value_and_range() {
    let e = err(&["plant.mass_kg=-1"]);
    assert!(
        e.contains("plant.mass_kg") && e.contains("-1") && e.contains("(0, 100]"),
        "{e}"
    );
    let e = err(&["scenario.fault.effectiveness=1.5"]);
    assert!(
        e.contains("scenario.fault.effectiveness") && e.contains("1.5") && e.contains("[0, 1]"),
        "{e}"
    );
    let e = err(&["scenario.fault.motors=[0,5]"]);
    assert!(
        e.contains("scenario.fault.motors") && e.contains("1..=4"),
        "{e}"
    );
    let e = err(&["plant.dt_s=NaN"]);
    assert!(e.contains("plant.dt_s"), "{e}");
    let e = err(&["plant.nope=1"]);
    assert!(
        e.contains("plant.nope") && e.contains("unknown field"),
        "{e}"
    );
    let e = err(&["controller.mode=pid"]);
    assert!(e.contains("controller.mode"), "{e}");
    let e = err(&["lqr.q_diag=[1,2,3]"]);
    assert!(e.contains("lqr.q_diag"), "{e}");
    let e = err(&["fuzzy.rules.0.0=X"]);
    assert!(e.contains("fuzzy.rules.0.0") && e.contains("\"Z\""), "{e}");
    let e = err(&["scenario.step_m"]);
    assert!(e.contains("dotted.path=value"), "{e}");
    let e = err(&["service.signing.gcs_key_hex=abc"]);
    assert!(
        e.contains("service.signing.gcs_key_hex") && e.contains("64 hexadecimal"),
        "{e}"
    );
    assert!(!e.contains("abc"), "keys are not echoed: {e}");
    let ok = config::load(
        None,
        &[format!("service.signing.api_key_hex={}", "0f".repeat(32))],
    )
    .unwrap();
    assert_eq!(
        config::parse_key(ok.service.signing.api_key_hex.as_deref().unwrap()),
        Some([0x0f; 32])
    );
    let e = err(&["service.gcs_bind=localhost"]);
    assert!(e.contains("service.gcs_bind"), "{e}");
}

#[test]
fn config_file_merges_and_rejects_unknown_fields() {
    let dir = std::env::temp_dir().join(format!("flqr-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.json");
    std::fs::write(&good, r#"{"plant": {"mass_kg": 1.5}}"#).unwrap();
    let c = config::load(good.to_str(), &[]).unwrap();
    assert_eq!(c.plant.mass_kg, 1.5);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"plant": {"mass": 1.5}}"#).unwrap();
    match config::load(bad.to_str(), &[]) {
        Err(ConfigError::Invalid { field, .. }) => assert_eq!(field, "plant.mass"),
        other => panic!("{other:?}"),
    }
    let broken = dir.join("broken.json");
    std::fs::write(&broken, "{ not json").unwrap();
    assert!(config::load(broken.to_str(), &[]).is_err());
    assert!(config::load(Some("/nonexistent/x.json"), &[]).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn memberships_stay_in_unit_interval(e in -10.0f64..10.0, ed in -50.0f64..50.0) {
        let f = FuzzySystem::from_config(&Config::default().fuzzy);
        let (fe, fd) = f.memberships(e, ed);
        for m in fe.iter().chain(fd.iter()) {
            prop_assert!((0.0..=1.0).contains(m));
        }
        let o = f.output(e, ed);
        prop_assert!((0.0..=1.0).contains(&o.t));
        let y = f.output_maxmin(e, ed);
        prop_assert!((-1.0..=1.0).contains(&y));
    }

    #[test]
    fn projection_keeps_a_valid_fuzzy_system(noise in prop::collection::vec(-3.0f64..3.0, N_PARAMS)) {
        let cfg = Config::default();
        let f = FuzzySystem::from_config(&cfg.fuzzy);
        let t = Tuner::new(&cfg.ekf, &f);
        let mut th = f.theta;
        for (x, n) in th.iter_mut().zip(&noise) {
            *x += n * x.abs().max(0.3);
        }
        t.project(&mut th);
        for (off, n) in [(0usize, 5usize), (15, 5), (30, 4)] {
            for i in 0..n {
                let o = off + 3 * i;
                prop_assert!(th[o] > 0.0 && th[o + 1] > 0.0);
                if i > 0 {
                    prop_assert!(th[o + 2] > th[o - 1]);
                }
            }
        }
        let g = FuzzySystem { theta: th, ..f };
        for k in 0..200 {
            let e = -4.0 + 8.0 * k as f64 / 199.0;
            let ed = -20.0 + 40.0 * k as f64 / 199.0;
            let (fe, fd) = g.memberships(e, ed);
            prop_assert!(fe.iter().any(|m| *m > 0.0) && fd.iter().any(|m| *m > 0.0));
        }
    }

    #[test]
    fn no_command_sequence_puts_nan_into_the_motors(
        cmds in prop::collection::vec((0u8..18, -1e3f64..1e3, any::<bool>()), 1..25)
    ) {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let specials = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e300];
        for (i, (kind, x, special)) in cmds.into_iter().enumerate() {
            let x = if special { specials[i % specials.len()] } else { x };
            let c = match kind {
                0 => Command::Arm { force: false },
                1 => Command::Takeoff { altitude_m: Some(x) },
                2 => Command::SetAltitude(x),
                3 => Command::SetClimbRate(x),
                4 => Command::SetEffectiveness { motor: (i % 6) as u8, effectiveness: x },
                5 => Command::Land,
                6 => Command::Setpoint { altitude_m: Some(x), climb_rate: None, xy: None, yaw: None, yaw_rate: None },
                7 => Command::SetMode(FlightMode::Offboard),
                8 => Command::Goto { xy: Some([x, -x]), altitude_m: Some(x.abs().min(50.0)), yaw: Some(x) },
                9 => Command::Setpoint {
                    altitude_m: None,
                    climb_rate: None,
                    xy: Some(XySetpoint::Velocity([x, 1.0])),
                    yaw: None,
                    yaw_rate: Some(x),
                },
                10 => Command::SetSpeed(x),
                11 => Command::SetYaw { yaw: x, rate: Some(x) },
                12 => Command::LandAt([x, x]),
                13 => Command::ReturnToLaunch,
                14 => Command::Orbit {
                    center: Some([x, x]),
                    radius: x,
                    speed: Some(x),
                    turns: Some(x),
                    altitude_m: Some(x.abs().min(50.0)),
                    yaw: if special { OrbitYaw::Tangent } else { OrbitYaw::Initial },
                },
                15 => Command::Sticks(Sticks {
                    forward: x / 1e3,
                    right: -x / 1e3,
                    throttle: 0.5 + x / 2e3,
                    yaw: x,
                }),
                16 => Command::SetHome(Some([x, 2.0 * x])),
                _ => Command::Disarm { force: special },
            };
            let _ = v.apply(c);
            for _ in 0..200 {
                v.step();
            }
            let s = v.snapshot();
            prop_assert!(s.pwm.iter().all(|p| p.is_finite() && (0.0..=1.0).contains(p)));
            prop_assert!(s.pos.iter().all(|p| p.is_finite()));
            prop_assert!(s.pos[2] >= 0.0);
        }
    }
}

#[test]
fn ekf_covariance_stays_symmetric_and_positive_during_a_fault_run() {
    let cfg = Config::default();
    let mut v = Vehicle::new_airborne(&cfg, options_from_config(&cfg), 1.0).unwrap();
    v.autopilot.setpoint_z = 1.0;
    for i in 0..20_000 {
        if i == 5_000 {
            v.apply(Command::SetEffectiveness {
                motor: 0,
                effectiveness: 0.7,
            })
            .unwrap();
        }
        v.step();
        if i % 1000 == 0 {
            assert!(v.autopilot.alt.tuner.ekf.asymmetry() < 1e-12);
            assert!(v.autopilot.alt.tuner.ekf.min_diag() > 0.0);
        }
    }
    // the EKF learns after the fault (at hover the sensitivity is zero)
    assert!(
        v.autopilot.alt.tuner.updates > 100,
        "{} updates",
        v.autopilot.alt.tuner.updates
    );
    assert_eq!(v.autopilot.alt.tuner.resets, 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn command_translation_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..40),
        int in any::<bool>(),
        cmd in prop::sample::select(vec![16u16, 17, 20, 21, 22, 176, 185, 186, 192, 300, 400, 420, 511, 512, 9999]),
        params in prop::collection::vec(prop::num::f32::ANY, 7),
    ) {
        use fuzzy_lqr_sitl::mavlink::command::{command_action, decode_command};
        use fuzzy_lqr_sitl::mavlink::geo::Home;
        let cfg = Config::default();
        let v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let snap = v.snapshot();
        let home = Home { lat_deg: 47.4, lon_deg: 8.5, alt_m: 488.0 };
        let id = if int { 75 } else { 76 };
        if let Some(c) = decode_command(id, &bytes) {
            let _ = command_action(&c, &snap, &home);
        }
        let mut payload = Vec::new();
        for p in &params {
            payload.extend_from_slice(&p.to_le_bytes());
        }
        payload.extend_from_slice(&cmd.to_le_bytes());
        payload.extend_from_slice(&[1, 1, 6, 0, 0]);
        let c = decode_command(id, &payload).unwrap();
        let _ = command_action(&c, &snap, &home);
    }

    #[test]
    fn mission_items_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..40),
        msgid in prop::sample::select(vec![39u32, 73]),
    ) {
        use fuzzy_lqr_sitl::mavlink::mission::decode_item;
        use fuzzy_lqr_sitl::mavlink::items::Geometry;
        use fuzzy_lqr_sitl::autopilot::mission::MissionItem;
        if let Some(it) = decode_item(msgid, &bytes) {
            let d = |lat: f64, lon: f64| [(lat - 47.4) * 1.1e5, -(lon - 8.5) * 7.5e4];
            let g = Geometry { home_alt_m: 488.0, max_alt_m: 100.0, to_world: &d };
            if let Ok(m) = MissionItem::new(it.seq, it.command, it.frame, it.params, it.x, it.y, it.z, it.autocontinue, &g) {
                let cfg = Config::default();
                let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
                v.apply(Command::SetMission(vec![m])).unwrap();
                let _ = v.apply(Command::Arm { force: false });
                let _ = v.apply(Command::SetMode(FlightMode::Mission));
                for _ in 0..300 {
                    v.step();
                }
                prop_assert!(v.snapshot().pwm.iter().all(|p| p.is_finite()));
            }
        }
    }
}

#[test]
fn a_motor_lost_in_flight_ends_on_the_ground_with_finite_state() {
    let cfg = Config::default();
    let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(10.0),
    })
    .unwrap();
    for _ in 0..8000 {
        v.step();
    }
    assert!((v.world.plant().state.pos[2] - 10.0).abs() < 0.2);
    v.apply(Command::SetEffectiveness {
        motor: 1,
        effectiveness: 0.0,
    })
    .unwrap();
    assert!(!v.flyable());
    let mut texts = Vec::new();
    for _ in 0..60_000 {
        v.step();
        texts.extend(v.events.drain(..).map(|e| e.text));
        let s = v.snapshot();
        assert!(s
            .pos
            .iter()
            .chain(&s.att)
            .chain(&s.vel)
            .all(|x| x.is_finite()));
        assert!(s.pos[2] >= 0.0);
    }
    // announced, and the flip is a crash, never a normal landing
    texts.extend(v.events.drain(..).map(|e| e.text));
    assert!(
        texts.iter().any(|t| t.contains("Motor failure in flight")),
        "{texts:?}"
    );
    assert!(texts.iter().any(|t| t.starts_with("Crash")), "{texts:?}");
    assert!(!texts.iter().any(|t| t == "Landed"), "{texts:?}");
    assert!(v.snapshot().crashed.is_some());
    // it came down and disarmed; it cannot be re-armed with the fault
    let s = v.snapshot();
    assert!(s.pos[2] < 0.01, "z = {}", s.pos[2]);
    assert!(!s.armed, "disarmed after the touchdown");
    assert!(v.apply(Command::Arm { force: false }).is_err());
}

#[test]
fn the_airframe_preset_sits_under_the_users_values() {
    use fuzzy_lqr_sitl::config::Airframe;
    let paper = config::load(None, &[]).unwrap();
    assert_eq!(paper.airframe, Airframe::Paper);
    assert_eq!(paper.plant.mass_kg, 1.4);
    // serve's default, and the same asked for by name from any command
    let x500 = config::load_for(Airframe::X500, None, &[]).unwrap();
    let asked = config::load(None, &["airframe=x500".into()]).unwrap();
    assert_eq!(x500, asked);
    assert_eq!(x500.plant.mass_kg, 2.0);
    assert_eq!(x500.lqr.design_mass_kg, 2.0);
    let hover = x500.plant.mass_kg * x500.plant.gravity_m_s2 / (4.0 * x500.plant.motor_gain_n);
    assert!((hover - 0.5).abs() < 1e-9, "hover PWM {hover}");
    // a user's value wins over the preset, and paper can be asked for under serve
    let heavier = config::load_for(Airframe::X500, None, &["plant.mass_kg=2.2".into()]).unwrap();
    assert_eq!(heavier.plant.mass_kg, 2.2);
    assert_eq!(heavier.plant.motor_gain_n, 9.81);
    let back = config::load_for(Airframe::X500, None, &["airframe=paper".into()]).unwrap();
    assert_eq!(back, paper);
    let e = err(&["airframe=banana"]);
    assert!(
        e.contains("airframe") && e.contains("banana") && e.contains("x500"),
        "{e}"
    );
}

#[test]
fn a_config_whose_top_level_is_not_an_object_is_an_error_not_a_panic() {
    // found by the config fuzz target: a file that is a bare number
    for text in ["7777777777777777", "[]", "\"x\"", "null"] {
        let r = config::load_str(Some(("f.json", text)), &[]);
        assert!(r.is_err(), "{text} accepted");
        let r = config::load_str_for(config::Airframe::X500, Some(("f.json", text)), &[]);
        assert!(r.is_err(), "{text} accepted under x500");
    }
}
