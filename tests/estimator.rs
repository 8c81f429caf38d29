//! The inertial filter on noisy sensors, flown in process on simulated
//! time: accuracy against the truth, consistency (NIS), determinism,
//! outages and failsafes.

use fuzzy_lqr_sitl::autopilot::ins::ALIGN_S;
use fuzzy_lqr_sitl::config::{self, Config, Defaults};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Command, FlightMode, Vehicle};

fn serve_cfg(extra: &[&str]) -> Config {
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    config::load_with(Defaults::serve(), None, &sets).unwrap()
}

/// Steps a vehicle standing on the ground through its stationary
/// alignment (arming waits for it).
fn boot(v: &mut Vehicle) {
    for _ in 0..((ALIGN_S + 0.1) / v.dt()) as usize {
        v.step();
        v.events.clear();
    }
}

fn fly(cfg: &Config, alt: f64) -> Vehicle {
    let mut v = Vehicle::new(cfg, options_from_config(cfg)).unwrap();
    boot(&mut v);
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(alt),
    })
    .unwrap();
    for _ in 0..(20.0 / v.dt()) as usize {
        v.step();
        v.events.clear();
    }
    v
}

/// RMS of (truth - estimate) over `secs`: (vertical, horizontal, tilt deg).
fn hover_errors(v: &mut Vehicle, secs: f64) -> (f64, f64, f64) {
    let n = (secs / v.dt()) as usize;
    let (mut ez, mut eh, mut ea) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        v.step();
        v.events.clear();
        let s = v.snapshot();
        let t = s.truth.state;
        ez += (t.pos[2] - s.pos[2]).powi(2);
        eh += (t.pos[0] - s.pos[0]).powi(2) + (t.pos[1] - s.pos[1]).powi(2);
        ea += (t.att[0] - s.att[0]).powi(2) + (t.att[1] - s.att[1]).powi(2);
    }
    let k = n as f64;
    (
        (ez / k).sqrt(),
        (eh / k).sqrt(),
        (ea / k).sqrt().to_degrees(),
    )
}

#[test]
fn hover_on_typical_sensors_is_estimated_within_the_bounds_over_seeds() {
    for seed in 1..=5 {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 10.0);
        let (z, h, tilt) = hover_errors(&mut v, 30.0);
        eprintln!("seed {seed}: vertical {z:.3} m, horizontal {h:.3} m, tilt {tilt:.2} deg");
        assert!(z < 0.3, "seed {seed}: vertical RMS {z:.3} m");
        assert!(h < 1.0, "seed {seed}: horizontal RMS {h:.3} m");
        assert!(tilt < 2.0, "seed {seed}: tilt RMS {tilt:.2} deg");
        let s = v.snapshot();
        assert!(
            (s.truth.state.pos[2] - 10.0).abs() < 1.0,
            "true height {:.2}",
            s.truth.state.pos[2]
        );
        assert_eq!(s.mode, FlightMode::Hold);
    }
}

#[test]
fn the_filter_is_consistent_its_innovations_match_their_predicted_spread() {
    for seed in 1..=3 {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 10.0);
        hover_errors(&mut v, 60.0);
        let [gps, baro] = v.autopilot.estimator_consistency().expect("fused");
        eprintln!("seed {seed}: mean NIS GNSS {gps:.2}, baro {baro:.2}");
        // a consistent filter has a mean NIS of 1 per scalar measurement
        assert!((0.3..2.0).contains(&gps), "seed {seed}: GNSS NIS {gps:.2}");
        assert!(
            (0.3..2.0).contains(&baro),
            "seed {seed}: baro NIS {baro:.2}"
        );
    }
}

#[test]
fn one_seed_gives_one_flight_bit_for_bit_and_seeds_differ() {
    let trace = |seed: u64| {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 5.0);
        let mut out = Vec::new();
        for _ in 0..3000 {
            v.step();
            let s = v.snapshot();
            out.push((s.pos, s.att, s.pwm, s.truth.state.pos));
        }
        out
    };
    let a = trace(11);
    assert!(a == trace(11), "the same seed gave a different flight");
    assert!(a != trace(12), "two seeds gave the same flight");
}

fn fault(
    v: &mut Vehicle,
    sensor: fuzzy_lqr_sitl::world::Sensor,
    f: fuzzy_lqr_sitl::world::SensorFault,
) {
    v.apply(Command::SensorFault { sensor, fault: f }).unwrap();
}

