//! The paper's two tests (Section IV) run for every controller on the same
//! plant, and the metrics of PAPER.md computed from the recorded traces.

use super::vehicle::{options_from_config, Command, Vehicle};
use crate::config::{Config, ControllerMode};
use crate::control::altitude::AltOptions;
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::LqrError;
use serde::Serialize;

/// Which test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// airborne at hover at 0 m, setpoint step to `step_m` at t = 0
    Step,
    /// hovering at `step_m`, fault at `fault.time_s`
    Fault,
}

impl Scenario {
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Step => "step",
            Scenario::Fault => "fault",
        }
    }
}

/// One controller variant of a comparison.
#[derive(Debug, Clone)]
pub struct Variant {
    pub name: &'static str,
    pub opts: AltOptions,
    /// what it is, for the README and plots
    pub label: &'static str,
}

/// The controllers every experiment compares. `lqr` is the paper's
/// conventional LQR; `lqr_aug` is the same LQR with every mechanism the
/// fuzzy-LQR uses (prefilter, observer, anti-windup as configured), so the
/// comparison stays honest; `fuzzy_lqr_paper` is the learning fuzzy-LQR
/// without those mechanisms.
pub fn variants(cfg: &Config) -> Vec<Variant> {
    let base = options_from_config(cfg);
    let plain = AltOptions {
        prefilter: false,
        observer: false,
        anti_windup: false,
        ..base
    };
    vec![
        Variant {
            name: "lqr",
            opts: AltOptions {
                mode: ControllerMode::Lqr,
                learning: false,
                ..plain
            },
            label: "LQR (paper)",
        },
        Variant {
            name: "lqr_aug",
            opts: AltOptions {
                mode: ControllerMode::Lqr,
                learning: false,
                ..base
            },
            label: "LQR + same mechanisms",
        },
        Variant {
            name: "fuzzy_lqr",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: true,
                ..base
            },
            label: "fuzzy-LQR, online EKF",
        },
        Variant {
            name: "fuzzy_lqr_frozen",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: false,
                ..base
            },
            label: "fuzzy-LQR, frozen MFs",
        },
        Variant {
            name: "fuzzy_lqr_paper",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: true,
                ..plain
            },
            label: "fuzzy-LQR, online EKF, no mechanisms",
        },
    ]
}

/// Recorded trace of one run (every tick).
#[derive(Debug, Clone, Default)]
pub struct Trace {
    pub t: Vec<f64>,
    pub setpoint: Vec<f64>,
    pub z: Vec<f64>,
    pub z_dot: Vec<f64>,
    pub pwm: Vec<[f64; 4]>,
    pub tt: Vec<f64>,
    pub k: Vec<[f64; 4]>,
    pub eps: Vec<f64>,
    pub saturated: Vec<bool>,
}

/// Metrics of one run (PAPER.md's list).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Metrics {
    pub overshoot_pct: f64,
    pub rise_time_s: Option<f64>,
    pub settling_time_s: Option<f64>,
    pub iae: f64,
    pub max_error_pct: Option<f64>,
    pub recovery_time_s: Option<f64>,
    pub peak_pwm: f64,
    pub saturated: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_cost_first: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_cost_last: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_cost_by_episode: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_resets: Option<u32>,
    pub mean_t: f64,
}

/// Result of one controller on one scenario.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub name: &'static str,
    pub label: &'static str,
    pub trace: Trace,
    pub metrics: Metrics,
    pub theta_initial: [f64; N_PARAMS],
    pub theta_final: [f64; N_PARAMS],
}

/// Runs one episode of `scenario`; `theta` seeds the MFs if given.
pub fn run_episode(
    cfg: &Config,
    scenario: Scenario,
    opts: AltOptions,
    theta: Option<&[f64; N_PARAMS]>,
    record: bool,
) -> Result<(Vehicle, Trace), LqrError> {
    let r = cfg.scenario.step_m;
    let z0 = match scenario {
        Scenario::Step => 0.0,
        Scenario::Fault => r,
    };
    let mut v = Vehicle::new_airborne(cfg, opts, z0)?;
    if let Some(th) = theta {
        v.autopilot.alt.fuzzy.theta = *th;
        v.autopilot.alt.tuner.ekf.x = *th;
    }
    v.autopilot.setpoint_z = r;
    v.autopilot.alt.prime(r, z0);
    let dt = v.dt();
    let n = (cfg.scenario.duration_s / dt).round() as usize;
    let fault_tick = (cfg.scenario.fault.time_s / dt).round() as usize;
    let mut tr = Trace::default();
    if record {
        tr.t.reserve(n + 1);
    }
    let push = |v: &Vehicle, tr: &mut Trace| {
        let s = &v.world.plant().state;
        let a = &v.autopilot.alt.last;
        tr.t.push(v.time_s());
        tr.setpoint.push(v.autopilot.setpoint_z);
        tr.z.push(s.pos[2]);
        tr.z_dot.push(s.vel[2]);
        tr.pwm.push(v.world.plant().pwm);
        tr.tt.push(a.t);
        tr.k.push(a.k);
        tr.eps.push(a.eps);
        tr.saturated.push(a.saturated);
    };
    push(&v, &mut tr);
    for i in 0..n {
        if scenario == Scenario::Fault && i == fault_tick {
            for &m in &cfg.scenario.fault.motors {
                // validated: motors in 1..=4, effectiveness in [0, 1]
                let _ = v.apply(Command::SetEffectiveness {
                    motor: m,
                    effectiveness: cfg.scenario.fault.effectiveness,
                });
            }
        }
        v.step();
        if record {
            push(&v, &mut tr);
        }
    }
    if !record {
        push(&v, &mut tr);
    }
    Ok((v, tr))
}

