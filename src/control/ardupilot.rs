//! ArduCopter's vertical position controller as a baseline height
//! controller (`controller.mode = "ardupilot"`), written from ArduCopter
//! 4.6.2 (branch ArduPilot-4.6, commit 1ebd4d9):
//!
//! - `libraries/AC_AttitudeControl/AC_PosControl.cpp`, `update_z_controller`:
//!   the square-root controller on position (`AC_P_1D`, PSC_POSZ_P, its
//!   error leashed to what the speed and acceleration limits allow), a P
//!   controller on velocity with its 5 Hz error filter (`AC_PID_Basic`,
//!   PSC_VELZ_P; I, D and FF are 0 as shipped), and the acceleration PID on
//!   the accelerometer (`AC_PID`, PSC_ACCZ_P/I, its 20 Hz error filter,
//!   IMAX raised to the hover throttle, the integrator that only shrinks
//!   while the motors are at a limit), throttle = 0.001 (P + I) + hover;
//! - `libraries/AP_Math/control.cpp`: `sqrt_controller`,
//!   `inv_sqrt_controller`;
//! - `libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.cpp`: the angle
//!   boost, throttle / clamp(cos tilt, 0.1, 1);
//! - `libraries/AP_Motors/AP_MotorsMulticopter.cpp`: the 2 Hz throttle
//!   filter of the position-controlled modes, applied at the next loop (the
//!   motors' output runs before the flight mode), the limit flags, and the
//!   hover throttle learning (MOT_HOVER_LEARN: tau 10 s at 100 Hz, only
//!   with no climb asked, |vz| < 60 cm/s and less than 5 deg of tilt).
//!
//! Units are ArduPilot's inside (cm, cm/s, cm/s^2, throttle 0..1); the
//! interface is in metres, z up. It runs at 400 Hz (SCHED_LOOP_RATE).

use super::indi::Butterworth2;

/// ArduCopter's main loop rate [Hz].
pub const RATE_HZ: f64 = 400.0;

/// The PSC_* and MOT_* parameters, ArduCopter 4.6's defaults, with the
/// AltHold limits (PILOT_SPEED_UP 250 cm/s, PILOT_SPEED_DN 0 = the same,
/// PILOT_ACCEL_Z 250 cm/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArduParams {
    /// PSC_POSZ_P [1/s]
    pub posz_p: f64,
    /// PSC_VELZ_P [1/s]
    pub velz_p: f64,
    /// PSC_VELZ_FLTE [Hz]
    pub velz_flte_hz: f64,
    /// PSC_ACCZ_P [per-mille throttle per cm/s^2]
    pub accz_p: f64,
    /// PSC_ACCZ_I
    pub accz_i: f64,
    /// PSC_ACCZ_IMAX [per-mille]
    pub accz_imax: f64,
    /// PSC_ACCZ_FLTE [Hz]
    pub accz_flte_hz: f64,
    /// INS_ACCEL_FILTER [Hz], two-pole
    pub ins_accel_filter_hz: f64,
    /// POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ
    pub throttle_filter_hz: f64,
    /// speed up / down [cm/s] and acceleration [cm/s^2] limits
    pub speed_up: f64,
    pub speed_down: f64,
    pub accel_z: f64,
    /// MOT_THST_HOVER
    pub thst_hover: f64,
    /// MOT_HOVER_LEARN (0 off)
    pub hover_learn: bool,
}

impl ArduParams {
    /// ArduCopter's defaults with this airframe's hover throttle.
    pub fn arducopter(thst_hover: f64) -> Self {
        ArduParams {
            posz_p: 1.0,
            velz_p: 5.0,
            velz_flte_hz: 5.0,
            accz_p: 0.5,
            accz_i: 1.0,
            accz_imax: 800.0,
            accz_flte_hz: 20.0,
            ins_accel_filter_hz: 20.0,
            throttle_filter_hz: 2.0,
            speed_up: 250.0,
            speed_down: 250.0,
            accel_z: 250.0,
            thst_hover,
            hover_learn: true,
        }
    }

    /// The position and velocity loops' poles times `s` (PSC_POSZ_P and
    /// PSC_VELZ_P times s); the acceleration loop, filters and limits stay.
    pub fn scaled(self, s: f64) -> Self {
        ArduParams {
            posz_p: self.posz_p * s,
            velz_p: self.velz_p * s,
            ..self
        }
    }
}

/// `sqrt_controller(error, p, second_ord_lim, dt)` of `control.cpp`.
pub fn sqrt_controller(e: f64, p: f64, a2: f64, dt: f64) -> f64 {
    let r = if a2 <= 0.0 {
        p * e
    } else if p == 0.0 {
        e.signum() * (2.0 * a2 * e.abs()).sqrt()
    } else {
        let l = a2 / (p * p);
        if e > l {
            (2.0 * a2 * (e - l / 2.0)).sqrt()
        } else if e < -l {
            -(2.0 * a2 * (-e - l / 2.0)).sqrt()
        } else {
            p * e
        }
    };
    if dt > 0.0 {
        r.clamp(-e.abs() / dt, e.abs() / dt)
    } else {
        r
    }
}