#[test]
fn a_gps_failure_in_flight_lands_where_it_is_and_never_flies_away() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for (seed, kind) in [
        (1, SensorFault::Off),
        (2, SensorFault::Garbage),
        (3, SensorFault::Stuck),
    ] {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 10.0);
        let start = v.snapshot().truth.state.pos;
        fault(&mut v, Sensor::Gps, kind);
        let mut texts = Vec::new();
        let mut worst: f64 = 0.0;
        for _ in 0..(60.0 / v.dt()) as usize {
            v.step();
            texts.extend(v.events.drain(..).map(|e| e.text));
            let p = v.snapshot().truth.state.pos;
            worst = worst.max((p[0] - start[0]).hypot(p[1] - start[1]));
            if !v.snapshot().armed {
                break;
            }
        }
        let s = v.snapshot();
        eprintln!("{kind:?}: drifted at most {worst:.2} m");
        assert!(
            texts.iter().any(|t| t.contains("Position estimate lost")),
            "{kind:?}: {texts:?}"
        );
        assert!(!s.armed, "{kind:?}: still flying");
        assert!(s.crashed.is_none(), "{kind:?}: {:?}", s.crashed);
        // dead reckoning on the IMU from 10 m: a few metres of drift,
        // never a fly-away toward a stale or wild fix
        assert!(worst < 15.0, "{kind:?}: flew {worst:.1} m away");
        // without a position, commands that need one are refused
        v.apply(Command::Arm { force: false }).unwrap();
        assert!(v
            .apply(Command::Goto {
                xy: Some([5.0, 0.0]),
                altitude_m: None,
                yaw: None
            })
            .is_err());
    }
}

#[test]
fn the_filter_recovers_after_a_gps_outage_and_rejects_a_baro_glitch() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    let cfg = serve_cfg(&["sensors.seed=4"]);
    let mut v = fly(&cfg, 10.0);
    // a barometer reading 20 m wrong for 5 s: gated, the height holds
    fault(&mut v, Sensor::Baro, SensorFault::Wrong);
    let mut worst: f64 = 0.0;
    for _ in 0..(5.0 / v.dt()) as usize {
        v.step();
        v.events.clear();
        let s = v.snapshot();
        worst = worst.max((s.truth.state.pos[2] - s.pos[2]).abs());
    }
    fault(&mut v, Sensor::Baro, SensorFault::None);
    assert!(worst < 0.5, "height error {worst:.2} m during the glitch");
    assert!((v.snapshot().truth.state.pos[2] - 10.0).abs() < 0.5);
    // a short GPS outage (0.8 s, inside the timeout): no failsafe, back on track
    fault(&mut v, Sensor::Gps, SensorFault::Off);
    for _ in 0..(0.8 / v.dt()) as usize {
        v.step();
    }
    fault(&mut v, Sensor::Gps, SensorFault::None);
    let texts: Vec<String> = v.events.drain(..).map(|e| e.text).collect();
    assert!(
        !texts.iter().any(|t| t.contains("Position estimate lost")),
        "{texts:?}"
    );
    let (z, h, _) = hover_errors(&mut v, 10.0);
    assert!(
        z < 0.3 && h < 1.0,
        "after the outage: vertical {z:.2}, horizontal {h:.2}"
    );
}

#[test]
fn turbulence_and_gusts_do_not_make_the_filter_diverge() {
    let cfg = serve_cfg(&[
        "sensors.seed=9",
        "wind.speed_m_s=5",
        "wind.direction_deg=45",
        "wind.turbulence_m_s=1.5",
        "wind.gust_m_s=4",
        "wind.gust_period_s=10",
    ]);
    let mut v = fly(&cfg, 10.0);
    let (z, h, tilt) = hover_errors(&mut v, 60.0);
    eprintln!("turbulence: vertical {z:.3} m, horizontal {h:.3} m, tilt {tilt:.2} deg");
    assert!(z < 0.5 && h < 1.5 && tilt < 4.0, "{z} {h} {tilt}");
    let s = v.snapshot();
    let p = s.truth.state.pos;
    assert!(
        p[0].hypot(p[1]) < 5.0 && (p[2] - 10.0).abs() < 2.0,
        "blown to {p:?}"
    );
    assert!(
        s.truth.wind[0].hypot(s.truth.wind[1]) > 0.5,
        "no wind: {:?}",
        s.truth.wind
    );
}

#[test]
fn an_airborne_start_waits_for_its_first_fix_instead_of_failing_safe() {
    // the paper's experiments start in the air: the filter has no fix for
    // the receiver's first delay, which is not a lost position
    let cfg = config::load(None, &["sensors.profile=\"typical\"".into()]).unwrap();
    let mut v = Vehicle::new_airborne(&cfg, options_from_config(&cfg), 3.0).unwrap();
    let mut texts = Vec::new();
    for _ in 0..(10.0 / v.dt()) as usize {
        v.step();
        texts.extend(v.events.drain(..).map(|e| e.text));
    }
    assert!(
        !texts.iter().any(|t| t.contains("Position estimate lost")),
        "{texts:?}"
    );
    let s = v.snapshot();
    assert_eq!(s.mode, FlightMode::Hold);
    assert!(s.estimate.position_valid);
    // aligned in the air from the barometer: the accelerometer's bias is
    // learnt in flight, so the height settles within half a metre
    let z = s.truth.state.pos[2];
    assert!((z - 3.0).abs() < 0.5, "at {z:.2} m");
}

