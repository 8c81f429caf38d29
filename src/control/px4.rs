//! PX4's multicopter vertical cascade as a baseline height controller
//! (`controller.mode = "px4"`), written from PX4 v1.16 (commit 6ea3539):
//!
//! - `src/modules/mc_pos_control/PositionControl/PositionControl.cpp`: P on
//!   position (MPC_Z_P) to a velocity clamped to MPC_Z_VEL_MAX_UP/DN, PID on
//!   velocity in acceleration units (MPC_Z_VEL_*_ACC, the derivative on the
//!   5 Hz low-passed velocity difference, MPC_VELD_LP), acceleration to
//!   thrust through the hover thrust, T = a Th / g - Th (NED), the thrust
//!   limits MPC_THR_MIN/MAX, conditional integration and the integrator
//!   re-based when the hover thrust changes (`updateHoverThrust`);
//! - `src/modules/mc_hover_thrust_estimator/zero_order_hover_thrust_ekf.cpp`
//!   and `MulticopterHoverThrustEstimator.cpp`: the one-state Kalman filter
//!   on the hover thrust (HTE_*), with its innovation gate, recovery bump,
//!   measurement-noise adaptation and the 2 s validity hysteresis.
//!
//! It runs at 100 Hz, the rate of EKF2's local position that triggers
//! `mc_pos_control`. Signs follow PX4 inside (NED: z and thrust negative
//! up); the interface is in this project's z-up convention.

/// PX4's `CONSTANTS_ONE_G`.
pub const G: f64 = 9.80665;
/// `mc_pos_control`'s rate: one EKF2 local position every 10 ms
/// (EKF2_PREDICT_US = 10000).
pub const RATE_HZ: f64 = 100.0;

/// The vertical MPC_* parameters, PX4 v1.16's defaults
/// (`multicopter_position_control_gain_params.c`, `_limits_params.c`,
/// `multicopter_position_control_params.c`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Params {
    /// MPC_Z_P [1/s]
    pub z_p: f64,
    /// MPC_Z_VEL_P_ACC [1/s]
    pub z_vel_p_acc: f64,
    /// MPC_Z_VEL_I_ACC [1/s^2]
    pub z_vel_i_acc: f64,
    /// MPC_Z_VEL_D_ACC [-]
    pub z_vel_d_acc: f64,
    /// MPC_Z_VEL_MAX_UP [m/s]
    pub z_vel_max_up: f64,
    /// MPC_Z_VEL_MAX_DN [m/s]
    pub z_vel_max_dn: f64,
    /// MPC_THR_MIN (normalized)
    pub thr_min: f64,
    /// MPC_THR_MAX (normalized)
    pub thr_max: f64,
    /// MPC_THR_HOVER (normalized)
    pub thr_hover: f64,
    /// MPC_USE_HTE
    pub use_hte: bool,
    /// MPC_VELD_LP [Hz]
    pub veld_lp_hz: f64,
    /// HTE_HT_NOISE [1/s]
    pub hte_ht_noise: f64,
    /// HTE_ACC_GATE [SD]
    pub hte_acc_gate: f64,
    /// HTE_HT_ERR_INIT
    pub hte_ht_err_init: f64,
    /// HTE_VZ_THR [m/s]
    pub hte_vz_thr: f64,
    /// HTE_THR_RANGE
    pub hte_thr_range: f64,
}

impl Default for Px4Params {
    fn default() -> Self {
        Px4Params {
            z_p: 1.0,
            z_vel_p_acc: 4.0,
            z_vel_i_acc: 2.0,
            z_vel_d_acc: 0.0,
            z_vel_max_up: 3.0,
            z_vel_max_dn: 1.5,
            thr_min: 0.12,
            thr_max: 1.0,
            thr_hover: 0.5,
            use_hte: true,
            veld_lp_hz: 5.0,
            hte_ht_noise: 0.0036,
            hte_acc_gate: 3.0,
            hte_ht_err_init: 0.1,
            hte_vz_thr: 2.0,
            hte_thr_range: 0.2,
        }
    }
}

