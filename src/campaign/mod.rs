//! Paired Monte-Carlo campaigns: every controller flies every sampled
//! condition (the same condition and sensor seed for each, so differences
//! are paired), rows stream to `runs.csv` in run order, and `summary.json`
//! and the plots are computed from the rows alone, so a merge of shards
//! writes the same bytes as one unsharded run.

pub mod plot;
pub mod spec;
pub mod summary;

use crate::config::{Config, ControllerMode, Schedule};
use crate::control::altitude::AltOptions;
use crate::sim::experiment::{
    climb_end_s, ekf_cost_first_last, metrics, run_episode_into, variants_with, Gain, Scenario,
    Trace,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spec::{Condition, RowController, Spec};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Schema tag of `spec.json`.
pub const SPEC_SCHEMA: &str = "fuzzy-lqr-sitl/campaign-spec-v1";

/// Conditions flown per parallel batch: rows are written after each batch,
/// so memory stays bounded whatever the campaign's size.
pub const BATCH: usize = 32;

#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("condition {condition}, {controller}: {source}")]
    Run {
        condition: u32,
        controller: String,
        source: crate::control::lqr::LqrError,
    },
    #[error("{path}: {msg}")]
    Io { path: String, msg: String },
    #[error("merge: {0}")]
    Merge(String),
    #[error("shard: {0}")]
    Shard(String),
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> CampaignError {
    CampaignError::Io {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

/// One run: a condition, a controller, its metrics. The columns of
/// `runs.csv` in order (empty: undefined, e.g. never settled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub run: u64,
    pub condition: u32,
    pub split: String,
    pub seed: u64,
    pub controller: String,
    pub q_scale: Option<f64>,
    pub mass_kg: f64,
    pub step_m: f64,
    pub fault_effectiveness: f64,
    pub fault_motors: String,
    pub fault_time_s: f64,
    pub fault_phase: String,
    pub wind_m_s: f64,
    pub gust_m_s: f64,
    pub turbulence_m_s: f64,
    pub overshoot_pct: f64,
    pub rise_time_s: Option<f64>,
    pub settling_time_s: Option<f64>,
    pub iae: f64,
    pub max_error_pct: Option<f64>,
    pub recovery_time_s: Option<f64>,
    pub peak_pwm: f64,
    pub saturated: bool,
    pub mean_t: f64,
    pub est_error_rms_m: f64,
    pub pwm_jitter: f64,
    /// total variation of the motor commands per second, mean over motors
    /// [PWM/s]: how hard the controller works the motors
    pub effort_tv: f64,
    pub ekf_cost_first: Option<f64>,
    pub ekf_cost_last: Option<f64>,
    pub ekf_resets: Option<u32>,
    /// the learning EKF's mean normalised innovation squared (1 when its
    /// model of its errors is right)
    pub ekf_nis_mean: Option<f64>,
    /// covariance resets the divergence guard fired (`ekf.guard`)
    pub ekf_guard_resets: Option<u32>,
    /// trace of the EKF's covariance at the end over its initial trace
    pub ekf_p_trace_ratio: Option<f64>,
    /// a fault in hover: the most the height fell below the setpoint after
    /// it [m]
    pub peak_loss_m: Option<f64>,
    /// a fault: time from it until the height stays within 5 cm of the
    /// setpoint [s] (undefined: never)
    pub within_5cm_s: Option<f64>,
    /// the same within 10 cm [s]
    pub within_10cm_s: Option<f64>,
    /// RMS of the height error in hover, from the end of the climb [m]
    /// (the gust response in wind)
    pub hover_rms_m: f64,
    /// time the altitude loop spent at the motor limits [s]
    pub saturation_s: f64,
    /// the vehicle crashed (hit the ground hard, flipped, ...): 1, else 0
    pub crashed: f64,
}

/// The fault and hover metrics users judge a height loop by, from a run's
/// trace: (peak height loss after a fault in hover, at most the height: a
/// crash loses all of it, time from a fault until
/// the height stays within 5 cm and within 10 cm of `r`, RMS height error
/// from `hover_from_s` on, time at the motor limits). `fault`: its time
/// [s] and whether it struck in hover.
fn fault_metrics(
    tr: &Trace,
    r: f64,
    dt: f64,
    fault: Option<(f64, bool)>,
    hover_from_s: f64,
) -> (Option<f64>, Option<f64>, Option<f64>, f64, f64) {
    let n = tr.z.len();
    let at = |t: f64| ((t / dt).round().max(0.0) as usize).min(n.saturating_sub(1));
    // the ground is at zero: a vehicle that falls loses at most its height
    // (the campaign's plant has no ground to stop a crashed vehicle's fall)
    let peak_loss = fault.filter(|f| f.1).map(|f| {
        tr.z[at(f.0)..]
            .iter()
            .fold(0.0f64, |m, z| m.max(r - z.max(0.0)))
    });
    let within = |band: f64| -> Option<f64> {
        let from = at(fault?.0);
        match (from..n).rev().find(|&i| (tr.z[i] - r).abs() > band) {
            None => Some(0.0),
            Some(i) if i + 1 < n => Some(tr.t[i + 1] - tr.t[from]),
            Some(_) => None,
        }
    };
    let hover = &tr.z[((hover_from_s / dt).round() as usize).min(n)..];
    let hover_rms = if hover.is_empty() {
        0.0
    } else {
        (hover.iter().map(|z| (z - r).powi(2)).sum::<f64>() / hover.len() as f64).sqrt()
    };
    let saturation = tr.saturated.iter().filter(|s| **s).count() as f64 * dt;
    (peak_loss, within(0.05), within(0.10), hover_rms, saturation)
}

/// The options, gain and configuration of a row's controller on `cfg`.
pub fn controller_setup(
    spec: &Spec,
    rc: &RowController,
    cfg: &Config,
) -> (AltOptions, Gain, Config) {
    let vars = variants_with(cfg, 1.0);
    let find = |n: &str| {
        vars.iter()
            .find(|v| v.name == n)
            .map(|v| (v.opts, v.gain))
            .unwrap_or_else(|| unreachable!("variant {n}"))
    };
    match rc {
        RowController::Sweep(s) => (find("lqr_aug").0, Gain::QScale(*s), cfg.clone()),
        RowController::Scaled(base, s) => (find(base).0, Gain::BaselineScale(*s), cfg.clone()),
        RowController::Named(n) => match n.as_str() {
            "fuzzy_lqr_sym" => {
                let mut c = cfg.clone();
                c.controller.schedule = Schedule::Symmetric;
                let (o, g) = find("fuzzy_lqr");
                (o, g, c)
            }
            "fuzzy_lqr_scaled" => {
                let mut c = cfg.clone();
                c.fuzzy.input_scale = spec.scaled_inputs;
                let (o, g) = find("fuzzy_lqr");
                (o, g, c)
            }
            "fuzzy_lqr_ref" | "fuzzy_lqr_ref_frozen" => {
                let mut c = cfg.clone();
                c.fuzzy.input_scale = spec.scaled_inputs;
                c.fuzzy.error_from = crate::config::ErrorFrom::Reference;
                let base = if n == "fuzzy_lqr_ref" {
                    "fuzzy_lqr"
                } else {
                    "fuzzy_lqr_frozen"
                };
                let (o, g) = find(base);
                (o, g, c)
            }
            "fuzzy_lqr_gauss" | "fuzzy_lqr_bell" => {
                let mut c = cfg.clone();
                c.fuzzy.mf_shape = if n == "fuzzy_lqr_gauss" {
                    crate::config::MfShape::Gaussian
                } else {
                    crate::config::MfShape::Bell
                };
                let (o, g) = find("fuzzy_lqr");
                (o, g, c)
            }
            "lqr_adaptive" | "fuzzy_lqr_adaptive" => {
                let mut c = cfg.clone();
                c.controller.adaptive_lqr = true;
                let (o, g) = find(if n == "lqr_adaptive" {
                    "lqr_aug"
                } else {
                    "fuzzy_lqr"
                });
                (o, g, c)
            }
            "fuzzy_lqr_guard" => {
                let mut c = cfg.clone();
                c.ekf.guard = true;
                let (o, g) = find("fuzzy_lqr");
                (o, g, c)
            }
            "fuzzy_lqr_effort" => {
                let mut c = cfg.clone();
                c.fuzzy.input_scale = spec.scaled_inputs;
                c.fuzzy.error_from = crate::config::ErrorFrom::Reference;
                c.ekf.effort_weight = spec.effort_weight;
                let (o, g) = find("fuzzy_lqr");
                (o, g, c)
            }
            other => {
                let (o, g) = find(other);
                (o, g, cfg.clone())
            }
        },
    }
}

fn effort_tv(tr: &Trace, duration: f64) -> f64 {
    if tr.pwm.len() < 2 || duration <= 0.0 {
        return 0.0;
    }
    let mut s = 0.0;
    for w in tr.pwm.windows(2) {
        for m in 0..4 {
            s += (w[1][m] - w[0][m]).abs();
        }
    }
    s / 4.0 / duration
}

/// Flies one condition with one controller.
pub fn run_one(
    spec: &Spec,
    base: &Config,
    cond: &Condition,
    rc: &RowController,
    run: u64,
) -> Result<Row, CampaignError> {
    let ccfg = cond.config(base, spec.duration_s);
    let (opts, gain, cfg) = controller_setup(spec, rc, &ccfg);
    thread_local! {
        static TRACE: std::cell::RefCell<Trace> = std::cell::RefCell::new(Trace::default());
    }
    TRACE.with(|cell| {
        let mut tr = cell.borrow_mut();
        run_with_trace(spec, cond, rc, run, &cfg, opts, gain, &mut tr)
    })
}

#[allow(clippy::too_many_arguments)]
fn run_with_trace(
    spec: &Spec,
    cond: &Condition,
    rc: &RowController,
    run: u64,
    cfg: &Config,
    opts: AltOptions,
    gain: Gain,
    tr: &mut Trace,
) -> Result<Row, CampaignError> {
    let v = run_episode_into(cfg, Scenario::Climb, opts, None, true, gain, tr).map_err(|e| {
        CampaignError::Run {
            condition: cond.index,
            controller: rc.name(),
            source: e,
        }
    })?;
    let tr = &*tr;
    let m = metrics(cfg, Scenario::Climb, tr);
    let fault = (cond.fault_effectiveness < 1.0)
        .then(|| (cond.fault_time_s, cond.fault_phase(cfg) == "hover"));
    let (peak_loss_m, within_5cm_s, within_10cm_s, hover_rms_m, saturation_s) = fault_metrics(
        tr,
        cfg.scenario.step_m,
        cfg.plant.dt_s,
        fault,
        climb_end_s(cfg),
    );
    let crashed = if v.snapshot().crashed.is_some() || !tr.z.iter().all(|z| z.is_finite()) {
        1.0
    } else {
        0.0
    };
    let learning = opts.mode == ControllerMode::FuzzyLqr && opts.learning;
    let ekf_costs = learning.then(|| ekf_cost_first_last(&tr.eps));
    Ok(Row {
        run,
        condition: cond.index,
        split: cond.split.name().into(),
        seed: cond.seed,
        controller: rc.name(),
        q_scale: match rc {
            RowController::Sweep(s) => Some(*s),
            _ => None,
        },
        mass_kg: cond.mass_kg,
        step_m: cond.step_m,
        fault_effectiveness: cond.fault_effectiveness,
        fault_motors: cond.fault_motors.name(),
        fault_time_s: cond.fault_time_s,
        fault_phase: cond.fault_phase(cfg).into(),
        wind_m_s: cond.wind_m_s,
        gust_m_s: cond.gust_m_s,
        turbulence_m_s: cond.turbulence_m_s,
        overshoot_pct: m.overshoot_pct,
        rise_time_s: m.rise_time_s,
        settling_time_s: m.settling_time_s,
        iae: m.iae,
        max_error_pct: m.max_error_pct,
        recovery_time_s: m.recovery_time_s,
        peak_pwm: m.peak_pwm,
        saturated: m.saturated,
        mean_t: m.mean_t,
        est_error_rms_m: m.est_error_rms_m,
        pwm_jitter: m.pwm_jitter,
        effort_tv: effort_tv(tr, spec.duration_s),
        ekf_cost_first: ekf_costs.map(|c| c.0),
        ekf_cost_last: ekf_costs.map(|c| c.1),
        ekf_resets: learning.then_some(v.autopilot.alt.tuner.resets),
        ekf_nis_mean: learning
            .then_some(v.autopilot.alt.tuner.health.nis_mean)
            .filter(|_| v.autopilot.alt.tuner.updates > 0),
        ekf_guard_resets: learning.then_some(v.autopilot.alt.tuner.health.nis_resets),
        ekf_p_trace_ratio: learning
            .then(|| {
                let t = &v.autopilot.alt.tuner;
                t.ekf.trace() / t.initial_trace()
            })
            .filter(|_| v.autopilot.alt.tuner.updates > 0),
        peak_loss_m,
        within_5cm_s,
        within_10cm_s,
        hover_rms_m,
        saturation_s,
        crashed,
    })
}

/// A slice of the conditions: shard `index` of `count` (0-based) flies
/// conditions [index n / count, (index + 1) n / count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> Result<Shard, CampaignError> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| CampaignError::Shard(format!("`{s}`: expected I/N, e.g. 0/4")))?;
        let i: u32 = i
            .trim()
            .parse()
            .map_err(|_| CampaignError::Shard(format!("`{s}`: index `{i}` is not an integer")))?;
        let n: u32 = n
            .trim()
            .parse()
            .map_err(|_| CampaignError::Shard(format!("`{s}`: count `{n}` is not an integer")))?;
        Shard::new(i, n)
    }

    pub fn new(index: u32, count: u32) -> Result<Shard, CampaignError> {
        if count == 0 || count > 100_000 {
            return Err(CampaignError::Shard(format!(
                "count {count}: must be in [1, 100000]"
            )));
        }
        if index >= count {
            return Err(CampaignError::Shard(format!(
                "index {index}: must be in [0, {}] for {count} shards (0-based)",
                count - 1
            )));
        }
        Ok(Shard { index, count })
    }

    /// This shard's conditions among `n`.
    pub fn range(self, n: usize) -> std::ops::Range<usize> {
        let a = (self.index as u64 * n as u64 / self.count as u64) as usize;
        let b = ((self.index as u64 + 1) * n as u64 / self.count as u64) as usize;
        a..b
    }
}