#[test]
fn the_learning_ekf_takes_the_height_estimates_noise_as_its_own() {
    // each learning step uses R = max(the configured R, the variance of
    // the height estimate it learns from), so it does not learn from noise
    let cfg = serve_cfg(&["sensors.seed=2"]);
    let base = cfg.ekf.measurement_noise_m2;
    // an airborne start: the filter begins unsure of its height
    let mut v = Vehicle::new_airborne(&cfg, options_from_config(&cfg), 5.0).unwrap();
    let mut above = 0;
    for _ in 0..(10.0 / v.dt()) as usize {
        let var = v.snapshot().estimate.pos_var[2];
        let updates = v.autopilot.alt.tuner.updates;
        v.step();
        if v.autopilot.alt.tuner.updates > updates {
            assert_eq!(v.autopilot.alt.tuner.ekf.r, base.max(var));
            if var > base {
                above += 1;
            }
        }
    }
    assert!(
        above > 0,
        "the height variance never exceeded the configured R"
    );
    // on the truth the configured R stays
    let ideal = config::load(None, &[]).unwrap();
    let mut v = fly(&ideal, 5.0);
    hover_errors(&mut v, 2.0);
    assert_eq!(v.autopilot.alt.tuner.ekf.r, base);
}

#[test]
fn slow_delayed_and_intermittent_gps_and_baro_have_their_effect_and_the_vehicle_holds() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for (seed, sensor) in [(5, Sensor::Gps), (6, Sensor::Baro)] {
        for kind in [
            SensorFault::Slow,
            SensorFault::Delayed,
            SensorFault::Intermittent,
        ] {
            let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
            let mut v = fly(&cfg, 10.0);
            let dt = v.dt();
            let nominal = if sensor == Sensor::Gps {
                cfg.sensors.gps_rate_hz
            } else {
                cfg.sensors.baro_rate_hz
            };
            fault(&mut v, sensor, kind);
            let secs = 20.0;
            let (mut samples, mut first_at, mut worst_z, mut worst_h) =
                (0usize, None, 0.0f64, 0.0f64);
            let mut texts = Vec::new();
            for i in 0..(secs / dt) as usize {
                v.step();
                texts.extend(v.events.drain(..).map(|e| e.text));
                let d = v.world.sensors();
                let got = if sensor == Sensor::Gps {
                    d.gps.is_some()
                } else {
                    d.baro.is_some()
                };
                if got {
                    samples += 1;
                    first_at.get_or_insert(i as f64 * dt);
                }
                let s = v.snapshot();
                let t = s.truth.state.pos;
                worst_z = worst_z.max((t[2] - s.pos[2]).abs());
                worst_h = worst_h.max((t[0] - s.pos[0]).hypot(t[1] - s.pos[1]));
            }
            let rate = samples as f64 / secs;
            eprintln!(
                "{sensor:?} {kind:?}: {rate:.1} Hz (nominal {nominal}), first after {:.2} s, worst error vertical {worst_z:.2} m, horizontal {worst_h:.2} m",
                first_at.unwrap_or(f64::NAN)
            );
            assert!(
                texts.iter().any(|t| t.contains(kind.name())),
                "{kind:?} not announced: {texts:?}"
            );
            let first = first_at.expect("no samples at all");
            match kind {
                SensorFault::Slow => {
                    let want = nominal / 5.0;
                    assert!(
                        (rate - want).abs() < 0.1 * want + 0.1,
                        "{sensor:?} slow at {rate} Hz"
                    );
                }
                SensorFault::Delayed => {
                    assert!(
                        (rate - nominal).abs() < 0.05 * nominal,
                        "{sensor:?} delayed at {rate} Hz"
                    );
                    assert!(
                        first >= 0.45,
                        "{sensor:?}: a delayed sample after {first:.2} s"
                    );
                }
                _ => {
                    assert!(
                        (rate - nominal / 2.0).abs() < 0.15 * nominal,
                        "{sensor:?} intermittent at {rate} Hz"
                    );
                }
            }
            // the vehicle keeps its hover on the remaining data
            let s = v.snapshot();
            assert_eq!(s.mode, FlightMode::Hold, "{sensor:?} {kind:?}: {texts:?}");
            assert!(
                worst_z < 0.6,
                "{sensor:?} {kind:?}: height error {worst_z:.2} m"
            );
            assert!(
                worst_h < 1.5,
                "{sensor:?} {kind:?}: position error {worst_h:.2} m"
            );
            assert!(
                (s.truth.state.pos[2] - 10.0).abs() < 0.7,
                "{sensor:?} {kind:?}: true height {:.2}",
                s.truth.state.pos[2]
            );
            // back to OK: the full rate returns
            fault(&mut v, sensor, SensorFault::None);
            let mut n = 0;
            for _ in 0..(2.0 / dt) as usize {
                v.step();
                let d = v.world.sensors();
                n += usize::from(if sensor == Sensor::Gps {
                    d.gps.is_some()
                } else {
                    d.baro.is_some()
                });
            }
            assert!(
                (n as f64 / 2.0 - nominal).abs() <= 1.0,
                "{n} samples in 2 s after OK"
            );
        }
    }
}

