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
    /// the step of `Step`, and the fault of `Fault` at `fault.time_s`
    /// (during the climb when early): the campaign's conditions
    Climb,
}

impl Scenario {
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Step => "step",
            Scenario::Fault => "fault",
            Scenario::Climb => "climb",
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
    /// which fixed gain an LQR-mode variant holds
    pub gain: Gain,
}

/// The gain of a variant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gain {
    /// the configured design: K0 (and dK for the fuzzy-LQR)
    Design,
    /// the LQR of Q x s (R unchanged): `lqr_best`
    QScale(f64),
    /// K0 + dK from t = 0 (the fuzzy-LQR's gain at T = 1): `fuzzy_lqr_t1`
    FullSchedule,
}

/// Q scales the `lqr_best` sweep tries.
pub const LQR_SWEEP: [f64; 12] = [
    1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0,
];

/// One point of the `lqr_best` sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    pub q_scale: f64,
    /// IAE of the training step plus IAE of the training fault
    pub cost: f64,
    /// peak PWM of the training step and of the training fault
    pub peak_pwm: [f64; 2],
    /// the input limit was reached
    pub saturated: bool,
    /// within the effort budget: no input limit reached, and neither peak
    /// above the fuzzy-LQR's on the same run
    pub allowed: bool,
}

/// The training conditions of `lqr_best`: this configuration at its design
/// mass, with the embedded default scenario (the paper's 1 m step and 20 %
/// loss on all motors at 10 s). Variations of mass, step or fault are held
/// out: they never choose the scale.
pub fn training_config(cfg: &Config) -> Config {
    let mut t = cfg.clone();
    t.plant.mass_kg = t.lqr.design_mass_kg;
    let seeds = t.scenario.seeds;
    t.scenario = Config::default().scenario;
    t.scenario.seeds = seeds;
    t
}

/// The `lqr_best` sweep: the fixed-gain LQR with the mechanisms at each
/// Q scale of [`LQR_SWEEP`] on the training conditions. The cost is the
/// step's IAE plus the fault's, under an effort budget: the input limit
/// never reached, and the peak PWM of each training run no higher than the
/// learning fuzzy-LQR's on the same run (with ideal sensors more gain always
/// tracks better, so tracking alone would pick the largest scale tried).
/// Returns the chosen scale (the allowed minimum; the smallest scale if
/// none is allowed) and every point.
pub fn lqr_best_sweep(cfg: &Config) -> Result<(f64, Vec<SweepPoint>), LqrError> {
    let tc = training_config(cfg);
    let base = options_from_config(&tc);
    let fuzzy = AltOptions {
        mode: ControllerMode::FuzzyLqr,
        learning: true,
        ..base
    };
    let mut budget = [0.0; 2];
    for (i, sc) in [Scenario::Step, Scenario::Fault].into_iter().enumerate() {
        let (_, tr) = run_episode_with(&tc, sc, fuzzy, None, true, Gain::Design)?;
        budget[i] = metrics(&tc, sc, &tr).peak_pwm;
    }
    let opts = AltOptions {
        mode: ControllerMode::Lqr,
        learning: false,
        ..base
    };
    let mut pts = Vec::new();
    for s in LQR_SWEEP {
        let mut cost = 0.0;
        let mut saturated = false;
        let mut peak_pwm = [0.0; 2];
        for (i, sc) in [Scenario::Step, Scenario::Fault].into_iter().enumerate() {
            let (_, tr) = run_episode_with(&tc, sc, opts, None, true, Gain::QScale(s))?;
            let m = metrics(&tc, sc, &tr);
            cost += m.iae;
            saturated |= m.saturated;
            peak_pwm[i] = m.peak_pwm;
        }
        let saturated = saturated || !cost.is_finite();
        pts.push(SweepPoint {
            q_scale: s,
            cost,
            peak_pwm,
            saturated,
            allowed: !saturated
                && peak_pwm[0] <= budget[0] + 1e-12
                && peak_pwm[1] <= budget[1] + 1e-12,
        });
    }
    let best = pts
        .iter()
        .filter(|p| p.allowed)
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|p| p.q_scale)
        .unwrap_or(LQR_SWEEP[0]);
    Ok((best, pts))
}

