//! The quadrotor plant: Eq. 17 (6-DOF rigid body), Eq. 18 (mixer), Eq. 19
//! (first-order motor lag) with Table I parameters, integrated by RK4.
//!
//! Frames: world x, y horizontal and z up (Eq. 17); body x forward, y left,
//! z up, rotation R = Rz(psi) Ry(theta) Rx(phi). Eq. 17 drives phi with u3 and
//! theta with u2, so Eq. 18's rows read, in this frame:
//! u3 = F3 - F1 is the roll torque / l (motor 3 left, motor 1 right),
//! u2 = F4 - F2 the pitch torque / l (motor 4 back, motor 2 front),
//! u4 = F1 - F2 + F3 - F4 the yaw torque / c. A positive roll torque raises the
//! left side (the right side goes down: positive roll in MAVLink's FRD frame
//! too); a positive pitch torque lowers the nose (negative pitch in FRD).

use crate::config::PlantConfig;

/// Number of integrated states: position 3, velocity 3, Euler angles 3,
/// Euler rates 3, motor thrusts 4.
pub const NX: usize = 16;

/// Plant state. Angles [rad], rates [rad/s], thrust per motor [N].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    /// phi, theta, psi
    pub att: [f64; 3],
    /// phi_dot, theta_dot, psi_dot
    pub rate: [f64; 3],
    /// F_1..F_4
    pub thrust: [f64; 4],
}

impl PlantState {
    fn to_array(self) -> [f64; NX] {
        let mut x = [0.0; NX];
        x[0..3].copy_from_slice(&self.pos);
        x[3..6].copy_from_slice(&self.vel);
        x[6..9].copy_from_slice(&self.att);
        x[9..12].copy_from_slice(&self.rate);
        x[12..16].copy_from_slice(&self.thrust);
        x
    }
    fn from_array(x: &[f64; NX]) -> Self {
        PlantState {
            pos: [x[0], x[1], x[2]],
            vel: [x[3], x[4], x[5]],
            att: [x[6], x[7], x[8]],
            rate: [x[9], x[10], x[11]],
            thrust: [x[12], x[13], x[14], x[15]],
        }
    }
}

/// Parameters copied out of [`PlantConfig`] for the hot path.
#[derive(Debug, Clone, Copy)]
pub struct PlantParams {
    pub mass: f64,
    pub g: f64,
    pub l: f64,
    pub c: f64,
    pub inertia: [f64; 3],
    pub drag_t: [f64; 3],
    pub drag_r: [f64; 3],
    pub k_motor: f64,
    pub w_motor: f64,
    pub pwm_min: f64,
    pub pwm_max: f64,
    pub dt: f64,
    /// rotor radius of the ground effect [m] (0: none)
    pub ge_radius: f64,
}

impl PlantParams {
    pub fn from_config(c: &PlantConfig) -> Self {
        PlantParams {
            mass: c.mass_kg,
            g: c.gravity_m_s2,
            l: c.arm_length_m,
            c: c.yaw_moment_coeff_m,
            inertia: c.inertia_kg_m2,
            drag_t: c.drag_translational_n_s_m,
            drag_r: c.drag_rotational_n_m_s_rad,
            k_motor: c.motor_gain_n,
            w_motor: c.motor_bandwidth_rad_s,
            pwm_min: c.pwm_min,
            pwm_max: c.pwm_max,
            dt: c.dt_s,
            ge_radius: c.ground_effect_rotor_radius_m,
        }
    }
    /// PWM that hovers this plant with healthy motors: m g / (4 K_motor).
    pub fn pwm_hover(&self) -> f64 {
        self.mass * self.g / (4.0 * self.k_motor)
    }
}

/// Ground-effect thrust gain of a rotor of radius `r` at height `z` above
/// the ground, T_IGE / T_OGE = 1 / (1 - (r / 4z)^2) (Cheeseman and Bennett,
/// 1955); below half a radius it stays at its value there (4/3), where the
/// formula's singularity at z = r/4 is far outside its validity.
pub fn ground_effect_gain(r: f64, z: f64) -> f64 {
    if r <= 0.0 {
        return 1.0;
    }
    let q = r / (4.0 * z.max(0.5 * r));
    1.0 / (1.0 - q * q)
}

/// `x.sin_cos()`, without the library call at exactly 0 (level flight in
/// still air, where every angle is 0): the same bits either way.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x == 0.0 {
        (x, 1.0)
    } else {
        x.sin_cos()
    }
}

