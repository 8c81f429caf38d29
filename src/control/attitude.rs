//! Attitude stabilisation about hover (not in the paper, which studies the
//! height loop alone): one LQR per axis on [angle error, rate, torque,
//! integral of angle error] with the motor lag of Eq. 19 in the model, the
//! torque estimated by running the commanded torque through the nominal
//! lag. The integral states absorb the torque imbalance of a single faulted
//! motor. Roll and pitch setpoints come from the position cascade
//! ([`super::position`]). The mixer inverts Eq. 18.

use super::lqr::{care, LqrError};
use crate::config::Config;
use crate::model::wrap_pi;
use nalgebra::DMatrix;

/// Per-axis gains [angle, rate, torque, integral].
#[derive(Debug, Clone, Copy)]
pub struct AxisGains(pub [f64; 4]);

/// Attitude and horizontal-hold controller.
#[derive(Debug, Clone)]
pub struct AttitudeController {
    pub gains: [AxisGains; 3],
    integral: [f64; 3],
    /// rate mode: the integral of the rate error, the angle away from the
    /// attitude the rate setpoint would have reached [rad]
    rate_angle: [f64; 3],
    torque_est: [f64; 3],
    w_motor: f64,
    l: f64,
    c: f64,
    dt: f64,
    /// commanded torques of the last step [N m]
    pub torque_cmd: [f64; 3],
    /// the sign of each axis's torque the mixer could not allocate last
    /// step (0: all of it allocated), which stops its integrator growing
    /// that way (PX4's rate controller takes the allocator's saturation
    /// flags the same way)
    unallocated: [f64; 3],
    /// attitude setpoint of the last step [rad]
    pub setpoint: [f64; 3],
    /// axes given up (a motor pair out of the allocation leaves yaw and
    /// that pair's axis without torque): no torque is asked of them and
    /// their integrators rest
    pub given_up: [bool; 3],
}

/// Designs the per-axis LQR gain for inertia `inertia`, rate damping `kd`.
pub fn axis_gains(
    inertia: f64,
    kd: f64,
    w: f64,
    q: [f64; 4],
    r: f64,
) -> Result<AxisGains, LqrError> {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        0.0, -kd / inertia, 1.0 / inertia, 0.0,
        0.0, 0.0, -w, 0.0,
        1.0, 0.0, 0.0, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, w, 0.0]);
    let qm = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&q));
    let rm = DMatrix::from_element(1, 1, r);
    let s = care(&a, &b, &qm, &rm)?;
    Ok(AxisGains([
        s.k[(0, 0)],
        s.k[(0, 1)],
        s.k[(0, 2)],
        s.k[(0, 3)],
    ]))
}

impl AttitudeController {
    pub fn new(cfg: &Config) -> Result<Self, LqrError> {
        let p = &cfg.plant;
        let c = &cfg.controller;
        let mut gains = [AxisGains([0.0; 4]); 3];
        for (i, g) in gains.iter_mut().enumerate() {
            *g = axis_gains(
                p.inertia_kg_m2[i],
                p.drag_rotational_n_m_s_rad[i],
                p.motor_bandwidth_rad_s,
                c.attitude_q_diag,
                c.attitude_r,
            )?;
        }
        Ok(AttitudeController {
            gains,
            integral: [0.0; 3],
            rate_angle: [0.0; 3],
            torque_est: [0.0; 3],
            w_motor: p.motor_bandwidth_rad_s,
            l: p.arm_length_m,
            c: p.yaw_moment_coeff_m,
            dt: p.dt_s,
            torque_cmd: [0.0; 3],
            unallocated: [0.0; 3],
            setpoint: [0.0; 3],
            given_up: [false; 3],
        })
    }

    /// Clears integrators and torque estimates (on the ground).
    pub fn reset(&mut self) {
        self.integral = [0.0; 3];
        self.rate_angle = [0.0; 3];
        self.torque_est = [0.0; 3];
        self.torque_cmd = [0.0; 3];
        self.unallocated = [0.0; 3];
    }

    /// Torque commands [N m] for attitude `att`, rates `rate`, setpoint `sp`.
    pub fn step(
        &mut self,
        att: [f64; 3],
        rate: [f64; 3],
        sp: [f64; 3],
        integrate: bool,
    ) -> [f64; 3] {
        let mut tau = [0.0; 3];
        for i in 0..3 {
            if self.given_up[i] {
                self.integral[i] = 0.0;
                self.torque_est[i] = 0.0;
                continue;
            }
            let err = if i == 2 {
                wrap_pi(att[i] - sp[i])
            } else {
                att[i] - sp[i]
            };
            let k = self.gains[i].0;
            // the integrator's push on the torque (-k3 per unit) must not
            // deepen a saturation
            let deepens = self.unallocated[i] != 0.0
                && (-k[3] * err).signum() == self.unallocated[i].signum();
            if integrate && !deepens {
                self.integral[i] = (self.integral[i] + err * self.dt).clamp(-0.5, 0.5);
            }
            let t = -(k[0] * err
                + k[1] * rate[i]
                + k[2] * self.torque_est[i]
                + k[3] * self.integral[i]);
            tau[i] = if t.is_finite() { t } else { 0.0 };
            self.torque_est[i] += self.dt * self.w_motor * (tau[i] - self.torque_est[i]);
        }
        self.torque_cmd = tau;
        self.setpoint = sp;
        self.rate_angle = [0.0; 3];
        tau
    }

