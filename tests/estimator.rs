//! The inertial filter on noisy sensors, flown in process on simulated
//! time: accuracy against the truth, consistency (NIS), determinism,
//! outages and failsafes.

use fuzzy_lqr_sitl::config::{self, Config, Defaults};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Command, FlightMode, Vehicle};

fn serve_cfg(extra: &[&str]) -> Config {
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    config::load_with(Defaults::serve(), None, &sets).unwrap()
}

fn fly(cfg: &Config, alt: f64) -> Vehicle {
    let mut v = Vehicle::new(cfg, options_from_config(cfg)).unwrap();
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