#[test]
fn vibration_is_measured_as_configured_and_a_small_accelerometer_range_clips() {
    // the poor profile shakes the accelerometer with 3 m/s^2 RMS per axis
    let cfg = serve_cfg(&["sensors.profile=poor", "sensors.seed=7"]);
    assert_eq!(cfg.sensors.accel_vibration_m_s2, 3.0);
    let mut v = fly(&cfg, 10.0);
    let (z, h, _) = hover_errors(&mut v, 10.0);
    let vib = v.snapshot().vibration;
    let white = cfg.sensors.accel_noise_density * (1.0 / v.dt()).sqrt();
    let want = (3.0f64.powi(2) + white.powi(2)).sqrt();
    eprintln!(
        "vibration {vib:?} (want {want:.2}), hover error vertical {z:.2} m, horizontal {h:.2} m"
    );
    for a in vib {
        assert!(
            (a - want).abs() < 0.15 * want,
            "vibration {a:.2}, want {want:.2}"
        );
    }
    assert!(
        z < 0.5 && h < 2.0,
        "hover on poor sensors: {z:.2} m, {h:.2} m"
    );
    assert_eq!(v.snapshot().sensors.accel_clipping, [0; 3]);
    // at rest on a typical IMU the metric reads the white noise only
    let cfg = serve_cfg(&["sensors.seed=7"]);
    let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
    for _ in 0..3000 {
        v.step();
    }
    assert!(
        v.snapshot().vibration.iter().all(|a| *a < 0.5),
        "{:?}",
        v.snapshot().vibration
    );
    // a 2 g accelerometer under 10 m/s^2 of vibration clips, and counts it
    let cfg = serve_cfg(&[
        "sensors.seed=7",
        "sensors.accel_vibration_m_s2=10",
        "sensors.accel_range_m_s2=20",
    ]);
    let v = fly(&cfg, 5.0);
    let c = v.snapshot().sensors.accel_clipping;
    eprintln!("clipping {c:?}");
    assert!(c.iter().all(|n| *n > 0), "{c:?}");
    assert!(c[2] > c[0], "z carries gravity, so it clips most: {c:?}");
}

#[test]
fn with_the_ground_effect_on_the_vehicle_still_takes_off_hovers_and_lands() {
    // the x500's 10-inch propellers: 0.127 m rotor radius
    let cfg = serve_cfg(&["plant.ground_effect_rotor_radius_m=0.127", "sensors.seed=8"]);
    let mut v = fly(&cfg, 3.0);
    let s = v.snapshot();
    assert!(
        (s.truth.state.pos[2] - 3.0).abs() < 0.3,
        "{:.2}",
        s.truth.state.pos[2]
    );
    v.apply(Command::Land).unwrap();
    let mut texts = Vec::new();
    for _ in 0..(40.0 / v.dt()) as usize {
        v.step();
        texts.extend(v.events.drain(..).map(|e| e.text));
        if !v.snapshot().armed {
            break;
        }
    }
    let s = v.snapshot();
    assert!(!s.armed, "still armed: {texts:?}");
    assert!(s.crashed.is_none(), "{:?}", s.crashed);
    assert!(texts.iter().any(|t| t == "Landed"), "{texts:?}");
}

#[test]
fn arming_waits_for_the_stationary_alignment_which_keeps_a_blind_landing_level() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for seed in [3, 11, 29] {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        // at boot the gyro biases are unknown: PX4 waits for EKF2 as well
        let e = v.apply(Command::Arm { force: false }).unwrap_err();
        assert!(format!("{e:?}").contains("aligning"), "{e:?}");
        assert!(!v.snapshot().estimate.attitude_aligned);
        boot(&mut v);
        assert!(v.snapshot().estimate.attitude_aligned);
        v.apply(Command::Arm { force: false }).unwrap();
        v.apply(Command::Takeoff {
            altitude_m: Some(15.0),
        })
        .unwrap();
        // the GPS goes at once, before the flight taught the filter anything
        for _ in 0..(0.3 / v.dt()) as usize {
            v.step();
        }
        fault(&mut v, Sensor::Gps, SensorFault::Off);
        let start = v.snapshot().truth.state.pos;
        let (mut tilt, mut drift, mut t) = (0.0f64, 0.0f64, 0.0);
        while v.snapshot().armed && t < 60.0 {
            v.step();
            v.events.clear();
            t += v.dt();
            let s = v.snapshot();
            let (e, a) = (s.estimate.att, s.truth.state.att);
            tilt = tilt.max((e[0] - a[0]).abs().max((e[1] - a[1]).abs()).to_degrees());
            let p = s.truth.state.pos;
            drift = drift.max((p[0] - start[0]).hypot(p[1] - start[1]));
        }
        eprintln!("seed {seed}: tilt error at most {tilt:.2} deg, drift {drift:.1} m in {t:.0} s");
        assert!(
            !v.snapshot().armed,
            "seed {seed}: still flying after {t:.0} s"
        );
        // the biases learnt at rest hold the attitude: without alignment the
        // tilt error grew by the gyro bias (up to 0.5 deg/s) all the way down
        assert!(tilt < 2.0, "seed {seed}: tilt error {tilt:.2} deg");
        assert!(drift < 30.0, "seed {seed}: drifted {drift:.1} m");
    }
}