/// The controllers every experiment compares. `lqr` is the paper's
/// conventional LQR; `lqr_aug` is the same LQR with every mechanism the
/// fuzzy-LQR uses (prefilter, observer, anti-windup as configured), so the
/// comparison stays honest; `fuzzy_lqr_paper` is the learning fuzzy-LQR
/// without those mechanisms.
pub fn variants(cfg: &Config) -> Vec<Variant> {
    variants_with(cfg, lqr_best_sweep(cfg).map(|(s, _)| s).unwrap_or(1.0))
}

/// [`variants`] with `lqr_best` at Q scale `best`.
pub fn variants_with(cfg: &Config, best: f64) -> Vec<Variant> {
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
            gain: Gain::Design,
        },
        Variant {
            name: "lqr_aug",
            opts: AltOptions {
                mode: ControllerMode::Lqr,
                learning: false,
                ..base
            },
            label: "LQR + same mechanisms",
            gain: Gain::Design,
        },
        Variant {
            name: "lqr_best",
            opts: AltOptions {
                mode: ControllerMode::Lqr,
                learning: false,
                ..base
            },
            label: "best fixed-gain LQR + same mechanisms",
            gain: Gain::QScale(best),
        },
        Variant {
            name: "fuzzy_lqr",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: true,
                ..base
            },
            label: "fuzzy-LQR, online EKF",
            gain: Gain::Design,
        },
        Variant {
            name: "fuzzy_lqr_t1",
            opts: AltOptions {
                mode: ControllerMode::Lqr,
                learning: false,
                ..base
            },
            label: "K0 + dK fixed (T = 1) + same mechanisms",
            gain: Gain::FullSchedule,
        },
        Variant {
            name: "fuzzy_lqr_frozen",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: false,
                ..base
            },
            label: "fuzzy-LQR, frozen MFs",
            gain: Gain::Design,
        },
        Variant {
            name: "fuzzy_lqr_paper",
            opts: AltOptions {
                mode: ControllerMode::FuzzyLqr,
                learning: true,
                ..plain
            },
            label: "fuzzy-LQR, online EKF, no mechanisms",
            gain: Gain::Design,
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
    /// the Q scale of a fixed-gain LQR other than the design (`lqr_best`)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_scale: Option<f64>,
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
    run_episode_with(cfg, scenario, opts, theta, record, Gain::Design)
}

/// [`run_episode`] with the gain of a variant.
pub fn run_episode_with(
    cfg: &Config,
    scenario: Scenario,
    opts: AltOptions,
    theta: Option<&[f64; N_PARAMS]>,
    record: bool,
    gain: Gain,
) -> Result<(Vehicle, Trace), LqrError> {
    let mut tr = Trace::default();
    let v = run_episode_into(cfg, scenario, opts, theta, record, gain, &mut tr)?;
    Ok((v, tr))
}

impl Trace {
    fn clear(&mut self) {
        self.t.clear();
        self.setpoint.clear();
        self.z.clear();
        self.z_est.clear();
        self.z_dot.clear();
        self.pwm.clear();
        self.tt.clear();
        self.k.clear();
        self.eps.clear();
        self.saturated.clear();
    }
}