/// What `spec.json` holds: the spec and the resolved base configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecFile {
    pub schema: String,
    pub spec: Spec,
    pub config: serde_json::Value,
}

/// What `shard.json` holds in a shard's folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    pub shard: Shard,
    pub conditions: [usize; 2],
    pub runs: u64,
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    std::fs::write(path, bytes).map_err(|e| io_err(path, e))
}

fn json_pretty<T: Serialize>(v: &T) -> Vec<u8> {
    let mut s = serde_json::to_vec_pretty(v).unwrap_or_default();
    s.push(b'\n');
    s
}

/// Runs the campaign's slice `shard` into `out` with `threads` worker
/// threads (0: one per core). Writes `runs.csv` and `spec.json`; the whole
/// campaign (one shard) also `summary.json` and the plots, a slice
/// `shard.json`. `progress` gets the number of runs done so far.
pub fn run(
    spec: &Spec,
    base: &Config,
    out: &Path,
    shard: Shard,
    threads: usize,
    mut progress: impl FnMut(u64, u64),
) -> Result<Vec<PathBuf>, CampaignError> {
    spec.validate()?;
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let conds = spec.conditions(base.lqr.design_mass_kg);
    let range = shard.range(conds.len());
    let ctrls = spec.row_controllers();
    let per = ctrls.len() as u64;
    let total = range.len() as u64 * per;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CampaignError::Shard(format!("thread pool: {e}")))?;
    let csv_path = out.join("runs.csv");
    let file = std::fs::File::create(&csv_path).map_err(|e| io_err(&csv_path, e))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let mut rows: Vec<Row> = Vec::new();
    let whole = shard.count == 1;
    let mut done = 0u64;
    for batch in conds[range.clone()].chunks(BATCH) {
        // (condition, controller, run number): runs are numbered in
        // condition-major order, the order they are written in
        let jobs: Vec<(&Condition, &RowController, u64)> = batch
            .iter()
            .flat_map(|c| {
                ctrls
                    .iter()
                    .enumerate()
                    .map(move |(k, r)| (c, r, c.index as u64 * per + k as u64))
            })
            .collect();
        let got: Vec<Result<Row, CampaignError>> = pool.install(|| {
            jobs.par_iter()
                .map(|(c, rc, run)| run_one(spec, base, c, rc, *run))
                .collect()
        });
        for r in got {
            let r = r?;
            w.serialize(&r).map_err(|e| io_err(&csv_path, e))?;
            if whole {
                rows.push(r);
            }
        }
        w.flush().map_err(|e| io_err(&csv_path, e))?;
        done += jobs.len() as u64;
        progress(done, total);
    }
    drop(w);
    let mut files = vec![csv_path];
    let sf = SpecFile {
        schema: SPEC_SCHEMA.into(),
        spec: spec.clone(),
        config: serde_json::to_value(base).unwrap_or_default(),
    };
    let p = out.join("spec.json");
    write_file(&p, &json_pretty(&sf))?;
    files.push(p);
    if whole {
        files.extend(write_results(&sf, &rows, out)?);
    } else {
        let p = out.join("shard.json");
        write_file(
            &p,
            &json_pretty(&ShardFile {
                shard,
                conditions: [range.start, range.end],
                runs: total,
            }),
        )?;
        files.push(p);
    }
    Ok(files)
}