#[test]
fn garbage_fixes_are_refused_from_the_first_and_a_flipped_compass_never_turns_the_yaw() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    let cfg = serve_cfg(&["sensors.seed=5"]);
    let mut v = fly(&cfg, 10.0);
    fault(&mut v, Sensor::Gps, SensorFault::Garbage);
    let mut worst: f64 = 0.0;
    let mut lost_after = None;
    for k in 0..(5.0 / v.dt()) as usize {
        v.step();
        v.events.clear();
        let s = v.snapshot();
        if s.estimate.position_valid {
            // until the position is declared lost it stays the true one:
            // not one garbage fix (500 m, 50 m/s of noise) got in
            let (p, e) = (s.truth.state.pos, s.estimate.pos);
            worst = worst.max((p[0] - e[0]).hypot(p[1] - e[1]));
        } else if lost_after.is_none() {
            lost_after = Some(k as f64 * v.dt());
        }
    }
    let lost_after = lost_after.expect("the position was never declared lost");
    eprintln!("garbage GPS: estimate within {worst:.2} m, lost after {lost_after:.2} s");
    assert!(worst < 1.0, "the estimate moved {worst:.2} m on garbage");
    assert!(lost_after < 1.2, "lost only after {lost_after:.2} s");

    // a compass reading the field turned by 180 degrees
    let mut v = fly(&serve_cfg(&["sensors.seed=6"]), 10.0);
    let start = v.snapshot().truth.state.pos;
    fault(&mut v, Sensor::Mag, SensorFault::Wrong);
    let (mut yaw, mut off) = (0.0f64, 0.0f64);
    for _ in 0..(30.0 / v.dt()) as usize {
        v.step();
        v.events.clear();
        let s = v.snapshot();
        let e = fuzzy_lqr_sitl::model::wrap_pi(s.estimate.att[2] - s.truth.state.att[2]);
        yaw = yaw.max(e.abs().to_degrees());
        let p = s.truth.state.pos;
        off = off.max((p[0] - start[0]).hypot(p[1] - start[1]));
    }
    eprintln!("wrong compass: yaw error at most {yaw:.2} deg, {off:.2} m off the hold point");
    assert!(yaw < 5.0, "yaw error {yaw:.1} deg");
    assert!(off < 2.0, "{off:.2} m off the hold point");
}

#[test]
fn a_failed_accelerometer_is_not_integrated_a_blind_landing_after_it_stays_near() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for (seed, sensors) in [(7, "typical"), (8, "typical"), (9, "poor")] {
        let cfg = serve_cfg(&[
            &format!("sensors.seed={seed}"),
            &format!("sensors.profile=\"{sensors}\""),
        ]);
        let mut v = fly(&cfg, 15.0);
        assert!(
            v.snapshot().estimate.accel_valid,
            "seed {seed}: healthy accelerometer flagged"
        );
        fault(&mut v, Sensor::Accel, SensorFault::Garbage);
        let mut flagged = None;
        for k in 0..(1.0 / v.dt()) as usize {
            v.step();
            v.events.clear();
            if flagged.is_none() && !v.snapshot().estimate.accel_valid {
                flagged = Some(k as f64 * v.dt());
            }
        }
        let flagged = flagged.unwrap_or_else(|| panic!("seed {seed}: garbage never flagged"));
        // then the GPS goes: the landing is blind on a failed accelerometer
        fault(&mut v, Sensor::Gps, SensorFault::Off);
        let start = v.snapshot().truth.state.pos;
        let (mut drift, mut t, mut est_v) = (0.0f64, 0.0, 0.0f64);
        let mut promised = f64::INFINITY;
        while v.snapshot().armed && t < 90.0 {
            v.step();
            v.events.clear();
            t += v.dt();
            let s = v.snapshot();
            let p = s.truth.state.pos;
            drift = drift.max((p[0] - start[0]).hypot(p[1] - start[1]));
            est_v = est_v.max(s.estimate.vel[0].hypot(s.estimate.vel[1]));
            promised = 30.0 + fuzzy_lqr_sitl::sim::invariants::dead_reckoning_drift(&s, t);
        }
        let s = v.snapshot();
        eprintln!(
            "seed {seed} ({sensors}): flagged after {flagged:.2} s, drift {drift:.1} m in {t:.0} s \
             (promised {promised:.0} m), estimated speed at most {est_v:.2} m/s"
        );
        assert!(!s.armed, "seed {seed}: still flying after {t:.0} s");
        assert!(s.crashed.is_none(), "seed {seed}: crashed: {:?}", s.crashed);
        assert!(
            flagged < 0.5,
            "seed {seed}: flagged only after {flagged:.2} s"
        );
        // 20 m/s^2 of noise integrated reads metres per second within
        // seconds; the thrust model's velocity holds near zero, and the
        // drift is the tilt error's alone
        assert!(est_v < 2.5, "seed {seed}: estimated speed {est_v:.2} m/s");
        assert!(
            drift < promised,
            "seed {seed}: drifted {drift:.1} m, promised {promised:.0} m"
        );
    }
}

