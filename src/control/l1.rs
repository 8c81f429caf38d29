//! L1 adaptive augmentation of the vertical channel (`controller.mode =
//! "l1"`), a baseline written from Wu, Cheng, Zhao et al., "L1Quad: L1
//! adaptive augmentation of geometric control for agile quadrotors with
//! performance guarantees" (IEEE TCST 33(2), 2025; arXiv:2302.07208) and
//! its Crazyflie port (cfc-ray/L1-Crazyflie, `controller_L1/src/controller_L1.c`):
//!
//! - the baseline: a fixed-gain controller without integral terms (the
//!   port removes Mellinger's; here the project's LQR K0 on height, climb
//!   rate and thrust, its integral gain left out, so the L1 loop is all
//!   that rejects a constant disturbance);
//! - the state predictor on the vertical velocity,
//!   v_hat' = a_model + sigma_hat + A_s (v_hat - v), with a_model the
//!   upward acceleration the commanded thrust gives on the nominal model
//!   (here through the motors' modelled lag, the thrust the mixer's last
//!   command is producing) and A_s = -5 1/s (the port's As_v);
//! - the piecewise-constant adaptation law over the loop period T_s:
//!   sigma_hat = -Phi(T_s)^-1 e^(A_s T_s) (v_hat - v), Phi = A_s^-1 (e^(A_s T_s) - 1);
//! - the compensation u_ad = -C(s) sigma_hat, C a first-order low pass
//!   (the port's force filter w_f1 = 1 rad/s, the cutoff the `l1_best`
//!   sweep scales), added to the baseline's upward acceleration.
//!
//! The law leaves an O(T_s) bias: with the port's Euler predictor a constant
//! disturbance d is estimated as K T_s / (K T_s - A_s T_s) d (K = Phi^-1
//! e^(A_s T_s); 0.990 d at 2 ms), and the baseline's proportional path holds
//! the last 1 % (a few millimetres here), as it does on the Crazyflie.
//!
//! It runs at the port's ATTITUDE_RATE (500 Hz; here every 2 ms). On the
//! ground the ground's reaction would read as a disturbance, so the
//! predictor and the filter stay at rest until the vehicle is in the air
//! (as PX4's hover thrust estimator waits for it).

/// The Crazyflie port's controller rate [Hz] (ATTITUDE_RATE).
pub const RATE_HZ: f64 = 500.0;

/// The parameters, the Crazyflie port's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct L1Params {
    /// A_s of the predictor [1/s] (negative: the prediction error decays)
    pub a_s: f64,
    /// cutoff of C(s) [rad/s]
    pub cutoff_rad_s: f64,
}

impl Default for L1Params {
    fn default() -> Self {
        L1Params {
            a_s: -5.0,
            cutoff_rad_s: 1.0,
        }
    }
}

impl L1Params {
    /// The filter's cutoff times `s` (the `l1_x<s>` rows of a campaign and
    /// `controller.baseline_gain_scale`); the predictor stays.
    pub fn scaled(self, s: f64) -> Self {
        L1Params {
            cutoff_rad_s: self.cutoff_rad_s * s,
            ..self
        }
    }
}

/// The adaptive loop's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct L1Vertical {
    pub params: L1Params,
    /// predicted vertical velocity (up) [m/s]
    pub v_hat: f64,
    /// prediction error v_hat - v [m/s]
    pub v_tilde: f64,
    /// estimated disturbance acceleration (up) [m/s^2]
    pub sigma: f64,
    /// C(s) sigma [m/s^2]
    pub filtered: f64,
    /// the compensation u_ad = -C(s) sigma [m/s^2]
    pub u_ad: f64,
    /// the predictor has been started from a measured velocity
    started: bool,
}

impl L1Vertical {
    pub fn new(params: L1Params) -> Self {
        L1Vertical {
            params,
            v_hat: 0.0,
            v_tilde: 0.0,
            sigma: 0.0,
            filtered: 0.0,
            u_ad: 0.0,
            started: false,
        }
    }

    /// Back to rest (the gains kept): the predictor restarts from the next
    /// measured velocity.
    pub fn reset(&mut self) {
        *self = L1Vertical::new(self.params);
    }