/// Writes `summary.json` and the plots of the whole campaign's rows.
fn write_results(sf: &SpecFile, rows: &[Row], out: &Path) -> Result<Vec<PathBuf>, CampaignError> {
    let s = summary::summarize(&sf.spec, rows);
    let mut files = Vec::new();
    let p = out.join("summary.json");
    write_file(&p, &json_pretty(&s))?;
    files.push(p);
    for (name, svg) in plot::all(&sf.spec, rows, &s) {
        let p = out.join(name);
        write_file(&p, svg.as_bytes())?;
        files.push(p);
    }
    Ok(files)
}

/// Rewrites `summary.json` and the plots of a whole campaign's folder from
/// its `runs.csv` and `spec.json` (after an upgrade, say): the same bytes
/// the run wrote, if nothing changed.
pub fn report(dir: &Path) -> Result<Vec<PathBuf>, CampaignError> {
    let sp = dir.join("spec.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| io_err(&sp, e))?;
    let sf: SpecFile = serde_json::from_str(&text).map_err(|e| io_err(&sp, e))?;
    sf.spec.validate()?;
    if dir.join("shard.json").exists() {
        return Err(CampaignError::Merge(format!(
            "{}: a shard's folder; merge the shards first",
            dir.display()
        )));
    }
    let rows = read_rows(&dir.join("runs.csv"))?;
    let want = sf.spec.conditions as usize * sf.spec.row_controllers().len();
    if rows.len() != want {
        return Err(CampaignError::Merge(format!(
            "{}: {} rows, the spec makes {want}",
            dir.join("runs.csv").display(),
            rows.len()
        )));
    }
    write_results(&sf, &rows, dir)
}

/// Reads the rows of a `runs.csv`.
pub fn read_rows(path: &Path) -> Result<Vec<Row>, CampaignError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| io_err(path, e))?;
    let mut rows = Vec::new();
    for rec in r.deserialize() {
        rows.push(rec.map_err(|e| io_err(path, e))?);
    }
    Ok(rows)
}

