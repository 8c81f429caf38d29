//! `summary.json`: per controller and split the mean and quantiles of each
//! metric; `lqr_best` chosen on the training rows; paired differences
//! against it with percentile-bootstrap 95 % intervals, win rates and a
//! verdict. Computed from the rows alone (so a merge gives the same bytes).

use super::spec::{sweep_name, Spec};
use super::Row;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Schema tag of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "fuzzy-lqr-sitl/campaign-summary-v2";

/// A metric of the rows: name and accessor (lower is better for all).
pub struct MetricDef {
    pub name: &'static str,
    pub get: fn(&Row) -> Option<f64>,
}

/// The metrics the summary reports.
pub const METRICS: [MetricDef; 17] = [
    MetricDef {
        name: "iae",
        get: |r| Some(r.iae),
    },
    MetricDef {
        name: "max_error_pct",
        get: |r| r.max_error_pct,
    },
    MetricDef {
        name: "recovery_time_s",
        get: |r| r.recovery_time_s,
    },
    MetricDef {
        name: "settling_time_s",
        get: |r| r.settling_time_s,
    },
    MetricDef {
        name: "overshoot_pct",
        get: |r| Some(r.overshoot_pct),
    },
    MetricDef {
        name: "peak_pwm",
        get: |r| Some(r.peak_pwm),
    },
    MetricDef {
        name: "effort_tv",
        get: |r| Some(r.effort_tv),
    },
    MetricDef {
        name: "pwm_jitter",
        get: |r| Some(r.pwm_jitter),
    },
    MetricDef {
        name: "est_error_rms_m",
        get: |r| Some(r.est_error_rms_m),
    },
    MetricDef {
        name: "peak_loss_m",
        get: |r| r.peak_loss_m,
    },
    MetricDef {
        name: "within_5cm_s",
        get: |r| r.within_5cm_s,
    },
    MetricDef {
        name: "within_10cm_s",
        get: |r| r.within_10cm_s,
    },
    MetricDef {
        name: "hover_rms_m",
        get: |r| Some(r.hover_rms_m),
    },
    MetricDef {
        name: "saturation_s",
        get: |r| Some(r.saturation_s),
    },
    MetricDef {
        // the mean is the crash rate
        name: "crashed",
        get: |r| Some(r.crashed),
    },
    MetricDef {
        name: "ekf_nis_mean",
        get: |r| r.ekf_nis_mean,
    },
    MetricDef {
        name: "ekf_guard_resets",
        get: |r| r.ekf_guard_resets.map(f64::from),
    },
];

/// The accessor of metric `name`.
pub fn metric(name: &str) -> Option<fn(&Row) -> Option<f64>> {
    METRICS.iter().find(|m| m.name == name).map(|m| m.get)
}

/// Mean and quantiles of one metric.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stats {
    /// runs where the metric is defined
    pub n: usize,
    /// runs where it is not (never settled, no fault in hover, ...)
    pub undefined: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    pub q05: Option<f64>,
    pub q25: Option<f64>,
    pub q50: Option<f64>,
    pub q75: Option<f64>,
    pub q95: Option<f64>,
}

/// Quantile `p` of sorted `v` (linear interpolation).
pub fn quantile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let h = p * (v.len() - 1) as f64;
    let i = h.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    v[i] + (h - i as f64) * (v[j] - v[i])
}

fn stats(xs: &[Option<f64>]) -> Stats {
    let mut v: Vec<f64> = xs.iter().flatten().copied().collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let some = |x: f64| (n > 0).then_some(x);
    let mean = v.iter().sum::<f64>() / n.max(1) as f64;
    let sd = if n > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    Stats {
        n,
        undefined: xs.len() - n,
        mean: some(mean),
        sd: some(sd),
        q05: some(quantile(&v, 0.05)),
        q25: some(quantile(&v, 0.25)),
        q50: some(quantile(&v, 0.5)),
        q75: some(quantile(&v, 0.75)),
        q95: some(quantile(&v, 0.95)),
    }
}