    /// Torque commands [N m] that follow body rates `rate_sp` (offboard
    /// rate mode): the same per-axis LQR with the angle error replaced by
    /// the integral of the rate error (bounded to +-0.5 rad), which acts
    /// as the rate loop's integrator; the attitude integrators rest.
    pub fn step_rates(&mut self, rate: [f64; 3], rate_sp: [f64; 3], integrate: bool) -> [f64; 3] {
        let mut tau = [0.0; 3];
        for i in 0..3 {
            if self.given_up[i] {
                self.rate_angle[i] = 0.0;
                self.torque_est[i] = 0.0;
                continue;
            }
            let e = rate[i] - rate_sp[i];
            if integrate && e.is_finite() {
                self.rate_angle[i] = (self.rate_angle[i] + e * self.dt).clamp(-0.5, 0.5);
            }
            let k = self.gains[i].0;
            let t = -(k[0] * self.rate_angle[i] + k[1] * e + k[2] * self.torque_est[i]);
            tau[i] = if t.is_finite() { t } else { 0.0 };
            self.torque_est[i] += self.dt * self.w_motor * (tau[i] - self.torque_est[i]);
        }
        self.integral = [0.0; 3];
        self.torque_cmd = tau;
        tau
    }

    /// Eq. 18: the torques (roll, pitch, yaw) [N m] of per-motor thrust
    /// offsets `df` [N] (a common part makes none).
    pub fn unmix(&self, df: [f64; 4]) -> [f64; 3] {
        [
            self.l * (df[2] - df[0]),
            self.l * (df[3] - df[1]),
            self.c * (df[0] - df[1] + df[2] - df[3]),
        ]
    }

    /// The torques the mixer made of the last command, after its
    /// desaturation [N m]: the torque estimate follows them (it models
    /// the motors), and an axis left short stops its integrator growing
    /// that way.
    pub fn allocated(&mut self, tau: [f64; 3]) {
        for i in 0..3 {
            if self.given_up[i] {
                continue;
            }
            let short = self.torque_cmd[i] - tau[i];
            let scale = self.torque_cmd[i].abs().max(1e-6);
            if short.is_finite() && short.abs() > 1e-6 * scale {
                self.torque_est[i] -= self.dt * self.w_motor * short;
                self.unallocated[i] = short.signum();
            } else {
                self.unallocated[i] = 0.0;
            }
        }
    }

    /// Inverse of Eq. 18: per-motor thrust offsets [N] for torques
    /// (roll, pitch, yaw); add to the collective thrust per motor.
    pub fn mix(&self, tau: [f64; 3]) -> [f64; 4] {
        let r = tau[0] / (2.0 * self.l);
        let p = tau[1] / (2.0 * self.l);
        let y = tau[2] / (4.0 * self.c);
        [-r + y, -p - y, r + y, p - y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rigid body about one axis with the motor lag, driven by the
    /// controller: the rate follows a rate setpoint, and the attitude a
    /// 30 degree roll target, with no steady error under a torque bias.
    #[test]
    fn rates_and_attitude_are_followed_with_a_torque_bias() {
        let cfg = Config::default();
        let p = &cfg.plant;
        let (j, w, dt) = (p.inertia_kg_m2[0], p.motor_bandwidth_rad_s, p.dt_s);
        let fly = |a: &mut AttitudeController, rate_mode: bool, target: f64| {
            let (mut ang, mut rate, mut torque) = (0.0f64, 0.0f64, 0.0f64);
            for _ in 0..(6.0 / dt) as usize {
                let tau = if rate_mode {
                    a.step_rates([rate, 0.0, 0.0], [target, 0.0, 0.0], true)
                } else {
                    a.step([ang, 0.0, 0.0], [rate, 0.0, 0.0], [target, 0.0, 0.0], true)
                };
                torque += dt * w * (tau[0] - torque);
                rate += dt * (torque + 0.05 - p.drag_rotational_n_m_s_rad[0] * rate) / j;
                ang += dt * rate;
            }
            (ang, rate)
        };
        let mut a = AttitudeController::new(&cfg).unwrap();
        let (_, rate) = fly(&mut a, true, 0.5);
        assert!((rate - 0.5).abs() < 0.01, "rate {rate}");
        let mut a = AttitudeController::new(&cfg).unwrap();
        let (ang, rate) = fly(&mut a, false, 30f64.to_radians());
        assert!((ang - 30f64.to_radians()).abs() < 0.01, "angle {ang}");
        assert!(rate.abs() < 0.01, "rate {rate}");
    }

    #[test]
    fn mixer_inverts_eq18() {
        let cfg = Config::default();
        let a = AttitudeController::new(&cfg).unwrap();
        let tau = [0.3, -0.2, 0.1];
        let f = a.mix(tau);
        let l = cfg.plant.arm_length_m;
        let c = cfg.plant.yaw_moment_coeff_m;
        assert!(((f[2] - f[0]) * l - tau[0]).abs() < 1e-12);
        assert!(((f[3] - f[1]) * l - tau[1]).abs() < 1e-12);
        assert!(((f[0] - f[1] + f[2] - f[3]) * c - tau[2]).abs() < 1e-12);
        assert!(f.iter().sum::<f64>().abs() < 1e-12);
    }
}