/// [`run_episode_with`] into `tr`, cleared first: a campaign reuses one
/// trace per thread instead of allocating (and page-faulting) megabytes per
/// run.
pub fn run_episode_into(
    cfg: &Config,
    scenario: Scenario,
    opts: AltOptions,
    theta: Option<&[f64; N_PARAMS]>,
    record: bool,
    gain: Gain,
    tr: &mut Trace,
) -> Result<Vehicle, LqrError> {
    tr.clear();
    let r = cfg.scenario.step_m;
    let z0 = match scenario {
        Scenario::Step | Scenario::Climb => 0.0,
        Scenario::Fault => r,
    };
    let mut v = Vehicle::new_airborne(cfg, opts, z0)?;
    match gain {
        Gain::Design => {}
        Gain::QScale(s) => {
            let mut q = cfg.lqr.q_diag;
            for x in q.iter_mut() {
                *x *= s;
            }
            let g = crate::control::lqr::design_gains(
                cfg.lqr.design_mass_kg,
                cfg.plant.motor_bandwidth_rad_s,
                q,
                cfg.lqr.r,
                cfg.lqr.kmin_q_scale,
                cfg.lqr.kmax_q_scale,
            )?;
            v.autopilot.alt.set_gains(g);
        }
        Gain::FullSchedule => {
            // the gain at T = 1 in the configured reading of Eq. 16
            let mut g = v.autopilot.alt.gains.clone();
            g.k0 = v.autopilot.alt.scheduled_gain(1.0).0;
            v.autopilot.alt.set_gains(g);
        }
    }
    if let Some(th) = theta {
        v.autopilot.alt.fuzzy.theta = *th;
        v.autopilot.alt.tuner.ekf.x = *th;
    }
    v.autopilot.setpoint_z = r;
    v.autopilot.alt.prime(r, z0);
    let dt = v.dt();
    let n = (cfg.scenario.duration_s / dt).round() as usize;
    let fault_tick = (cfg.scenario.fault.time_s / dt).round() as usize;
    if record {
        let m = n + 1;
        tr.t.reserve(m);
        tr.setpoint.reserve(m);
        tr.z.reserve(m);
        tr.z_est.reserve(m);
        tr.z_dot.reserve(m);
        tr.pwm.reserve(m);
        tr.tt.reserve(m);
        tr.k.reserve(m);
        tr.eps.reserve(m);
        tr.saturated.reserve(m);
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
    push(&v, tr);
    for i in 0..n {
        let faulted = scenario == Scenario::Fault
            || (scenario == Scenario::Climb && cfg.scenario.fault.effectiveness < 1.0);
        if faulted && i == fault_tick {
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
            push(&v, tr);
        }
    }
    if !record {
        push(&v, tr);
    }
    Ok(v)
}

fn mean_cost(eps: &[f64]) -> f64 {
    if eps.is_empty() {
        return 0.0;
    }
    eps.iter().map(|e| 0.5 * e * e).sum::<f64>() / eps.len() as f64
}

/// The EKF's cost (1/2N) sum eps^2 (Eq. 11) over the first and the last
/// tenth of a run's innovations.
pub fn ekf_cost_first_last(eps: &[f64]) -> (f64, f64) {
    let tenth = (eps.len() / 10).max(1).min(eps.len());
    (
        mean_cost(&eps[..tenth]),
        mean_cost(&eps[eps.len() - tenth..]),
    )
}

/// Computes the metrics of a trace.
pub fn metrics(cfg: &Config, scenario: Scenario, tr: &Trace) -> Metrics {
    let r = cfg.scenario.step_m;
    let dt = cfg.plant.dt_s;
    let n = tr.t.len();
    let fault_tick = ((cfg.scenario.fault.time_s / dt).round() as usize).min(n - 1);
    let start = match scenario {
        Scenario::Step | Scenario::Climb => 0,
        Scenario::Fault => fault_tick,
    };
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
        Scenario::Step | Scenario::Climb => {
            let t10 = tr.z.iter().position(|z| *z >= 0.1 * r);
            let t90 = tr.z.iter().position(|z| *z >= 0.9 * r);
            match (t10, t90) {
                (Some(a), Some(b)) => Some(tr.t[b] - tr.t[a]),
                _ => None,
            }
        }
        Scenario::Fault => None,
    };
    // time from sample `from` until z stays within `band` of r
    let last_outside = |from: usize, band: f64| -> Option<f64> {
        let mut last = None;
        for i in from..n {
            if (tr.z[i] - r).abs() > band {
                last = Some(i);
            }
        }
        match last {
            None => Some(0.0),
            Some(i) if i + 1 < n => Some(tr.t[i + 1] - tr.t[from]),
            Some(_) => None,
        }
    };
    let settling = last_outside(start, 0.02 * r);
    let (max_error_pct, recovery) = match scenario {
        Scenario::Step => (None, None),
        Scenario::Fault => (Some(100.0 * max_err / r), last_outside(start, 0.01 * r)),
        Scenario::Climb if cfg.scenario.fault.effectiveness < 1.0 => {
            // the largest error after the fault is the fault's only when the
            // climb is over; during the climb it is the distance still to go
            let m = if cfg.scenario.fault.time_s >= climb_end_s(cfg) {
                let m = tr.z[fault_tick..]
                    .iter()
                    .fold(0.0f64, |m, z| m.max((z - r).abs()));
                Some(100.0 * m / r)
            } else {
                None
            };
            (m, last_outside(fault_tick, 0.01 * r))
        }
        Scenario::Climb => (None, None),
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
        Scenario::Step | Scenario::Climb => (n.saturating_sub(w), n),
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
        q_scale: None,
    }
}