impl Px4Params {
    /// Every closed-loop pole times `s`: the cascade's characteristic
    /// polynomial (double integrator, P on position, PI on velocity)
    /// s^3 + Kv s^2 + (Kv Kz + Ki) s + Ki Kz keeps its shape when Kz and
    /// Kv scale by `s` and Ki by `s^2`. The limits and the estimator stay.
    pub fn scaled(self, s: f64) -> Self {
        Px4Params {
            z_p: self.z_p * s,
            z_vel_p_acc: self.z_vel_p_acc * s,
            z_vel_i_acc: self.z_vel_i_acc * s * s,
            ..self
        }
    }

    /// The closed loop's slowest pole [rad/s] (the real root of the
    /// characteristic polynomial nearest the origin; Newton from 0).
    pub fn slowest_pole(&self) -> f64 {
        let (kz, kv, ki) = (self.z_p, self.z_vel_p_acc, self.z_vel_i_acc);
        let f = |s: f64| s * s * s + kv * s * s + (kv * kz + ki) * s + ki * kz;
        let df = |s: f64| 3.0 * s * s + 2.0 * kv * s + kv * kz + ki;
        let mut s = 0.0;
        for _ in 0..100 {
            s -= f(s) / df(s);
        }
        -s
    }
}

/// PX4's zero-order hover thrust EKF: state Th, variance P, measurement
/// a_up = g T / Th - g.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverThrustEkf {
    /// hover thrust estimate Th
    pub th: f64,
    /// its variance P
    pub p: f64,
    /// the adapted accelerometer noise variance R [(m/s^2)^2]
    pub r_acc: f64,
    residual_lpf: f64,
    sir_lpf: f64,
    /// process noise q = HTE_HT_NOISE^2
    q: f64,
    gate: f64,
    th_min: f64,
    th_max: f64,
    p_init: f64,
    /// last innovation and test ratio (innov^2 / (gate^2 S))
    pub innov: f64,
    pub test_ratio: f64,
}

impl HoverThrustEkf {
    pub fn new(p: &Px4Params) -> Self {
        let mut e = HoverThrustEkf {
            th: 0.0,
            p: 0.0,
            r_acc: 0.0,
            residual_lpf: 0.0,
            sir_lpf: 0.0,
            q: p.hte_ht_noise * p.hte_ht_noise,
            gate: p.hte_acc_gate,
            th_min: (p.thr_hover - p.hte_thr_range).clamp(0.0, 0.8),
            th_max: (p.thr_hover + p.hte_thr_range).clamp(0.2, 0.9),
            p_init: p.hte_ht_err_init * p.hte_ht_err_init,
            innov: 0.0,
            test_ratio: 0.0,
        };
        e.reset(p.thr_hover);
        e
    }

    /// `reset()`: as PX4 does every cycle while disarmed (the low-pass
    /// states are kept, as in PX4).
    pub fn reset(&mut self, thr_hover: f64) {
        self.th = thr_hover.clamp(0.1, 0.9);
        self.p = self.p_init;
        self.r_acc = 5.0;
    }

    /// `predict(dt)`: random walk, P += q dt^2 (PX4 scales by dt squared).
    pub fn predict(&mut self, dt: f64) {
        self.p += self.q * dt * dt;
    }

