//! EKF learning of the 42 membership parameters (Eq. 11-15), PAPER.md's
//! reading: the innovation is the tracking error eps = z_m - z of a
//! reference model (pseudo-measurement 0 = eps), with
//! H = -(dz/dT) dT/dtheta. dT/dtheta is the analytic gradient of Eq. 9 and
//! dz/dT the first entry of the sensitivity s' = (A - B K) s - B dK x.
//! After every update theta is projected back to a valid fuzzy system.

use super::ekf::ScalarEkf;
use super::fuzzy::{FuzzySystem, N_D, N_E, N_OUT, N_PARAMS, OFF_D, OFF_OUT};
use crate::config::EkfConfig;

/// Bounds that keep a fuzzy system valid.
#[derive(Debug, Clone, Copy)]
struct InputBounds {
    off: usize,
    n: usize,
    lo: f64,
    hi: f64,
    w_min: f64,
    w_max: f64,
    gap: f64,
    /// require the sets to cover [lo, hi] with overlap
    cover: bool,
}

/// The online MF tuner.
#[derive(Debug, Clone)]
pub struct Tuner {
    pub ekf: ScalarEkf<N_PARAMS>,
    bounds: [InputBounds; 3],
    /// sensitivity d x / d T of the design state
    pub sens: [f64; 4],
    pub every: u32,
    count: u32,
    /// number of covariance resets after a rejected update
    pub resets: u32,
    /// number of EKF updates applied
    pub updates: u64,
    grad: [f64; N_PARAMS],
    /// the consistency record and the divergence guard
    pub health: EkfHealth,
    guard: Option<Guard>,
}

/// What the learning EKF's consistency looks like: the normalised
/// innovation squared (NIS, nu^2 / S of the tracking row, chi-square with
/// one degree of freedom, mean 1, when the filter's model of its errors
/// is right); the covariance's trace is read off the filter when wanted
/// (`ekf.trace()`), not summed at every update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EkfHealth {
    /// NIS of the last update
    pub nis: f64,
    /// mean NIS over every update so far
    pub nis_mean: f64,
    /// mean NIS of the last complete window (the guard's)
    pub nis_window_mean: f64,
    /// updates after which some variance was bounded by its initial value
    pub capped: u64,
    /// covariance resets the guard's NIS test fired
    pub nis_resets: u32,
    nis_sum: f64,
    nis_n: u64,
}

/// The divergence guard's state.
#[derive(Debug, Clone, Copy)]
struct Guard {
    window: u32,
    /// the 99.9 % point of the mean of `window` chi-square(1) draws
    limit: f64,
    sum: f64,
    n: u32,
}

impl Guard {
    fn new(window: u32) -> Self {
        let w = window.max(1) as f64;
        // the mean of W chi-square(1) draws has mean 1 and variance 2 / W;
        // its 99.9 % point (Wilson-Hilferty, z = 3.090) is
        // (1 - 2/(9W) + z sqrt(2/(9W)))^3
        let c = 2.0 / (9.0 * w);
        Guard {
            window: window.max(1),
            limit: (1.0 - c + 3.090 * c.sqrt()).powi(3),
            sum: 0.0,
            n: 0,
        }
    }
}

impl Tuner {
    pub fn new(cfg: &EkfConfig, fuzzy: &FuzzySystem) -> Self {
        let er = fuzzy.e_range[1] - fuzzy.e_range[0];
        let dr = fuzzy.d_range[1] - fuzzy.d_range[0];
        let or = 2.0;
        let mut p0 = [0.0; N_PARAMS];
        let mut q = [0.0; N_PARAMS];
        let mut fill = |off: usize, n: usize, range: f64| {
            for i in 0..n {
                for k in 0..3 {
                    let frac = if k == 2 {
                        cfg.p0_center_frac
                    } else {
                        cfg.p0_width_frac
                    };
                    p0[off + 3 * i + k] = (frac * range).powi(2);
                    q[off + 3 * i + k] = cfg.process_noise_frac * range * range;
                }
            }
        };
        fill(0, N_E, er);
        fill(OFF_D, N_D, dr);
        fill(OFF_OUT, N_OUT, or);
        let mk = |off: usize, n: usize, lo: f64, hi: f64, cover: bool| {
            let spacing = (hi - lo) / (n as f64 - 1.0);
            InputBounds {
                off,
                n,
                lo,
                hi,
                w_min: cfg.min_half_width_frac * spacing,
                w_max: cfg.max_half_width_frac * spacing,
                gap: cfg.min_center_gap_frac * spacing,
                cover,
            }
        };
        Tuner {
            ekf: ScalarEkf::new(fuzzy.theta, p0, q, cfg.measurement_noise_m2),
            bounds: [
                mk(0, N_E, fuzzy.e_range[0], fuzzy.e_range[1], true),
                mk(OFF_D, N_D, fuzzy.d_range[0], fuzzy.d_range[1], true),
                mk(OFF_OUT, N_OUT, -1.0, 1.0, false),
            ],
            sens: [0.0; 4],
            every: cfg.update_every_ticks.max(1),
            count: 0,
            resets: 0,
            updates: 0,
            grad: [0.0; N_PARAMS],
            health: EkfHealth::default(),
            guard: cfg.guard.then(|| Guard::new(cfg.guard_window_updates)),
        }
    }