/// When a climb of `scenario.step_m` is over, for every controller: the
/// time the rate- and acceleration-limited reference takes (accelerate,
/// cruise at `max_climb_m_s`, brake) plus [`SETTLE_MARGIN_S`]. It depends on
/// the condition only, so the faults of a campaign split into faults during
/// the climb and faults in hover the same way for every controller.
pub fn climb_end_s(cfg: &Config) -> f64 {
    let c = &cfg.controller;
    let (v, a, d) = (
        c.max_climb_m_s.max(1e-6),
        c.max_accel_up_m_s2.max(1e-6),
        c.max_accel_down_m_s2.max(1e-6),
    );
    let h = cfg.scenario.step_m.abs();
    // distance used by accelerating to v and braking from it
    let ramp = 0.5 * v * v / a + 0.5 * v * v / d;
    let t = if h >= ramp {
        v / a + v / d + (h - ramp) / v
    } else {
        // triangular profile: peak speed sqrt(2 h a d / (a + d))
        let vp = (2.0 * h * a * d / (a + d)).sqrt();
        vp / a + vp / d
    };
    t + SETTLE_MARGIN_S
}

/// Settling allowance after the reference reaches the setpoint [s].
pub const SETTLE_MARGIN_S: f64 = 3.0;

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
    let vars = variants(cfg);
    for var in vars.iter().cloned() {
        progress(var.name);
        let (v, tr) = run_episode_with(cfg, scenario, var.opts, initial_theta, true, var.gain)?;
        let theta_initial = initial_theta
            .copied()
            .unwrap_or_else(|| crate::control::fuzzy::FuzzySystem::from_config(&cfg.fuzzy).theta);
        let mut m = metrics(cfg, scenario, &tr);
        if let Gain::QScale(s) = var.gain {
            m.q_scale = Some(s);
        }
        let mut theta_final = v.autopilot.alt.fuzzy.theta;
        if var.opts.mode == ControllerMode::FuzzyLqr && var.opts.learning {
            let (first, last) = ekf_cost_first_last(&tr.eps);
            m.ekf_cost_first = Some(first);
            m.ekf_cost_last = Some(last);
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
        for (r, var) in out.iter_mut().zip(vars) {
            let mut ms = vec![r.metrics.clone()];
            for &seed in &seeds[1..] {
                progress(var.name);
                let mut c = cfg.clone();
                c.sensors.seed = seed;
                let (_, tr) =
                    run_episode_with(&c, scenario, var.opts, initial_theta, true, var.gain)?;
                ms.push(metrics(&c, scenario, &tr));
            }
            r.over_seeds = Some(OverSeeds::of(seeds.clone(), &ms));
        }
    }
    Ok(out)
}