/// `inv_sqrt_controller(output, p, D_max)`: the error that gives `out`.
pub fn inv_sqrt_controller(out: f64, p: f64, dmax: f64) -> f64 {
    if dmax > 0.0 && p == 0.0 {
        return out * out / (2.0 * dmax);
    }
    if dmax <= 0.0 && p != 0.0 {
        return out / p;
    }
    if dmax <= 0.0 && p == 0.0 {
        return 0.0;
    }
    if out.abs() < dmax / p {
        out / p
    } else {
        out.signum() * (dmax / (2.0 * p * p) + out * out / (2.0 * dmax))
    }
}

/// `calc_lowpass_alpha_dt`.
fn alpha(dt: f64, hz: f64) -> f64 {
    if hz <= 0.0 {
        1.0
    } else if dt <= 0.0 {
        0.0
    } else {
        dt / (dt + 1.0 / (2.0 * std::f64::consts::PI * hz))
    }
}

/// One loop's inputs (metres, z up).
#[derive(Debug, Clone, Copy)]
pub struct ArduInput {
    /// the desired position, velocity and acceleration (the raw step: 0
    /// velocity and acceleration)
    pub z_des: f64,
    pub v_des: f64,
    pub a_des: f64,
    pub z: f64,
    pub vz: f64,
    /// upward kinematic acceleration, INS-filtered [m/s^2]
    pub acc_up: f64,
    /// cos(phi) cos(theta)
    pub tilt: f64,
    pub in_air: bool,
    pub dt: f64,
}

/// The controller's state.
#[derive(Debug, Clone, Copy)]
pub struct ArduVertical {
    pub params: ArduParams,
    /// the learned hover throttle
    pub hover: f64,
    vel_err: Option<f64>,
    acc_err: Option<f64>,
    /// the acceleration PID's integrator [per-mille]
    pub acc_i: f64,
    /// the throttle asked (boosted) and the motors' filtered throttle
    pub throttle_in: f64,
    pub throttle: f64,
    pub limit_upper: bool,
    pub limit_lower: bool,
    hover_dt: f64,
    /// the last velocity and acceleration targets [m/s, m/s^2]
    pub vel_target: f64,
    pub accel_target: f64,
    /// the INS accelerometer filter (runs every tick)
    pub ins: Butterworth2,
}

impl ArduVertical {
    pub fn new(params: ArduParams, tick_dt: f64) -> Self {
        ArduVertical {
            params,
            hover: params.thst_hover.clamp(0.125, 0.6875),
            vel_err: None,
            acc_err: None,
            acc_i: 0.0,
            throttle_in: params.thst_hover,
            throttle: params.thst_hover,
            limit_upper: false,
            limit_lower: false,
            hover_dt: 0.0,
            vel_target: 0.0,
            accel_target: 0.0,
            ins: Butterworth2::new(params.ins_accel_filter_hz, tick_dt, 0.0),
        }
    }