    /// One period `ts`: `vz` the measured (estimated) climb rate, `a_model`
    /// the upward acceleration the thrust applied over the last period gives
    /// on the nominal model (thrust over the design mass, minus g). Returns
    /// u_ad [m/s^2]. Non-finite inputs leave the estimate as it was.
    pub fn step(&mut self, vz: f64, a_model: f64, ts: f64) -> f64 {
        if !(vz.is_finite() && a_model.is_finite() && ts > 0.0) {
            return self.u_ad;
        }
        if !self.started {
            self.v_hat = vz;
            self.v_tilde = 0.0;
            self.started = true;
            return self.u_ad;
        }
        let a_s = self.params.a_s;
        // the predictor, forward Euler over the period with the last
        // estimate and prediction error (the port's v_hat_dot)
        self.v_hat += ts * (a_model + self.sigma + a_s * self.v_tilde);
        self.v_tilde = self.v_hat - vz;
        // the adaptation law: Phi^-1 e^(A_s T) = A_s e^(A_s T) / (e^(A_s T) - 1)
        let e = (a_s * ts).exp();
        let gain = a_s * e / (e - 1.0);
        self.sigma = -gain * self.v_tilde;
        // C(s): first-order low pass, exact for a sigma held over the period
        let keep = (-self.params.cutoff_rad_s * ts).exp();
        self.filtered = keep * self.filtered + (1.0 - keep) * self.sigma;
        self.u_ad = -self.filtered;
        self.u_ad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TS: f64 = 1.0 / RATE_HZ;

    /// A plant v' = a_model + d driven by the compensation alone: the
    /// estimate finds d within a few periods, and the compensation -d
    /// follows with C(s)'s time constant.
    #[test]
    fn the_estimate_finds_a_constant_disturbance_and_the_filter_sets_the_pace() {
        let p = L1Params::default();
        let mut l1 = L1Vertical::new(p);
        let d = -1.96; // a 20 % thrust loss at hover, in m/s^2
        let (mut v, mut t) = (0.0_f64, 0.0);
        let mut at_tau = None;
        // an open plant (nothing holds v): a_model is the baseline's 0
        // plus the compensation applied over the last period
        let mut u = 0.0;
        while t < 6.0 {
            let a_model = u;
            v += TS * (a_model + d);
            u = l1.step(v, a_model, TS);
            t += TS;
            if (10.0 * TS..11.0 * TS).contains(&t) {
                assert!(
                    (l1.sigma - d).abs() < 0.02 * d.abs(),
                    "sigma {} after 10 periods",
                    l1.sigma
                );
            }
            if at_tau.is_none() && t >= 1.0 / p.cutoff_rad_s {
                at_tau = Some(u);
            }
        }
        // C(s) = w / (s + w): 1 - e^-1 of the step at t = 1 / w
        let frac = at_tau.unwrap() / -d;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.03, "{frac}");
        // the law's own steady state: sigma_hat = K T / (K T - A_s T) d
        // (K = Phi^-1 e^(A_s T); with the Euler predictor 0.990 d at 2 ms),
        // an O(T) bias the baseline's proportional path holds
        let e = (p.a_s * TS).exp();
        let kt = p.a_s * e / (e - 1.0) * TS;
        let ratio = kt / (kt - p.a_s * TS);
        assert!((ratio - 0.990).abs() < 0.001, "{ratio}");
        assert!(
            (u + ratio * d).abs() < 0.003 * d.abs(),
            "u_ad {u} after 6 s"
        );
        // the scaled cutoff is faster by its scale
        assert_eq!(p.scaled(4.0).cutoff_rad_s, 4.0);
        assert_eq!(p.scaled(4.0).a_s, p.a_s);
    }

    #[test]
    fn non_finite_input_and_a_reset_leave_it_at_rest() {
        let mut l1 = L1Vertical::new(L1Params::default());
        l1.step(0.0, 0.0, TS);
        l1.step(0.1, 0.0, TS);
        let before = l1;
        assert_eq!(l1.step(f64::NAN, 0.0, TS), before.u_ad);
        assert_eq!(l1.step(0.0, f64::INFINITY, TS), before.u_ad);
        assert_eq!(l1, before);
        l1.reset();
        assert_eq!(l1.u_ad, 0.0);
        assert_eq!(l1.sigma, 0.0);
        // the first step after a reset only starts the predictor
        assert_eq!(l1.step(3.0, 5.0, TS), 0.0);
        assert_eq!(l1.v_hat, 3.0);
    }
}
