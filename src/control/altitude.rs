//! The altitude loop: conventional LQR (Eq. 3, K = K0) or the learning
//! fuzzy-LQR (Eq. 16, K = K0 + T dK with T from Eq. 9 and the EKF tuner),
//! with hover feed-forward and the input constraint |PWM - PWM_hover| <= 0.1.
//!
//! Three mechanisms the paper does not have, each switchable and applied
//! identically to every controller so comparisons stay honest:
//! a rate- and acceleration-limited reference model (prefilter), an
//! actuator-effectiveness observer (accelerometer thrust over modelled
//! thrust, the command divided by the estimate) and conditional-integration
//! anti-windup.

use super::ardupilot::{ArduInput, ArduParams, ArduVertical};
use super::fuzzy::FuzzySystem;
use super::indi::{IndiInput, IndiParams, IndiVertical};
use super::l1::{L1Params, L1Vertical};
use super::lqr::GainSet;
use super::px4::{Px4Input, Px4Params, Px4Vertical};
use super::tuner::Tuner;
use crate::config::{Config, ControllerMode};

/// Critically damped second-order reference model with bandwidth `w`,
/// velocity and acceleration limits: z_m'' = w^2 (r - z_m) - 2 w z_m'.
#[derive(Debug, Clone, Copy)]
pub struct ReferenceModel {
    pub w: f64,
    pub v_up: f64,
    pub v_down: f64,
    pub a_up: f64,
    pub a_down: f64,
    pub z: f64,
    pub v: f64,
    pub a: f64,
}

impl ReferenceModel {
    /// Resets the model to rest at `z`.
    pub fn reset(&mut self, z: f64) {
        self.z = z;
        self.v = 0.0;
        self.a = 0.0;
    }
    /// Advances by `dt` towards `r`, or at climb rate `rate` if given.
    #[inline]
    pub fn step(&mut self, r: f64, rate: Option<f64>, dt: f64) {
        let a = match rate {
            Some(vr) => {
                let vr = vr.clamp(-self.v_down, self.v_up);
                2.0 * self.w * (vr - self.v)
            }
            None => self.w * self.w * (r - self.z) - 2.0 * self.w * self.v,
        };
        self.a = a.clamp(-self.a_down, self.a_up);
        let mut v = (self.v + self.a * dt).clamp(-self.v_down, self.v_up);
        if rate.is_none() {
            // Braking curve: never faster than what the opposite acceleration
            // limit can stop within the remaining distance (no overshoot).
            let d = r - self.z;
            if d > 0.0 && v > 0.0 {
                let vmax = (2.0 * 0.9 * self.a_down * d).sqrt();
                if v > vmax {
                    v = vmax.max(self.v - self.a_down * dt);
                }
            } else if d < 0.0 && v < 0.0 {
                let vmax = (2.0 * 0.9 * self.a_up * -d).sqrt();
                if -v > vmax {
                    v = (-vmax).min(self.v + self.a_up * dt);
                }
            }
            self.a = (v - self.v) / dt;
        }
        self.v = v;
        self.z += self.v * dt;
    }
}

/// Sensor inputs of one altitude step.
#[derive(Debug, Clone, Copy)]
pub struct AltInput {
    /// setpoint r [m]
    pub r: f64,
    /// climb-rate setpoint instead of r [m/s]
    pub rate: Option<f64>,
    pub z: f64,
    pub z_dot: f64,
    /// accelerometer specific force along body z [m/s^2]
    pub specific_force: f64,
    /// cos(phi) cos(theta)
    pub tilt: f64,
    /// PWM applied per motor on the previous step
    pub pwm_applied: [f64; 4],
    /// variance of the height estimate [m^2] (0: exact, the paper's case)
    pub z_var: f64,
    /// `specific_force` is measured (false: the accelerometer failed, and
    /// the motor model's thrust stands in for it)
    pub force_measured: bool,
}

/// What the loop computed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AltOutput {
    /// collective PWM per motor before mixing
    pub pwm: f64,
    /// tuning parameter T of Eq. 16
    pub t: f64,
    /// gain row K in use
    pub k: [f64; 4],
    /// fuzzy inputs e = r - z, e_dot = -z_dot
    pub e: f64,
    pub e_dot: f64,
    /// design state x
    pub x: [f64; 4],
    /// reference model z_m
    pub z_m: f64,
    /// tracking error of the EKF, z_m - z
    pub eps: f64,
    /// effectiveness estimate
    pub eff_hat: f64,
    /// the input limit clipped the command
    pub saturated: bool,
    /// the EKF's cost: eps^2 averaged over the last second (exponential
    /// window, time constant [`COST_TAU_S`]) [m^2]
    pub cost: f64,
    /// `px4`: the hover thrust in use (normalized; 0 for the others)
    pub hover_thrust: f64,
}

