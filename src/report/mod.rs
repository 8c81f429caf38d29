//! Batch output: CSV traces, `metrics.json`, learned MFs and SVG plots,
//! all drawn from recorded data only.

pub mod plot;

use crate::control::fuzzy::{FuzzySystem, N_PARAMS};
use crate::sim::experiment::{RunResult, Scenario};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// Errors writing a report or reading an MF file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("plot {0}: {1}")]
    Plot(String, String),
    #[error("MF file {0}: {1}")]
    MfFile(String, String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// One CSV trace: t, setpoint, z, z_dot, pwm1..4, T, k1..4 (every `every` ticks).
pub fn trace_csv(run: &RunResult, every: usize) -> String {
    let tr = &run.trace;
    let mut s = String::with_capacity(tr.t.len() / every.max(1) * 120);
    s.push_str("t,setpoint,z,z_dot,pwm1,pwm2,pwm3,pwm4,T,k1,k2,k3,k4,z_est\n");
    for i in (0..tr.t.len()).step_by(every.max(1)) {
        let p = tr.pwm[i];
        let k = tr.k[i];
        let _ = writeln!(
            s,
            "{:.4},{:.6},{:.6},{:.6},{:.7},{:.7},{:.7},{:.7},{:.6},{:.6},{:.6},{:.7},{:.6},{:.6}",
            tr.t[i],
            tr.setpoint[i],
            tr.z[i],
            tr.z_dot[i],
            p[0],
            p[1],
            p[2],
            p[3],
            tr.tt[i],
            k[0],
            k[1],
            k[2],
            k[3],
            tr.z_est.get(i).copied().unwrap_or(f64::NAN)
        );
    }
    s
}

/// `{"scenario": ..., "controllers": {name: metrics}}`.
pub fn metrics_json(scenario: Scenario, runs: &[RunResult]) -> Value {
    let mut ctrl = serde_json::Map::new();
    for r in runs {
        let mut m = serde_json::to_value(&r.metrics).unwrap_or(Value::Null);
        if let (Some(o), Value::Object(map)) = (&r.over_seeds, &mut m) {
            map.insert(
                "over_seeds".into(),
                serde_json::to_value(o).unwrap_or(Value::Null),
            );
        }
        ctrl.insert(r.name.to_string(), m);
    }
    json!({ "scenario": scenario.name(), "controllers": ctrl })
}

/// Learned MF parameters, loadable with `controller.mf_file`.
pub fn mf_json(theta: &[f64; N_PARAMS]) -> Value {
    json!({
        "format": "fuzzy-lqr-sitl/mf-v1",
        "order": "Eq. 15: [b-, b+, c] x 5 e sets, [b-, b+, c] x 5 e_dot sets, [beta-, beta+, gamma] x 4 output sets",
        "theta": theta.to_vec(),
    })
}

/// Reads an MF file written by [`mf_json`] and checks it describes a valid
/// fuzzy system for `base`: 42 finite values, positive widths, increasing
/// centres inside `base`'s input ranges (outputs inside [-1, 1]).
pub fn read_mf_file(path: &str, base: &FuzzySystem) -> Result<[f64; N_PARAMS], ReportError> {
    let err = |m: String| ReportError::MfFile(path.to_string(), m);
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
    let arr = v
        .get("theta")
        .and_then(|t| t.as_array())
        .ok_or_else(|| err("missing array field `theta`".into()))?;
    if arr.len() != N_PARAMS {
        return Err(err(format!(
            "field `theta` has {} values, expected {N_PARAMS}",
            arr.len()
        )));
    }
    let mut theta = [0.0; N_PARAMS];
    for (i, x) in arr.iter().enumerate() {
        let f = x
            .as_f64()
            .filter(|f| f.is_finite())
            .ok_or_else(|| err(format!("theta[{i}] = {x} is not a finite number")))?;
        theta[i] = f;
    }
    for (group, off, n, range) in [
        ("e", 0, 5, base.e_range),
        ("e_dot", 15, 5, base.d_range),
        ("output", 30, 4, [-1.0, 1.0]),
    ] {
        for i in 0..n {
            let o = off + 3 * i;
            if !(theta[o] > 0.0 && theta[o + 1] > 0.0) {
                return Err(err(format!(
                    "theta[{o}..{}]: half-widths of {group} set {i} must be above 0",
                    o + 2
                )));
            }
            let c = theta[o + 2];
            if c < range[0] || c > range[1] {
                return Err(err(format!(
                    "theta[{}] = {c}: centre of {group} set {i} outside [{}, {}]",
                    o + 2,
                    range[0],
                    range[1]
                )));
            }
            if i > 0 && !(theta[o + 2] > theta[o - 1]) {
                return Err(err(format!(
                    "theta[{}]: centres of the {group} sets must increase",
                    o + 2
                )));
            }
        }
    }
    Ok(theta)
}

/// One self-contained, interactive `report.html` of a scenario's runs: the
/// dashboard's plots (its script and style inline, nothing fetched) drawn
/// from the recorded traces, every `every`-th sample.
pub fn report_html(
    scenario: Scenario,
    runs: &[RunResult],
    fuzzy: &FuzzySystem,
    every: usize,
) -> String {
    let every = every.max(1);
    let pick = |v: &[f64]| -> Vec<Value> { v.iter().step_by(every).map(|&x| num(x)).collect() };
    let pick4 = |v: &[[f64; 4]]| -> Vec<Value> {
        v.iter()
            .step_by(every)
            .map(|a| Value::Array(a.iter().map(|&x| num(x)).collect()))
            .collect()
    };
    let list: Vec<Value> = runs
        .iter()
        .map(|r| {
            let tr = &r.trace;
            json!({
                "name": r.name,
                "label": r.label,
                "t": pick(&tr.t),
                "setpoint": pick(&tr.setpoint),
                "z": pick(&tr.z),
                "T": pick(&tr.tt),
                "k": pick4(&tr.k),
                "pwm": pick4(&tr.pwm),
                "eps": pick(&tr.eps),
                "metrics": serde_json::to_value(&r.metrics).unwrap_or(Value::Null),
            })
        })
        .collect();
    let learned = runs.iter().find(|r| r.name == "fuzzy_lqr").or(runs.first());
    let fz = learned.map(|r| {
        let mut f = fuzzy.clone();
        f.theta = r.theta_final;
        let (es, ds, surface) = f.surface(25);
        json!({
            "initial_theta": r.theta_initial.to_vec(),
            "final_theta": r.theta_final.to_vec(),
            "e_range": fuzzy.e_range,
            "e_dot_range": fuzzy.d_range,
            "input_sets": crate::control::fuzzy::INPUT_SETS,
            "output_sets": crate::control::fuzzy::OUTPUT_SETS,
            "surface": { "e": es, "e_dot": ds, "T": surface },
        })
    });
    let data = json!({ "scenario": scenario.name(), "runs": list, "fuzzy": fz });
    // inside <script>: no "</" may end it early
    let data = data.to_string().replace("</", "<\\/");
    REPORT_HTML
        .replace("__SCENARIO__", scenario.name())
        .replace("__STYLE__", REPORT_CSS)
        .replace("__APP__", REPORT_JS)
        .replace("__DATA__", &data)
}

const REPORT_HTML: &str = include_str!("../dashboard/page/report.html");
const REPORT_JS: &str = include_str!("../dashboard/page/app.js");
const REPORT_CSS: &str = include_str!("../dashboard/page/style.css");

fn num(x: f64) -> Value {
    if x.is_finite() {
        // to a millionth: a smaller file, the same plot to the pixel
        json!((x * 1e6).round() / 1e6)
    } else {
        Value::Null
    }
}

/// Writes every file of one scenario into `dir`.
pub fn write_scenario(
    dir: &Path,
    scenario: Scenario,
    runs: &[RunResult],
    fuzzy: &FuzzySystem,
    csv_every: usize,
    plots: bool,
) -> Result<Vec<String>, ReportError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut written = Vec::new();
    let mut put = |name: String, data: String| -> Result<(), ReportError> {
        let p = dir.join(&name);
        std::fs::write(&p, data).map_err(io(&p))?;
        written.push(p.display().to_string());
        Ok(())
    };
    for r in runs {
        put(format!("{}.csv", r.name), trace_csv(r, csv_every))?;
    }
    let m = metrics_json(scenario, runs);
    put(
        "metrics.json".into(),
        serde_json::to_string_pretty(&m).unwrap_or_default(),
    )?;
    if let Some(r) = runs.iter().find(|r| r.name == "fuzzy_lqr") {
        put(
            "mf_learned.json".into(),
            serde_json::to_string_pretty(&mf_json(&r.theta_final)).unwrap_or_default(),
        )?;
    }
    if plots {
        for (name, svg) in plot::all(scenario, runs, fuzzy)? {
            put(name, svg)?;
        }
        put(
            "report.html".into(),
            report_html(scenario, runs, fuzzy, csv_every),
        )?;
    }
    Ok(written)
}