/// EKF2_HGT_REF: with the barometer as the reference the height follows
/// its drift (GNSS height only teaches its own bias); with GNSS (PX4's
/// default) the drift is learnt as the barometer's offset and the true
/// height holds. The estimate stays continuous when the reference changes
/// in flight. Seeds whose barometer drifts well over a metre in two
/// minutes (0.2 m/sqrt(s), 40x `typical`).
#[test]
fn the_height_reference_decides_whether_the_barometers_drift_is_followed() {
    use fuzzy_lqr_sitl::autopilot::estimator::HeightRef;
    for seed in [4u64, 5, 6] {
        for r in [HeightRef::Baro, HeightRef::Gnss] {
            let cfg = serve_cfg(&[
                &format!("sensors.seed={seed}"),
                "sensors.baro_drift_m_per_sqrt_s=0.2",
            ]);
            let mut v = fly(&cfg, 10.0);
            v.autopilot.set_height_ref(r);
            let d0 = v.world.baro_drift();
            let mut last = v.snapshot().pos[2];
            let (mut jump, mut follow, mut truth) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..(120.0 / v.dt()) as usize {
                v.step();
                v.events.clear();
                let s = v.snapshot();
                jump = jump.max((s.pos[2] - last).abs());
                last = s.pos[2];
                if k as f64 * v.dt() > 20.0 {
                    let d = v.world.baro_drift() - d0;
                    follow = follow.max((s.pos[2] - s.truth.state.pos[2] - d).abs());
                    truth = truth.max((s.truth.state.pos[2] - 10.0).abs());
                }
            }
            let drift = v.world.baro_drift() - d0;
            eprintln!(
                "seed {seed} {r:?}: drift {drift:.2} m; at worst the estimate is {follow:.2} m off \
                 truth plus drift, the truth {truth:.2} m off 10 m; largest step {jump:.3} m"
            );
            assert!(drift.abs() > 1.5, "seed {seed}: drift only {drift:.2} m");
            assert_eq!(v.autopilot.height_ref(), (r, Some(r)));
            assert!(
                jump < 0.05,
                "seed {seed} {r:?}: the estimate jumped {jump:.3} m"
            );
            match r {
                HeightRef::Baro => {
                    assert!(
                        follow < 0.8,
                        "seed {seed}: baro reference not followed ({follow:.2})"
                    );
                    assert!(truth > 1.0, "seed {seed}: the drift was not followed");
                }
                _ => {
                    assert!(
                        truth < 0.3,
                        "seed {seed}: GNSS reference let the height go {truth:.2} m"
                    );
                    assert!(follow > 1.0, "seed {seed}: the drift was followed");
                }
            }
        }
    }
}

