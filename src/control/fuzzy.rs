//! Mamdani fuzzy system of Eq. 4-10 with two inputs (e, e_dot) and one
//! output, its Eq. 9 crisp output with the analytic gradient with respect
//! to all 42 membership parameters, and the exact max-min / centroid
//! evaluation for cross-checking.
//!
//! Parameter vector (Eq. 15): for each e set i: `[b-_i1, b+_i1, c_i1]`,
//! then for each e_dot set: `[b-_k2, b+_k2, c_k2]`, then for each output
//! set: `[beta-_j, beta+_j, gamma_j]`. Output sets are Z, S, M, B.

use crate::config::{FuzzyConfig, MfShape};

pub const N_E: usize = 5;
pub const N_D: usize = 5;
pub const N_OUT: usize = 4;
/// 3 * (5 + 5 + 4)
pub const N_PARAMS: usize = 42;
pub const OFF_D: usize = 3 * N_E;
pub const OFF_OUT: usize = 3 * (N_E + N_D);

/// Output set names, in index order (the rule base's vocabulary, which
/// the configuration owns).
pub use crate::config::OUTPUT_SETS;
/// Input set names, in index order.
pub const INPUT_SETS: [&str; 5] = ["NL", "NS", "Z", "PS", "PL"];

pub use crate::config::output_set_index;

/// Triangle membership of Eq. 4/5 with half-widths `lo` (b-), `hi` (b+)
/// and centre `c`.
#[inline]
pub fn tri(z: f64, lo: f64, hi: f64, c: f64) -> f64 {
    let d = z - c;
    if d <= 0.0 {
        if d >= -lo {
            1.0 + d / lo
        } else {
            0.0
        }
    } else if d <= hi {
        1.0 - d / hi
    } else {
        0.0
    }
}

/// Membership and its partial derivatives with respect to (b-, b+, c).
#[inline]
fn tri_grad(z: f64, lo: f64, hi: f64, c: f64) -> (f64, [f64; 3]) {
    let d = z - c;
    if d <= 0.0 {
        if d >= -lo {
            (1.0 + d / lo, [-d / (lo * lo), 0.0, -1.0 / lo])
        } else {
            (0.0, [0.0; 3])
        }
    } else if d <= hi {
        (1.0 - d / hi, [0.0, d / (hi * hi), 1.0 / hi])
    } else {
        (0.0, [0.0; 3])
    }
}

/// sigma of the Gaussian set per unit half-width: 1 / (2 sqrt(2 ln 2)),
/// so that it is 1/2 at half the half-width, as the triangle is.
const GAUSS_SIGMA_PER_WIDTH: f64 = 0.424_660_900_144_009_5;

/// Membership of `z` in an input set of `shape` with half-widths `lo`
/// (b-), `hi` (b+) and centre `c`.
#[inline]
pub fn membership(shape: MfShape, z: f64, lo: f64, hi: f64, c: f64) -> f64 {
    match shape {
        MfShape::Triangle => tri(z, lo, hi, c),
        _ => smooth_grad(shape, z, lo, hi, c).0,
    }
}

/// A smooth set's membership and its partial derivatives with respect to
/// (b-, b+, c): positive everywhere, so every parameter of every set has a
/// sensitivity at every input (the triangle's is zero outside its support).
#[inline]
fn smooth_grad(shape: MfShape, z: f64, lo: f64, hi: f64, c: f64) -> (f64, [f64; 3]) {
    let d = z - c;
    let (w, side) = if d <= 0.0 { (lo, 0) } else { (hi, 1) };
    let mut g = [0.0; 3];
    let mu = match shape {
        MfShape::Gaussian => {
            // mu = exp(-u^2 / 2), u = d / s, s = k w:
            // dmu/dc = mu d / s^2, dmu/dw = mu u^2 / w
            let s = GAUSS_SIGMA_PER_WIDTH * w;
            let u = d / s;
            let mu = (-0.5 * u * u).exp();
            g[2] = mu * d / (s * s);
            g[side] = mu * u * u / w;
            mu
        }
        _ => {
            // mu = 1 / (1 + u^4), u = d / a, a = w / 2:
            // dmu/dc = 4 u^3 mu^2 / a, dmu/dw = 2 u^4 mu^2 / a
            let a = 0.5 * w;
            let u = d / a;
            let u2 = u * u;
            let mu = 1.0 / (1.0 + u2 * u2);
            g[2] = 4.0 * u2 * u * mu * mu / a;
            g[side] = 2.0 * u2 * u2 * mu * mu / a;
            mu
        }
    };
    (mu, g)
}