/// Percentile-bootstrap 95 % interval of the mean of `d`: `b` resamples
/// with replacement from a generator seeded with `seed`.
pub fn bootstrap_ci(d: &[f64], b: u32, seed: u64) -> [f64; 2] {
    if d.is_empty() {
        return [f64::NAN, f64::NAN];
    }
    let n = d.len();
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..b)
        .map(|_| {
            let mut s = 0.0;
            for _ in 0..n {
                s += d[rng.random_range(0..n)];
            }
            s / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    [quantile(&means, 0.025), quantile(&means, 0.975)]
}

/// One point of the fixed-gain sweep on the training rows.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SweepPoint {
    pub q_scale: f64,
    /// mean of the choice metric over the training conditions
    pub metric_mean: Option<f64>,
    pub peak_pwm_mean: f64,
    /// within the budget (no budget: always)
    pub allowed: bool,
}

/// How `lqr_best` was chosen, and what it is.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LqrBest {
    /// the chosen Q scale (none without a sweep)
    pub q_scale: Option<f64>,
    /// its rows' controller name (`lqr_q<s>`)
    pub rows: Option<String>,
    pub rule: String,
    /// the budget controller's mean peak PWM on the training conditions
    pub budget_peak_pwm: Option<f64>,
    pub sweep: Vec<SweepPoint>,
}

/// One controller's statistics, per split and metric.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ControllerStats {
    pub controller: String,
    pub training: BTreeMap<String, Stats>,
    pub held_out: BTreeMap<String, Stats>,
}

/// Controllers from other projects that every controller is also paired
/// against when the campaign flies them.
pub const EXTERNAL_BASELINES: [&str; 4] = ["px4", "indi", "ardupilot", "l1"];

/// A paired comparison against a baseline (`lqr_best`, or an external one
/// of [`EXTERNAL_BASELINES`]) on one split and metric.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Paired {
    pub controller: String,
    /// `lqr_best` or the external baseline's name
    pub baseline: String,
    pub split: String,
    pub metric: String,
    /// conditions where both are defined
    pub n: usize,
    /// conditions where only `lqr_best`'s (only this controller's) value is
    /// defined: e.g. this controller never settled
    pub undefined_controller: usize,
    pub undefined_baseline: usize,
    pub baseline_mean: Option<f64>,
    /// mean of (controller - lqr_best): negative is better
    pub mean_diff: Option<f64>,
    pub ci95: Option<[f64; 2]>,
    /// median of 100 (controller - lqr_best) / lqr_best [%]
    pub median_rel_pct: Option<f64>,
    /// better / within 0.5 % of lqr_best / worse
    pub wins: usize,
    pub ties: usize,
    pub losses: usize,
    /// `better` (the interval below 0), `worse` (above 0) or `no difference`
    pub verdict: String,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub schema: String,
    pub conditions_training: usize,
    pub conditions_held_out: usize,
    pub runs: usize,
    pub lqr_best: LqrBest,
    /// each baseline flown (`px4`, `indi`) at the gain scale of its sweep
    /// the same rule chooses (`q_scale` is the gain scale), by name
    /// (`px4_best`, `indi_best`)
    pub baseline_best: BTreeMap<String, LqrBest>,
    pub controllers: Vec<ControllerStats>,
    pub paired: Vec<Paired>,
}

/// Relative tolerance of a tie.
pub const TIE_REL: f64 = 0.005;

/// Index of rows by (controller, condition).
struct Index<'a> {
    by: BTreeMap<(&'a str, u32), &'a Row>,
}

impl<'a> Index<'a> {
    fn new(rows: &'a [Row]) -> Self {
        Index {
            by: rows
                .iter()
                .map(|r| ((r.controller.as_str(), r.condition), r))
                .collect(),
        }
    }
    fn get(&self, c: &str, cond: u32) -> Option<&'a Row> {
        self.by.get(&(c, cond)).copied()
    }
}