/// `x.atan()`, without the library call at exactly 0.
#[inline]
pub fn atan(x: f64) -> f64 {
    if x == 0.0 {
        x
    } else {
        x.atan()
    }
}

/// `x.cos()`, without the library call at exactly 0.
#[inline]
pub fn cos(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        x.cos()
    }
}

/// Body z axis expressed in the world frame (third column of R).
#[inline]
pub fn body_z(att: &[f64; 3]) -> [f64; 3] {
    let (sf, cf) = sin_cos(att[0]);
    let (st, ct) = sin_cos(att[1]);
    let (sp, cp) = sin_cos(att[2]);
    [sp * sf + cp * st * cf, sp * st * cf - cp * sf, ct * cf]
}

/// Body-to-world rotation R = Rz(psi) Ry(theta) Rx(phi) of `att`; its
/// third column is [`body_z`].
pub fn rotation(att: &[f64; 3]) -> [[f64; 3]; 3] {
    let (sf, cf) = sin_cos(att[0]);
    let (st, ct) = sin_cos(att[1]);
    let (sp, cp) = sin_cos(att[2]);
    [
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]
}

/// The rigid body with its motors, faults and ground contact.
#[derive(Debug, Clone)]
pub struct Plant {
    pub params: PlantParams,
    pub state: PlantState,
    /// actuator effectiveness per motor, 1.0 healthy (the fault)
    pub effectiveness: [f64; 4],
    /// PWM held over the step, after limits
    pub pwm: [f64; 4],
    /// ground plane at z = 0 (the service); experiments fly without it
    pub ground: bool,
    /// true while resting on the ground
    pub on_ground: bool,
    /// vertical speed at which the vehicle touched the ground on this step
    /// (0 if it did not) [m/s]
    pub impact_speed: f64,
    /// accelerometer: specific force along body z [m/s^2]
    pub specific_force_z: f64,
    /// world-frame acceleration of the last step [m/s^2]
    pub accel: [f64; 3],
    /// the air's velocity, world frame [m/s] (0: still air, the paper)
    pub wind: [f64; 3],
}

impl Plant {
    /// A plant at rest at the origin with motors off.
    pub fn new(params: PlantParams) -> Self {
        Plant {
            params,
            state: PlantState {
                pos: [0.0; 3],
                vel: [0.0; 3],
                att: [0.0; 3],
                rate: [0.0; 3],
                thrust: [0.0; 4],
            },
            effectiveness: [1.0; 4],
            pwm: [0.0; 4],
            ground: false,
            on_ground: false,
            impact_speed: 0.0,
            specific_force_z: 0.0,
            accel: [0.0; 3],
            wind: [0.0; 3],
        }
    }

    /// Places the plant in hover equilibrium at height `z` (its true mass).
    pub fn set_hover(&mut self, z: f64) {
        let f = self.params.mass * self.params.g / 4.0;
        self.state = PlantState {
            pos: [0.0, 0.0, z],
            vel: [0.0; 3],
            att: [0.0; 3],
            rate: [0.0; 3],
            thrust: [f; 4],
        };
        self.pwm = [self.params.pwm_hover(); 4];
        self.specific_force_z = self.params.g;
        self.on_ground = false;
    }

    /// Sets the commanded PWM (clamped to [pwm_min, pwm_max]; NaN -> pwm_min).
    #[inline]
    pub fn set_pwm(&mut self, pwm: [f64; 4]) {
        for (dst, v) in self.pwm.iter_mut().zip(pwm) {
            *dst = if v.is_nan() {
                self.params.pwm_min
            } else {
                v.clamp(self.params.pwm_min, self.params.pwm_max)
            };
        }
    }