/// GNSS lost in the middle of a mission leg, under either height
/// reference (EKF2_HGT_REF 0 and 1): the height carries on from the
/// barometer without a step (beyond its own climb rate's) as the source
/// changes, the position failsafe lands the vehicle, and
/// it comes down without a crash close to where the fix went.
#[test]
fn gps_loss_in_a_mission_lands_under_either_height_reference() {
    use fuzzy_lqr_sitl::autopilot::estimator::HeightRef;
    use fuzzy_lqr_sitl::autopilot::mission::{MissionItem, Step};
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for r in [HeightRef::Baro, HeightRef::Gnss] {
        let cfg = serve_cfg(&["sensors.seed=7"]);
        let mut v = fly(&cfg, 10.0);
        v.autopilot.set_height_ref(r);
        let wp = |seq, x: f64| {
            MissionItem::of_step(
                seq,
                Step::Waypoint {
                    xy: Some([x, 0.0]),
                    alt: Some(10.0),
                    hold: 0.0,
                    radius: None,
                    yaw: None,
                },
            )
        };
        v.apply(Command::SetMission(vec![wp(0, 40.0), wp(1, 0.0)]))
            .unwrap();
        v.apply(Command::SetMode(FlightMode::Mission)).unwrap();
        let mut t = 0.0;
        while v.snapshot().truth.state.pos[0] < 15.0 && t < 30.0 {
            v.step();
            v.events.clear();
            t += v.dt();
        }
        assert!(t < 30.0, "{r:?}: the mission never got going");
        fault(&mut v, Sensor::Gps, SensorFault::Off);
        let lost_at = v.snapshot().truth.state.pos;
        let mut last = v.snapshot().pos[2];
        let (mut jump, mut texts, mut t) = (0.0f64, Vec::new(), 0.0);
        while v.snapshot().armed && t < 120.0 {
            v.step();
            texts.extend(v.events.drain(..).map(|e| e.text));
            t += v.dt();
            // the change of source, over the three seconds after the loss
            // (lower down the range finder joins in: not the reference's)
            let z = v.snapshot().pos[2];
            if t < 3.0 {
                let step = z - last - v.snapshot().vel[2] * v.dt();
                jump = jump.max(step.abs());
            }
            last = z;
        }
        let s = v.snapshot();
        let p = s.truth.state.pos;
        let off = (p[0] - lost_at[0]).hypot(p[1] - lost_at[1]);
        eprintln!("{r:?}: landed after {t:.0} s, {off:.1} m from the loss, largest height step {jump:.3} m");
        assert!(
            texts.iter().any(|t| t.contains("Position estimate lost")),
            "{r:?}: {texts:?}"
        );
        assert!(!s.armed, "{r:?}: still flying after {t:.0} s");
        assert!(s.crashed.is_none(), "{r:?}: crashed: {:?}", s.crashed);
        // each 50 Hz barometer sample moves the estimate by a few cm (its
        // 0.2 m noise): a step is three times that
        assert!(jump < 0.15, "{r:?}: the height jumped {jump:.3} m");
        assert!(off < 40.0, "{r:?}: came down {off:.1} m away");
        assert_eq!(v.autopilot.height_ref(), (r, Some(HeightRef::Baro)));
    }
}

/// Gyro or accelerometer OFF or STUCK, as PX4's SITL (simulator_mavlink)
/// takes them: its single IMU delivers nothing ("Gyro #0 fail: TIMEOUT!"),
/// the estimate and the control loops stop and the outputs repeat; one
/// second later the attitude is invalid and, with no mode left that flies
/// without it, the vehicle terminates. Back within that second, it flies
/// on and is level and at its height again. On the ground arming is
/// refused until the IMU delivers.
#[test]
fn a_lost_imu_terminates_after_a_second_as_px4s_sitl_and_a_short_loss_is_flown_through() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    let cases = [
        (Sensor::Gyro, SensorFault::Off, "Gyro #0 fail"),
        (Sensor::Accel, SensorFault::Stuck, "Accel #0 fail"),
    ];
    for (seed, (sensor, kind, text)) in cases.into_iter().enumerate() {
        let cfg = serve_cfg(&[&format!("sensors.seed={}", seed + 4)]);
        let mut v = fly(&cfg, 10.0);
        v.apply(Command::SensorFault {
            sensor,
            fault: kind,
        })
        .unwrap();
        let t0 = v.time_s();
        let (mut texts, mut pwm, mut frozen) = (Vec::new(), None, true);
        let mut terminated = None;
        while v.time_s() - t0 < 1.5 {
            v.step();
            texts.extend(v.events.drain(..).map(|e| e.text));
            let s = v.snapshot();
            if s.armed {
                frozen &= pwm.is_none_or(|p| p == s.pwm);
                pwm = Some(s.pwm);
            } else if terminated.is_none() {
                terminated = Some(v.time_s() - t0);
            }
        }
        let t = terminated.expect("terminated");
        eprintln!("{text}: terminated {t:.3} s after the loss; texts {texts:?}");
        assert!(texts.iter().any(|x| x.contains(text)), "{texts:?}");
        assert!(
            texts.iter().any(|x| x.contains("flight termination")),
            "{texts:?}"
        );
        assert!((t - 1.0).abs() <= 2.0 * v.dt(), "terminated after {t:.3} s");
        assert!(frozen, "the outputs moved while the IMU was lost");
        // it falls
        for _ in 0..(5.0 / v.dt()) as usize {
            v.step();
            v.events.clear();
        }
        assert!(v.snapshot().truth.state.pos[2] < 0.3);
        // on the ground: arming is refused until the IMU delivers again
        let r = v.apply(Command::Arm { force: false });
        assert!(format!("{r:?}").contains("no valid data"), "{r:?}");
        v.apply(Command::SensorFault {
            sensor,
            fault: SensorFault::None,
        })
        .unwrap();
        v.step();
        assert!(v.events.iter().any(|e| e.text == "IMU data regained"));
    }
    // half a second without the gyro in a hover: flown through, the
    // attitude estimate re-converges (levelled on the GNSS acceleration)
    for seed in [4, 5, 6] {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 10.0);
        fault(&mut v, Sensor::Gyro, SensorFault::Off);
        for _ in 0..(0.5 / v.dt()) as usize {
            v.step();
            v.events.clear();
        }
        fault(&mut v, Sensor::Gyro, SensorFault::None);
        let t0 = v.time_s();
        let (mut worst_tilt, mut worst_err) = (0.0f64, 0.0f64);
        let (mut converged, mut level) = (None, None);
        while v.time_s() - t0 < 15.0 {
            v.step();
            v.events.clear();
            let s = v.snapshot();
            let a = s.truth.state.att;
            let tilt = a[0].hypot(a[1]).to_degrees();
            let err = (s.att[0] - a[0]).hypot(s.att[1] - a[1]).to_degrees();
            let dz = (s.truth.state.pos[2] - 10.0).abs();
            worst_tilt = worst_tilt.max(tilt);
            worst_err = worst_err.max(err);
            let t = Some(v.time_s() - t0);
            converged = if err > 2.0 { None } else { converged.or(t) };
            level = if tilt > 5.0 || dz > 0.3 {
                None
            } else {
                level.or(t)
            };
        }
        let s = v.snapshot();
        eprintln!(
            "seed {seed}: 0.5 s without the gyro: tilt up to {worst_tilt:.1} deg, its estimate up to \
             {worst_err:.1} deg off; the estimate within 2 deg for good after {converged:?} s, \
             level (5 deg) and within 0.3 m of the height after {level:?} s"
        );
        assert!(s.armed && s.crashed.is_none(), "seed {seed}");
        let converged = converged.expect("the attitude estimate re-converges");
        let level = level.expect("level and at its height again");
        assert!(
            converged < 10.0,
            "seed {seed}: estimate back after {converged:.1} s"
        );
        assert!(level < 10.0, "seed {seed}: level after {level:.1} s");
    }
}

