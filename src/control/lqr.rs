//! Linear quadratic regulator (Eq. 1-3): continuous algebraic Riccati
//! equation A'P + PA - P B R^-1 B' P + Q = 0 solved by the matrix sign
//! function of the Hamiltonian, refined by Newton-Kleinman steps, with the
//! residual checked. K = R^-1 B' P and u = -K x (Eq. 3).
//!
//! The altitude design model is PAPER.md's: Eq. 20 augmented with the motor
//! lag of Eq. 19 and an integral state, x = [z - r, z_dot, F_tot - m g,
//! int(z - r)], u = thrust command per motor [N] (deviation from hover).

use nalgebra::DMatrix;

/// A Riccati solve that failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LqrError {
    #[error("matrix dimensions do not agree: {0}")]
    Dimensions(String),
    #[error("R is not positive definite")]
    RNotPositiveDefinite,
    #[error("sign-function iteration did not converge after {0} iterations")]
    NoConvergence(usize),
    #[error("Hamiltonian has eigenvalues on the imaginary axis (not stabilisable/detectable)")]
    Singular,
    #[error("Riccati residual {0:e} above tolerance {1:e}")]
    Residual(f64, f64),
    #[error("closed loop not stable (max real part {0})")]
    Unstable(f64),
}

/// Result of a Riccati solve.
#[derive(Debug, Clone)]
pub struct LqrSolution {
    pub p: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// relative residual ||A'P + PA - PGP + Q||_F / (||A'P|| + ||PA|| + ||PGP|| + ||Q||)
    pub residual: f64,
}

/// Residual tolerance a solution must meet.
pub const RESIDUAL_TOL: f64 = 1e-9;

fn riccati_residual(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let atp = a.transpose() * p;
    let pa = p * a;
    let pgp = p * g * p;
    let r = &atp + &pa - &pgp + q;
    let scale = atp.norm() + pa.norm() + pgp.norm() + q.norm();
    r.norm() / scale.max(f64::MIN_POSITIVE)
}

/// Solves the continuous ARE for (A, B, Q, R).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrSolution, LqrError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(LqrError::Dimensions(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    let r_chol = r.clone().cholesky().ok_or(LqrError::RNotPositiveDefinite)?;
    let r_inv = r_chol.inverse();
    let g = b * &r_inv * b.transpose();

    // Hamiltonian H = [[A, -G], [-Q, -A']]
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    // Matrix sign function with determinant scaling.
    let mut z = h;
    let max_iter = 100;
    let mut converged = false;
    for _ in 0..max_iter {
        let lu = z.clone().lu();
        let det = lu.determinant();
        if !det.is_finite() || det == 0.0 {
            return Err(LqrError::Singular);
        }
        let zinv = lu.try_inverse().ok_or(LqrError::Singular)?;
        let c = det.abs().powf(1.0 / (2 * n) as f64);
        let next = (&z / c + &zinv * c) * 0.5;
        let delta = (&next - &z).norm() / next.norm();
        z = next;
        if delta < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(LqrError::NoConvergence(max_iter));
    }
    // [W12; W22 + I] P = -[W11 + I; W21]
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(w22 + &eye));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(w11 + &eye)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w21));
    let svd = lhs.svd(true, true);
    let mut p = svd.solve(&rhs, 1e-14).map_err(|_| LqrError::Singular)?;
    p = (&p + p.transpose()) * 0.5;

    // Newton-Kleinman refinement: (A-BK)'P + P(A-BK) + Q + K'RK = 0.
    for _ in 0..8 {
        let k = &r_inv * b.transpose() * &p;
        let acl = a - b * &k;
        let rhs = -(q + k.transpose() * r * &k);
        match lyapunov(&acl, &rhs) {
            Some(pn) => {
                let pn = (&pn + pn.transpose()) * 0.5;
                if riccati_residual(a, &g, q, &pn) <= riccati_residual(a, &g, q, &p) {
                    p = pn;
                } else {
                    break;
                }
            }
            None => break,
        }
    }
    let residual = riccati_residual(a, &g, q, &p);
    if !residual.is_finite() || residual > RESIDUAL_TOL {
        return Err(LqrError::Residual(residual, RESIDUAL_TOL));
    }
    let k = &r_inv * b.transpose() * &p;
    let acl = a - b * &k;
    let max_re = acl
        .complex_eigenvalues()
        .iter()
        .map(|c| c.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if !(max_re < 0.0) {
        return Err(LqrError::Unstable(max_re));
    }
    Ok(LqrSolution { p, k, residual })
}

/// Solves A'X + XA = C by the Kronecker form (small n only).
fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // vec(A'X + XA) = (I kron A' + A' kron I) vec(X)
    let at = a.transpose();
    let big = eye.kronecker(&at) + at.kronecker(&eye);
    let vc = DMatrix::from_column_slice(n * n, 1, c.as_slice());
    let vx = big.lu().solve(&vc)?;
    Some(DMatrix::from_column_slice(n, n, vx.as_slice()))
}

