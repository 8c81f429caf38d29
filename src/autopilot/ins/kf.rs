//! The small Kalman filter of each axis, and vector helpers.

use super::GATE;

/// A small Kalman filter on n states (n <= 4).
#[derive(Debug, Clone, Copy)]
pub(super) struct Kf<const N: usize> {
    pub(super) x: [f64; N],
    pub(super) p: [[f64; N]; N],
}

impl<const N: usize> Kf<N> {
    pub(super) fn new(var: [f64; N]) -> Self {
        let mut p = [[0.0; N]; N];
        for i in 0..N {
            p[i][i] = var[i];
        }
        Kf { x: [0.0; N], p }
    }

    /// P = F P F' + Q for a state transition applied by the caller.
    pub(super) fn propagate(&mut self, f: &[[f64; N]; N], q: &[f64; N]) {
        let mut fp = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                fp[i][j] = (0..N).map(|k| f[i][k] * self.p[k][j]).sum();
            }
        }
        for i in 0..N {
            for j in 0..N {
                self.p[i][j] = (0..N).map(|k| fp[i][k] * f[j][k]).sum::<f64>();
            }
            self.p[i][i] += q[i];
        }
    }

    /// Sets state `i` to `value` with variance `var`, uncorrelated with the
    /// others (a reset, when a measurement the state failed is trusted).
    pub(super) fn reset_state(&mut self, i: usize, value: f64, var: f64) {
        self.x[i] = value;
        for j in 0..N {
            self.p[i][j] = 0.0;
            self.p[j][i] = 0.0;
        }
        self.p[i][i] = var;
    }

    /// A scalar measurement `z = h x + noise(r)` with innovation `y` (already
    /// computed, possibly against a delayed state). Returns the NIS, and
    /// applies the update only if it passes the gate.
    pub(super) fn update(&mut self, h: &[f64; N], y: f64, r: f64) -> (f64, bool) {
        let mut ph = [0.0; N];
        for i in 0..N {
            ph[i] = (0..N).map(|k| self.p[i][k] * h[k]).sum();
        }
        let s = (0..N).map(|k| h[k] * ph[k]).sum::<f64>() + r;
        if !(s > 0.0) || !y.is_finite() {
            return (f64::INFINITY, false);
        }
        let nis = y * y / s;
        if nis > GATE {
            return (nis, false);
        }
        let k: [f64; N] = std::array::from_fn(|i| ph[i] / s);
        for i in 0..N {
            self.x[i] += k[i] * y;
        }
        let mut p = self.p;
        for i in 0..N {
            for j in 0..N {
                p[i][j] -= k[i] * ph[j];
            }
        }
        // keep it symmetric
        for i in 0..N {
            for j in 0..i {
                let m = 0.5 * (p[i][j] + p[j][i]);
                p[i][j] = m;
                p[j][i] = m;
            }
        }
        self.p = p;
        (nis, true)
    }
}

pub(super) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub(super) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The horizontal angle from the measured field `m` to the expected `f`
/// (positive counter-clockwise, as yaw).
pub(super) fn heading_error(m: [f64; 3], f: [f64; 3]) -> f64 {
    let c = m[0] * f[1] - m[1] * f[0];
    let d = m[0] * f[0] + m[1] * f[1];
    c.atan2(d)
}
