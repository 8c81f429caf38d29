//! `design`: the LQR design of the configuration.

use anyhow::{Context, Result};
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::control::lqr::closed_loop_poles;
use fuzzy_lqr_sitl::sim::vehicle::gains_from_config;
use nalgebra::DMatrix;

/// Prints the LQR design: model, K0, Kmin, Kmax, closed-loop poles.
pub fn run(cfg: &Config, json: bool) -> Result<()> {
    use std::fmt::Write;
    let mut o = String::new();
    let g = gains_from_config(cfg).context("LQR design failed")?;
    let a = &g.model.a;
    let b = &g.model.b;
    let k0 = DMatrix::from_row_slice(1, 4, &g.k0);
    let poles = closed_loop_poles(a, b, &k0);
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    if json {
        let v = serde_json::json!({
            "state": "[z - r, z_dot, F_tot - m g, int(z - r)]",
            "input": "thrust command per motor [N], deviation from hover",
            "A": rows(a),
            "B": rows(b),
            "Q_diag": cfg.lqr.q_diag,
            "R": cfg.lqr.r,
            "K0": g.k0,
            "Kmin": g.kmin,
            "Kmax": g.kmax,
            "dK": g.dk(),
            "riccati_residuals": g.residuals,
            "closed_loop_poles": poles.iter().map(|(r, i)| [*r, *i]).collect::<Vec<_>>(),
            "pwm_hover": cfg.lqr.design_mass_kg * cfg.plant.gravity_m_s2 / (4.0 * cfg.plant.motor_gain_n),
        });
        writeln!(o, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        writeln!(o, "design model (PAPER.md): x = [z - r, z_dot, F_tot - m g, int(z - r)], u = per-motor thrust [N]")?;
        writeln!(o, "A =")?;
        for r in rows(a) {
            writeln!(o, "  {r:?}")?;
        }
        writeln!(o, "B' = {:?}", rows(&b.transpose())[0])?;
        writeln!(o, "Q = diag{:?}, R = {}", cfg.lqr.q_diag, cfg.lqr.r)?;
        writeln!(o, "K0   = {:?}", g.k0)?;
        writeln!(o, "Kmin = {:?}  (Q x {})", g.kmin, cfg.lqr.kmin_q_scale)?;
        writeln!(o, "Kmax = {:?}  (Q x {})", g.kmax, cfg.lqr.kmax_q_scale)?;
        writeln!(o, "dK   = {:?}", g.dk())?;
        writeln!(o, "Riccati residuals: {:?}", g.residuals)?;
        writeln!(o, "closed-loop poles of A - B K0:")?;
        for (r, i) in poles {
            writeln!(o, "  {r:.9} {i:+.9}i")?;
        }
    }
    super::out(&o)
}
