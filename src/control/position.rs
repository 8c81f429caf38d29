//! Horizontal flight (not in the paper, which studies the height loop
//! alone): a speed-, acceleration- and jerk-limited trajectory generator in
//! the style of PX4's auto modes, and a cascade on its output, position P ->
//! velocity P with velocity and acceleration feed-forward -> acceleration,
//! which the vehicle turns into roll and pitch through Eq. 17.
//!
//! At rest on its target the cascade is a PD law on the hold point
//! (a = -kp_vel kp_pos e - kp_vel v), so hovering is what it was before
//! horizontal flight existed and the paper's experiments do not move.
//!
//! Frame: world x north, y west (the plant's), [m], [m/s], [m/s^2].

/// Share of the acceleration limit used to brake for a goal.
const BRAKE_FRACTION: f64 = 0.4;

/// Limits and gains (PX4 parameter names in brackets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionLimits {
    /// cruise speed of auto modes [m/s] (MPC_XY_CRUISE)
    pub cruise_m_s: f64,
    /// largest horizontal speed any mode may ask for [m/s] (MPC_XY_VEL_MAX)
    pub max_speed_m_s: f64,
    /// horizontal acceleration [m/s^2] (MPC_ACC_HOR)
    pub accel_m_s2: f64,
    /// jerk [m/s^3] (MPC_JERK_AUTO)
    pub jerk_m_s3: f64,
    /// position gain [1/s] (MPC_XY_P)
    pub kp_pos: f64,
    /// velocity gain [1/s] (MPC_XY_VEL_P_ACC)
    pub kp_vel: f64,
}

impl Default for PositionLimits {
    fn default() -> Self {
        PositionLimits {
            cruise_m_s: 5.0,
            max_speed_m_s: 12.0,
            accel_m_s2: 3.0,
            jerk_m_s3: 4.0,
            kp_pos: 0.5,
            kp_vel: 1.2,
        }
    }
}

/// What the trajectory is heading for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// a point, approached at up to `speed` [m/s]
    Position { xy: [f64; 2], speed: f64 },
    /// a velocity held until changed [m/s]
    Velocity([f64; 2]),
}

/// The reference the cascade follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub pos: [f64; 2],
    pub vel: [f64; 2],
    pub acc: [f64; 2],
}

/// Trajectory generator plus cascade.
#[derive(Debug, Clone)]
pub struct PositionController {
    pub limits: PositionLimits,
    goal: Goal,
    r: Reference,
}

fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// `v` scaled down to length at most `max`.
fn clamp_norm(v: [f64; 2], max: f64) -> [f64; 2] {
    let n = norm(v);
    if n > max && n > 0.0 {
        [v[0] * max / n, v[1] * max / n]
    } else {
        v
    }
}

impl PositionController {
    /// Holding `xy` at rest.
    pub fn new(limits: PositionLimits, xy: [f64; 2]) -> Self {
        PositionController {
            limits,
            goal: Goal::Position {
                xy,
                speed: limits.cruise_m_s,
            },
            r: Reference {
                pos: xy,
                vel: [0.0; 2],
                acc: [0.0; 2],
            },
        }
    }

    pub fn goal(&self) -> Goal {
        self.goal
    }

    pub fn reference(&self) -> Reference {
        self.r
    }

    /// Heads for `goal` from the current reference (smoothly: the reference
    /// keeps its velocity and acceleration).
    pub fn set_goal(&mut self, goal: Goal) {
        self.goal = match goal {
            Goal::Position { xy, speed } => Goal::Position {
                xy,
                speed: speed.clamp(0.1, self.limits.max_speed_m_s),
            },
            Goal::Velocity(v) => Goal::Velocity(clamp_norm(v, self.limits.max_speed_m_s)),
        };
    }

    /// Holds `xy` at once, at rest (after touchdown, a reset, a jump).
    pub fn reset(&mut self, xy: [f64; 2]) {
        *self = PositionController::new(self.limits, xy);
    }

    /// The deceleration a brake uses [m/s^2].
    pub fn brake_accel(&self) -> f64 {
        BRAKE_FRACTION * self.limits.accel_m_s2
    }

    /// Time the jerk limit takes to turn the largest acceleration into the
    /// braking deceleration [s] (the speed is still held meanwhile).
    pub fn brake_ramp_s(&self) -> f64 {
        let l = self.limits;
        (1.0 + BRAKE_FRACTION) * l.accel_m_s2 / l.jerk_m_s3.max(1e-3)
    }