    /// Time derivative of the state (Eq. 17 and Eq. 19).
    #[inline]
    fn deriv(&self, x: &[f64; NX]) -> [f64; NX] {
        let p = &self.params;
        let f = [x[12], x[13], x[14], x[15]];
        // near the ground plane the rotors lift more (ground effect)
        let ge = if self.ground {
            ground_effect_gain(p.ge_radius, x[2])
        } else {
            1.0
        };
        let u1 = (f[0] + f[1] + f[2] + f[3]) * ge;
        let u2 = f[3] - f[1];
        let u3 = f[2] - f[0];
        let u4 = f[0] - f[1] + f[2] - f[3];
        let bz = body_z(&[x[6], x[7], x[8]]);
        let mut d = [0.0; NX];
        d[0] = x[3];
        d[1] = x[4];
        d[2] = x[5];
        // drag acts on the velocity relative to the air (the wind)
        let w = self.wind;
        d[3] = (bz[0] * u1 - p.drag_t[0] * (x[3] - w[0])) / p.mass;
        d[4] = (bz[1] * u1 - p.drag_t[1] * (x[4] - w[1])) / p.mass;
        d[5] = (bz[2] * u1 - p.drag_t[2] * (x[5] - w[2])) / p.mass - p.g;
        d[6] = x[9];
        d[7] = x[10];
        d[8] = x[11];
        d[9] = (u3 * p.l - p.drag_r[0] * x[9]) / p.inertia[0];
        d[10] = (u2 * p.l - p.drag_r[1] * x[10]) / p.inertia[1];
        d[11] = (u4 * p.c - p.drag_r[2] * x[11]) / p.inertia[2];
        for i in 0..4 {
            d[12 + i] = p.w_motor * (p.k_motor * self.effectiveness[i] * self.pwm[i] - x[12 + i]);
        }
        d
    }

    /// Advances one RK4 step of `params.dt` with the held PWM.
    pub fn step(&mut self) {
        let h = self.params.dt;
        let x0 = self.state.to_array();
        let k1 = self.deriv(&x0);
        let mut xt = [0.0; NX];
        for i in 0..NX {
            xt[i] = x0[i] + 0.5 * h * k1[i];
        }
        let k2 = self.deriv(&xt);
        for i in 0..NX {
            xt[i] = x0[i] + 0.5 * h * k2[i];
        }
        let k3 = self.deriv(&xt);
        for i in 0..NX {
            xt[i] = x0[i] + h * k3[i];
        }
        let k4 = self.deriv(&xt);
        let mut x1 = [0.0; NX];
        for i in 0..NX {
            x1[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let v_old = self.state.vel;
        self.impact_speed = 0.0;
        self.state = PlantState::from_array(&x1);
        self.state.att[2] = wrap_pi(self.state.att[2]);
        if self.ground {
            self.ground_contact();
        }
        for i in 0..3 {
            self.accel[i] = (self.state.vel[i] - v_old[i]) / h;
        }
        // Accelerometer: non-gravitational force along body z over mass.
        let s = &self.state;
        let bz = body_z(&s.att);
        let ge = if self.ground {
            ground_effect_gain(self.params.ge_radius, s.pos[2])
        } else {
            1.0
        };
        let u1: f64 = s.thrust.iter().sum::<f64>() * ge;
        let w = self.wind;
        let drag_bz = -(self.params.drag_t[0] * (s.vel[0] - w[0]) * bz[0]
            + self.params.drag_t[1] * (s.vel[1] - w[1]) * bz[1]
            + self.params.drag_t[2] * (s.vel[2] - w[2]) * bz[2]);
        self.specific_force_z = if self.on_ground {
            // resting: the ground carries the weight the rotors do not
            self.params.g
        } else {
            (u1 + drag_bz) / self.params.mass
        };
    }

    /// Ground plane at z = 0: no sinking, no bounce; the vehicle rests level.
    fn ground_contact(&mut self) {
        let ge = ground_effect_gain(self.params.ge_radius, self.state.pos[2]);
        let s = &mut self.state;
        let lift = body_z(&s.att)[2] * s.thrust.iter().sum::<f64>() * ge;
        let weight = self.params.mass * self.params.g;
        if s.pos[2] <= 0.0 && (s.vel[2] <= 0.0 || lift <= weight) {
            if !self.on_ground {
                self.impact_speed = (-s.vel[2]).max(0.0);
            }
            s.pos[2] = 0.0;
            s.vel = [0.0; 3];
            s.att[0] = 0.0;
            s.att[1] = 0.0;
            s.rate = [0.0; 3];
            // resting unless the rotors carry more than the weight (lift-off)
            self.on_ground = lift <= weight;
        } else {
            self.on_ground = false;
        }
    }

    /// Total thrust [N].
    pub fn total_thrust(&self) -> f64 {
        self.state.thrust.iter().sum()
    }
}

/// Wraps an angle to (-pi, pi].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    if a.is_finite() && (a > std::f64::consts::PI || a <= -std::f64::consts::PI) {
        let t = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI);
        t - std::f64::consts::PI
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn plant() -> Plant {
        Plant::new(PlantParams::from_config(&Config::default().plant))
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let mut p = plant();
        p.set_hover(1.0);
        for _ in 0..2000 {
            p.step();
        }
        assert!(
            (p.state.pos[2] - 1.0).abs() < 1e-9,
            "z = {}",
            p.state.pos[2]
        );
        assert!((p.params.pwm_hover() - 0.0286125).abs() < 1e-12);
    }