/// The metrics table printed after a run.
pub fn metrics_table(scenario: Scenario, runs: &[RunResult]) -> String {
    let f = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
    let mut s = format!(
        "scenario: {}\n{:<18} {:>9} {:>8} {:>9} {:>8} {:>9} {:>9} {:>8} {:>5} {:>11} {:>9} {:>10}\n",
        scenario.name(),
        "controller",
        "overshoot",
        "rise_s",
        "settle_s",
        "iae",
        "max_err%",
        "recover_s",
        "peak_pwm",
        "sat",
        "ekf_cost",
        "est_err_m",
        "pwm_jitter"
    );
    for r in runs {
        let m = &r.metrics;
        let cost = match (&m.ekf_cost_by_episode, m.ekf_cost_first) {
            (Some(ep), _) if ep.len() > 1 => format!("{:.2e}->{:.2e}", ep[0], ep[ep.len() - 1]),
            (_, Some(c)) => format!("{c:.2e}"),
            _ => "-".into(),
        };
        let _ = writeln!(
            s,
            "{:<18} {:>8.2}% {:>8} {:>9} {:>8.4} {:>9} {:>9} {:>8.4} {:>5} {:>11} {:>9.4} {:>10.5}",
            r.name,
            m.overshoot_pct,
            f(m.rise_time_s),
            f(m.settling_time_s),
            m.iae,
            f(m.max_error_pct),
            f(m.recovery_time_s),
            m.peak_pwm,
            if m.saturated { "yes" } else { "no" },
            cost,
            m.est_error_rms_m,
            m.pwm_jitter
        );
    }
    if let Some(n) = runs
        .iter()
        .find_map(|r| r.over_seeds.as_ref().map(|o| o.seeds.len()))
    {
        let ms = |st: &Option<crate::sim::experiment::Stat>, prec: usize| match st {
            Some(st) if st.missing > 0 => {
                format!("{:.prec$}±{:.prec$} ({}x -)", st.mean, st.sd, st.missing)
            }
            Some(st) => format!("{:.prec$}±{:.prec$}", st.mean, st.sd),
            None => "-".into(),
        };
        let _ = writeln!(
            s,
            "over {n} seeds (mean ± sd; the rows above are the first seed's):\n{:<18} {:>13} {:>13} {:>15} {:>13} {:>13} {:>15} {:>15}",
            "controller", "overshoot%", "settle_s", "iae", "max_err%", "recover_s", "est_err_m", "pwm_jitter"
        );
        for r in runs {
            if let Some(o) = &r.over_seeds {
                let _ = writeln!(
                    s,
                    "{:<18} {:>13} {:>13} {:>15} {:>13} {:>13} {:>15} {:>15}",
                    r.name,
                    ms(&o.overshoot_pct, 2),
                    ms(&o.settling_time_s, 2),
                    ms(&o.iae, 4),
                    ms(&o.max_error_pct, 2),
                    ms(&o.recovery_time_s, 2),
                    ms(&o.est_error_rms_m, 4),
                    ms(&o.pwm_jitter, 5),
                );
            }
        }
    }
    s
}