    /// Brakes to a stop and holds where the reference stops.
    pub fn brake(&mut self) {
        let l = self.limits;
        let v = norm(self.r.vel);
        // stopping distance at the braking deceleration used below
        let d = v * v / (2.0 * BRAKE_FRACTION * l.accel_m_s2);
        let xy = if v > 1e-6 {
            [
                self.r.pos[0] + self.r.vel[0] / v * d,
                self.r.pos[1] + self.r.vel[1] / v * d,
            ]
        } else {
            self.r.pos
        };
        self.goal = Goal::Position {
            xy,
            speed: v.max(0.1),
        };
    }

    /// Distance from the reference to the position goal [m] (0 for a velocity goal).
    pub fn remaining(&self) -> f64 {
        match self.goal {
            Goal::Position { xy, .. } => norm([xy[0] - self.r.pos[0], xy[1] - self.r.pos[1]]),
            Goal::Velocity(_) => 0.0,
        }
    }

    /// Advances the reference by `dt` [s] and returns the acceleration
    /// setpoint [m/s^2] for the measured `pos`, `vel`.
    pub fn update(&mut self, pos: [f64; 2], vel: [f64; 2], dt: f64) -> [f64; 2] {
        self.advance(dt);
        let l = self.limits;
        let mut a = [0.0; 2];
        for i in 0..2 {
            let v_sp = self.r.vel[i] + l.kp_pos * (self.r.pos[i] - pos[i]);
            a[i] = self.r.acc[i] + l.kp_vel * (v_sp - vel[i]);
        }
        a
    }

    /// One step of the trajectory generator: the desired velocity brakes in
    /// time for the goal, the acceleration follows it within the
    /// acceleration limit and changes no faster than the jerk limit.
    fn advance(&mut self, dt: f64) {
        let l = self.limits;
        let v_des = match self.goal {
            Goal::Velocity(v) => v,
            Goal::Position { xy, speed } => {
                let d = [xy[0] - self.r.pos[0], xy[1] - self.r.pos[1]];
                let dist = norm(d);
                if dist < 1e-3 && norm(self.r.vel) < 1e-3 {
                    self.r = Reference {
                        pos: xy,
                        vel: [0.0; 2],
                        acc: [0.0; 2],
                    };
                    return;
                }
                // braking at 0.4 of the acceleration limit leaves room for
                // the jerk-limited ramp, and the last metres are a
                // first-order approach (0.8 /s): no overshoot (tested)
                let s = speed
                    .min((2.0 * BRAKE_FRACTION * l.accel_m_s2 * dist).sqrt())
                    .min(0.8 * dist);
                if dist > 0.0 {
                    [d[0] / dist * s, d[1] / dist * s]
                } else {
                    [0.0; 2]
                }
            }
        };
        let k = 3.0; // [1/s] velocity tracking of the generator
        let a_des = clamp_norm(
            [
                k * (v_des[0] - self.r.vel[0]),
                k * (v_des[1] - self.r.vel[1]),
            ],
            l.accel_m_s2,
        );
        let step = l.jerk_m_s3 * dt;
        let da = clamp_norm([a_des[0] - self.r.acc[0], a_des[1] - self.r.acc[1]], step);
        for i in 0..2 {
            self.r.acc[i] += da[i];
            self.r.vel[i] += self.r.acc[i] * dt;
            self.r.pos[i] += self.r.vel[i] * dt;
        }
    }
}

