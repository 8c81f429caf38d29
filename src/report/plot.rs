//! SVG plots, the equivalents of the paper's Fig. 2-9.

use super::ReportError;
use crate::control::fuzzy::{FuzzySystem, INPUT_SETS, N_PARAMS, OFF_D, OFF_OUT, OUTPUT_SETS};
use crate::sim::experiment::{RunResult, Scenario};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

const COLORS: [RGBColor; 5] = [
    RGBColor(0, 140, 0),
    RGBColor(120, 120, 120),
    RGBColor(220, 30, 30),
    RGBColor(30, 80, 220),
    RGBColor(200, 130, 0),
];

fn perr(name: &str) -> impl Fn(String) -> ReportError + '_ {
    move |e| ReportError::Plot(name.to_string(), e)
}

/// Every plot of a scenario as (file name, SVG text).
pub fn all(
    scenario: Scenario,
    runs: &[RunResult],
    fuzzy: &FuzzySystem,
) -> Result<Vec<(String, String)>, ReportError> {
    let mut out = Vec::new();
    let resp_name = match scenario {
        Scenario::Step => "step_comparison.svg",
        Scenario::Fault => "fault_comparison.svg",
        Scenario::Climb => "climb_comparison.svg",
    };
    out.push((
        resp_name.to_string(),
        response(scenario, runs).map_err(perr(resp_name))?,
    ));
    out.push((
        "t_history.svg".to_string(),
        t_history(runs).map_err(perr("t_history.svg"))?,
    ));
    if let Some(r) = runs.iter().find(|r| r.name == "fuzzy_lqr") {
        out.push((
            "membership_functions.svg".to_string(),
            mfs(fuzzy, &r.theta_initial, &r.theta_final)
                .map_err(perr("membership_functions.svg"))?,
        ));
    }
    Ok(out)
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws y(t) (at most about 2000 points) as a labelled line.
fn line(
    chart: &mut Chart,
    t: &[f64],
    y: &[f64],
    c: RGBColor,
    width: u32,
    label: String,
) -> Result<(), String> {
    let step = (t.len() / 2000).max(1);
    chart
        .draw_series(LineSeries::new(
            t.iter().zip(y).step_by(step).map(|(t, y)| (*t, *y)),
            c.stroke_width(width),
        ))
        .map_err(|e| e.to_string())?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width)));
    Ok(())
}

/// Height response of every controller (Fig. 8 / Fig. 9).
fn response(scenario: Scenario, runs: &[RunResult]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let t_end = runs
            .first()
            .and_then(|r| r.trace.t.last().copied())
            .unwrap_or(1.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for r in runs {
            for z in r.trace.z.iter().chain(r.trace.setpoint.iter()) {
                lo = lo.min(*z);
                hi = hi.max(*z);
            }
        }
        let pad = 0.05 * (hi - lo).max(1e-3);
        let title = match scenario {
            Scenario::Step => "Step response (Fig. 8)",
            Scenario::Fault => "Loss of control effectiveness (Fig. 9)",
            Scenario::Climb => "Step with a loss of effectiveness",
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("height z [m]")
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some(r) = runs.first() {
            line(
                &mut chart,
                &r.trace.t,
                &r.trace.setpoint,
                BLACK,
                1,
                "setpoint".into(),
            )?;
        }
        for (i, r) in runs.iter().enumerate() {
            let c = COLORS[i % COLORS.len()];
            line(
                &mut chart,
                &r.trace.t,
                &r.trace.z,
                c,
                2,
                format!("{} ({})", r.name, r.label),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// T(t) of the fuzzy controllers.
fn t_history(runs: &[RunResult]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let t_end = runs
            .first()
            .and_then(|r| r.trace.t.last().copied())
            .unwrap_or(1.0);
        let mut chart = ChartBuilder::on(&root)
            .caption("Fuzzy tuning parameter T(t) (Eq. 16)", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, -0.02..1.02)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("T")
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, r) in runs.iter().enumerate() {
            if r.name.starts_with("fuzzy") {
                let c = COLORS[i % COLORS.len()];
                line(
                    &mut chart,
                    &r.trace.t,
                    &r.trace.tt,
                    c,
                    2,
                    r.name.to_string(),
                )?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Membership functions before (dashed) and after (solid) learning
/// (Fig. 2-7): e, e_dot and output panels.
fn mfs(
    fuzzy: &FuzzySystem,
    before: &[f64; N_PARAMS],
    after: &[f64; N_PARAMS],
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((3, 1));
        // (title, first parameter, sets, range, set names)
        type Group<'a> = (&'a str, usize, usize, [f64; 2], &'a [&'a str]);
        let groups: [Group; 3] = [
            (
                "error e (Fig. 2 / Fig. 5)",
                0,
                5,
                fuzzy.e_range,
                &INPUT_SETS,
            ),
            (
                "error rate e_dot (Fig. 3 / Fig. 6)",
                OFF_D,
                5,
                fuzzy.d_range,
                &INPUT_SETS,
            ),
            (
                "output y (Fig. 4 / Fig. 7)",
                OFF_OUT,
                4,
                [-1.0, 1.0],
                &OUTPUT_SETS,
            ),
        ];
        for (panel, (title, off, n, range, names)) in panels.iter().zip(groups) {
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{title}: initial dashed, learned solid"),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(range[0]..range[1], 0.0..1.05)
                .map_err(|e| e.to_string())?;
            chart.configure_mesh().draw().map_err(|e| e.to_string())?;
            for i in 0..n {
                let c = COLORS[i % COLORS.len()];
                for (theta, solid) in [(before, false), (after, true)] {
                    let o = off + 3 * i;
                    let (lo, hi, cc) = (theta[o], theta[o + 1], theta[o + 2]);
                    // the output sets are triangles (Eq. 10) whatever the
                    // input sets' shape
                    let shape = if off == OFF_OUT {
                        crate::config::MfShape::Triangle
                    } else {
                        fuzzy.shape
                    };
                    let pts: Vec<(f64, f64)> = if shape == crate::config::MfShape::Triangle {
                        [
                            (cc - lo).max(range[0]),
                            cc.clamp(range[0], range[1]),
                            (cc + hi).min(range[1]),
                        ]
                        .into_iter()
                        .map(|z| (z, crate::control::fuzzy::tri(z, lo, hi, cc)))
                        .collect()
                    } else {
                        (0..=200)
                            .map(|k| range[0] + (range[1] - range[0]) * k as f64 / 200.0)
                            .map(|z| (z, crate::control::fuzzy::membership(shape, z, lo, hi, cc)))
                            .collect()
                    };
                    if solid {
                        chart
                            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                            .map_err(|e| e.to_string())?
                            .label(names[i])
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                            });
                    } else {
                        chart
                            .draw_series(DashedLineSeries::new(
                                pts,
                                6,
                                4,
                                c.mix(0.6).stroke_width(1),
                            ))
                            .map_err(|e| e.to_string())?;
                    }
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