/// Membership and its gradient for `shape`.
#[inline]
fn membership_grad(shape: MfShape, z: f64, lo: f64, hi: f64, c: f64) -> (f64, [f64; 3]) {
    match shape {
        MfShape::Triangle => tri_grad(z, lo, hi, c),
        _ => smooth_grad(shape, z, lo, hi, c),
    }
}

/// A two-input Mamdani system with a 5 x 5 rule base.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzySystem {
    /// the 42 parameters in Eq. 15 order
    pub theta: [f64; N_PARAMS],
    /// rule consequent per (e_dot set, e set)
    pub rules: [[u8; N_E]; N_D],
    pub e_range: [f64; 2],
    pub d_range: [f64; 2],
    /// the input sets' shape
    pub shape: MfShape,
}

/// Output of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzyOut {
    /// crisp output y of Eq. 9 in [-1, 1]
    pub y: f64,
    /// tuning parameter T = clamp((y + 1) / 2, 0, 1) of Eq. 16
    pub t: f64,
}

impl FuzzySystem {
    /// Builds the system of the configuration (initial MFs, Table II rules).
    pub fn from_config(c: &FuzzyConfig) -> Self {
        let mut theta = [0.0; N_PARAMS];
        for i in 0..N_E {
            theta[3 * i] = c.e_half_widths[i];
            theta[3 * i + 1] = c.e_half_widths[i];
            theta[3 * i + 2] = c.e_centers[i];
        }
        for k in 0..N_D {
            theta[OFF_D + 3 * k] = c.e_dot_half_widths[k];
            theta[OFF_D + 3 * k + 1] = c.e_dot_half_widths[k];
            theta[OFF_D + 3 * k + 2] = c.e_dot_centers[k];
        }
        for j in 0..N_OUT {
            theta[OFF_OUT + 3 * j] = c.output_half_widths[j];
            theta[OFF_OUT + 3 * j + 1] = c.output_half_widths[j];
            theta[OFF_OUT + 3 * j + 2] = c.output_centers[j];
        }
        let mut rules = [[0u8; N_E]; N_D];
        for (r, row) in c.rules.iter().enumerate() {
            for (col, s) in row.iter().enumerate() {
                // validated in Config::validate
                rules[r][col] = output_set_index(s).unwrap_or(0) as u8;
            }
        }
        FuzzySystem {
            theta,
            rules,
            e_range: c.e_range,
            d_range: c.e_dot_range,
            shape: c.mf_shape,
        }
    }

    #[inline]
    fn clip_inputs(&self, e: f64, ed: f64) -> (f64, f64) {
        let e = if e.is_nan() { 0.0 } else { e };
        let ed = if ed.is_nan() { 0.0 } else { ed };
        (
            e.clamp(self.e_range[0], self.e_range[1]),
            ed.clamp(self.d_range[0], self.d_range[1]),
        )
    }