    #[test]
    fn motor_lag_is_first_order_at_15_rad_s() {
        let mut p = plant();
        p.set_hover(10.0);
        let f0 = p.state.thrust[0];
        let target = 120.0 * 0.05;
        p.set_pwm([0.05; 4]);
        let n = (1.0 / 15.0 / p.params.dt).round() as usize;
        for _ in 0..n {
            p.step();
        }
        let frac = (p.state.thrust[0] - f0) / (target - f0);
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.01, "frac {frac}");
    }

    #[test]
    fn axis_signs_follow_the_documented_convention() {
        let h = 0.0286125;
        // more thrust on motor 3 (left) than motor 1 (right): positive roll
        let mut p = plant();
        p.set_hover(10.0);
        p.set_pwm([h - 0.001, h, h + 0.001, h]);
        for _ in 0..200 {
            p.step();
        }
        assert!(p.state.att[0] > 0.0 && p.state.att[1].abs() < 1e-12);
        // positive roll tilts thrust towards -y (Eq. 17)
        for _ in 0..500 {
            p.step();
        }
        assert!(p.state.vel[1] < 0.0);
        // more thrust on motor 4 (back): positive pitch, accelerates +x
        let mut p = plant();
        p.set_hover(10.0);
        p.set_pwm([h, h - 0.001, h, h + 0.001]);
        for _ in 0..700 {
            p.step();
        }
        assert!(p.state.att[1] > 0.0 && p.state.vel[0] > 0.0);
        // motors 1 and 3 faster than 2 and 4: positive yaw
        let mut p = plant();
        p.set_hover(10.0);
        p.set_pwm([h + 0.001, h - 0.001, h + 0.001, h - 0.001]);
        for _ in 0..200 {
            p.step();
        }
        assert!(p.state.att[2] > 0.0 && p.state.att[0].abs() < 1e-12);
    }

    #[test]
    fn the_ground_effect_lifts_near_the_ground_and_fades_with_height() {
        assert_eq!(ground_effect_gain(0.0, 0.1), 1.0);
        let r = 0.127;
        // 1 / (1 - (r / 4z)^2)
        assert!((ground_effect_gain(r, 0.1) - 1.0 / (1.0 - (r / 0.4f64).powi(2))).abs() < 1e-12);
        assert!((ground_effect_gain(r, 0.0) - 4.0 / 3.0).abs() < 1e-12);
        assert!(ground_effect_gain(r, 2.0) < 1.0003);
        // a plant holding hover thrust at 10 cm with the ground plane climbs;
        // without the rotor radius it does not
        for (radius, climbs) in [(r, true), (0.0, false)] {
            let cfg = crate::config::Config::default();
            let mut pp = PlantParams::from_config(&cfg.plant);
            pp.ge_radius = radius;
            let mut p = Plant::new(pp);
            p.ground = true;
            p.set_hover(0.1);
            for _ in 0..200 {
                p.step();
            }
            assert_eq!(p.state.vel[2] > 0.05, climbs, "vz {}", p.state.vel[2]);
        }
    }

    #[test]
    fn fault_scales_thrust_at_the_actuator() {
        let mut p = plant();
        p.set_hover(10.0);
        p.effectiveness = [0.8; 4];
        for _ in 0..3000 {
            p.step();
        }
        let expect = 0.8 * 1.4 * 9.81;
        assert!((p.total_thrust() - expect).abs() < 1e-6);
        assert!(p.state.vel[2] < 0.0);
    }

    #[test]
    fn ground_holds_the_vehicle() {
        let mut p = plant();
        p.ground = true;
        p.set_pwm([0.0; 4]);
        for _ in 0..1000 {
            p.step();
            assert!(p.state.pos[2] >= 0.0);
        }
        assert!(p.on_ground);
        assert!((p.specific_force_z - 9.81).abs() < 1e-12);
        p.set_pwm([0.05; 4]);
        for _ in 0..1000 {
            p.step();
        }
        assert!(p.state.pos[2] > 0.1 && !p.on_ground);
    }

    #[test]
    fn nan_pwm_is_clamped() {
        let mut p = plant();
        p.set_pwm([f64::NAN, 2.0, -1.0, 0.5]);
        assert_eq!(p.pwm, [0.0, 1.0, 0.0, 0.5]);
    }
}