    /// One 400 Hz loop: the motors' output of what was asked last loop,
    /// then `update_z_controller`. Returns the throttle the motors run at
    /// until the next loop (0..1).
    pub fn step(&mut self, inp: &ArduInput) -> f64 {
        let p = self.params;
        let dt = inp.dt;
        // motors_output: the 2 Hz throttle filter and the limit flags
        self.throttle += alpha(dt, p.throttle_filter_hz) * (self.throttle_in - self.throttle);
        self.throttle = self.throttle.clamp(0.0, 1.0);
        self.limit_upper = self.throttle >= 1.0;
        self.limit_lower = self.throttle <= 0.0;
        // the hover throttle, learnt at 100 Hz
        self.hover_dt += dt;
        while self.hover_dt >= 0.01 {
            self.hover_dt -= 0.01;
            let level = inp.tilt >= 5f64.to_radians().cos().powi(2);
            if p.hover_learn
                && inp.in_air
                && inp.v_des == 0.0
                && self.throttle > 0.0
                && (inp.vz * 100.0).abs() < 60.0
                && level
            {
                self.hover += (0.01 / (0.01 + 10.0)) * (self.throttle - self.hover);
                self.hover = self.hover.clamp(0.125, 0.6875);
            }
        }
        // position: the leash, then the square-root controller (dt 0)
        let (z, vz, az) = (inp.z * 100.0, inp.vz * 100.0, inp.acc_up * 100.0);
        let err_max = inv_sqrt_controller(p.speed_up, p.posz_p, p.accel_z);
        let err_min = inv_sqrt_controller(-p.speed_down, p.posz_p, p.accel_z);
        let e = (inp.z_des * 100.0 - z).clamp(err_min, err_max);
        let v_corr = sqrt_controller(e, p.posz_p, p.accel_z, 0.0);
        let vel_target = v_corr + inp.v_des * 100.0;
        // velocity: P on the 5 Hz-filtered error (I, D, FF 0 as shipped)
        let raw_v = vel_target - vz;
        let ve = match self.vel_err {
            None => raw_v,
            Some(prev) => prev + alpha(dt, p.velz_flte_hz) * (raw_v - prev),
        };
        self.vel_err = Some(ve);
        let accel_target = p.velz_p * ve + inp.a_des * 100.0;
        // acceleration PID on the accelerometer
        let imax = p.accz_imax.max(1000.0 * self.hover);
        let raw_a = accel_target - az;
        let ae = match self.acc_err {
            None => raw_a,
            Some(prev) => prev + alpha(dt, p.accz_flte_hz) * (raw_a - prev),
        };
        self.acc_err = Some(ae);
        let limited = self.limit_upper || self.limit_lower;
        let shrinks = (self.acc_i > 0.0 && ae < 0.0) || (self.acc_i < 0.0 && ae > 0.0);
        if ae.is_finite() && (!limited || shrinks) {
            self.acc_i = (self.acc_i + p.accz_i * ae * dt).clamp(-imax, imax);
        }
        let thr = 0.001 * (p.accz_p * ae + self.acc_i) + self.hover;
        // angle boost (ATC_ANGLE_BOOST 1)
        let inverted = (10.0 * inp.tilt).clamp(0.0, 1.0);
        let boosted = thr * inverted / inp.tilt.clamp(0.1, 1.0);
        self.throttle_in = if boosted.is_finite() {
            boosted
        } else {
            self.hover
        };
        self.vel_target = vel_target / 100.0;
        self.accel_target = accel_target / 100.0;
        self.throttle
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// GRAVITY_MSS
    const G: f64 = 9.80665;

    /// A point mass whose thrust is `eff` times the command (hover 0.35),
    /// under ArduCopter's loop at 400 Hz (1 ms ticks, the loop every 2 or 3).
    fn fly(c: &mut ArduVertical, eff: f64, z_des: f64, secs: f64, z: &mut f64, vz: &mut f64) {
        let dt = 0.001;
        let k = G / 0.35;
        let mut thr = c.throttle;
        let mut next = 0.0;
        let mut last = 0.0;
        let mut t = 0.0;
        for _ in 0..(secs / dt) as usize {
            let acc = eff * k * thr - G;
            *vz += acc * dt;
            *z += *vz * dt;
            t += dt;
            let a_f = c.ins.update(acc);
            if t >= next {
                thr = c.step(&ArduInput {
                    z_des,
                    v_des: 0.0,
                    a_des: 0.0,
                    z: *z,
                    vz: *vz,
                    acc_up: a_f,
                    tilt: 1.0,
                    in_air: true,
                    dt: t - last,
                });
                last = t;
                next += 1.0 / RATE_HZ;
            }
        }
    }

    #[test]
    fn the_square_root_controller_and_its_inverse_agree() {
        for e in [-400.0, -120.0, 0.0, 30.0, 250.0, 900.0] {
            let v = sqrt_controller(e, 1.0, 250.0, 0.0);
            assert!((inv_sqrt_controller(v, 1.0, 250.0) - e).abs() < 1e-9, "{e}");
        }
        // AltHold's limits: linear within the 250 cm leash
        assert_eq!(inv_sqrt_controller(250.0, 1.0, 250.0), 250.0);
        assert_eq!(sqrt_controller(100.0, 1.0, 250.0, 0.0), 100.0);
    }

    #[test]
    fn a_step_settles_on_the_acceleration_integrator() {
        let mut c = ArduVertical::new(ArduParams::arducopter(0.35), 0.001);
        let (mut z, mut vz) = (0.0, 0.0);
        fly(&mut c, 1.0, 2.0, 20.0, &mut z, &mut vz);
        assert!((z - 2.0).abs() < 0.01, "{z}");
    }

    #[test]
    fn the_hover_throttle_is_learnt_with_its_ten_second_time_constant() {
        // the true hover is 0.35 / 0.8 = 0.4375 after a 20 % loss; the
        // parameter says 0.35. After 10 s of hovering the learnt value has
        // closed 1 - 1/e = 63 % of the gap (the integrator holds the rest).
        let mut c = ArduVertical::new(ArduParams::arducopter(0.35), 0.001);
        let (mut z, mut vz) = (0.0, 0.0);
        fly(&mut c, 0.8, 0.0, 2.0, &mut z, &mut vz);
        let h0 = c.hover;
        fly(&mut c, 0.8, 0.0, 10.0, &mut z, &mut vz);
        let closed = (c.hover - h0) / (0.4375 - h0);
        assert!((closed - 0.632).abs() < 0.03, "closed {closed}");
        // and the height is held meanwhile
        assert!(z.abs() < 0.02, "{z}");
        // the integrator holds what the hover value does not
        let thr_err = 0.4375 - c.hover;
        assert!(
            (c.acc_i * 0.001 - thr_err).abs() < 0.01,
            "{} vs {thr_err}",
            c.acc_i
        );
    }
}
