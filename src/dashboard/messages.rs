//! The dashboard's stream messages, built from the same [`Snapshot`]s the
//! MAVLink links send from. Schema `fuzzy-lqr-sitl/dashboard-v1`; every
//! message is one JSON object, sent as a server-sent event named by its
//! kind (`hello`, `state`, `surface`, `map`, `status`).

use crate::autopilot::{FlightMode, LandedState, Severity, Zone};
use crate::config::ControllerMode;
use crate::control::fuzzy::{FuzzySystem, INPUT_SETS, N_PARAMS, OUTPUT_SETS};
use crate::sim::vehicle::Snapshot;
use serde_json::{json, Value};

/// The schema every `hello` names.
pub const SCHEMA: &str = "fuzzy-lqr-sitl/dashboard-v1";

/// Cells per axis of the fuzzy surface heat map.
pub const SURFACE_N: usize = 25;

/// The flight mode as QGroundControl names PX4's.
pub fn mode_name(m: FlightMode) -> &'static str {
    match m {
        FlightMode::Hold => "Hold",
        FlightMode::Takeoff => "Takeoff",
        FlightMode::Land => "Land",
        FlightMode::Offboard => "Offboard",
        FlightMode::Orbit => "Orbit",
        FlightMode::FollowTarget => "Follow Me",
        FlightMode::Altctl => "Altitude",
        FlightMode::Posctl => "Position",
        FlightMode::Rtl => "Return",
        FlightMode::Mission => "Mission",
    }
}

fn landed_name(l: LandedState) -> &'static str {
    match l {
        LandedState::OnGround => "on_ground",
        LandedState::InAir => "in_air",
        LandedState::Takeoff => "takeoff",
        LandedState::Landing => "landing",
    }
}

pub fn controller_name(c: ControllerMode) -> &'static str {
    match c {
        ControllerMode::Lqr => "lqr",
        ControllerMode::FuzzyLqr => "fuzzy_lqr",
        ControllerMode::Px4 => "px4",
        ControllerMode::Indi => "indi",
        ControllerMode::Ardupilot => "ardupilot",
        ControllerMode::L1 => "l1",
    }
}

pub fn severity_name(s: Severity) -> &'static str {
    match s {
        Severity::Critical => "critical",
        Severity::Warning => "warning",
        Severity::Notice => "notice",
        Severity::Info => "info",
    }
}

/// A float for JSON: non-finite values become null (JSON has no NaN).
fn f(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

fn fa(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| f(x)).collect())
}

/// The first message of a stream: what does not change while it lasts.
pub fn hello(system_id: u8, rate_hz: f64, base: &FuzzySystem, initial: &[f64; N_PARAMS]) -> Value {
    json!({
        "schema": SCHEMA,
        "system_id": system_id,
        "rate_hz": rate_hz,
        "initial_theta": fa(initial),
        "e_range": fa(&base.e_range),
        "e_dot_range": fa(&base.d_range),
        "input_sets": INPUT_SETS,
        // the input sets' shape: triangle, gaussian or bell (fuzzy.mf_shape)
        "mf_shape": base.shape,
        "output_sets": OUTPUT_SETS,
        "rules": base.rules.iter().map(|r| r.iter().map(|&j| OUTPUT_SETS[j as usize]).collect::<Vec<_>>()).collect::<Vec<_>>(),
    })
}

/// One sample of the vehicle: altitudes up positive above home [m], the
/// controller's internals (Eq. 16's T, the gain row K, the EKF's
/// innovation eps = z_m - z and its cost), motors and battery.
pub fn state(s: &Snapshot) -> Value {
    let a = &s.alt;
    let eff_true = s.effectiveness;
    json!({
        "t": f(s.time_s),
        "tick": s.tick,
        "armed": s.armed,
        "mode": mode_name(s.mode),
        "landed": landed_name(s.landed),
        "flyable": s.flyable,
        "crashed": s.crashed,
        "controller": controller_name(s.controller),
        "learning": s.learning,
        "pos": fa(&s.pos),
        "vel": fa(&s.vel),
        "z_true": f(s.truth.state.pos[2]),
        "xy_true": fa(&s.truth.state.pos[..2]),
        "yaw": f(s.att[2]),
        "setpoint_z": f(s.setpoint_z),
        "z_m": f(a.z_m),
        "T": f(a.t),
        "k": fa(&a.k),
        "e": f(a.e),
        "e_dot": f(a.e_dot),
        "eps": f(a.eps),
        "cost": f(a.cost),
        "ekf_updates": s.ekf_updates,
        "ekf_resets": s.ekf_resets,
        // NIS of the last update (1 on average when the EKF is consistent),
        // its mean so far, the covariance trace over its initial value, and
        // the resets of the divergence guard (ekf.guard)
        "ekf_nis": f(s.ekf_health.nis),
        "ekf_nis_mean": f(s.ekf_health.nis_mean),
        "ekf_p_trace_ratio": f(s.ekf_p_trace_ratio),
        "ekf_guard_resets": s.ekf_health.nis_resets,
        "saturated": a.saturated,
        "pwm": fa(&s.pwm),
        "pwm_limits": fa(&s.pwm_limits),
        "eff_true": fa(&eff_true),
        "eff_hat": f(a.eff_hat),
        // the baselines' internal state (AltOutput::x: height and velocity
        // errors, PX4's velocity integrator / INDI's filtered acceleration
        // error / ArduCopter's acceleration integrator / L1's disturbance
        // estimate and compensation) and the hover thrust
        // PX4's estimator or ArduCopter's learning holds
        "x": fa(&a.x),
        "hover_thrust": f(a.hover_thrust),
        "theta": fa(&s.theta),
        "battery": {
            "voltage_v": f(s.battery.voltage),
            "current_a": f(s.battery.current),
            "remaining": f(s.battery.remaining),
        },
        "home": fa(&s.home_xy),
        "mission_seq": s.mission_seq,
    })
}