/// Time constant of [`AltOutput::cost`] [s].
pub const COST_TAU_S: f64 = 1.0;

/// Switches of [`AltitudeController`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltOptions {
    pub mode: ControllerMode,
    pub learning: bool,
    pub prefilter: bool,
    pub observer: bool,
    pub anti_windup: bool,
}

/// The altitude controller.
#[derive(Debug, Clone)]
pub struct AltitudeController {
    /// the learning EKF's configured measurement noise [m^2]
    r_base: f64,
    /// scale factors on the fuzzy inputs (e, e_dot) before Eq. 4-9
    input_scale: [f64; 2],
    /// e = z_ref - z (the prefiltered reference) instead of r - z
    fuzzy_on_reference: bool,
    /// c of the EKF's effort row c u = 0: sqrt(rho R / Q_11), the LQR's own
    /// exchange rate of feedback thrust u [N] against height error [m],
    /// times sqrt(ekf.effort_weight); 0 turns the row off
    effort_scale: f64,
    pub opts: AltOptions,
    pub gains: GainSet,
    dk: [f64; 4],
    schedule: crate::config::Schedule,
    a_rows: [[f64; 4]; 4],
    b_col: [f64; 4],
    pub fuzzy: FuzzySystem,
    pub tuner: Tuner,
    pub refm: ReferenceModel,
    /// integral state int(z - z_ref) [m s]
    pub integral: f64,
    /// effectiveness estimate and the modelled thrust it compares against
    pub eff_hat: f64,
    f_model: f64,
    w_obs: f64,
    mass: f64,
    g: f64,
    k_motor: f64,
    w_motor: f64,
    pwm_hover: f64,
    limit: f64,
    pwm_min: f64,
    pwm_max: f64,
    dt: f64,
    /// `px4`: PX4's cascade, run every `px4_every` ticks (100 Hz) on the
    /// accelerometer averaged since its last run
    pub px4: Px4Vertical,
    /// PX4's parameters at gain scale 1 (this airframe's MPC_THR_HOVER)
    px4_base: Px4Params,
    px4_every: u32,
    px4_tick: u32,
    px4_acc: (f64, u32),
    /// PWM per unit of PX4's normalized thrust: 1 is the most the input
    /// constraint allows
    px4_pwm_per_thrust: f64,
    /// `indi`: incremental dynamic inversion, run every `indi_every` ticks
    pub indi: IndiVertical,
    /// INDI's parameters at gain scale 1
    indi_base: IndiParams,
    /// `ardupilot`: ArduCopter's loop at 400 Hz (every 2.5 ms of ticks)
    pub ardu: ArduVertical,
    ardu_base: ArduParams,
    /// simulated time since ArduCopter's loop last ran, and its period [s]
    ardu_clock: (f64, f64),
    indi_every: u32,
    /// `l1`: the adaptive loop, run every `l1_every` ticks with the
    /// baseline LQR (K0 without its integral gain)
    pub l1: L1Vertical,
    l1_base: L1Params,
    l1_every: u32,
    /// adaptive LQR: re-solve the gains for the estimated effectiveness
    adaptive: bool,
    /// simulated time since the last re-solve [s]
    since_redesign: f64,
    /// Riccati re-solves the adaptive LQR made
    pub redesigns: u32,
    /// armed and in the air (PX4's hover thrust estimator runs only then)
    pub in_air: bool,
    pub last: AltOutput,
}