    /// T (Eqs. 4-9, 16) on an `n` x `n` grid over the input ranges: the e
    /// axis, the e_dot axis, and rows of T per e_dot (low to high), each
    /// over e (low to high). The fuzzy surface of the dashboard and reports.
    pub fn surface(&self, n: usize) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
        let n = n.max(2);
        let axis = |r: [f64; 2]| -> Vec<f64> {
            (0..n)
                .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64)
                .collect()
        };
        let (es, ds) = (axis(self.e_range), axis(self.d_range));
        let t = ds
            .iter()
            .map(|&d| es.iter().map(|&e| self.output(e, d).t).collect())
            .collect();
        (es, ds, t)
    }

    /// Centroid C_j and area S_j of output triangle j (Eq. 10).
    #[inline]
    pub fn output_centroid_area(&self, j: usize) -> (f64, f64) {
        let lo = self.theta[OFF_OUT + 3 * j];
        let hi = self.theta[OFF_OUT + 3 * j + 1];
        let g = self.theta[OFF_OUT + 3 * j + 2];
        (g + (hi - lo) / 3.0, 0.5 * (lo + hi))
    }

    /// Memberships of the clipped inputs in every input set.
    #[inline]
    pub fn memberships(&self, e: f64, ed: f64) -> ([f64; N_E], [f64; N_D]) {
        let (e, ed) = self.clip_inputs(e, ed);
        let mut fe = [0.0; N_E];
        let mut fd = [0.0; N_D];
        for i in 0..N_E {
            let t = &self.theta[3 * i..3 * i + 3];
            fe[i] = membership(self.shape, e, t[0], t[1], t[2]);
        }
        for k in 0..N_D {
            let t = &self.theta[OFF_D + 3 * k..OFF_D + 3 * k + 3];
            fd[k] = membership(self.shape, ed, t[0], t[1], t[2]);
        }
        (fe, fd)
    }

    /// Eq. 9: y = sum w_j C_j S_j / sum w_j S_j over the 25 rules, with
    /// w_j = min(f_i1(e), f_k2(e_dot)) (Eq. 6). Returns y = -1 (T = 0, the
    /// conventional LQR) if no rule fires.
    #[inline]
    pub fn output(&self, e: f64, ed: f64) -> FuzzyOut {
        let (fe, fd) = self.memberships(e, ed);
        let mut cs = [(0.0, 0.0); N_OUT];
        for (j, v) in cs.iter_mut().enumerate() {
            *v = self.output_centroid_area(j);
        }
        let mut num = 0.0;
        let mut den = 0.0;
        for k in 0..N_D {
            if fd[k] <= 0.0 {
                continue;
            }
            for i in 0..N_E {
                if fe[i] <= 0.0 {
                    continue;
                }
                let w = fe[i].min(fd[k]);
                let (c, s) = cs[self.rules[k][i] as usize];
                num += w * c * s;
                den += w * s;
            }
        }
        let y = if den > 0.0 { num / den } else { -1.0 };
        FuzzyOut {
            y,
            t: ((y + 1.0) * 0.5).clamp(0.0, 1.0),
        }
    }

    /// Eq. 9 with dT/dtheta written into `grad` (zero where T is clamped).
    pub fn output_with_grad(&self, e: f64, ed: f64, grad: &mut [f64; N_PARAMS]) -> FuzzyOut {
        grad.fill(0.0);
        let (e, ed) = self.clip_inputs(e, ed);
        let mut fe = [(0.0, [0.0; 3]); N_E];
        let mut fd = [(0.0, [0.0; 3]); N_D];
        for i in 0..N_E {
            let t = &self.theta[3 * i..3 * i + 3];
            fe[i] = membership_grad(self.shape, e, t[0], t[1], t[2]);
        }
        for k in 0..N_D {
            let t = &self.theta[OFF_D + 3 * k..OFF_D + 3 * k + 3];
            fd[k] = membership_grad(self.shape, ed, t[0], t[1], t[2]);
        }
        let mut cs = [(0.0, 0.0); N_OUT];
        for (j, v) in cs.iter_mut().enumerate() {
            *v = self.output_centroid_area(j);
        }
        let mut num = 0.0;
        let mut den = 0.0;
        for k in 0..N_D {
            if fd[k].0 <= 0.0 {
                continue;
            }
            for i in 0..N_E {
                if fe[i].0 <= 0.0 {
                    continue;
                }
                let w = fe[i].0.min(fd[k].0);
                let (c, s) = cs[self.rules[k][i] as usize];
                num += w * c * s;
                den += w * s;
            }
        }
        if den <= 0.0 {
            return FuzzyOut { y: -1.0, t: 0.0 };
        }
        let y = num / den;
        let t = (y + 1.0) * 0.5;
        if !(t > 0.0 && t < 1.0) {
            return FuzzyOut {
                y,
                t: t.clamp(0.0, 1.0),
            };
        }
        // dy/dw_j = S_j (C_j - y) / D; dy/dC_j = w_j S_j / D; dy/dS_j = w_j (C_j - y) / D
        let inv = 0.5 / den; // includes dT/dy = 1/2
        let mut d_c = [0.0; N_OUT];
        let mut d_s = [0.0; N_OUT];
        for k in 0..N_D {
            if fd[k].0 <= 0.0 {
                continue;
            }
            for i in 0..N_E {
                if fe[i].0 <= 0.0 {
                    continue;
                }
                let j = self.rules[k][i] as usize;
                let (c, s) = cs[j];
                let (w, dw, off) = if fe[i].0 <= fd[k].0 {
                    (fe[i].0, fe[i].1, 3 * i)
                } else {
                    (fd[k].0, fd[k].1, OFF_D + 3 * k)
                };
                let dy_dw = s * (c - y) * inv;
                grad[off] += dy_dw * dw[0];
                grad[off + 1] += dy_dw * dw[1];
                grad[off + 2] += dy_dw * dw[2];
                d_c[j] += w * s * inv;
                d_s[j] += w * (c - y) * inv;
            }
        }
        for j in 0..N_OUT {
            let o = OFF_OUT + 3 * j;
            // C = gamma + (beta+ - beta-)/3, S = (beta- + beta+)/2
            grad[o] += -d_c[j] / 3.0 + 0.5 * d_s[j];
            grad[o + 1] += d_c[j] / 3.0 + 0.5 * d_s[j];
            grad[o + 2] += d_c[j];
        }
        FuzzyOut { y, t }
    }

    /// Exact max-min inference with centroid defuzzification over the
    /// output universe [-1, 1]: min implication, max aggregation, the
    /// piecewise-linear aggregate integrated exactly between its breakpoints.
    pub fn output_maxmin(&self, e: f64, ed: f64) -> f64 {
        let (fe, fd) = self.memberships(e, ed);
        let mut alpha = [0.0f64; N_OUT];
        for k in 0..N_D {
            for i in 0..N_E {
                let w = fe[i].min(fd[k]);
                let j = self.rules[k][i] as usize;
                alpha[j] = alpha[j].max(w);
            }
        }
        let sets: Vec<(f64, f64, f64, f64)> = (0..N_OUT)
            .filter(|&j| alpha[j] > 0.0)
            .map(|j| {
                let o = OFF_OUT + 3 * j;
                (
                    self.theta[o],
                    self.theta[o + 1],
                    self.theta[o + 2],
                    alpha[j],
                )
            })
            .collect();
        if sets.is_empty() {
            return -1.0;
        }
        let mu = |y: f64| {
            sets.iter()
                .map(|&(lo, hi, g, a)| a.min(tri(y, lo, hi, g)))
                .fold(0.0, f64::max)
        };
        // Lines a + b y that make up every clipped triangle.
        let mut lines: Vec<(f64, f64)> = Vec::new();
        let mut pts: Vec<f64> = vec![-1.0, 1.0];
        for &(lo, hi, g, a) in &sets {
            lines.push((1.0 - g / lo, 1.0 / lo)); // rising edge
            lines.push((1.0 + g / hi, -1.0 / hi)); // falling edge
            lines.push((a, 0.0)); // clip level
            lines.push((0.0, 0.0)); // zero outside the support
            pts.extend_from_slice(&[g - lo, g, g + hi]);
        }
        for i in 0..lines.len() {
            for j in i + 1..lines.len() {
                let (a1, b1) = lines[i];
                let (a2, b2) = lines[j];
                if (b1 - b2).abs() > 1e-300 {
                    pts.push((a2 - a1) / (b1 - b2));
                }
            }
        }
        pts.retain(|p| p.is_finite() && *p >= -1.0 && *p <= 1.0);
        pts.sort_by(f64::total_cmp);
        pts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
        let mut area = 0.0;
        let mut moment = 0.0;
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (ma, mb) = (mu(a), mu(b));
            let m = 0.5 * (a + b);
            let mm = 0.5 * (ma + mb);
            area += (b - a) * mm;
            // Simpson on y * mu(y), exact for the quadratic integrand.
            moment += (b - a) / 6.0 * (a * ma + 4.0 * m * mm + b * mb);
        }
        if area > 0.0 {
            moment / area
        } else {
            -1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn sys() -> FuzzySystem {
        FuzzySystem::from_config(&Config::default().fuzzy)
    }

    #[test]
    fn paper_samples() {
        let f = sys();
        let cases = [
            (0.0, 0.0, 1.0 / 3.0),
            (1.0, 0.0, 0.5),
            (0.5, -2.0, 0.392857142857),
            (2.378923658661873, 7.050186830038982, 0.712466115181),
            (-0.871123595184728, -6.68744288534462, 0.246003247139),
        ];
        for (e, ed, t) in cases {
            let o = f.output(e, ed);
            assert!((o.t - t).abs() < 1e-11, "({e},{ed}) -> {} want {t}", o.t);
        }
    }

    #[test]
    fn smooth_sets_keep_the_triangles_half_width_and_their_gradient_is_exact() {
        for shape in [MfShape::Triangle, MfShape::Gaussian, MfShape::Bell] {
            // 1/2 at half of each side's half-width, 1 at the centre
            let (lo, hi, c) = (0.8, 1.4, 0.3);
            assert!((membership(shape, c - lo / 2.0, lo, hi, c) - 0.5).abs() < 1e-12);
            assert!((membership(shape, c + hi / 2.0, lo, hi, c) - 0.5).abs() < 1e-12);
            assert_eq!(membership(shape, c, lo, hi, c), 1.0);
            if shape != MfShape::Triangle {
                // positive outside the triangle's support
                assert!(membership(shape, c + 1.5 * hi, lo, hi, c) > 0.0);
            }
            // dT/dtheta of the whole system against central differences
            let mut f = sys();
            f.shape = shape;
            let mut g = [0.0; N_PARAMS];
            for (e, ed) in [(0.37, -1.3), (-1.9, 2.2), (2.6, 0.4)] {
                let o = f.output_with_grad(e, ed, &mut g);
                assert!(o.t > 0.0 && o.t < 1.0);
                let mut nonzero = 0;
                for j in 0..N_PARAMS {
                    let h = 1e-6;
                    let (mut a, mut b) = (f.clone(), f.clone());
                    a.theta[j] += h;
                    b.theta[j] -= h;
                    let fd = (a.output(e, ed).t - b.output(e, ed).t) / (2.0 * h);
                    assert!(
                        (fd - g[j]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "{shape:?} at ({e}, {ed}) param {j}: {fd} vs {}",
                        g[j]
                    );
                    nonzero += (g[j] != 0.0) as usize;
                }
                // the smooth sets give every input parameter a sensitivity
                if shape != MfShape::Triangle {
                    assert!(nonzero >= 3 * (N_E + N_D), "{shape:?}: {nonzero}");
                }
            }
        }
    }

    #[test]
    fn nothing_fires_outside_a_hole_gives_lqr() {
        let mut f = sys();
        // shrink every e set so e = 1 lies in no set
        for i in 0..N_E {
            f.theta[3 * i] = 0.5;
            f.theta[3 * i + 1] = 0.5;
        }
        let o = f.output(1.0, 0.0);
        assert_eq!(o.t, 0.0);
        assert!(f.output(f64::NAN, f64::NAN).t.is_finite());
    }
}
