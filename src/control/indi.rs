//! Incremental nonlinear dynamic inversion of the vertical acceleration
//! (`controller.mode = "indi"`), a baseline written from Smeur, de Croon
//! and Chu, "Cascaded incremental nonlinear dynamic inversion for MAV
//! disturbance rejection" (Control Engineering Practice 73, 2018) and
//! Paparazzi's implementation of it
//! (`sw/airborne/firmwares/rotorcraft/guidance/guidance_indi.c`):
//!
//! - the outer loops: v_sp = K_pos (z_sp - z), a_sp = K_speed (v_sp - v)
//!   (Paparazzi's defaults GUIDANCE_INDI_POS_GAIN 0.5, SPEED_GAIN 1.8);
//! - the inner loop: the thrust that produced the measured acceleration,
//!   plus the increment that makes up the difference:
//!   T = T_f + (a_sp - a_f) / G, with a_f the measured acceleration and T_f
//!   the thrust, both through the same second-order Butterworth low pass
//!   (GUIDANCE_INDI_FILTER_CUTOFF 3 Hz) so they stay in step, T_f taken from
//!   a first-order actuator model of the command (the motors' bandwidth),
//!   and the increment's acceleration bounded to +-9 m/s^2 as Paparazzi
//!   bounds it;
//! - no integrator: the increment is taken from the thrust actually
//!   delivered, so a lost fraction of thrust shows as an acceleration error
//!   and is made up until the measured acceleration equals the commanded
//!   one. A wrong effectiveness G only changes how fast (the loop gain),
//!   not where it settles.
//!
//! It runs at Paparazzi's PERIODIC_FREQUENCY (512 Hz; here every 2 ms).

/// Paparazzi's rotorcraft loop rate [Hz] (PERIODIC_FREQUENCY 512), as
/// near as this plant's 1 kHz tick allows: every second tick.
pub const RATE_HZ: f64 = 500.0;

/// The parameters, Paparazzi's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndiParams {
    /// GUIDANCE_INDI_POS_GAIN [1/s]
    pub pos_gain: f64,
    /// GUIDANCE_INDI_SPEED_GAIN [1/s]
    pub speed_gain: f64,
    /// GUIDANCE_INDI_FILTER_CUTOFF [Hz]
    pub filter_cutoff_hz: f64,
    /// the bound of the increment's acceleration [m/s^2]
    pub max_accel_diff: f64,
    /// the actuator model's bandwidth [rad/s] (GUIDANCE_INDI_THRUST_DYNAMICS_FREQ)
    pub thrust_dynamics_rad_s: f64,
    /// climb and descent speed limits [m/s]
    pub max_climb: f64,
    pub max_descent: f64,
}

impl IndiParams {
    /// Paparazzi's gains and filter with this airframe's motor bandwidth and
    /// speed limits.
    pub fn paparazzi(motor_bandwidth_rad_s: f64, max_climb: f64, max_descent: f64) -> Self {
        IndiParams {
            pos_gain: 0.5,
            speed_gain: 1.8,
            filter_cutoff_hz: 3.0,
            max_accel_diff: 9.0,
            thrust_dynamics_rad_s: motor_bandwidth_rad_s,
            max_climb,
            max_descent,
        }
    }
}

impl IndiParams {
    /// Both outer-loop poles (s^2 + Ks s + Ks Kp = 0, the inner loop taken
    /// as exact) times `s`: both gains times `s`. The filter and the
    /// limits stay.
    pub fn scaled(self, s: f64) -> Self {
        IndiParams {
            pos_gain: self.pos_gain * s,
            speed_gain: self.speed_gain * s,
            ..self
        }
    }
}

/// Paparazzi's second-order Butterworth low pass (bilinear transform),
/// `init_butterworth_2_low_pass(tau, sample_time, value)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Butterworth2 {
    pub fn new(cutoff_hz: f64, dt: f64, value: f64) -> Self {
        // prewarped bilinear transform of w^2 / (s^2 + sqrt(2) w s + w^2)
        let k = (std::f64::consts::PI * cutoff_hz * dt).tan();
        let k2 = k * k;
        let s2 = std::f64::consts::SQRT_2;
        let d = 1.0 + s2 * k + k2;
        Butterworth2 {
            b: [k2 / d, 2.0 * k2 / d, k2 / d],
            a: [2.0 * (k2 - 1.0) / d, (1.0 - s2 * k + k2) / d],
            x: [value; 2],
            y: [value; 2],
        }
    }

    /// Filters one sample; returns the output.
    pub fn update(&mut self, u: f64) -> f64 {
        let y = self.b[0] * u + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [u, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }

    pub fn output(&self) -> f64 {
        self.y[0]
    }
}

/// One step's inputs, z up.
#[derive(Debug, Clone, Copy)]
pub struct IndiInput {
    pub z_sp: f64,
    /// velocity and acceleration feed-forward (0: none)
    pub v_ff: f64,
    pub a_ff: f64,
    pub z: f64,
    pub vz: f64,
    /// measured upward kinematic acceleration [m/s^2] (NaN: none)
    pub acc_up: f64,
    /// cos(phi) cos(theta)
    pub tilt: f64,
}

/// The INDI vertical controller. Thrust is in the plant's per-motor
/// command units; `g_eff` is the modelled upward acceleration per unit of
/// command (4 K_motor / m).
#[derive(Debug, Clone, Copy)]
pub struct IndiVertical {
    pub params: IndiParams,
    g_eff: f64,
    dt: f64,
    thrust_dyn: f64,
    /// the actuator model's thrust, and both filters
    pub thrust_act: f64,
    pub acc_filt: Butterworth2,
    pub thrust_filt: Butterworth2,
    /// the last command and accelerations (for telemetry)
    pub thrust_cmd: f64,
    pub accel_sp: f64,
    pub vel_sp: f64,
    /// the increment's acceleration was bounded
    pub saturated: bool,
    hover: f64,
}