impl AltitudeController {
    /// Builds the controller from a validated config and a solved design.
    pub fn new(cfg: &Config, gains: GainSet, opts: AltOptions) -> Self {
        let fuzzy = FuzzySystem::from_config(&cfg.fuzzy);
        let tuner = Tuner::new(&cfg.ekf, &fuzzy);
        let c = &cfg.controller;
        let mut a_rows = [[0.0; 4]; 4];
        let mut b_col = [0.0; 4];
        for i in 0..4 {
            for j in 0..4 {
                a_rows[i][j] = gains.model.a[(i, j)];
            }
            b_col[i] = gains.model.b[(i, 0)];
        }
        let mass = cfg.lqr.design_mass_kg;
        let g = cfg.plant.gravity_m_s2;
        let k_motor = cfg.plant.motor_gain_n;
        let dk = gains.dk();
        let pwm_hover = mass * g / (4.0 * k_motor);
        let indi_every = ((1.0 / (super::indi::RATE_HZ * cfg.plant.dt_s)).round() as u32).max(1);
        let indi_base = IndiParams::paparazzi(
            cfg.plant.motor_bandwidth_rad_s,
            c.max_climb_m_s,
            c.max_descent_m_s,
        );
        let pwm_hi = (pwm_hover + cfg.lqr.input_limit_pwm).min(cfg.plant.pwm_max);
        // MOT_THST_HOVER: the design's hover throttle in PX4's normalization
        let ardu_base = ArduParams::arducopter((pwm_hover / pwm_hi).clamp(0.125, 0.6875));
        // MPC_THR_HOVER set to the airframe's hover thrust, as a PX4
        // airframe file does (x500: 0.60), in that normalization
        let px4_base = Px4Params {
            thr_hover: (pwm_hover / pwm_hi).clamp(0.1, 0.8),
            ..Px4Params::default()
        };
        AltitudeController {
            r_base: cfg.ekf.measurement_noise_m2,
            input_scale: cfg.fuzzy.input_scale,
            fuzzy_on_reference: cfg.fuzzy.error_from == crate::config::ErrorFrom::Reference,
            effort_scale: (cfg.ekf.effort_weight * cfg.lqr.r / cfg.lqr.q_diag[0].max(1e-12)).sqrt(),
            opts,
            dk,
            schedule: cfg.controller.schedule,
            a_rows,
            b_col,
            gains,
            fuzzy,
            tuner,
            refm: ReferenceModel {
                w: cfg.ekf.reference_bandwidth_rad_s,
                v_up: c.max_climb_m_s,
                v_down: c.max_descent_m_s,
                a_up: c.max_accel_up_m_s2,
                a_down: c.max_accel_down_m_s2,
                z: 0.0,
                v: 0.0,
                a: 0.0,
            },
            integral: 0.0,
            eff_hat: 1.0,
            f_model: mass * g,
            w_obs: c.observer_bandwidth_rad_s,
            mass,
            g,
            k_motor,
            w_motor: cfg.plant.motor_bandwidth_rad_s,
            pwm_hover,
            limit: cfg.lqr.input_limit_pwm,
            pwm_min: cfg.plant.pwm_min,
            pwm_max: cfg.plant.pwm_max,
            dt: cfg.plant.dt_s,
            px4: Px4Vertical::new(px4_base.scaled(c.baseline_gain_scale)),
            px4_base,
            px4_every: ((1.0 / (super::px4::RATE_HZ * cfg.plant.dt_s)).round() as u32).max(1),
            px4_tick: 0,
            px4_acc: (0.0, 0),
            px4_pwm_per_thrust: pwm_hi,
            indi: IndiVertical::new(
                indi_base.scaled(c.baseline_gain_scale),
                4.0 * k_motor / mass,
                pwm_hover,
                cfg.plant.dt_s * indi_every as f64,
            ),
            indi_base,
            ardu: ArduVertical::new(ardu_base.scaled(c.baseline_gain_scale), cfg.plant.dt_s),
            ardu_base,
            ardu_clock: (f64::INFINITY, 0.0),
            indi_every,
            l1: L1Vertical::new(L1Params::default().scaled(c.baseline_gain_scale)),
            l1_base: L1Params::default(),
            l1_every: ((1.0 / (super::l1::RATE_HZ * cfg.plant.dt_s)).round() as u32).max(1),
            adaptive: c.adaptive_lqr,
            since_redesign: f64::INFINITY,
            redesigns: 0,
            in_air: true,
            last: AltOutput::default(),
        }
    }

    /// Replaces the gain set (live retuning of Q and R), and the
    /// sensitivity model of the EKF with its design model.
    pub fn set_gains(&mut self, gains: GainSet) {
        self.dk = gains.dk();
        for i in 0..4 {
            for j in 0..4 {
                self.a_rows[i][j] = gains.model.a[(i, j)];
            }
            self.b_col[i] = gains.model.b[(i, 0)];
        }
        self.gains = gains;
    }

    /// Relative change of the effectiveness estimate that re-solves the
    /// adaptive LQR's gains, and the least time between two re-solves [s].
    pub const REDESIGN_STEP: f64 = 0.02;
    pub const REDESIGN_EVERY_S: f64 = 0.1;

    /// The adaptive LQR: when the effectiveness estimate has moved more
    /// than [`Self::REDESIGN_STEP`] from the one the gains were designed
    /// for, the three Riccati equations are solved again for the model
    /// with that input gain (B = [0, 0, 4 w eta, 0]'). A failed solve keeps
    /// the gains in use.
    fn adapt_gains(&mut self) {
        self.since_redesign += self.dt;
        let eta = self.eff_hat;
        let spec = self.gains.spec;
        if self.gains.frozen
            || self.since_redesign < Self::REDESIGN_EVERY_S
            || !eta.is_finite()
            || (eta / spec.eta - 1.0).abs() <= Self::REDESIGN_STEP
        {
            return;
        }
        self.since_redesign = 0.0;
        if let Ok(g) = (crate::control::lqr::DesignSpec { eta, ..spec }).solve() {
            self.set_gains(g);
            self.redesigns += 1;
        }
    }