/// The fuzzy surface T(e, e_dot) of the membership functions `theta` on a
/// [`SURFACE_N`] x [`SURFACE_N`] grid over the input ranges (Eqs. 4-9, 16):
/// rows are e_dot from low to high, columns e from low to high.
pub fn surface(base: &FuzzySystem, theta: &[f64; N_PARAMS]) -> Value {
    let mut fz = base.clone();
    fz.theta = *theta;
    let (es, ds, t) = fz.surface(SURFACE_N);
    let rows: Vec<Value> = t.iter().map(|r| fa(r)).collect();
    json!({ "e": fa(&es), "e_dot": fa(&ds), "T": rows })
}

/// Home, the mission's positions and the fence in world x (north), y
/// (west) metres, for the map.
pub fn map(s: &Snapshot) -> Value {
    use crate::autopilot::mission::Step;
    let mission: Vec<Value> = s
        .mission
        .iter()
        .filter_map(|it| match it.step {
            Step::Waypoint { xy, alt, .. } => Some(json!({
                "seq": it.seq,
                "xy": xy.map(|p| fa(&p)),
                "alt": alt.map(f),
            })),
            _ => None,
        })
        .collect();
    let zones: Vec<Value> = s
        .fence
        .zones
        .iter()
        .map(|z| match z {
            Zone::InclusionPolygon(v) | Zone::ExclusionPolygon(v) => json!({
                "kind": if matches!(z, Zone::InclusionPolygon(_)) { "inclusion" } else { "exclusion" },
                "polygon": v.iter().map(|p| fa(p)).collect::<Vec<_>>(),
            }),
            Zone::InclusionCircle { center, radius } | Zone::ExclusionCircle { center, radius } => {
                json!({
                    "kind": if matches!(z, Zone::InclusionCircle { .. }) { "inclusion" } else { "exclusion" },
                    "center": fa(center),
                    "radius": f(*radius),
                })
            }
        })
        .collect();
    json!({
        "home": fa(&s.home_xy),
        "mission": mission,
        "fence": { "max_hor_m": f(s.fence.max_hor_m), "zones": zones },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::sim::vehicle::{options_from_config, Vehicle};

    #[test]
    fn state_has_every_field_and_no_nan() {
        let cfg = Config::default();
        let v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let s = state(&v.snapshot());
        for k in [
            "t",
            "armed",
            "mode",
            "pos",
            "setpoint_z",
            "z_m",
            "T",
            "k",
            "eps",
            "cost",
            "pwm",
            "pwm_limits",
            "eff_true",
            "eff_hat",
            "x",
            "hover_thrust",
            "theta",
            "battery",
            "ekf_nis",
            "ekf_nis_mean",
            "ekf_p_trace_ratio",
            "ekf_guard_resets",
        ] {
            assert!(s.get(k).is_some(), "missing {k}");
        }
        assert_eq!(s["theta"].as_array().unwrap().len(), N_PARAMS);
        let text = serde_json::to_string(&s).unwrap();
        assert!(!text.contains("NaN"));
    }

    #[test]
    fn surface_is_the_fuzzy_output() {
        let cfg = Config::default();
        let fz = FuzzySystem::from_config(&cfg.fuzzy);
        let s = surface(&fz, &fz.theta);
        let t = s["T"].as_array().unwrap();
        assert_eq!(t.len(), SURFACE_N);
        // the centre cell is e = 0, e_dot = 0 (symmetric ranges)
        let mid = SURFACE_N / 2;
        let e = s["e"][mid].as_f64().unwrap();
        let d = s["e_dot"][mid].as_f64().unwrap();
        let want = fz.output(e, d).t;
        assert!((t[mid][mid].as_f64().unwrap() - want).abs() < 1e-12);
        // the corner: the last e, the first e_dot
        let want = fz.output(cfg.fuzzy.e_range[1], cfg.fuzzy.e_dot_range[0]).t;
        assert!((t[0][SURFACE_N - 1].as_f64().unwrap() - want).abs() < 1e-12);
    }
}
