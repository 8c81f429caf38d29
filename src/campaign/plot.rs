//! The campaign's plots: the fixed-gain sweep as a Pareto front of tracking
//! cost against effort with every other controller placed on it, and
//! robustness maps of the maximum fault error over fault size x mass.

use super::spec::Spec;
use super::summary::Summary;
use super::Row;
use plotters::prelude::*;

/// Every plot as (file name, SVG text); a plot that cannot be drawn (no
/// rows of its kind) is left out.
pub fn all(spec: &Spec, rows: &[Row], s: &Summary) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (name, x, label) in [
        ("pareto.svg", "peak_pwm", "mean peak PWM"),
        (
            "pareto_tv.svg",
            "effort_tv",
            "mean command total variation [PWM/s]",
        ),
        (
            "pareto_jitter.svg",
            "pwm_jitter",
            "mean PWM jitter in hover (RMS)",
        ),
    ] {
        if let Ok(svg) = pareto(spec, s, x, label) {
            out.push((name.to_string(), svg));
        }
    }
    if let Ok(svg) = robustness(rows, s) {
        out.push(("robustness.svg".to_string(), svg));
    }
    out
}

/// A mean and its 95 % interval (lo, hi).
type MeanCi = (f64, f64, f64);
/// Binned means per (fault size, mass) cell.
type Grid = Vec<Vec<Option<f64>>>;

/// Controllers without the mechanisms: far off the front, left out of the
/// Pareto plots (their numbers are in summary.json).
const OFF_FRONT: [&str; 2] = ["lqr", "fuzzy_lqr_paper"];

const PALETTE: [RGBColor; 10] = [
    RGBColor(30, 80, 220),
    RGBColor(220, 30, 30),
    RGBColor(200, 130, 0),
    RGBColor(0, 140, 0),
    RGBColor(150, 50, 180),
    RGBColor(0, 160, 170),
    RGBColor(230, 90, 160),
    RGBColor(90, 60, 20),
    RGBColor(120, 170, 0),
    RGBColor(40, 40, 120),
];

/// Held-out paired differences against `lqr_best` of IAE against metric
/// `x`: the sweep as a line through lqr_best at (0, 0), every controller
/// with the mechanisms as a point with its bootstrap 95 % intervals.
fn pareto(spec: &Spec, s: &Summary, x: &str, xlabel: &str) -> Result<String, String> {
    let base = s.lqr_best.rows.clone().ok_or("no lqr_best")?;
    let paired = |c: &str, m: &str| -> Option<MeanCi> {
        if c == base {
            return Some((0.0, 0.0, 0.0));
        }
        let p = s.paired.iter().find(|p| {
            p.baseline == "lqr_best" && p.controller == c && p.split == "held_out" && p.metric == m
        })?;
        let d = p.mean_diff?;
        let [lo, hi] = p.ci95.unwrap_or([d, d]);
        Some((d, lo, hi))
    };
    let pt = |c: &str| -> Option<(MeanCi, MeanCi)> { Some((paired(c, x)?, paired(c, "iae")?)) };
    let sweep: Vec<(f64, MeanCi, MeanCi)> = spec
        .sweep
        .iter()
        .filter_map(|q| pt(&super::spec::sweep_name(*q)).map(|(a, b)| (*q, a, b)))
        .collect();
    let others: Vec<(String, MeanCi, MeanCi)> = spec
        .controllers
        .iter()
        .filter(|c| !OFF_FRONT.contains(&c.as_str()))
        .filter_map(|c| pt(c).map(|(a, b)| (c.clone(), a, b)))
        .collect();
    if sweep.is_empty() && others.is_empty() {
        return Err("no rows".into());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, (_, xl, xh), (_, yl, yh)) in sweep
        .iter()
        .map(|(_, a, b)| ((), *a, *b))
        .chain(others.iter().map(|(_, a, b)| ((), *a, *b)))
    {
        x0 = x0.min(xl);
        x1 = x1.max(xh);
        y0 = y0.min(yl);
        y1 = y1.max(yh);
    }
    let px = 0.08 * (x1 - x0).max(1e-12);
    let py = 0.08 * (y1 - y0).max(1e-12);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let best = s
            .lqr_best
            .q_scale
            .map(|q| format!(" (lqr_best: Q x {q})"))
            .unwrap_or_default();
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Held-out, paired against lqr_best{best}: tracking against effort"),
                ("sans-serif", 20),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(format!("{xlabel}, minus lqr_best's"))
            .y_desc("mean IAE minus lqr_best's [m s]")
            .draw()
            .map_err(|e| e.to_string())?;
        let grey = RGBColor(90, 90, 90);
        chart
            .draw_series(LineSeries::new(
                sweep.iter().map(|(_, (x, _, _), (y, _, _))| (*x, *y)),
                grey.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label("fixed-gain LQR + mechanisms, Q x s")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(2))
            });
        for (q, (x, _, _), (y, _, _)) in &sweep {
            let chosen = s.lqr_best.q_scale == Some(*q);
            chart
                .draw_series(std::iter::once(Circle::new(
                    (*x, *y),
                    if chosen { 6 } else { 3 },
                    if chosen {
                        BLACK.filled()
                    } else {
                        grey.filled()
                    },
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{q}"),
                    (*x, *y),
                    ("sans-serif", 11).into_font().color(&grey),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (i, (name, (x, xl, xh), (y, yl, yh))) in others.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            chart
                .draw_series([
                    PathElement::new(vec![(*xl, *y), (*xh, *y)], c.stroke_width(1)),
                    PathElement::new(vec![(*x, *yl), (*x, *yh)], c.stroke_width(1)),
                ])
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (*x, *y),
                    6,
                    c.filled(),
                )))
                .map_err(|e| e.to_string())?
                .label(name.clone())
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, c.filled()));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Bins of the robustness maps per axis.
const BINS: usize = 6;