    /// The baselines (`px4`, `indi`) with every closed-loop pole times `s`
    /// of their shipped gains (`controller.baseline_gain_scale`); their
    /// state starts afresh.
    pub fn set_baseline_gain_scale(&mut self, s: f64) {
        self.px4 = Px4Vertical::new(self.px4_base.scaled(s));
        let mut i = self.indi;
        i.params = self.indi_base.scaled(s);
        i.reset();
        self.indi = i;
        self.ardu = ArduVertical::new(self.ardu_base.scaled(s), self.dt);
        self.l1 = L1Vertical::new(self.l1_base.scaled(s));
    }

    /// The baselines' states back to rest at hover (their gains kept).
    pub fn reset_baselines(&mut self) {
        self.px4.reset();
        self.indi.reset();
        self.l1.reset();
        self.ardu = ArduVertical::new(self.ardu.params, self.dt);
        self.ardu_clock = (f64::INFINITY, 0.0);
        self.px4_tick = 0;
        self.px4_acc = (0.0, 0);
    }

    /// Nominal hover PWM m g / (4 K_motor) of the design mass.
    pub fn pwm_hover(&self) -> f64 {
        self.pwm_hover
    }

    /// Allowed collective PWM range: |PWM - PWM_hover| <= limit, inside [min, max].
    /// PWM for PX4's normalized thrust `t` (1 is the most the input
    /// constraint allows, the scale of MPC_THR_HOVER); NaN gives none.
    pub fn thrust_pwm(&self, t: f64) -> f64 {
        if t.is_finite() {
            t.clamp(0.0, 1.0) * self.px4_pwm_per_thrust
        } else {
            0.0
        }
    }

    pub fn pwm_bounds(&self) -> (f64, f64) {
        (
            (self.pwm_hover - self.limit).max(self.pwm_min),
            (self.pwm_hover + self.limit).min(self.pwm_max),
        )
    }

    /// Resets the loop to hover at `z` (reference model, integrator,
    /// sensitivity, observer); the learned MFs are kept.
    pub fn reset(&mut self, z: f64) {
        self.refm.reset(z);
        self.integral = 0.0;
        self.tuner.sens = [0.0; 4];
        self.eff_hat = 1.0;
        self.f_model = self.mass * self.g;
        self.px4.reset();
        self.indi.reset();
        self.l1.reset();
        self.ardu = ArduVertical::new(self.ardu.params, self.dt);
        self.ardu_clock = (f64::INFINITY, 0.0);
        self.px4_tick = 0;
        self.px4_acc = (0.0, 0);
        self.last = AltOutput::default();
    }

    /// The gain at fuzzy output `t` and its derivative dK/dT (Eq. 16 in the
    /// configured reading).
    pub fn scheduled_gain(&self, t: f64) -> ([f64; 4], [f64; 4]) {
        let g = &self.gains;
        let mut k = g.k0;
        let mut dkdt = self.dk;
        match self.schedule {
            crate::config::Schedule::Paper => {
                for i in 0..4 {
                    k[i] += t * self.dk[i];
                }
            }
            crate::config::Schedule::Symmetric => {
                let y = 2.0 * t - 1.0;
                for i in 0..4 {
                    let span = if y >= 0.0 {
                        g.kmax[i] - g.k0[i]
                    } else {
                        g.k0[i] - g.kmin[i]
                    };
                    k[i] += y * span;
                    dkdt[i] = 2.0 * span;
                }
            }
        }
        (k, dkdt)
    }

    /// Fills `last` with the T and K the first step at (r, z) will use, so a
    /// trace's first sample is not a placeholder.
    pub fn prime(&mut self, r: f64, z: f64) {
        let t = match self.opts.mode {
            ControllerMode::FuzzyLqr => self.fuzzy.output((r - z) * self.input_scale[0], 0.0).t,
            _ => 0.0,
        };
        let k = match self.opts.mode {
            ControllerMode::Lqr => self.gains.k0,
            ControllerMode::FuzzyLqr => self.scheduled_gain(t).0,
            ControllerMode::L1 => self.l1_gain(),
            _ => [0.0; 4],
        };
        self.last = AltOutput {
            pwm: self.pwm_hover,
            t,
            k,
            e: r - z,
            z_m: self.refm.z,
            eff_hat: 1.0,
            ..AltOutput::default()
        };
    }