/// Joins shard folders into `out`: the same `runs.csv`, `spec.json`,
/// `summary.json` and plots one unsharded run writes. Every shard of the
/// same spec and configuration must be there exactly once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>, CampaignError> {
    if dirs.is_empty() {
        return Err(CampaignError::Merge("no shard folders given".into()));
    }
    // writing into a shard's own folder would truncate its rows before
    // they are read
    if let Ok(o) = out.canonicalize() {
        for d in dirs {
            if d.canonicalize().is_ok_and(|d| d == o) {
                return Err(CampaignError::Merge(format!(
                    "--out {} is one of the shard folders; merge into another folder",
                    out.display()
                )));
            }
        }
    }
    let mut shards: Vec<(ShardFile, PathBuf)> = Vec::new();
    let mut spec_text: Option<(String, PathBuf)> = None;
    for d in dirs {
        let sp = d.join("spec.json");
        let text = std::fs::read_to_string(&sp).map_err(|e| io_err(&sp, e))?;
        match &spec_text {
            None => spec_text = Some((text, d.clone())),
            Some((t, first)) if *t != text => {
                return Err(CampaignError::Merge(format!(
                    "{} and {} were run from different specs or configurations",
                    first.display(),
                    d.display()
                )))
            }
            _ => {}
        }
        let shp = d.join("shard.json");
        let sh: ShardFile = match std::fs::read_to_string(&shp) {
            Ok(t) => serde_json::from_str(&t).map_err(|e| io_err(&shp, e))?,
            Err(_) => {
                return Err(CampaignError::Merge(format!(
                    "{}: no shard.json (an unfinished shard, or not a shard folder)",
                    d.display()
                )))
            }
        };
        shards.push((sh, d.clone()));
    }
    let (text, _) = spec_text.unwrap_or_default();
    let sf: SpecFile =
        serde_json::from_str(&text).map_err(|e| CampaignError::Merge(format!("spec.json: {e}")))?;
    sf.spec.validate()?;
    let count = shards[0].0.shard.count;
    shards.sort_by_key(|(s, _)| s.shard.index);
    for (k, (s, d)) in shards.iter().enumerate() {
        if s.shard.count != count {
            return Err(CampaignError::Merge(format!(
                "{}: shard {}/{}, others are of {count}",
                d.display(),
                s.shard.index,
                s.shard.count
            )));
        }
        if s.shard.index as usize != k {
            let missing = k as u32;
            return Err(CampaignError::Merge(format!(
                "shard {missing}/{count} is missing or given twice"
            )));
        }
    }
    if shards.len() != count as usize {
        return Err(CampaignError::Merge(format!(
            "{} of {count} shards given; missing {:?}",
            shards.len(),
            (shards.len() as u32..count).collect::<Vec<_>>()
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let csv_path = out.join("runs.csv");
    let mut outf = std::io::BufWriter::new(
        std::fs::File::create(&csv_path).map_err(|e| io_err(&csv_path, e))?,
    );
    let mut rows = Vec::new();
    let mut header: Option<String> = None;
    for (s, d) in &shards {
        let p = d.join("runs.csv");
        let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
        if text.is_empty() {
            // a shard of no conditions (more shards than conditions)
            if s.runs != 0 {
                return Err(CampaignError::Merge(format!(
                    "{}: empty, shard.json says {} rows (an unfinished shard?)",
                    p.display(),
                    s.runs
                )));
            }
            continue;
        }
        let (h, body) = text.split_once('\n').unwrap_or((&text, ""));
        match &header {
            None => {
                header = Some(h.to_string());
                writeln!(outf, "{h}").map_err(|e| io_err(&csv_path, e))?;
            }
            Some(h0) if h0 != h => {
                return Err(CampaignError::Merge(format!(
                    "{}: other columns than the first shard's",
                    p.display()
                )))
            }
            _ => {}
        }
        let got = read_rows(&p)?;
        if got.len() as u64 != s.runs {
            return Err(CampaignError::Merge(format!(
                "{}: {} rows, shard.json says {} (an unfinished shard?)",
                p.display(),
                got.len(),
                s.runs
            )));
        }
        outf.write_all(body.as_bytes())
            .map_err(|e| io_err(&csv_path, e))?;
        rows.extend(got);
    }
    outf.flush().map_err(|e| io_err(&csv_path, e))?;
    drop(outf);
    let mut files = vec![csv_path];
    let p = out.join("spec.json");
    write_file(&p, text.as_bytes())?;
    files.push(p);
    files.extend(write_results(&sf, &rows, out)?);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_metrics_measure_the_loss_the_bands_the_hover_and_saturation() {
        // 10 s at 0.01 s: at 2 m from 4 s, a fault at 5 s drops it 0.3 m,
        // back within 10 cm at 6 s and within 5 cm at 7 s
        let dt = 0.01;
        let mut tr = Trace::default();
        for i in 0..=1000 {
            let t = i as f64 * dt;
            let z = if t < 4.0 {
                0.5 * t
            } else if t < 5.0 {
                2.0
            } else if t < 5.5 {
                2.0 - 0.6 * (t - 5.0)
            } else if t < 6.0 {
                1.7 + 0.2 * (t - 5.5) / 0.5
            } else if t < 7.0 {
                1.92
            } else {
                2.0
            };
            tr.t.push(t);
            tr.z.push(z);
            tr.saturated.push((5.0..5.5).contains(&t));
        }
        let (loss, w5, w10, rms, sat) = fault_metrics(&tr, 2.0, dt, Some((5.0, true)), 4.0);
        assert!((loss.unwrap() - 0.3).abs() < 0.01, "{loss:?}");
        assert!((w10.unwrap() - 1.0).abs() < 0.02, "{w10:?}");
        assert!((w5.unwrap() - 2.0).abs() < 0.02, "{w5:?}");
        assert!(rms > 0.05 && rms < 0.2, "{rms}");
        assert!((sat - 0.5).abs() < 0.02, "{sat}");
        // a fault in the climb has no peak loss; no fault, no bands
        assert_eq!(fault_metrics(&tr, 2.0, dt, Some((3.0, false)), 4.0).0, None);
        let none = fault_metrics(&tr, 2.0, dt, None, 4.0);
        assert_eq!((none.0, none.1, none.2), (None, None, None));
        // never back within 5 cm: undefined
        tr.z.iter_mut().skip(900).for_each(|z| *z = 1.9);
        let (_, w5, _, _, _) = fault_metrics(&tr, 2.0, dt, Some((5.0, true)), 4.0);
        assert_eq!(w5, None);
        // a crash: the plant falls on below the ground; the loss is the
        // whole height, no more
        tr.z.iter_mut().skip(600).for_each(|z| *z = -480.0);
        let (loss, _, _, _, _) = fault_metrics(&tr, 2.0, dt, Some((5.0, true)), 4.0);
        assert_eq!(loss, Some(2.0));
    }
}