fn mean_cost(eps: &[f64]) -> f64 {
    if eps.is_empty() {
        return 0.0;
    }
    eps.iter().map(|e| 0.5 * e * e).sum::<f64>() / eps.len() as f64
}

/// Computes the metrics of a trace.
pub fn metrics(cfg: &Config, scenario: Scenario, tr: &Trace) -> Metrics {
    let r = cfg.scenario.step_m;
    let dt = cfg.plant.dt_s;
    let n = tr.t.len();
    let start = match scenario {
        Scenario::Step => 0,
        Scenario::Fault => ((cfg.scenario.fault.time_s / dt).round() as usize).min(n - 1),
    };
    let t0 = tr.t[start];
    let mut over: f64 = 0.0;
    let mut iae = 0.0;
    let mut max_err: f64 = 0.0;
    for i in start..n {
        let e = tr.z[i] - r;
        over = over.max(e);
        max_err = max_err.max(e.abs());
        if i > start {
            iae += e.abs() * (tr.t[i] - tr.t[i - 1]);
        }
    }
    let rise = match scenario {
        Scenario::Step => {
            let t10 = tr.z.iter().position(|z| *z >= 0.1 * r);
            let t90 = tr.z.iter().position(|z| *z >= 0.9 * r);
            match (t10, t90) {
                (Some(a), Some(b)) => Some(tr.t[b] - tr.t[a]),
                _ => None,
            }
        }
        Scenario::Fault => None,
    };
    let last_outside = |band: f64| -> Option<f64> {
        let mut last = None;
        for i in start..n {
            if (tr.z[i] - r).abs() > band {
                last = Some(i);
            }
        }
        match last {
            None => Some(0.0),
            Some(i) if i + 1 < n => Some(tr.t[i + 1] - t0),
            Some(_) => None,
        }
    };
    let settling = last_outside(0.02 * r);
    let (max_error_pct, recovery) = match scenario {
        Scenario::Step => (None, None),
        Scenario::Fault => (Some(100.0 * max_err / r), last_outside(0.01 * r)),
    };
    let peak_pwm = tr
        .pwm
        .iter()
        .flat_map(|p| p.iter().cloned())
        .fold(0.0, f64::max);
    let saturated = tr.saturated.iter().any(|s| *s);
    let mean_t = tr.tt.iter().sum::<f64>() / n as f64;
    Metrics {
        overshoot_pct: 100.0 * over.max(0.0) / r,
        rise_time_s: rise,
        settling_time_s: settling,
        iae,
        max_error_pct,
        recovery_time_s: recovery,
        peak_pwm,
        saturated,
        ekf_cost_first: None,
        ekf_cost_last: None,
        ekf_cost_by_episode: None,
        ekf_resets: None,
        mean_t,
    }
}

/// Runs every controller variant on `scenario`.
pub fn run_scenario(
    cfg: &Config,
    scenario: Scenario,
    initial_theta: Option<&[f64; N_PARAMS]>,
    mut progress: impl FnMut(&str),
) -> Result<Vec<RunResult>, LqrError> {
    let mut out = Vec::new();
    for var in variants(cfg) {
        progress(var.name);
        let (v, tr) = run_episode(cfg, scenario, var.opts, initial_theta, true)?;
        let theta_initial = initial_theta
            .copied()
            .unwrap_or_else(|| crate::control::fuzzy::FuzzySystem::from_config(&cfg.fuzzy).theta);
        let mut m = metrics(cfg, scenario, &tr);
        let mut theta_final = v.autopilot.alt.fuzzy.theta;
        if var.opts.mode == ControllerMode::FuzzyLqr && var.opts.learning {
            let tenth = (tr.eps.len() / 10).max(1);
            m.ekf_cost_first = Some(mean_cost(&tr.eps[..tenth]));
            m.ekf_cost_last = Some(mean_cost(&tr.eps[tr.eps.len() - tenth..]));
            m.ekf_resets = Some(v.autopilot.alt.tuner.resets);
            let mut by_ep = vec![mean_cost(&tr.eps)];
            let mut theta = v.autopilot.alt.fuzzy.theta;
            for _ in 1..cfg.scenario.episodes {
                let (v2, tr2) = run_episode(cfg, scenario, var.opts, Some(&theta), true)?;
                by_ep.push(mean_cost(&tr2.eps));
                theta = v2.autopilot.alt.fuzzy.theta;
            }
            theta_final = theta;
            m.ekf_cost_by_episode = Some(by_ep);
        }
        out.push(RunResult {
            name: var.name,
            label: var.label,
            trace: tr,
            metrics: m,
            theta_initial,
            theta_final,
        });
    }
    Ok(out)
}