fn viridis(u: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let u = u.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (u.floor() as usize).min(stops.len() - 2);
    let f = u - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let l = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(l(a.0, b.0), l(a.1, b.1), l(a.2, b.2))
}

fn diverging(u: f64) -> RGBColor {
    // -1 blue (better), 0 white, +1 red (worse)
    let u = u.clamp(-1.0, 1.0);
    let l = |p: f64| (255.0 - p * 200.0).round() as u8;
    if u < 0.0 {
        RGBColor(l(-u), l(-u * 0.6), 255)
    } else {
        RGBColor(255, l(u * 0.6), l(u))
    }
}

/// Mean maximum fault error (faults in hover, all conditions) per bin of
/// fault size x mass, for `lqr_best`, the learning fuzzy-LQR and K0 + dK,
/// and the fuzzy-LQR's difference to `lqr_best`.
fn robustness(rows: &[Row], s: &Summary) -> Result<String, String> {
    let best = s.lqr_best.rows.clone().ok_or("no lqr_best")?;
    let hov: Vec<&Row> = rows.iter().filter(|r| r.max_error_pct.is_some()).collect();
    if hov.is_empty() {
        return Err("no faults in hover".into());
    }
    let (mut l0, mut l1, mut m0, mut m1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for r in &hov {
        let loss = 1.0 - r.fault_effectiveness;
        l0 = l0.min(loss);
        l1 = l1.max(loss);
        m0 = m0.min(r.mass_kg);
        m1 = m1.max(r.mass_kg);
    }
    let (l1, m1) = (l1.max(l0 + 1e-9), m1.max(m0 + 1e-9));
    let bin = |r: &Row| -> (usize, usize) {
        let i = (((1.0 - r.fault_effectiveness - l0) / (l1 - l0)) * BINS as f64) as usize;
        let j = (((r.mass_kg - m0) / (m1 - m0)) * BINS as f64) as usize;
        (i.min(BINS - 1), j.min(BINS - 1))
    };
    let grid = |c: &str| -> Grid {
        let mut sum = vec![vec![(0.0, 0usize); BINS]; BINS];
        for r in hov.iter().filter(|r| r.controller == c) {
            let (i, j) = bin(r);
            sum[i][j].0 += r.max_error_pct.unwrap_or(0.0);
            sum[i][j].1 += 1;
        }
        sum.iter()
            .map(|col| {
                col.iter()
                    .map(|(s, n)| (*n > 0).then(|| s / *n as f64))
                    .collect()
            })
            .collect()
    };
    let mut panels: Vec<(String, Grid)> = Vec::new();
    for c in [best.as_str(), "fuzzy_lqr", "fuzzy_lqr_t1"] {
        if hov.iter().any(|r| r.controller == c) {
            let label = if c == best {
                format!("lqr_best ({c})")
            } else {
                c.to_string()
            };
            panels.push((label, grid(c)));
        }
    }
    let vmax = panels
        .iter()
        .flat_map(|(_, g)| g.iter().flatten().flatten())
        .fold(0.0f64, |m, v| m.max(*v))
        .max(1e-9);
    let diff = if hov.iter().any(|r| r.controller == "fuzzy_lqr") {
        let (a, b) = (grid("fuzzy_lqr"), grid(&best));
        Some(
            (0..BINS)
                .map(|i| {
                    (0..BINS)
                        .map(|j| match (a[i][j], b[i][j]) {
                            (Some(x), Some(y)) => Some(x - y),
                            _ => None,
                        })
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>(),
        )
    } else {
        None
    };
    let dmax = diff
        .iter()
        .flat_map(|g| g.iter().flatten().flatten())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-9);
    let n_panels = panels.len() + diff.is_some() as usize;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (330 * n_panels as u32, 380)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((1, n_panels));
        let mut all: Vec<(String, Grid, bool)> =
            panels.into_iter().map(|(n, g)| (n, g, false)).collect();
        if let Some(d) = diff {
            all.push(("fuzzy_lqr - lqr_best".to_string(), d, true));
        }
        for ((name, g, is_diff), area) in all.iter().zip(areas.iter()) {
            let caption = if *is_diff {
                format!("{name} (blue better, +/-{dmax:.2} %)")
            } else {
                format!("{name} (0-{vmax:.2} %)")
            };
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 13))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(44)
                .build_cartesian_2d(l0..l1, m0..m1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("loss of effectiveness")
                .y_desc("mass [kg]")
                .x_labels(4)
                .y_labels(4)
                .draw()
                .map_err(|e| e.to_string())?;
            let (dl, dm) = ((l1 - l0) / BINS as f64, (m1 - m0) / BINS as f64);
            for i in 0..BINS {
                for j in 0..BINS {
                    let Some(v) = g[i][j] else { continue };
                    let color = if *is_diff {
                        diverging(v / dmax)
                    } else {
                        viridis(v / vmax)
                    };
                    let x = l0 + i as f64 * dl;
                    let y = m0 + j as f64 * dm;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x, y), (x + dl, y + dm)],
                            color.filled(),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
