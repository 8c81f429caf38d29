//! The paper's two tests (Section IV) run for every controller on the same
//! plant, and the metrics of PAPER.md computed from the recorded traces.

use super::vehicle::{options_from_config, Command, Vehicle};
use crate::config::{Config, ControllerMode};
use crate::control::altitude::AltOptions;
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::LqrError;
use serde::Serialize;

mod metrics;
pub use metrics::*;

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
    /// a baseline (`px4`, `indi`) with every closed-loop pole times s:
    /// `px4_best`, `indi_best`
    BaselineScale(f64),
}

/// Gain scales (closed-loop poles times s) the `px4_best` sweep tries.
pub const PX4_SWEEP: [f64; 9] = [1.0, 1.1, 1.2, 1.3, 1.5, 1.75, 2.0, 2.5, 3.0];
/// Gain scales the `indi_best` sweep tries (Paparazzi's gains are tuned
/// for 4 Hz GPS, so the sweep reaches further).
pub const INDI_SWEEP: [f64; 9] = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0];

/// Gain scales the `ardupilot_best` sweep tries.
pub const ARDUPILOT_SWEEP: [f64; 9] = [0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0];

/// Cutoff scales of C(s) the `l1_best` sweep tries (the Crazyflie port's
/// 1 rad/s times s; L1 theory trades a higher cutoff's faster rejection
/// against robustness to delay and noise, so the sweep settles it).
pub const L1_SWEEP: [f64; 9] = [1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0];

/// The gain sweep of a baseline mode (`px4`, `indi`, `ardupilot`, `l1`).
pub fn baseline_sweep(mode: ControllerMode) -> &'static [f64] {
    match mode {
        ControllerMode::Indi => &INDI_SWEEP,
        ControllerMode::Ardupilot => &ARDUPILOT_SWEEP,
        ControllerMode::L1 => &L1_SWEEP,
        _ => &PX4_SWEEP,
    }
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

/// The `px4_best`, `indi_best`, `ardupilot_best` and `l1_best` sweeps: the baseline `mode` at each
/// gain scale of [`baseline_sweep`] on the training conditions, chosen by
/// `lqr_best`'s rule on the step: the lowest IAE of step plus fault, the
/// input limit never reached and the step's peak PWM no higher than the
/// learning fuzzy-LQR's. The fault's peak is not budgeted: at every scale
/// PX4's cascade peaks a little above the fuzzy-LQR there (it wins the
/// lost thrust back on its integrator, later and higher), so the budget
/// would leave no scale at all. When no scale is within the step's
/// budget, the budget falls to the lowest unsaturated step peak plus 1 %
/// ([`crate::campaign::summary::relaxed_budget`]). Returns the chosen
/// scale (the smallest if none is allowed) and every point.
pub fn baseline_best_sweep(
    cfg: &Config,
    mode: ControllerMode,
) -> Result<(f64, Vec<SweepPoint>), LqrError> {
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
        mode,
        learning: false,
        prefilter: false,
        observer: false,
        anti_windup: false,
    };
    let scales = baseline_sweep(mode);
    let mut pts = Vec::new();
    for &s in scales {
        let (mut cost, mut saturated, mut peak_pwm) = (0.0, false, [0.0; 2]);
        for (i, sc) in [Scenario::Step, Scenario::Fault].into_iter().enumerate() {
            let (_, tr) = run_episode_with(&tc, sc, opts, None, true, Gain::BaselineScale(s))?;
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
            allowed: !saturated && peak_pwm[0] <= budget[0] + 1e-12,
        });
    }
    if !pts.iter().any(|p| p.allowed) {
        // no scale within the budget (the `l1` baseline LQR sets its step
        // peak, whatever the cutoff): the budget falls to the lowest step
        // peak among the unsaturated scales, as a campaign's does
        let floor = crate::campaign::summary::relaxed_budget(
            pts.iter().filter(|p| !p.saturated).map(|p| p.peak_pwm[0]),
        );
        for p in &mut pts {
            p.allowed = !p.saturated && p.peak_pwm[0] <= floor;
        }
    }
    let best = pts
        .iter()
        .filter(|p| p.allowed)
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|p| p.q_scale)
        .unwrap_or(scales[0]);
    Ok((best, pts))
}

/// The controllers every experiment compares. `lqr` is the paper's
/// conventional LQR; `lqr_aug` is the same LQR with every mechanism the
/// fuzzy-LQR uses (prefilter, observer, anti-windup as configured), so the
/// comparison stays honest; `fuzzy_lqr_paper` is the learning fuzzy-LQR
/// without those mechanisms.
pub fn variants(cfg: &Config) -> Vec<Variant> {
    let mut v = variants_with(cfg, lqr_best_sweep(cfg).map(|(s, _)| s).unwrap_or(1.0));
    for (base, name, label) in [
        (
            "px4",
            "px4_best",
            "PX4's cascade at the gain scale its sweep chooses",
        ),
        (
            "indi",
            "indi_best",
            "INDI at the gain scale its sweep chooses",
        ),
        (
            "ardupilot",
            "ardupilot_best",
            "ArduCopter's controller at the gain scale its sweep chooses",
        ),
        (
            "l1",
            "l1_best",
            "L1 augmentation at the filter cutoff its sweep chooses",
        ),
    ] {
        if let Some(p) = v.iter().find(|x| x.name == base).cloned() {
            let s = baseline_best_sweep(cfg, p.opts.mode)
                .map(|(s, _)| s)
                .unwrap_or(1.0);
            v.push(Variant {
                name,
                label,
                gain: Gain::BaselineScale(s),
                ..p
            });
        }
    }
    v
}

/// [`variants`] with `lqr_best` at Q scale `best` (without `px4_best` and
/// `indi_best`, which a campaign chooses from its own sweeps).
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
        Variant {
            name: "px4",
            opts: AltOptions {
                mode: ControllerMode::Px4,
                learning: false,
                ..plain
            },
            label: "PX4 v1.16 cascade + hover thrust estimator",
            gain: Gain::Design,
        },
        Variant {
            name: "indi",
            opts: AltOptions {
                mode: ControllerMode::Indi,
                learning: false,
                ..plain
            },
            label: "INDI (Smeur et al., Paparazzi's gains)",
            gain: Gain::Design,
        },
        Variant {
            name: "ardupilot",
            opts: AltOptions {
                mode: ControllerMode::Ardupilot,
                learning: false,
                ..plain
            },
            label: "ArduCopter 4.6 position controller + hover learning",
            gain: Gain::Design,
        },
        Variant {
            name: "l1",
            opts: AltOptions {
                mode: ControllerMode::L1,
                learning: false,
                ..plain
            },
            label: "L1 adaptive augmentation of the LQR (L1Quad)",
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
            g.frozen = true;
            v.autopilot.alt.set_gains(g);
        }
        Gain::BaselineScale(s) => v.autopilot.alt.set_baseline_gain_scale(s),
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
        if let Gain::BaselineScale(s) = var.gain {
            m.baseline_gain_scale = Some(s);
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
