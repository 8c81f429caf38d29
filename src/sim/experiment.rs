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
    /// the height the controller saw (the estimate)
    pub z_est: Vec<f64>,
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
    /// RMS of the true height minus the estimate over the run [m]
    pub est_error_rms_m: f64,
    /// RMS of the motor commands about their mean over a hover window
    /// (PWM units): the last 5 s of the step test, the 5 s before the fault
    pub pwm_jitter: f64,
}

/// Mean and spread of one metric over seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stat {
    pub mean: f64,
    /// sample standard deviation (0 for one value)
    pub sd: f64,
    pub min: f64,
    pub max: f64,
    /// seeds where the metric is undefined (never settled, say)
    #[serde(skip_serializing_if = "is_zero")]
    pub missing: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl Stat {
    /// The statistics of the defined values among `xs` (None: none defined).
    pub fn of(xs: &[Option<f64>]) -> Option<Stat> {
        let v: Vec<f64> = xs.iter().flatten().copied().collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Some(Stat {
            mean,
            sd,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            missing: xs.len() - v.len(),
        })
    }
}

/// One controller's metrics over several seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OverSeeds {
    pub seeds: Vec<u64>,
    pub overshoot_pct: Option<Stat>,
    pub settling_time_s: Option<Stat>,
    pub iae: Option<Stat>,
    pub max_error_pct: Option<Stat>,
    pub recovery_time_s: Option<Stat>,
    pub peak_pwm: Option<Stat>,
    pub est_error_rms_m: Option<Stat>,
    pub pwm_jitter: Option<Stat>,
}

impl OverSeeds {
    fn of(seeds: Vec<u64>, ms: &[Metrics]) -> OverSeeds {
        let col = |f: &dyn Fn(&Metrics) -> Option<f64>| -> Option<Stat> {
            Stat::of(&ms.iter().map(f).collect::<Vec<_>>())
        };
        OverSeeds {
            seeds,
            overshoot_pct: col(&|m| Some(m.overshoot_pct)),
            settling_time_s: col(&|m| m.settling_time_s),
            iae: col(&|m| Some(m.iae)),
            max_error_pct: col(&|m| m.max_error_pct),
            recovery_time_s: col(&|m| m.recovery_time_s),
            peak_pwm: col(&|m| Some(m.peak_pwm)),
            est_error_rms_m: col(&|m| Some(m.est_error_rms_m)),
            pwm_jitter: col(&|m| Some(m.pwm_jitter)),
        }
    }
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
    /// the metrics over `scenario.seeds` seeds when the run is random
    /// (`trace` and `metrics` are the first seed's)
    pub over_seeds: Option<OverSeeds>,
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
        tr.z_est.push(v.autopilot.estimate().pos[2]);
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
    let est_error_rms_m = (tr
        .z
        .iter()
        .zip(&tr.z_est)
        .map(|(z, e)| (z - e).powi(2))
        .sum::<f64>()
        / n.max(1) as f64)
        .sqrt();
    // the hover window: the last 5 s of the step test, the 5 s before the fault
    let w = (HOVER_WINDOW_S / dt).round() as usize;
    let (a, b) = match scenario {
        Scenario::Step => (n.saturating_sub(w), n),
        Scenario::Fault => (start.saturating_sub(w), start),
    };
    let pwm_jitter = pwm_rms_about_mean(&tr.pwm[a.min(n)..b.min(n)]);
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
        est_error_rms_m,
        pwm_jitter,
    }
}

/// Length of the hover window of the PWM jitter [s].
pub const HOVER_WINDOW_S: f64 = 5.0;

/// RMS of each motor's command about its mean, averaged over the motors.
fn pwm_rms_about_mean(p: &[[f64; 4]]) -> f64 {
    if p.len() < 2 {
        return 0.0;
    }
    let n = p.len() as f64;
    let mut ms = 0.0;
    for m in 0..4 {
        let mean = p.iter().map(|x| x[m]).sum::<f64>() / n;
        ms += p.iter().map(|x| (x[m] - mean).powi(2)).sum::<f64>() / n;
    }
    (ms / 4.0).sqrt()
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
            over_seeds: None,
        });
    }
    // random sensors or air: every controller again on the further seeds
    let n_seeds = if cfg.is_random() {
        cfg.scenario.seeds.max(1) as u64
    } else {
        1
    };
    if n_seeds > 1 {
        let base = cfg.sensors.seed;
        let seeds: Vec<u64> = (0..n_seeds).map(|k| base.wrapping_add(k)).collect();
        for (r, var) in out.iter_mut().zip(variants(cfg)) {
            let mut ms = vec![r.metrics.clone()];
            for &seed in &seeds[1..] {
                progress(var.name);
                let mut c = cfg.clone();
                c.sensors.seed = seed;
                let (_, tr) = run_episode(&c, scenario, var.opts, initial_theta, true)?;
                ms.push(metrics(&c, scenario, &tr));
            }
            r.over_seeds = Some(OverSeeds::of(seeds.clone(), &ms));
        }
    }
    Ok(out)
}
