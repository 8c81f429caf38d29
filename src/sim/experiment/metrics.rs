//! The metrics of PAPER.md computed from a recorded trace, and their
//! mean and spread over seeds.

use super::*;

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
    /// the gain scale of a baseline other than its defaults (`px4_best`,
    /// `indi_best`)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline_gain_scale: Option<f64>,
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
    pub(super) fn of(seeds: Vec<u64>, ms: &[Metrics]) -> OverSeeds {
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

pub(super) fn mean_cost(eps: &[f64]) -> f64 {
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
        baseline_gain_scale: None,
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