impl IndiVertical {
    /// At hover command `hover`, stepping every `dt`.
    pub fn new(params: IndiParams, g_eff: f64, hover: f64, dt: f64) -> Self {
        let mut c = IndiVertical {
            params,
            g_eff,
            dt,
            thrust_dyn: 1.0 - (-params.thrust_dynamics_rad_s * dt).exp(),
            thrust_act: hover,
            acc_filt: Butterworth2::new(params.filter_cutoff_hz, dt, 0.0),
            thrust_filt: Butterworth2::new(params.filter_cutoff_hz, dt, hover),
            thrust_cmd: hover,
            accel_sp: 0.0,
            vel_sp: 0.0,
            saturated: false,
            hover,
        };
        c.reset();
        c
    }

    /// `guidance_indi_enter`: the filters start at hover and rest.
    pub fn reset(&mut self) {
        let (p, h) = (self.params, self.hover);
        self.thrust_act = h;
        self.thrust_cmd = h;
        self.acc_filt = Butterworth2::new(p.filter_cutoff_hz, self.dt, 0.0);
        self.thrust_filt = Butterworth2::new(p.filter_cutoff_hz, self.dt, h);
        self.accel_sp = 0.0;
        self.vel_sp = 0.0;
        self.saturated = false;
    }

    /// One step; `applied` is the command the motors got since the last
    /// one (after every limit). Returns the new command, before limits.
    pub fn step(&mut self, inp: &IndiInput, applied: f64) -> f64 {
        let p = self.params;
        // the actuator model follows what was sent, then both filters
        self.thrust_act += self.thrust_dyn * (applied - self.thrust_act);
        let t_f = self.thrust_filt.update(self.thrust_act);
        let a_f = if inp.acc_up.is_finite() {
            self.acc_filt.update(inp.acc_up)
        } else {
            self.acc_filt.output()
        };
        self.vel_sp =
            (inp.v_ff + p.pos_gain * (inp.z_sp - inp.z)).clamp(-p.max_descent, p.max_climb);
        self.accel_sp = inp.a_ff + p.speed_gain * (self.vel_sp - inp.vz);
        let raw = self.accel_sp - a_f;
        let diff = raw.clamp(-p.max_accel_diff, p.max_accel_diff);
        self.saturated = diff != raw;
        let g = self.g_eff * inp.tilt.clamp(0.5, 1.0);
        let cmd = t_f + diff / g;
        self.thrust_cmd = if cmd.is_finite() { cmd } else { self.hover };
        self.thrust_cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point mass with a first-order motor (15 rad/s) whose thrust is
    /// `eff` times the modelled one, under INDI at 500 Hz; returns (z, the
    /// last acceleration error against the setpoint).
    fn fly(eff: f64, secs: f64, z_sp: f64) -> (f64, f64, f64) {
        let (g, m, k) = (9.81, 1.4, 120.0);
        let g_eff = 4.0 * k / m;
        let hover = m * g / (4.0 * k);
        let dt = 1.0 / RATE_HZ;
        let mut c = IndiVertical::new(IndiParams::paparazzi(15.0, 5.0, 1.5), g_eff, hover, dt);
        let (mut z, mut vz, mut thrust, mut cmd) = (0.0, 0.0, hover, hover);
        let mut acc = 0.0;
        for _ in 0..(secs * RATE_HZ) as usize {
            thrust += (1.0 - (-15.0 * dt).exp()) * (cmd - thrust);
            acc = eff * g_eff * thrust - g;
            vz += acc * dt;
            z += vz * dt;
            cmd = c
                .step(
                    &IndiInput {
                        z_sp,
                        v_ff: 0.0,
                        a_ff: 0.0,
                        z,
                        vz,
                        acc_up: acc,
                        tilt: 1.0,
                    },
                    cmd,
                )
                .clamp(0.0, 1.0);
        }
        (z, acc - c.accel_sp, cmd)
    }

    #[test]
    fn a_lost_fifth_of_thrust_leaves_no_steady_acceleration_error() {
        let (m, k) = (1.4, 120.0);
        let hover = m * 9.81 / (4.0 * k);
        let (z, acc_err, cmd) = fly(0.8, 40.0, 0.0);
        assert!(acc_err.abs() < 1e-3, "acceleration error {acc_err}");
        assert!(z.abs() < 1e-3, "height error {z}");
        // the command made up the lost fifth: hover / 0.8
        assert!((cmd - hover / 0.8).abs() < 1e-4 * hover, "{cmd}");
    }

    #[test]
    fn a_step_is_reached_without_an_integrator() {
        let (z, _, _) = fly(1.0, 30.0, 2.0);
        assert!((z - 2.0).abs() < 1e-3, "{z}");
    }

    #[test]
    fn the_filter_is_a_unit_gain_second_order_low_pass() {
        let mut f = Butterworth2::new(3.0, 0.002, 0.0);
        let mut y = 0.0;
        for _ in 0..2000 {
            y = f.update(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9, "DC gain {y}");
        // -3 dB at the cutoff: a 3 Hz sine's amplitude falls to 1/sqrt(2)
        let mut f = Butterworth2::new(3.0, 0.002, 0.0);
        let mut peak: f64 = 0.0;
        for i in 0..5000 {
            let t = i as f64 * 0.002;
            let y = f.update((2.0 * std::f64::consts::PI * 3.0 * t).sin());
            if t > 5.0 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{peak}"
        );
    }
}
