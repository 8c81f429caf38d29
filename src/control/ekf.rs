//! Extended Kalman filter with a random-walk state (F = I, Eq. 12) and a
//! scalar measurement (Eq. 13), in the recursion of Eq. 14:
//! K = P H' (R + H P H')^-1, x += K (d - h(x)), P = P - K H P + Q.
//!
//! The covariance is stored dense (row-major) and updated symmetrically;
//! the Jacobian row H may be sparse (indices of its non-zeros are passed).

/// Why an update was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EkfError {
    #[error("innovation variance {0} not positive and finite")]
    BadInnovation(f64),
    #[error("covariance lost positive definiteness (diagonal {0})")]
    NotPositiveDefinite(f64),
    #[error("non-finite measurement or Jacobian")]
    NonFinite,
}

/// EKF over `N` parameters with scalar measurements.
#[derive(Debug, Clone)]
pub struct ScalarEkf<const N: usize> {
    pub x: [f64; N],
    /// row-major N x N covariance
    pub p: Vec<f64>,
    /// process noise (diagonal)
    pub q: [f64; N],
    /// measurement noise variance
    pub r: f64,
    p0: Vec<f64>,
}

impl<const N: usize> ScalarEkf<N> {
    /// A filter at `x0` with diagonal initial covariance `p0_diag`.
    pub fn new(x0: [f64; N], p0_diag: [f64; N], q: [f64; N], r: f64) -> Self {
        let mut p = vec![0.0; N * N];
        for i in 0..N {
            p[i * N + i] = p0_diag[i];
        }
        ScalarEkf {
            x: x0,
            p0: p.clone(),
            p,
            q,
            r,
        }
    }

    /// Restores the initial covariance (after divergence).
    pub fn reset_covariance(&mut self) {
        self.p.copy_from_slice(&self.p0);
    }

    /// The initial covariance's diagonal entry `i`.
    pub fn p0_diag(&self, i: usize) -> f64 {
        self.p0[i * N + i]
    }

    /// Trace of P.
    pub fn trace(&self) -> f64 {
        (0..N).map(|i| self.p[i * N + i]).sum()
    }

    /// Bounds every variance by its initial value: P <- D P D with
    /// D_ii = min(1, sqrt(P0_ii / P_ii)), which keeps P symmetric positive
    /// definite and every correlation as it was. The random walk adds Q at
    /// every update, so a direction the measurements do not excite (every
    /// parameter of a rule that is not firing, all of them in a still
    /// hover, where dz/dT decays to 0) would grow without bound, and the
    /// first excitation after a long hover would then take a step of that
    /// size. Returns whether any variance was bounded.
    pub fn cap_to_initial(&mut self) -> bool {
        let mut d = [1.0; N];
        let mut any = false;
        for (i, di) in d.iter_mut().enumerate() {
            let (pii, p0) = (self.p[i * N + i], self.p0[i * N + i]);
            // (a variance at its bound, up to rounding, is left)
            if pii > p0 * (1.0 + 1e-9) {
                *di = (p0 / pii).sqrt();
                any = true;
            }
        }
        if any {
            for i in 0..N {
                let row = &mut self.p[i * N..(i + 1) * N];
                for (pij, dj) in row.iter_mut().zip(d.iter()) {
                    *pij *= d[i] * dj;
                }
            }
        }
        any
    }