/// Three seconds of garbage gyro data in a 10 m hover (2 rad/s of noise
/// a sample): the filter flags the gyro from its noise, hands the rate loop
/// its rates low-passed meanwhile (raw, they held the motors at their
/// limits and lost 1.5-1.9 m of height), and levels the tilt on the GNSS
/// acceleration until 8 s after it is healthy again.
#[test]
fn three_seconds_of_garbage_gyro_cost_little_attitude_and_height() {
    use fuzzy_lqr_sitl::world::{Sensor, SensorFault};
    for seed in [4, 5, 6, 7] {
        let cfg = serve_cfg(&[&format!("sensors.seed={seed}")]);
        let mut v = fly(&cfg, 10.0);
        let p0 = v.snapshot().truth.state.pos;
        fault(&mut v, Sensor::Gyro, SensorFault::Garbage);
        let (mut tilt, mut dz, mut dxy) = (0.0f64, 0.0f64, 0.0f64);
        let mut watch = |v: &Vehicle| {
            let s = v.snapshot();
            let (a, p) = (s.truth.state.att, s.truth.state.pos);
            tilt = tilt.max(a[0].hypot(a[1]).to_degrees());
            dz = dz.max((p[2] - 10.0).abs());
            dxy = dxy.max((p[0] - p0[0]).hypot(p[1] - p0[1]));
        };
        for _ in 0..(3.0 / v.dt()) as usize {
            v.step();
            v.events.clear();
            watch(&v);
        }
        fault(&mut v, Sensor::Gyro, SensorFault::None);
        let t0 = v.time_s();
        let (mut converged, mut level) = (None, None);
        while v.time_s() - t0 < 15.0 {
            v.step();
            v.events.clear();
            watch(&v);
            let s = v.snapshot();
            let a = s.truth.state.att;
            let err = (s.att[0] - a[0]).hypot(s.att[1] - a[1]).to_degrees();
            let off =
                a[0].hypot(a[1]).to_degrees() > 5.0 || (s.truth.state.pos[2] - 10.0).abs() > 0.3;
            let t = Some(v.time_s() - t0);
            converged = if err > 2.0 { None } else { converged.or(t) };
            level = if off { None } else { level.or(t) };
        }
        eprintln!(
            "seed {seed}: 3 s of garbage gyro: tilt up to {tilt:.1} deg, height off by up to \
             {dz:.2} m, {dxy:.1} m from the hold point; after it, level (5 deg) and within 0.3 m \
             after {level:?} s, the attitude estimate within 2 deg after {converged:?} s"
        );
        assert!(v.snapshot().armed, "seed {seed}: landed or disarmed");
        assert!(tilt < 15.0, "seed {seed}: tilted {tilt:.1} deg");
        assert!(dz < 0.3, "seed {seed}: height off by {dz:.2} m");
        assert!(dxy < 3.0, "seed {seed}: {dxy:.1} m from the hold point");
        assert!(
            level.is_some_and(|t| t < 3.0),
            "seed {seed}: level after {level:?} s"
        );
        assert!(
            converged.is_some_and(|t| t < 5.0),
            "seed {seed}: estimate after {converged:?} s"
        );
    }
}
