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

    /// One predict + update with innovation `nu = d - h(x)` and Jacobian
    /// row `h` whose non-zeros are at `nz`. On error nothing is changed.
    pub fn update(&mut self, nu: f64, h: &[f64; N], nz: &[usize]) -> Result<(), EkfError> {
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
        Ok(())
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