/// Chooses `lqr_best` on the training rows of `rows`.
pub fn choose_lqr_best(spec: &Spec, rows: &[Row]) -> LqrBest {
    choose_best_by(spec, rows, &spec.sweep, &sweep_name, "sweep scale")
}

/// Chooses `<base>_best` among the `<base>_x<s>` rows by `lqr_best`'s
/// rule (`base` of [`Spec::baseline_sweeps`]).
pub fn choose_baseline_best(spec: &Spec, rows: &[Row], base: &str, scales: &[f64]) -> LqrBest {
    let names: Vec<String> = scales
        .iter()
        .map(|s| super::spec::scaled_name(base, *s))
        .collect();
    let name_of = |s: f64| {
        scales
            .iter()
            .position(|x| *x == s)
            .map(|i| names[i].clone())
            .unwrap_or_default()
    };
    let what = if base == "l1" {
        "l1 filter cutoff scale".to_string()
    } else {
        format!("{base} gain scale")
    };
    choose_best_by(spec, rows, scales, &name_of, &what)
}

/// The scale of `scales` (rows named by `name`) with the lowest mean
/// `choose.metric` over the training rows within `choose.budget`.
fn choose_best_by(
    spec: &Spec,
    rows: &[Row],
    scales: &[f64],
    name: &dyn Fn(f64) -> String,
    what: &str,
) -> LqrBest {
    let get = metric(&spec.choose.metric).unwrap_or(|r| Some(r.iae));
    let train: Vec<&Row> = rows.iter().filter(|r| r.split == "training").collect();
    let mean_of = |name: &str, f: &dyn Fn(&Row) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = train
            .iter()
            .filter(|r| r.controller == name)
            .filter_map(|r| f(r))
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let budget = spec
        .choose
        .budget
        .as_ref()
        .and_then(|b| mean_of(b, &|r| Some(r.peak_pwm)));
    let mut sweep: Vec<SweepPoint> = scales
        .iter()
        .map(|&s| {
            let name = name(s);
            let peak = mean_of(&name, &|r| Some(r.peak_pwm)).unwrap_or(f64::NAN);
            SweepPoint {
                q_scale: s,
                metric_mean: mean_of(&name, &get),
                peak_pwm_mean: peak,
                allowed: match budget {
                    Some(b) => peak <= b + 1e-12,
                    None => spec.choose.budget.is_none(),
                },
            }
        })
        .collect();
    if budget.is_some() && !sweep.iter().any(|p| p.allowed && p.metric_mean.is_some()) {
        // no scale within the budget: the part of the controller the scale
        // does not change sets its peak (the `l1` baseline LQR's step), so
        // the budget falls to the lowest peak the sweep reaches
        let floor = relaxed_budget(sweep.iter().map(|p| p.peak_pwm_mean));
        for p in &mut sweep {
            p.allowed = p.peak_pwm_mean <= floor;
        }
    }
    let best = sweep
        .iter()
        .filter(|p| p.allowed && p.metric_mean.is_some())
        .min_by(|a, b| {
            a.metric_mean
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.metric_mean.unwrap_or(f64::INFINITY))
        })
        .map(|p| p.q_scale)
        .or_else(|| scales.iter().copied().min_by(f64::total_cmp));
    let rule = match &spec.choose.budget {
        Some(b) => format!(
            "the {what} with the lowest mean {} over the training conditions among those whose mean peak PWM there is no higher than {b}'s (if none is, no higher than the sweep's lowest plus {:.0} %)",
            spec.choose.metric,
            RELAXED_BUDGET_MARGIN * 100.0
        ),
        None => format!(
            "the {what} with the lowest mean {} over the training conditions",
            spec.choose.metric
        ),
    };
    LqrBest {
        q_scale: best,
        rows: best.map(name),
        rule,
        budget_peak_pwm: budget,
        sweep,
    }
}