    /// `fuseAccZ`: upward acceleration `acc_up` [m/s^2] and upward thrust
    /// `thrust` (normalized, vertical component); `noise_scale` multiplies R
    /// (PX4 squares the speed scale before passing it).
    pub fn fuse(&mut self, acc_up: f64, thrust: f64, noise_scale: f64, dt: f64) {
        if !(acc_up.is_finite() && thrust.is_finite()) {
            return;
        }
        let th = self.th;
        let h = -G * thrust / (th * th);
        let innov = acc_up - (G * thrust / th - G);
        let r = self.r_acc * noise_scale;
        let s = (h * h * self.p + r).max(r);
        let k = self.p * h / s;
        let test_ratio = innov * innov / (self.gate * self.gate * s);
        let mut residual = innov;
        if test_ratio < 1.0 {
            self.th = (th + k * innov).clamp(self.th_min, self.th_max);
            self.p = ((1.0 - k * h) * self.p).clamp(1e-10, 1.0);
            residual = acc_up - (G * thrust / self.th - G);
        } else if self.sir_lpf.abs() > 0.2 {
            // a large, lasting offset: recover faster (bumpStateVariance)
            self.p += 1000.0 * self.q * dt * dt;
        }
        let sir = innov.signum() * test_ratio;
        let a1 = dt / (1.0 + dt);
        self.residual_lpf = (1.0 - a1) * self.residual_lpf + a1 * residual;
        self.sir_lpf = (1.0 - a1) * self.sir_lpf + a1 * sir.clamp(-1.0, 1.0);
        let a2 = dt / (2.0 + dt);
        let e = residual - self.residual_lpf;
        self.r_acc = ((1.0 - a2) * self.r_acc + a2 * (e * e + h * h * self.p)).clamp(1.0, 400.0);
        self.innov = innov;
        self.test_ratio = test_ratio;
    }
}

/// Hysteresis of the estimate's validity: true only after 2 s of valid
/// updates, false at once (`set_hysteresis_time_from(false, 2_s)`).
const HTE_VALID_S: f64 = 2.0;

/// One 100 Hz step's inputs, z up.
#[derive(Debug, Clone, Copy)]
pub struct Px4Input {
    /// position setpoint [m] (None: velocity control)
    pub z_sp: Option<f64>,
    /// velocity and acceleration feed-forward [m/s, m/s^2] (0: none)
    pub v_ff: f64,
    pub a_ff: f64,
    pub z: f64,
    pub vz: f64,
    /// upward kinematic acceleration over the last interval (NaN: none)
    pub acc_up: f64,
    /// upward thrust applied over the last interval (normalized, vertical)
    pub thrust_up: f64,
    /// cos(phi) cos(theta)
    pub tilt: f64,
    /// armed and in air: the estimator runs
    pub in_air: bool,
    pub dt: f64,
}

/// The vertical position and velocity controller with its estimator.
#[derive(Debug, Clone)]
pub struct Px4Vertical {
    pub params: Px4Params,
    pub hte: HoverThrustEkf,
    /// the hover thrust the controller uses
    pub th: f64,
    /// the velocity integrator [m/s^2] (NED)
    pub vel_int: f64,
    /// the estimate is valid (after the hysteresis)
    pub hte_valid: bool,
    valid_for: f64,
    acc_sp: f64,
    vel_dot: f64,
    vz_prev: Option<f64>,
    /// the last collective thrust (normalized, positive up)
    pub collective: f64,
    /// the last velocity setpoint (z up) and whether a limit was hit
    pub vel_sp: f64,
    pub saturated: bool,
}

impl Px4Vertical {
    pub fn new(params: Px4Params) -> Self {
        Px4Vertical {
            params,
            hte: HoverThrustEkf::new(&params),
            th: params.thr_hover.clamp(0.05, 0.9),
            vel_int: 0.0,
            hte_valid: false,
            valid_for: 0.0,
            acc_sp: 0.0,
            vel_dot: 0.0,
            vz_prev: None,
            collective: params.thr_hover,
            vel_sp: 0.0,
            saturated: false,
        }
    }

    /// Back to hover at the configured hover thrust (disarmed, on the
    /// ground): integrator, filters and the estimate reset.
    pub fn reset(&mut self) {
        let p = self.params;
        *self = Px4Vertical {
            hte: self.hte,
            ..Px4Vertical::new(p)
        };
        self.hte.reset(p.thr_hover);
    }

    /// `updateHoverThrust`: the thrust output stays where it was, the
    /// integrator takes the difference.
    fn update_hover_thrust(&mut self, th_new: f64) {
        let prev = self.th;
        self.th = th_new.clamp(0.05, 0.9);
        self.vel_int += (self.acc_sp - G) * prev / self.th + G - self.acc_sp;
    }