    /// Trace of the initial covariance.
    pub fn initial_trace(&self) -> f64 {
        (0..N_PARAMS).map(|i| self.ekf.p0_diag(i)).sum()
    }

    /// The guard's NIS limit on a window's mean (None: the guard is off).
    pub fn guard_limit(&self) -> Option<f64> {
        self.guard.map(|g| g.limit)
    }

    /// Records an applied update's NIS and runs the guard on it.
    fn after_update(&mut self, nis: f64) {
        let h = &mut self.health;
        h.nis = nis;
        h.nis_sum += nis;
        h.nis_n += 1;
        h.nis_mean = h.nis_sum / h.nis_n as f64;
        if let Some(g) = &mut self.guard {
            g.sum += nis;
            g.n += 1;
            if g.n >= g.window {
                h.nis_window_mean = g.sum / g.n as f64;
                // a window whose innovations are far larger than the
                // filter expects: its covariance is too confident for what
                // it now sees (a fault changed the plant), so it is reset
                // to the prior and learns again at its initial rate
                if h.nis_window_mean > g.limit {
                    self.ekf.reset_covariance();
                    h.nis_resets += 1;
                }
                g.sum = 0.0;
                g.n = 0;
            }
            if self.ekf.cap_to_initial() {
                h.capped += 1;
            }
        }
    }

    /// Integrates the sensitivity model one step: s' = Acl s - B dK x.
    #[inline]
    pub fn propagate_sensitivity(
        &mut self,
        a: &[[f64; 4]; 4],
        b: &[f64; 4],
        k: &[f64; 4],
        dk: &[f64; 4],
        x: &[f64; 4],
        dt: f64,
    ) {
        let ks: f64 = (0..4).map(|i| k[i] * self.sens[i]).sum();
        let dkx: f64 = (0..4).map(|i| dk[i] * x[i]).sum();
        let mut ds = [0.0; 4];
        for (i, d) in ds.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (j, s) in self.sens.iter().enumerate() {
                acc += a[i][j] * s;
            }
            *d = acc - b[i] * (ks + dkx);
        }
        for i in 0..4 {
            self.sens[i] += dt * ds[i];
            if !self.sens[i].is_finite() {
                self.sens = [0.0; 4];
                break;
            }
        }
    }

    /// One learning step for tracking error `eps = z_m - z` at fuzzy inputs
    /// (e, e_dot). Updates `fuzzy.theta` in place. Returns true if an update
    /// was applied.
    pub fn learn(&mut self, fuzzy: &mut FuzzySystem, e: f64, ed: f64, eps: f64) -> bool {
        self.learn_with_effort(fuzzy, e, ed, eps, None)
    }

    /// [`Tuner::learn`] with a second row of the pseudo-measurement:
    /// `effort = (v, dv/dT)`, the weighted effort v = c u and its slope in
    /// T, with target 0: the two-row measurement [eps; c u] = 0, applied as
    /// two sequential scalar updates, so that more gain is not free and
    /// T = 1 is no longer absorbing.
    pub fn learn_with_effort(
        &mut self,
        fuzzy: &mut FuzzySystem,
        e: f64,
        ed: f64,
        eps: f64,
        effort: Option<(f64, f64)>,
    ) -> bool {
        self.count += 1;
        if self.count < self.every {
            return false;
        }
        self.count = 0;
        fuzzy.output_with_grad(e, ed, &mut self.grad);
        let dz_dt = self.sens[0];
        let mut h = [0.0; N_PARAMS];
        let mut nz = [0usize; N_PARAMS];
        let mut n = 0;
        for j in 0..N_PARAMS {
            let v = -dz_dt * self.grad[j];
            if v != 0.0 {
                h[j] = v;
                nz[n] = j;
                n += 1;
            }
        }
        if n == 0 {
            return false;
        }
        self.ekf.x = fuzzy.theta;
        let before = fuzzy.theta;
        // innovation: d - h(x) = 0 - eps, then 0 - v for the effort row
        let mut res = self.ekf.update(-eps, &h, &nz[..n]);
        let nis = *res.as_ref().unwrap_or(&f64::NAN);
        if let (Ok(_), Some((v, dv_dt))) = (&res, effort) {
            if dv_dt != 0.0 && v.is_finite() {
                for &j in &nz[..n] {
                    h[j] = dv_dt * self.grad[j];
                }
                res = self.ekf.update(-v, &h, &nz[..n]);
            }
        }
        match res {
            Ok(_) => {
                let mut theta = self.ekf.x;
                self.project(&mut theta);
                if theta.iter().all(|v| v.is_finite()) {
                    fuzzy.theta = theta;
                    self.ekf.x = theta;
                    self.updates += 1;
                    self.after_update(nis);
                    true
                } else {
                    fuzzy.theta = before;
                    self.ekf.x = before;
                    self.ekf.reset_covariance();
                    self.resets += 1;
                    false
                }
            }
            Err(_) => {
                self.ekf.x = before;
                self.ekf.reset_covariance();
                self.resets += 1;
                false
            }
        }
    }

    /// Projects theta onto valid fuzzy systems: centres inside the range,
    /// ordered with a minimum gap; half-widths within bounds; neighbours
    /// overlapping and the input range covered.
    pub fn project(&self, theta: &mut [f64; N_PARAMS]) {
        for b in &self.bounds {
            project_group(theta, b);
        }
    }
}