/// How far above a sweep's lowest peak PWM the relaxed budget reaches
/// (see [`relaxed_budget`]).
pub const RELAXED_BUDGET_MARGIN: f64 = 0.01;

/// The budget a sweep falls back to when none of its scales is within
/// the fuzzy-LQR's peak PWM: the lowest peak among them (finite ones),
/// plus [`RELAXED_BUDGET_MARGIN`]. Infinite when none is finite.
pub fn relaxed_budget(peaks: impl Iterator<Item = f64>) -> f64 {
    let lowest = peaks
        .filter(|p| p.is_finite())
        .fold(f64::INFINITY, f64::min);
    lowest * (1.0 + RELAXED_BUDGET_MARGIN)
}

/// The whole summary.
pub fn summarize(spec: &Spec, rows: &[Row]) -> Summary {
    let idx = Index::new(rows);
    let mut conds: BTreeMap<u32, &str> = BTreeMap::new();
    for r in rows {
        conds.insert(r.condition, r.split.as_str());
    }
    let conds_of = |split: &str| -> Vec<u32> {
        conds
            .iter()
            .filter(|(_, s)| **s == split)
            .map(|(c, _)| *c)
            .collect()
    };
    let splits = [
        ("training", conds_of("training")),
        ("held_out", conds_of("held_out")),
    ];
    let names: Vec<String> = spec.row_controllers().iter().map(|c| c.name()).collect();
    let best = choose_lqr_best(spec, rows);
    let controllers = names
        .iter()
        .map(|c| {
            let per = |cs: &[u32]| -> BTreeMap<String, Stats> {
                METRICS
                    .iter()
                    .map(|m| {
                        let xs: Vec<Option<f64>> = cs
                            .iter()
                            .filter_map(|k| idx.get(c, *k))
                            .map(|r| (m.get)(r))
                            .collect();
                        (m.name.to_string(), stats(&xs))
                    })
                    .collect()
            };
            ControllerStats {
                controller: c.clone(),
                training: per(&splits[0].1),
                held_out: per(&splits[1].1),
            }
        })
        .collect();
    // the baselines: (name in the summary, rows, who is paired with it):
    // lqr_best against every row controller; an external baseline against
    // the named controllers and lqr_best's rows (not the whole sweep)
    let baseline_best: BTreeMap<String, LqrBest> = spec
        .baseline_sweeps()
        .into_iter()
        .map(|(b, scales)| {
            (
                format!("{b}_best"),
                choose_baseline_best(spec, rows, b, scales),
            )
        })
        .collect();
    let mut bases: Vec<(String, String, Vec<String>)> = Vec::new();
    if let Some(b) = &best.rows {
        bases.push(("lqr_best".into(), b.clone(), names.clone()));
        let mut with = spec.controllers.clone();
        with.push(b.clone());
        with.extend(baseline_best.values().filter_map(|c| c.rows.clone()));
        for ext in EXTERNAL_BASELINES {
            if spec.controllers.iter().any(|c| c == ext) {
                bases.push((ext.to_string(), ext.to_string(), with.clone()));
                let label = format!("{ext}_best");
                if let Some(p) = baseline_best.get(&label).and_then(|c| c.rows.clone()) {
                    bases.push((label, p, with.clone()));
                }
            }
        }
    }
    let mut tasks = Vec::new();
    for (bi, (label, base, with)) in bases.iter().enumerate() {
        for (ci, c) in names.iter().enumerate() {
            if c == base || !with.contains(c) {
                continue;
            }
            for (si, (split, cs)) in splits.iter().enumerate() {
                for (mi, m) in METRICS.iter().enumerate() {
                    let k = ((bi * names.len() + ci) * 2 + si) * METRICS.len() + mi;
                    let seed = spec.seed.wrapping_mul(1_000_003).wrapping_add(k as u64);
                    tasks.push((
                        c.clone(),
                        label.as_str(),
                        base.as_str(),
                        *split,
                        cs,
                        m,
                        seed,
                    ));
                }
            }
        }
    }
    let paired = tasks
        .par_iter()
        .map(|(c, label, base, split, cs, m, seed)| {
            let base = *base;
            let mut d = Vec::new();
            let mut rel = Vec::new();
            let mut base_vals = Vec::new();
            let (mut uc, mut ub, mut wins, mut ties, mut losses) = (0, 0, 0, 0, 0);
            for k in cs.iter() {
                let (Some(a), Some(b)) = (idx.get(c, *k), idx.get(base, *k)) else {
                    continue;
                };
                match ((m.get)(a), (m.get)(b)) {
                    (Some(x), Some(y)) => {
                        let diff = x - y;
                        d.push(diff);
                        base_vals.push(y);
                        if y != 0.0 {
                            rel.push(100.0 * diff / y.abs());
                        }
                        if diff.abs() <= TIE_REL * y.abs() + 1e-12 {
                            ties += 1;
                        } else if diff < 0.0 {
                            wins += 1;
                        } else {
                            losses += 1;
                        }
                    }
                    (None, Some(_)) => uc += 1,
                    (Some(_), None) => ub += 1,
                    (None, None) => {}
                }
            }
            rel.sort_by(f64::total_cmp);
            let n = d.len();
            let mean = (n > 0).then(|| d.iter().sum::<f64>() / n as f64);
            let ci = (n > 1).then(|| bootstrap_ci(&d, spec.bootstrap, *seed));
            let verdict = match ci {
                Some([lo, _]) if lo > 0.0 => "worse",
                Some([_, hi]) if hi < 0.0 => "better",
                _ => "no difference",
            };
            Paired {
                controller: c.clone(),
                baseline: label.to_string(),
                split: split.to_string(),
                metric: m.name.to_string(),
                n,
                undefined_controller: uc,
                undefined_baseline: ub,
                baseline_mean: (n > 0).then(|| base_vals.iter().sum::<f64>() / n as f64),
                mean_diff: mean,
                ci95: ci,
                median_rel_pct: (!rel.is_empty()).then(|| quantile(&rel, 0.5)),
                wins,
                ties,
                losses,
                verdict: verdict.into(),
            }
        })
        .collect();
    Summary {
        schema: SUMMARY_SCHEMA.into(),
        conditions_training: splits[0].1.len(),
        conditions_held_out: splits[1].1.len(),
        runs: rows.len(),
        lqr_best: best,
        baseline_best,
        controllers,
        paired,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn bootstrap_interval_covers_a_known_mean_at_the_nominal_rate() {
        // 400 samples of 60 draws from N(0.3, 1): the 95 % interval should
        // cover 0.3 in about 95 % of them (percentile bootstrap slightly
        // under-covers at this size); a binomial 99.9 % band around 0.95
        // is 0.915..0.975, widened a little for the method's own bias
        let mut rng = Pcg64Mcg::seed_from_u64(42);
        let dist = Normal::new(0.3, 1.0).unwrap_or_else(|_| unreachable!());
        let reps = 400;
        let mut covered = 0;
        for k in 0..reps {
            let d: Vec<f64> = (0..60).map(|_| dist.sample(&mut rng)).collect();
            let [lo, hi] = bootstrap_ci(&d, 1000, 1000 + k);
            assert!(lo < hi);
            if lo <= 0.3 && 0.3 <= hi {
                covered += 1;
            }
        }
        let rate = covered as f64 / reps as f64;
        assert!((0.90..=0.98).contains(&rate), "coverage {rate}");
        // a shifted mean is not covered: the interval is not just wide
        let d: Vec<f64> = (0..60).map(|_| dist.sample(&mut rng)).collect();
        let [lo, hi] = bootstrap_ci(&d, 1000, 7);
        assert!(hi - lo < 0.7, "width {}", hi - lo);
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        assert_eq!(quantile(&v, 0.1), 1.4);
        assert_eq!(quantile(&v, 1.0), 5.0);
    }
}