    /// One step: the estimator, then the cascade. Returns the collective
    /// thrust (normalized, positive up).
    pub fn step(&mut self, inp: &Px4Input) -> f64 {
        let p = self.params;
        let dt = inp.dt.clamp(0.002, 0.04);
        // NED states
        let (z, vz) = (-inp.z, -inp.vz);
        if inp.in_air {
            self.hte.predict(dt);
            let c = (inp.vz.abs() - p.hte_vz_thr + 1.0).max(1.0);
            let before = self.hte.th;
            self.hte.fuse(inp.acc_up, inp.thrust_up, c * c, dt);
            let mut raw = self.hte.p < 1e-3;
            if !self.hte_valid {
                raw = raw && self.hte.test_ratio < 1.0;
            }
            self.valid_for = if raw { self.valid_for + dt } else { 0.0 };
            self.hte_valid = raw && self.valid_for >= HTE_VALID_S;
            if p.use_hte && self.hte_valid && self.hte.th != before {
                self.update_hover_thrust(self.hte.th);
            }
        } else {
            self.hte.reset(p.thr_hover);
            self.hte_valid = false;
            self.valid_for = 0.0;
            if self.th != p.thr_hover {
                self.th = p.thr_hover.clamp(0.05, 0.9);
            }
        }
        // the velocity derivative: 5 Hz low pass of the difference
        let d = self.vz_prev.map_or(0.0, |v| (vz - v) / dt);
        self.vz_prev = Some(vz);
        let tau = 1.0 / (2.0 * std::f64::consts::PI * p.veld_lp_hz);
        let ts = 1.0 / RATE_HZ;
        self.vel_dot += ts / (tau + ts) * (d - self.vel_dot);
        // _positionControl
        let v_ff = -inp.v_ff;
        let vsp = match inp.z_sp {
            Some(zsp) => v_ff + p.z_p * (-zsp - z),
            None => v_ff,
        }
        .clamp(-p.z_vel_max_up, p.z_vel_max_dn);
        // _velocityControl
        self.vel_int = self.vel_int.clamp(-G, G);
        let e = vsp - vz;
        let acc = -inp.a_ff + p.z_vel_p_acc * e + self.vel_int - p.z_vel_d_acc * self.vel_dot;
        // _accelerationControl: collective, tilt-compensated
        let thr_min = p.thr_min.max(1e-3);
        let thrust_ned = acc * self.th / G - self.th;
        let pre = (thrust_ned / inp.tilt.clamp(0.5, 1.0)).min(-thr_min);
        let frozen = (pre >= -thr_min && e >= 0.0) || (pre <= -p.thr_max && e <= 0.0);
        let thr = pre.max(-p.thr_max);
        if !frozen && e.is_finite() {
            self.vel_int += e * p.z_vel_i_acc * dt;
        }
        self.acc_sp = acc;
        self.vel_sp = -vsp;
        self.saturated = pre >= -thr_min || pre < -p.thr_max;
        self.collective = if thr.is_finite() { -thr } else { self.th };
        self.collective
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point mass whose thrust is `k` times the normalized command
    /// (hover thrust g / k), under PX4's controller at 100 Hz.
    fn fly(
        ctl: &mut Px4Vertical,
        k: f64,
        z_sp: f64,
        secs: f64,
        z: &mut f64,
        vz: &mut f64,
    ) -> Vec<f64> {
        let dt = 1.0 / RATE_HZ;
        let mut thrust = ctl.collective;
        let mut out = Vec::new();
        for _ in 0..(secs * RATE_HZ) as usize {
            let acc = k * thrust - G;
            *vz += acc * dt;
            *z += *vz * dt;
            thrust = ctl.step(&Px4Input {
                z_sp: Some(z_sp),
                v_ff: 0.0,
                a_ff: 0.0,
                z: *z,
                vz: *vz,
                acc_up: acc,
                thrust_up: thrust,
                tilt: 1.0,
                in_air: true,
                dt,
            });
            out.push(*z);
        }
        out
    }

    #[test]
    fn a_step_climbs_at_the_velocity_limit_and_settles_without_error() {
        // the hover thrust exactly known: a 5 m step from hover
        let mut c = Px4Vertical::new(Px4Params {
            use_hte: false,
            ..Px4Params::default()
        });
        let (mut z, mut vz) = (0.0, 0.0);
        let mut top = 0.0f64;
        let mut tr = Vec::new();
        for _ in 0..100 {
            tr.extend(fly(&mut c, G / 0.5, 5.0, 0.02, &mut z, &mut vz));
            top = top.max(vz);
        }
        // climbs at up to MPC_Z_VEL_MAX_UP (the velocity PI tracks it
        // closely), then slows as the position error shrinks (MPC_Z_P)
        assert!(top > 2.9 && top < 3.25, "climb speed {top}");
        let tr2 = fly(&mut c, G / 0.5, 5.0, 10.0, &mut z, &mut vz);
        let peak = tr.iter().chain(&tr2).cloned().fold(f64::MIN, f64::max);
        assert!((z - 5.0).abs() < 0.01, "settled at {z}");
        // the P-PI cascade (Kz = 1, Kv = 4, Ki = 2) is well damped
        assert!(peak < 5.3, "overshoot to {peak}");
    }

    #[test]
    fn a_wrong_hover_thrust_is_learned_and_the_integrator_rebased() {
        // the true hover thrust is 0.6, the parameter says 0.5
        let mut c = Px4Vertical::new(Px4Params::default());
        let (mut z, mut vz) = (0.0, 0.0);
        fly(&mut c, G / 0.6, 0.0, 1.0, &mut z, &mut vz);
        let early = c.hte.th;
        fly(&mut c, G / 0.6, 0.0, 20.0, &mut z, &mut vz);
        assert!(early > 0.55, "moving within a second: {early}");
        assert!((c.hte.th - 0.6).abs() < 0.01, "HTE {}", c.hte.th);
        assert!(c.hte_valid);
        assert!((c.th - c.hte.th).abs() < 1e-9, "the controller uses it");
        // with Th right, the integrator holds only what Th does not
        assert!(c.vel_int.abs() < 0.2, "integrator {}", c.vel_int);
        assert!(z.abs() < 0.02, "height {z}");
    }

    #[test]
    fn the_estimate_converges_with_the_time_constant_its_equations_give() {
        // Measurement noise-free, P shrinks quickly: convergence is set by
        // the gain K H = H^2 P / (H^2 P + R) per 10 ms update. With H = g/Th
        // ~ 20 and R >= 1 the first updates nearly close the gap.
        let p = Px4Params::default();
        let mut e = HoverThrustEkf::new(&p);
        let th_true = 0.55;
        let dt = 0.01;
        let mut n = 0;
        while (e.th - th_true).abs() > 0.005 && n < 1000 {
            e.predict(dt);
            e.fuse(G * 0.5 / th_true - G, 0.5, 1.0, dt);
            n += 1;
        }
        // within 10 % of the step in under 0.5 s
        assert!(n < 50, "{n} updates");
        // the test ratio passed: the estimate moved by fusion, not bumps
        assert!(e.p < 0.01);
    }

    #[test]
    fn scaling_the_gains_scales_the_poles() {
        let p = Px4Params::default();
        // s^3 + 4 s^2 + 6 s + 2: the real root at -0.4563
        assert!(
            (p.slowest_pole() - 0.45631).abs() < 1e-4,
            "{}",
            p.slowest_pole()
        );
        let q = p.scaled(3.0);
        assert!((q.slowest_pole() - 3.0 * p.slowest_pole()).abs() < 1e-9);
        assert_eq!(q.thr_hover, p.thr_hover);
    }

    #[test]
    fn anti_windup_freezes_the_integrator_at_full_thrust() {
        let mut c = Px4Vertical::new(Px4Params {
            use_hte: false,
            ..Px4Params::default()
        });
        // thrust too weak to climb at all (k = g / 1.2 at full command)
        let (mut z, mut vz) = (0.0, 0.0);
        fly(&mut c, G / 1.2, 10.0, 3.0, &mut z, &mut vz);
        assert_eq!(c.collective, 1.0);
        assert_eq!(c.vel_int, 0.0, "frozen while saturated upward");
    }
}