fn project_group(theta: &mut [f64; N_PARAMS], b: &InputBounds) {
    let c = |i: usize| b.off + 3 * i + 2;
    let lo_w = |i: usize| b.off + 3 * i;
    let hi_w = |i: usize| b.off + 3 * i + 1;
    for i in 0..b.n {
        for idx in [lo_w(i), hi_w(i)] {
            let v = theta[idx];
            theta[idx] = if v.is_finite() {
                v.clamp(b.w_min, b.w_max)
            } else {
                b.w_min
            };
        }
        let v = theta[c(i)];
        theta[c(i)] = if v.is_finite() {
            v.clamp(b.lo, b.hi)
        } else {
            b.lo + (b.hi - b.lo) * i as f64 / (b.n as f64 - 1.0)
        };
    }
    // order centres with gap: forward pass, then backward pass from hi
    for i in 1..b.n {
        let min = theta[c(i - 1)] + b.gap;
        if theta[c(i)] < min {
            theta[c(i)] = min;
        }
    }
    let mut max = b.hi;
    for i in (0..b.n).rev() {
        if theta[c(i)] > max {
            theta[c(i)] = max;
        }
        max = theta[c(i)] - b.gap;
    }
    if !b.cover {
        return;
    }
    // outer sets reach the range ends
    // (with a margin, so the membership at the range end is positive)
    if theta[c(0)] - theta[lo_w(0)] >= b.lo {
        theta[lo_w(0)] = ((theta[c(0)] - b.lo) * 1.05).max(b.w_min);
    }
    let last = b.n - 1;
    if theta[c(last)] + theta[hi_w(last)] <= b.hi {
        theta[hi_w(last)] = ((b.hi - theta[c(last)]) * 1.05).max(b.w_min);
    }
    // neighbours overlap: each set reaches at least to the next centre's
    // foot plus a margin, growing both widths equally when they do not.
    for i in 0..last {
        let dist = theta[c(i + 1)] - theta[c(i)];
        let need = dist * 1.05;
        let have = theta[hi_w(i)] + theta[lo_w(i + 1)];
        if have < need {
            let add = 0.5 * (need - have);
            theta[hi_w(i)] += add;
            theta[lo_w(i + 1)] += add;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn divergence_is_detected_and_survived() {
        let cfg = Config::default();
        let mut f = FuzzySystem::from_config(&cfg.fuzzy);
        let mut t = Tuner::new(&cfg.ekf, &f);
        t.sens = [0.05, 0.1, 0.0, 0.01];
        let theta0 = f.theta;
        // a covariance that lost positive definiteness
        for i in 0..N_PARAMS {
            t.ekf.p[i * N_PARAMS + i] = -1.0;
        }
        assert!(!t.learn(&mut f, 0.5, -2.0, 0.01));
        assert_eq!(t.resets, 1);
        assert_eq!(f.theta, theta0, "a rejected update changes nothing");
        assert!(t.ekf.min_diag() > 0.0, "covariance restored");
        // non-finite innovation: rejected, counted, nothing changes
        assert!(!t.learn(&mut f, 0.5, -2.0, f64::NAN));
        assert_eq!(t.resets, 2);
        assert_eq!(f.theta, theta0);
        // and learning goes on afterwards
        assert!(t.learn(&mut f, 0.5, -2.0, 0.01));
        assert_ne!(f.theta, theta0);
        assert_eq!(t.updates, 1);
    }

    #[test]
    fn the_guards_limit_is_the_999_point_of_a_windows_mean_nis() {
        // chi-square quantiles / k: 149.449 / 100, 29.588 / 10
        for (w, exact, tol) in [(100, 1.49449, 0.002), (10, 2.9588, 0.01)] {
            let l = Guard::new(w).limit;
            assert!(
                (l / exact - 1.0).abs() < tol,
                "window {w}: {l} against {exact}"
            );
        }
    }

    #[test]
    fn the_guard_is_quiet_on_a_consistent_filter_and_resets_an_overconfident_one() {
        use rand::{RngExt, SeedableRng};
        let mut cfg = Config::default();
        cfg.ekf.guard = true;
        cfg.ekf.guard_window_updates = 100;
        let f = FuzzySystem::from_config(&cfg.fuzzy);
        let mut t = Tuner::new(&cfg.ekf, &f);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let mut normal = move || -> f64 { rng.sample(rand_distr::StandardNormal) };
        // 100 windows of NIS as a consistent filter gives them: chi-square(1)
        for _ in 0..10_000 {
            let z = normal();
            t.after_update(z * z);
        }
        assert!(
            (t.health.nis_mean - 1.0).abs() < 0.05,
            "{}",
            t.health.nis_mean
        );
        assert!(
            t.health.nis_resets <= 2,
            "{} false alarms in 100 windows",
            t.health.nis_resets
        );
        // innovations twice the size the filter expects (NIS x 4): every
        // window is reset
        let before = t.health.nis_resets;
        for _ in 0..10_000 {
            let z = 2.0 * normal();
            t.after_update(z * z);
        }
        assert!(
            t.health.nis_resets - before >= 99,
            "{}",
            t.health.nis_resets - before
        );
        // the cap: a covariance grown past the prior is bounded by it
        for i in 0..N_PARAMS {
            t.ekf.p[i * N_PARAMS + i] *= 10.0;
        }
        t.after_update(1.0);
        assert!(t.ekf.trace() <= t.initial_trace() * (1.0 + 1e-12));
        assert!(t.health.capped > 0);
        // off, the same record is kept and nothing is changed
        cfg.ekf.guard = false;
        let mut t = Tuner::new(&cfg.ekf, &f);
        for i in 0..N_PARAMS {
            t.ekf.p[i * N_PARAMS + i] *= 10.0;
        }
        for _ in 0..1000 {
            t.after_update(9.0);
        }
        assert_eq!(t.health.nis_resets, 0);
        assert_eq!(t.health.nis_mean, 9.0);
        assert!((t.ekf.trace() / t.initial_trace() - 10.0).abs() < 1e-9);
        assert_eq!(t.guard_limit(), None);
    }

    #[test]
    fn projection_repairs_a_broken_system() {
        let cfg = Config::default();
        let f = FuzzySystem::from_config(&cfg.fuzzy);
        let t = Tuner::new(&cfg.ekf, &f);
        let mut th = f.theta;
        th[2] = 3.0; // NL centre beyond Z
        th[3] = -1.0; // negative width
        th[OFF_OUT + 5] = f64::NAN;
        t.project(&mut th);
        let f2 = FuzzySystem { theta: th, ..f };
        for i in 1..N_E {
            assert!(th[3 * i + 2] > th[3 * (i - 1) + 2]);
        }
        assert!(th.iter().all(|v| v.is_finite() && *v != 0.0 || *v == 0.0));
        for k in 0..400 {
            let e = -4.0 + 8.0 * k as f64 / 399.0;
            let (fe, _) = f2.memberships(e, 0.0);
            assert!(fe.iter().any(|m| *m > 0.0), "hole at e = {e}");
        }
    }
}