    /// One predict + update with innovation `nu = d - h(x)` and Jacobian
    /// row `h` whose non-zeros are at `nz`; returns the normalised
    /// innovation squared nu^2 / S (chi-square with one degree of freedom
    /// when the filter is consistent). On error nothing is changed.
    pub fn update(&mut self, nu: f64, h: &[f64; N], nz: &[usize]) -> Result<f64, EkfError> {
        if !nu.is_finite() || nz.iter().any(|&j| !h[j].is_finite()) {
            return Err(EkfError::NonFinite);
        }
        // ph = P H'
        let mut ph = [0.0; N];
        for (i, phi) in ph.iter_mut().enumerate() {
            let row = &self.p[i * N..(i + 1) * N];
            let mut acc = 0.0;
            for &j in nz {
                acc += row[j] * h[j];
            }
            *phi = acc;
        }
        let mut s = self.r;
        for &j in nz {
            s += h[j] * ph[j];
        }
        if !(s > 0.0) || !s.is_finite() {
            return Err(EkfError::BadInnovation(s));
        }
        let inv_s = 1.0 / s;
        // Check the diagonal stays positive before committing.
        let mut min_diag = f64::INFINITY;
        for i in 0..N {
            let d = self.p[i * N + i] - ph[i] * ph[i] * inv_s + self.q[i];
            min_diag = min_diag.min(d);
        }
        if !(min_diag > 0.0) || !min_diag.is_finite() {
            return Err(EkfError::NotPositiveDefinite(min_diag));
        }
        let gain = nu * inv_s;
        for i in 0..N {
            self.x[i] += ph[i] * gain;
            let a = ph[i] * inv_s;
            let row = &mut self.p[i * N..(i + 1) * N];
            for (pij, phj) in row.iter_mut().zip(ph.iter()) {
                *pij -= a * phj;
            }
            row[i] += self.q[i];
        }
        Ok(nu * nu * inv_s)
    }

    /// Largest asymmetry |P_ij - P_ji|.
    pub fn asymmetry(&self) -> f64 {
        let mut m: f64 = 0.0;
        for i in 0..N {
            for j in 0..i {
                m = m.max((self.p[i * N + j] - self.p[j * N + i]).abs());
            }
        }
        m
    }

    /// Smallest diagonal entry of P.
    pub fn min_diag(&self) -> f64 {
        (0..N)
            .map(|i| self.p[i * N + i])
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimates_a_constant_linear_model() {
        // y = a * u + b with a = 2, b = -1, noiseless
        let mut f = ScalarEkf::<2>::new([0.0, 0.0], [10.0, 10.0], [0.0, 0.0], 1e-3);
        for k in 0..200 {
            let u = (k as f64 * 0.37).sin();
            let y = 2.0 * u - 1.0;
            let pred = f.x[0] * u + f.x[1];
            f.update(y - pred, &[u, 1.0], &[0, 1]).unwrap();
        }
        assert!((f.x[0] - 2.0).abs() < 1e-3 && (f.x[1] + 1.0).abs() < 1e-3);
        assert!(f.asymmetry() < 1e-12);
    }

    #[test]
    fn the_cap_bounds_each_variance_by_its_prior_and_keeps_correlations() {
        let mut f = ScalarEkf::<3>::new([0.0; 3], [1.0, 4.0, 9.0], [0.5; 3], 1.0);
        // grow P (no information in the third direction), then correlate
        for k in 0..50 {
            let u = (k as f64 * 0.7).sin();
            let nis = f.update(0.1 * u, &[u, 1.0, 0.0], &[0, 1]).unwrap();
            assert!(nis.is_finite() && nis >= 0.0);
        }
        assert!(f.p[8] > 9.0, "the unexcited variance grew: {}", f.p[8]);
        let corr = |f: &ScalarEkf<3>| f.p[1] / (f.p[0] * f.p[4]).sqrt();
        let before = corr(&f);
        assert!(f.cap_to_initial());
        for i in 0..3 {
            assert!(f.p[i * 3 + i] <= f.p0_diag(i) * (1.0 + 1e-12));
        }
        assert!((corr(&f) - before).abs() < 1e-12);
        assert!(f.asymmetry() < 1e-12);
        assert!(!f.cap_to_initial(), "nothing left to bound");
        assert!((f.trace() - (f.p[0] + f.p[4] + f.p[8])).abs() < 1e-12);
    }

    #[test]
    fn rejects_non_finite_and_keeps_state() {
        let mut f = ScalarEkf::<2>::new([1.0, 2.0], [1.0, 1.0], [0.0, 0.0], 1.0);
        assert_eq!(
            f.update(f64::NAN, &[1.0, 0.0], &[0]),
            Err(EkfError::NonFinite)
        );
        assert_eq!(f.x, [1.0, 2.0]);
        f.r = -10.0;
        assert!(f.update(1.0, &[1.0, 0.0], &[0]).is_err());
        assert_eq!(f.x, [1.0, 2.0]);
    }
}