/// Closed-loop poles of A - B K as (re, im) pairs, sorted by real part.
pub fn closed_loop_poles(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<(f64, f64)> {
    let acl = a - b * k;
    let mut v: Vec<(f64, f64)> = acl
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect();
    v.sort_by(|x, y| x.0.total_cmp(&y.0).then(y.1.total_cmp(&x.1)));
    v
}

/// The 4-state altitude design model of PAPER.md.
#[derive(Debug, Clone)]
pub struct AltitudeModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
}

impl AltitudeModel {
    /// A = [[0,1,0,0],[0,0,1/m,0],[0,0,-w,0],[1,0,0,0]], B = [0,0,4w,0]'.
    pub fn new(mass: f64, w_motor: f64) -> Self {
        Self::with_effectiveness(mass, w_motor, 1.0)
    }

    /// The model of a vehicle whose commands give `eta` of their nominal
    /// thrust (B = [0, 0, 4 w eta, 0]'): what the thrust state, measured on
    /// the accelerometer times the design mass, sees of a motor fault or a
    /// heavier vehicle (both scale the input gain by eta = effectiveness x
    /// design mass / true mass; the two are not separable from it).
    pub fn with_effectiveness(mass: f64, w_motor: f64, eta: f64) -> Self {
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 1.0 / mass, 0.0,
            0.0, 0.0, -w_motor, 0.0,
            1.0, 0.0, 0.0, 0.0,
        ]);
        let b = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, 4.0 * w_motor * eta, 0.0]);
        AltitudeModel { a, b }
    }
}

/// What a [`GainSet`] was designed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignSpec {
    pub mass: f64,
    pub w_motor: f64,
    pub q_diag: [f64; 4],
    pub r: f64,
    pub kmin_scale: f64,
    pub kmax_scale: f64,
    /// the input gain's effectiveness the model assumes (1: nominal)
    pub eta: f64,
}

impl DesignSpec {
    /// Solves the three Riccati equations of the spec.
    pub fn solve(&self) -> Result<GainSet, LqrError> {
        let model = AltitudeModel::with_effectiveness(self.mass, self.w_motor, self.eta);
        let rm = DMatrix::from_element(1, 1, self.r);
        let solve = |s: f64| {
            let q = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                4,
                self.q_diag.iter().map(|v| v * s),
            ));
            care(&model.a, &model.b, &q, &rm)
        };
        let s0 = solve(1.0)?;
        let smin = solve(self.kmin_scale)?;
        let smax = solve(self.kmax_scale)?;
        Ok(GainSet {
            k0: row4(&s0.k),
            kmin: row4(&smin.k),
            kmax: row4(&smax.k),
            residuals: [s0.residual, smin.residual, smax.residual],
            model,
            spec: *self,
            frozen: false,
        })
    }
}

/// K0, Kmin, Kmax of Eq. 16 for one design.
#[derive(Debug, Clone)]
pub struct GainSet {
    pub model: AltitudeModel,
    pub k0: [f64; 4],
    pub kmin: [f64; 4],
    pub kmax: [f64; 4],
    pub residuals: [f64; 3],
    /// what it was designed from
    pub spec: DesignSpec,
    /// not an LQR solution of `spec` (K0 + dK held, `fuzzy_lqr_t1`): the
    /// adaptive LQR leaves it as it is
    pub frozen: bool,
}

impl GainSet {
    /// dK = Kmax - Kmin (Eq. 16).
    pub fn dk(&self) -> [f64; 4] {
        let mut d = [0.0; 4];
        for (i, v) in d.iter_mut().enumerate() {
            *v = self.kmax[i] - self.kmin[i];
        }
        d
    }
}

fn row4(k: &DMatrix<f64>) -> [f64; 4] {
    [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(0, 3)]]
}

/// Designs K0 = lqr(Q, R), Kmin = lqr(s_min Q, R), Kmax = lqr(s_max Q, R).
pub fn design_gains(
    mass: f64,
    w_motor: f64,
    q_diag: [f64; 4],
    r: f64,
    kmin_scale: f64,
    kmax_scale: f64,
) -> Result<GainSet, LqrError> {
    DesignSpec {
        mass,
        w_motor,
        q_diag,
        r,
        kmin_scale,
        kmax_scale,
        eta: 1.0,
    }
    .solve()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_riccati_matches_closed_form() {
        // a = 1, b = 1, q = 1, r = 1: p = 1 + sqrt(2)
        let one = DMatrix::from_element(1, 1, 1.0);
        let s = care(&one, &one, &one, &one).unwrap();
        assert!((s.p[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn undetectable_pair_is_a_typed_error() {
        // unstable mode invisible in Q and not controllable: no stabilising solution
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 1.0]));
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(care(&a, &b, &q, &r).is_err());
        let bad_r = DMatrix::from_element(1, 1, -1.0);
        assert_eq!(
            care(&a, &b, &q, &bad_r).unwrap_err(),
            LqrError::RNotPositiveDefinite
        );
    }
}