    /// Anti-windup of the reference: a setpoint that turns back past the
    /// vehicle while the reference leads it the other way by more than
    /// half a metre (a reference that ran ahead of a vehicle that could not
    /// follow: a weak motor, a full climb) rebases the reference onto the
    /// vehicle, so the loop brakes from where the vehicle is. Without it a
    /// ceiling lowered under a weakened, climbing vehicle met a command held
    /// at full thrust, and it climbed on.
    fn rebase_reversed_reference(&mut self, inp: &AltInput) {
        let m = &mut self.refm;
        let (lead, ask) = (m.z - inp.z, inp.r - inp.z);
        if lead.abs() > 0.5 && lead * ask < 0.0 && inp.z.is_finite() && inp.z_dot.is_finite() {
            m.z = inp.z;
            m.v = inp.z_dot.clamp(-m.v_down, m.v_up);
            m.a = 0.0;
        }
    }

    /// One control step of `dt`.
    pub fn step(&mut self, inp: &AltInput) -> AltOutput {
        let dt = self.dt;
        // Effectiveness observer: measured thrust (accelerometer times
        // design mass) over the thrust the nominal motor model predicts.
        let pwm_sum: f64 = inp.pwm_applied.iter().sum();
        self.f_model += dt * self.w_motor * (self.k_motor * pwm_sum - self.f_model);
        let f_meas = if inp.force_measured {
            self.mass * inp.specific_force
        } else {
            self.f_model * self.eff_hat
        };
        if inp.force_measured && self.opts.observer && self.f_model > 0.2 * self.mass * self.g {
            let ratio = (f_meas / self.f_model).clamp(0.2, 2.0);
            self.eff_hat += dt * self.w_obs * (ratio - self.eff_hat);
            self.eff_hat = self.eff_hat.clamp(0.2, 2.0);
        }

        self.refm.step(inp.r, inp.rate, dt);
        if self.opts.anti_windup && inp.rate.is_none() {
            self.rebase_reversed_reference(inp);
        }
        let adaptive = self.adaptive
            && self.opts.observer
            && matches!(
                self.opts.mode,
                ControllerMode::Lqr | ControllerMode::FuzzyLqr
            );
        if adaptive {
            self.adapt_gains();
        }
        let (z_ref, v_ref, a_ref) = if self.opts.prefilter || inp.rate.is_some() {
            (self.refm.z, self.refm.v, self.refm.a)
        } else {
            (inp.r, 0.0, 0.0)
        };
        match self.opts.mode {
            ControllerMode::Px4 => return self.step_px4(inp, z_ref, v_ref, a_ref),
            ControllerMode::Indi => return self.step_indi(inp, z_ref, v_ref, a_ref),
            ControllerMode::Ardupilot => return self.step_ardupilot(inp, z_ref, v_ref, a_ref),
            ControllerMode::L1 => return self.step_l1(inp, f_meas, z_ref, v_ref, a_ref),
            _ => {}
        }
        // the fuzzy error: from the setpoint (the paper), or from the
        // prefiltered reference the loop tracks (always in rate mode)
        let r_fuzzy = if inp.rate.is_some() || self.fuzzy_on_reference {
            z_ref
        } else {
            inp.r
        };
        let e = r_fuzzy - inp.z;
        let e_dot = -inp.z_dot;
        // the fuzzy inputs, scaled to the operating region
        let (es, eds) = (e * self.input_scale[0], e_dot * self.input_scale[1]);
        let t = match self.opts.mode {
            ControllerMode::FuzzyLqr => self.fuzzy.output(es, eds).t,
            _ => 0.0,
        };
        let (k, dkdt) = match self.opts.mode {
            ControllerMode::FuzzyLqr => self.scheduled_gain(t),
            _ => (self.gains.k0, self.dk),
        };
        let f_ff = self.mass * (self.g + a_ref);
        let x = [
            inp.z - z_ref,
            inp.z_dot - v_ref,
            f_meas - f_ff,
            self.integral,
        ];
        let u: f64 = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3]);
        let tilt = inp.tilt.clamp(0.5, 1.0);
        let eff = if self.opts.observer {
            self.eff_hat
        } else {
            1.0
        };
        // the adaptive design's u is already for the plant's input gain:
        // only the feed-forward is divided by the estimate
        let raw = if adaptive {
            (f_ff / (4.0 * tilt * eff) + u) / self.k_motor
        } else {
            (f_ff / (4.0 * tilt) + u) / (self.k_motor * eff)
        };
        let (lo, hi) = self.pwm_bounds();
        let raw = if raw.is_finite() { raw } else { self.pwm_hover };
        let pwm = raw.clamp(lo, hi);
        let sat_hi = raw > hi;
        let sat_lo = raw < lo;
        // Integral of (z - z_ref); with anti-windup, frozen while the limit
        // is active in the direction the integration would push.
        let err = x[0];
        let winding = (sat_hi && err < 0.0) || (sat_lo && err > 0.0);
        if !(self.opts.anti_windup && winding) {
            self.integral += err * dt;
        }
        let eps = self.refm.z - inp.z;
        if self.opts.mode == ControllerMode::FuzzyLqr && self.opts.learning {
            self.tuner
                .propagate_sensitivity(&self.a_rows, &self.b_col, &k, &dkdt, &x, dt);
            // the innovation is measured on the estimated height: its noise
            // is at least the estimate's, so the EKF does not learn from it
            self.tuner.ekf.r = self.r_base.max(inp.z_var);
            let effort = (self.effort_scale > 0.0).then(|| {
                let du_dt = -(0..4).map(|i| dkdt[i] * x[i]).sum::<f64>();
                (self.effort_scale * u, self.effort_scale * du_dt)
            });
            self.tuner
                .learn_with_effort(&mut self.fuzzy, es, eds, eps, effort);
        }
        self.last = AltOutput {
            pwm,
            t,
            k,
            e,
            e_dot,
            x,
            z_m: self.refm.z,
            eps,
            eff_hat: eff,
            saturated: sat_hi || sat_lo,
            cost: self.last.cost + (dt / COST_TAU_S).min(1.0) * (eps * eps - self.last.cost),
            hover_thrust: 0.0,
        };
        self.last
    }

    /// Adds the upward acceleration the accelerometer measures this tick
    /// to the mean a baseline reads at its next run.
    fn gather_accel(&mut self, inp: &AltInput) {
        if inp.force_measured && inp.specific_force.is_finite() {
            self.px4_acc.0 += inp.specific_force * inp.tilt - self.g;
            self.px4_acc.1 += 1;
        }
    }

    /// The mean upward acceleration since the last call (NaN: no sample).
    fn take_accel(&mut self) -> f64 {
        let (sum, n) = std::mem::replace(&mut self.px4_acc, (0.0, 0));
        if n > 0 {
            sum / n as f64
        } else {
            f64::NAN
        }
    }

    /// Holds a baseline's command `raw` (not finite: hover) inside the
    /// input constraint until its next run; saturated when the constraint
    /// or the baseline's own limit (`own_limit`) bites.
    fn hold_command(&mut self, raw: f64, own_limit: bool) {
        let (lo, hi) = self.pwm_bounds();
        let raw = if raw.is_finite() { raw } else { self.pwm_hover };
        self.last.pwm = raw.clamp(lo, hi);
        self.last.saturated = raw > hi || raw < lo || own_limit;
    }

    /// A baseline step's output: the held command, its internal state `x`
    /// and the hover thrust it holds (0: none).
    fn baseline_output(&mut self, inp: &AltInput, x: [f64; 4], hover_thrust: f64) -> AltOutput {
        let eps = self.refm.z - inp.z;
        self.last = AltOutput {
            pwm: self.last.pwm,
            t: 0.0,
            k: [0.0; 4],
            e: inp.r - inp.z,
            e_dot: -inp.z_dot,
            x,
            z_m: self.refm.z,
            eps,
            eff_hat: 1.0,
            saturated: self.last.saturated,
            cost: self.last.cost + (self.dt / COST_TAU_S).min(1.0) * (eps * eps - self.last.cost),
            hover_thrust,
        };
        self.last
    }

    /// The `ardupilot` step: ArduCopter's loop every 2.5 ms of simulated
    /// time (every 2 or 3 ticks, its measured dt), the INS accelerometer
    /// filter every tick, the motors' filtered throttle held between loops.
    fn step_ardupilot(&mut self, inp: &AltInput, z_ref: f64, v_ref: f64, a_ref: f64) -> AltOutput {
        let dt = self.dt;
        let acc = if inp.force_measured && inp.specific_force.is_finite() {
            self.ardu.ins.update(inp.specific_force * inp.tilt - self.g)
        } else {
            self.ardu.ins.output()
        };
        let period = 1.0 / super::ardupilot::RATE_HZ;
        self.ardu_clock.0 += dt;
        if self.ardu_clock.0 >= period - 1e-9 {
            let elapsed = if self.ardu_clock.0.is_finite() {
                self.ardu_clock.0
            } else {
                period
            };
            self.ardu_clock.0 = 0.0;
            let filtered = self.opts.prefilter || inp.rate.is_some();
            let thr = self.ardu.step(&ArduInput {
                z_des: z_ref,
                v_des: if filtered { v_ref } else { 0.0 },
                a_des: if filtered { a_ref } else { 0.0 },
                z: inp.z,
                vz: inp.z_dot,
                acc_up: acc,
                tilt: inp.tilt,
                in_air: self.in_air,
                dt: elapsed,
            });
            self.hold_command(thr * self.px4_pwm_per_thrust, self.ardu.limit_upper);
        }
        let x = [
            inp.z - z_ref,
            inp.z_dot - self.ardu.vel_target,
            self.ardu.accel_target - acc,
            self.ardu.acc_i,
        ];
        self.baseline_output(inp, x, self.ardu.hover)
    }

    /// The `indi` step: the inversion at Paparazzi's rate on the same
    /// estimate and setpoint (feed-forward as for `px4`), the command held
    /// between runs and limited by the input constraint as every other's.
    fn step_indi(&mut self, inp: &AltInput, z_ref: f64, v_ref: f64, a_ref: f64) -> AltOutput {
        self.gather_accel(inp);
        let due = self.px4_tick.is_multiple_of(self.indi_every);
        self.px4_tick = self.px4_tick.wrapping_add(1);
        if due {
            let acc_up = self.take_accel();
            let applied = inp.pwm_applied.iter().sum::<f64>() / 4.0;
            let filtered = self.opts.prefilter || inp.rate.is_some();
            let raw = self.indi.step(
                &IndiInput {
                    z_sp: z_ref,
                    v_ff: if filtered { v_ref } else { 0.0 },
                    a_ff: if filtered { a_ref } else { 0.0 },
                    z: inp.z,
                    vz: inp.z_dot,
                    acc_up,
                    tilt: inp.tilt,
                },
                applied,
            );
            self.hold_command(raw, self.indi.saturated);
        }
        let x = [
            inp.z - z_ref,
            inp.z_dot - self.indi.vel_sp,
            self.indi.accel_sp - self.indi.acc_filt.output(),
            0.0,
        ];
        self.baseline_output(inp, x, 0.0)
    }

    /// The `l1` baseline's gain: K0 with its integral gain left out (the
    /// L1 loop takes the integrator's place, as L1Quad's baseline has none).
    pub fn l1_gain(&self) -> [f64; 4] {
        let mut k = self.gains.k0;
        k[3] = 0.0;
        k
    }

    /// The `l1` step at the Crazyflie port's rate: the baseline LQR on the
    /// design state (height, climb rate and thrust against the same
    /// feed-forward as the LQR's), plus the L1 compensation u_ad as an
    /// acceleration on the design mass. The predictor reads the thrust the
    /// motors' model gives for what was applied (so a command the input
    /// constraint clipped is not mistaken for a disturbance).
    fn step_l1(
        &mut self,
        inp: &AltInput,
        f_meas: f64,
        z_ref: f64,
        v_ref: f64,
        a_ref: f64,
    ) -> AltOutput {
        let tilt = inp.tilt.clamp(0.5, 1.0);
        let due = self.px4_tick.is_multiple_of(self.l1_every);
        self.px4_tick = self.px4_tick.wrapping_add(1);
        let k = self.l1_gain();
        let f_ff = self.mass * (self.g + a_ref);
        let x = [inp.z - z_ref, inp.z_dot - v_ref, f_meas - f_ff, 0.0];
        if due {
            let ts = self.dt * self.l1_every as f64;
            if self.in_air {
                let a_model = self.f_model * inp.tilt / self.mass - self.g;
                self.l1.step(inp.z_dot, a_model, ts);
            } else {
                self.l1.reset();
            }
            let u: f64 = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2]);
            let f_ad = self.mass * self.l1.u_ad / 4.0;
            let raw = (f_ff / (4.0 * tilt) + u + f_ad / tilt) / self.k_motor;
            self.hold_command(raw, false);
        }
        let mut out = self.baseline_output(inp, [x[0], x[1], self.l1.sigma, self.l1.u_ad], 0.0);
        out.k = k;
        self.last = out;
        out
    }

    /// The `px4` step: PX4's cascade at its own rate on the same estimate
    /// and setpoint, its collective held between runs. The setpoint is the
    /// raw one, or with `prefilter` (and in rate mode) the reference
    /// model's position, velocity and acceleration as feed-forward, as
    /// PX4's trajectory generator passes them. PX4's thrust limits sit
    /// inside the input constraint, which the mixer applies to every
    /// controller alike.
    fn step_px4(&mut self, inp: &AltInput, z_ref: f64, v_ref: f64, a_ref: f64) -> AltOutput {
        let dt = self.dt;
        self.gather_accel(inp);
        let due = self.px4_tick.is_multiple_of(self.px4_every);
        self.px4_tick = self.px4_tick.wrapping_add(1);
        if due {
            let acc_up = self.take_accel();
            let applied = inp.pwm_applied.iter().sum::<f64>() / 4.0;
            let filtered = self.opts.prefilter || inp.rate.is_some();
            let thr = self.px4.step(&Px4Input {
                z_sp: Some(z_ref),
                v_ff: if filtered { v_ref } else { 0.0 },
                a_ff: if filtered { a_ref } else { 0.0 },
                z: inp.z,
                vz: inp.z_dot,
                acc_up,
                thrust_up: applied / self.px4_pwm_per_thrust * inp.tilt,
                tilt: inp.tilt,
                in_air: self.in_air,
                dt: dt * self.px4_every as f64,
            });
            self.hold_command(thr * self.px4_pwm_per_thrust, self.px4.saturated);
        }
        let x = [
            inp.z - z_ref,
            inp.z_dot - self.px4.vel_sp,
            0.0,
            self.px4.vel_int,
        ];
        self.baseline_output(inp, x, self.px4.th)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Schedule};

    fn controller(schedule: Schedule) -> AltitudeController {
        let mut cfg = Config::default();
        cfg.controller.schedule = schedule;
        let gains = crate::autopilot::gains_from_config(&cfg).unwrap();
        let opts = crate::sim::vehicle::options_from_config(&cfg);
        AltitudeController::new(&cfg, gains, opts)
    }

    fn close(a: [f64; 4], b: [f64; 4]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * (1.0 + y.abs()))
    }

    #[test]
    fn the_adaptive_lqr_re_solves_for_the_estimated_input_gain() {
        let mut cfg = Config::default();
        cfg.controller.adaptive_lqr = true;
        let mut c = controller(Schedule::Paper);
        c.adaptive = true;
        let k_nominal = c.gains.k0;
        // within 2 %: nothing is solved
        c.eff_hat = 0.99;
        c.adapt_gains();
        assert_eq!(c.redesigns, 0);
        // a 20 % loss: solved for B x 0.8
        c.eff_hat = 0.8;
        c.adapt_gains();
        assert_eq!(c.redesigns, 1);
        assert!((c.gains.spec.eta - 0.8).abs() < 1e-12);
        assert!((c.b_col[2] - 0.8 * 4.0 * cfg.plant.motor_bandwidth_rad_s).abs() < 1e-9);
        // the solution is the LQR of the weakened plant: stabilising there,
        // different from K0, and less than K0 / 0.8 (a unit of command buys
        // less, so the optimum spends a little less than inverting it)
        let m = &c.gains.model;
        let k = nalgebra::DMatrix::from_row_slice(1, 4, &c.gains.k0);
        let poles = crate::control::lqr::closed_loop_poles(&m.a, &m.b, &k);
        assert!(poles.iter().all(|p| p.0 < 0.0), "{poles:?}");
        assert!(
            c.gains.k0[0] > k_nominal[0] && c.gains.k0[0] < k_nominal[0] / 0.8,
            "{:?} vs {k_nominal:?}",
            c.gains.k0
        );
        // at most every 0.1 s of simulated time
        c.eff_hat = 0.6;
        c.adapt_gains();
        assert_eq!(c.redesigns, 1);
        for _ in 0..(0.1 / c.dt).ceil() as usize {
            c.adapt_gains();
        }
        assert_eq!(c.redesigns, 2);
        // a held gain (fuzzy_lqr_t1) is left as it is
        c.gains.frozen = true;
        c.eff_hat = 0.9;
        for _ in 0..200 {
            c.adapt_gains();
        }
        assert_eq!(c.redesigns, 2);
    }

    #[test]
    fn both_readings_of_eq16_give_their_end_points_and_slopes() {
        let c = controller(Schedule::Paper);
        let g = c.gains.clone();
        let dk = g.dk();
        assert!(close(c.scheduled_gain(0.0).0, g.k0));
        let k1: [f64; 4] = std::array::from_fn(|i| g.k0[i] + dk[i]);
        assert!(close(c.scheduled_gain(1.0).0, k1));
        assert!(close(c.scheduled_gain(0.3).1, dk));
        let c = controller(Schedule::Symmetric);
        assert!(close(c.scheduled_gain(0.0).0, g.kmin));
        assert!(close(c.scheduled_gain(0.5).0, g.k0));
        assert!(close(c.scheduled_gain(1.0).0, g.kmax));
        // dK/dT against a finite difference on either side of T = 1/2
        for t in [0.2, 0.8] {
            let h = 1e-6;
            let (a, b) = (c.scheduled_gain(t + h).0, c.scheduled_gain(t - h).0);
            let fd: [f64; 4] = std::array::from_fn(|i| (a[i] - b[i]) / (2.0 * h));
            let d = c.scheduled_gain(t).1;
            assert!(
                fd.iter()
                    .zip(d)
                    .all(|(x, y)| (x - y).abs() < 1e-5 * (1.0 + y.abs())),
                "{fd:?} vs {d:?}"
            );
        }
        // the symmetric reading never leaves [Kmin, Kmax]
        for k in 0..=20 {
            let kk = c.scheduled_gain(k as f64 / 20.0).0;
            for i in 0..4 {
                let (lo, hi) = (g.kmin[i].min(g.kmax[i]), g.kmin[i].max(g.kmax[i]));
                assert!(kk[i] >= lo - 1e-9 && kk[i] <= hi + 1e-9);
            }
        }
    }
}