/// Roll and pitch [rad] that produce horizontal acceleration `a` at yaw
/// `psi`, from Eq. 17 with u1 cos(theta) cos(phi) = m g:
/// x'' = g (cos psi tan theta + sin psi tan phi / cos theta),
/// y'' = g (sin psi tan theta - cos psi tan phi / cos theta), limited to `max_tilt`.
pub fn tilt_for_accel(a: [f64; 2], psi: f64, g: f64, max_tilt: f64) -> [f64; 2] {
    // the largest horizontal acceleration the tilt limit allows
    let a = clamp_norm(a, g * max_tilt.tan());
    let (s, c) = crate::model::sin_cos(psi);
    // acceleration in the yaw-aligned frame: forward (pitch), left (roll)
    let fwd = c * a[0] + s * a[1];
    let lat = s * a[0] - c * a[1];
    let theta = crate::model::atan(fwd / g);
    let phi = crate::model::atan(lat * crate::model::cos(theta) / g);
    [
        phi.clamp(-max_tilt, max_tilt),
        theta.clamp(-max_tilt, max_tilt),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point mass following the acceleration setpoint exactly.
    fn fly(pc: &mut PositionController, secs: f64) -> ([f64; 2], [f64; 2], f64) {
        let dt = 0.001;
        let (mut p, mut v) = (pc.reference().pos, [0.0; 2]);
        let mut vmax: f64 = 0.0;
        for _ in 0..(secs / dt) as usize {
            let a = pc.update(p, v, dt);
            for i in 0..2 {
                v[i] += a[i] * dt;
                p[i] += v[i] * dt;
            }
            vmax = vmax.max(norm(v));
        }
        (p, v, vmax)
    }

    #[test]
    fn reaches_a_far_point_at_cruise_speed_without_overshoot() {
        let l = PositionLimits::default();
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        pc.set_goal(Goal::Position {
            xy: [100.0, -30.0],
            speed: l.cruise_m_s,
        });
        let mut worst_overshoot: f64 = 0.0;
        let dt = 0.001;
        let (mut p, mut v) = ([0.0; 2], [0.0; 2]);
        let mut vmax: f64 = 0.0;
        let dir = [100.0 / 104.4, -30.0 / 104.4];
        for _ in 0..60_000 {
            let a = pc.update(p, v, dt);
            for i in 0..2 {
                v[i] += a[i] * dt;
                p[i] += v[i] * dt;
            }
            vmax = vmax.max(norm(v));
            let along = p[0] * dir[0] + p[1] * dir[1];
            worst_overshoot = worst_overshoot.max(along - 104.4);
        }
        assert!(norm([p[0] - 100.0, p[1] + 30.0]) < 0.05, "{p:?}");
        assert!(norm(v) < 0.01);
        assert!(vmax <= l.cruise_m_s * 1.05, "vmax {vmax}");
        assert!(vmax > l.cruise_m_s * 0.95, "never reached cruise: {vmax}");
        assert!(worst_overshoot < 0.1, "overshoot {worst_overshoot}");
    }

    #[test]
    fn acceleration_and_jerk_stay_within_limits() {
        let l = PositionLimits::default();
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        pc.set_goal(Goal::Position {
            xy: [0.0, 50.0],
            speed: 8.0,
        });
        let dt = 0.001;
        let mut last = pc.reference().acc;
        for _ in 0..30_000 {
            pc.advance(dt);
            let r = pc.reference();
            assert!(norm(r.acc) <= l.accel_m_s2 + 1e-9);
            let j = norm([r.acc[0] - last[0], r.acc[1] - last[1]]) / dt;
            assert!(j <= l.jerk_m_s3 + 1e-6, "jerk {j}");
            last = r.acc;
        }
    }

    #[test]
    fn velocity_goal_is_held_and_brake_stops_smoothly() {
        let l = PositionLimits::default();
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        pc.set_goal(Goal::Velocity([2.0, 0.0]));
        let (p, v, _) = fly(&mut pc, 10.0);
        assert!((v[0] - 2.0).abs() < 0.02 && v[1].abs() < 0.01, "{v:?}");
        assert!(p[0] > 15.0);
        pc.brake();
        let (_, v, _) = fly(&mut pc, 10.0);
        assert!(norm(v) < 0.01, "{v:?}");
    }

    #[test]
    fn speed_requests_are_bounded() {
        let l = PositionLimits::default();
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        pc.set_goal(Goal::Velocity([100.0, 0.0]));
        assert_eq!(pc.goal(), Goal::Velocity([l.max_speed_m_s, 0.0]));
        pc.set_goal(Goal::Position {
            xy: [1.0, 1.0],
            speed: 1e9,
        });
        assert!(matches!(pc.goal(), Goal::Position { speed, .. } if speed == l.max_speed_m_s));
    }

    #[test]
    fn tilt_matches_eq17_and_is_limited() {
        let g = 9.81;
        // north acceleration at yaw 0: pitch forward, no roll
        let t = tilt_for_accel([1.0, 0.0], 0.0, g, 0.6);
        assert!(t[0].abs() < 1e-12 && (t[1] - (1.0f64 / g).atan()).abs() < 1e-12);
        // west acceleration (world y) at yaw 0: x'' = 0, y'' = -g tan(phi)/cos(theta) -> phi < 0
        let t = tilt_for_accel([0.0, 1.0], 0.0, g, 0.6);
        assert!(t[0] < 0.0 && t[1].abs() < 1e-12);
        // limited
        let t = tilt_for_accel([100.0, 0.0], 0.3, g, 0.5);
        assert!(t[0].abs() <= 0.5 && t[1].abs() <= 0.5);
    }
}
