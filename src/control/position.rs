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
    /// share of the acceleration limit a turn through a waypoint may use
    /// (MPC_XY_TRAJ_P)
    pub traj_p: f64,
    /// lag of the tilt response [s]: the jerk times it is fed forward
    pub lag_s: f64,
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
            traj_p: 0.5,
            lag_s: 0.1,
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

/// A position goal flown through rather than stopped at: the waypoint
/// after it, as PX4's navigator passes it in the setpoint triplet's `next`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Through {
    /// the next waypoint [m]
    pub next: [f64; 2],
    /// the goal's acceptance radius [m] (NAV_ACC_RAD or the item's)
    pub radius: f64,
}

/// Within this distance of a goal flown through [m], the reference turns
/// onto the next leg (the navigator has switched long before, unless it
/// waits for the altitude).
const PASS_M: f64 = 0.3;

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
    through: Option<Through>,
    /// the reference's jerk over the last step [m/s^3]
    jerk: [f64; 2],
    /// the reference reached the goal flown through and heads on at this
    /// speed [m/s]
    passed: Option<f64>,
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
            through: None,
            jerk: [0.0; 2],
            passed: None,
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
    /// A new point forgets the one flown through; a new speed for the same
    /// point keeps it.
    pub fn set_goal(&mut self, goal: Goal) {
        let same_point = matches!((self.goal, goal),
            (Goal::Position { xy: a, .. }, Goal::Position { xy: b, .. }) if a == b);
        if !same_point {
            self.set_through(None);
        }
        self.goal = match goal {
            Goal::Position { xy, speed } => Goal::Position {
                xy,
                speed: speed.clamp(0.1, self.limits.max_speed_m_s),
            },
            Goal::Velocity(v) => Goal::Velocity(clamp_norm(v, self.limits.max_speed_m_s)),
        };
    }

    /// Flies through the position goal toward `t.next` (None: stops at it).
    pub fn set_through(&mut self, t: Option<Through>) {
        if t.is_none() {
            self.passed = None;
        }
        self.through = t;
    }

    pub fn through(&self) -> Option<Through> {
        self.through
    }

    /// The speed to pass `target` at [m/s], PX4 v1.16's
    /// `computeStartXYSpeedFromWaypoints` (motion_planning/TrajectoryConstraints.hpp):
    /// zero without a next waypoint or when it lies within the acceptance
    /// radius; else the speed of a circle tangent to both legs at the
    /// acceptance radius, sqrt(MPC_XY_TRAJ_P a R tan(alpha/2)) for the angle
    /// alpha between the legs (unbounded on a straight line), no faster than
    /// the next leg lets the vehicle stop at its end, nor than `speed`.
    pub fn arrival_speed(&self, target: [f64; 2], speed: f64) -> f64 {
        let Some(t) = self.through else { return 0.0 };
        let l = self.limits;
        let out = [t.next[0] - target[0], t.next[1] - target[1]];
        let leg = norm(out);
        if leg < t.radius.max(1e-3) {
            return 0.0;
        }
        let mut inn = [target[0] - self.r.pos[0], target[1] - self.r.pos[1]];
        if norm(inn) < 1e-3 {
            inn = self.r.vel;
        }
        let n_in = norm(inn);
        // cos of the angle between target - here and target - next
        let cos = if n_in > 1e-6 {
            -(inn[0] * out[0] + inn[1] * out[1]) / (n_in * leg)
        } else {
            1.0
        };
        let alpha = cos.clamp(-1.0, 1.0).acos().min(std::f64::consts::PI - 1e-6);
        let turn = (l.traj_p * l.accel_m_s2 * t.radius * (alpha / 2.0).tan()).sqrt();
        let stop_at_next = (2.0 * BRAKE_FRACTION * l.accel_m_s2 * leg).sqrt();
        turn.min(stop_at_next).min(speed)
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
        self.set_through(None);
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
            a[i] = self.r.acc[i] + l.lag_s * self.jerk[i] + l.kp_vel * (v_sp - vel[i]);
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
                let v_arr = self.passed.unwrap_or_else(|| self.arrival_speed(xy, speed));
                if v_arr > 0.0 && (self.passed.is_some() || dist < PASS_M) {
                    // through the point: on along the next leg at the
                    // arrival speed until the navigator switches to it
                    self.passed = Some(v_arr);
                    let next = self.through.map_or(xy, |t| t.next);
                    let out = [next[0] - xy[0], next[1] - xy[1]];
                    let n = norm(out).max(1e-9);
                    [out[0] / n * v_arr, out[1] / n * v_arr]
                } else {
                    if v_arr == 0.0 && dist < 1e-3 && norm(self.r.vel) < 1e-3 {
                        self.r = Reference {
                            pos: xy,
                            vel: [0.0; 2],
                            acc: [0.0; 2],
                        };
                        return;
                    }
                    // braking at 0.4 of the acceleration limit leaves room
                    // for the jerk-limited ramp down to the arrival speed,
                    // and the last metres before a stop are a first-order
                    // approach (0.8 /s): no overshoot (tested)
                    let s = speed
                        .min((2.0 * BRAKE_FRACTION * l.accel_m_s2 * dist + v_arr * v_arr).sqrt())
                        .min((0.8 * dist).max(v_arr));
                    if dist > 0.0 {
                        [d[0] / dist * s, d[1] / dist * s]
                    } else {
                        [0.0; 2]
                    }
                }
            }
        };
        let k = 3.0; // [1/s] velocity tracking of the generator
        let e = [v_des[0] - self.r.vel[0], v_des[1] - self.r.vel[1]];
        // no more acceleration than the jerk limit can take back to zero
        // before the velocity error closes (|a| <= sqrt(2 j |e|)): the
        // reference reaches the speed asked for without passing it
        let a_max = l.accel_m_s2.min((2.0 * l.jerk_m_s3 * norm(e)).sqrt());
        let a_des = clamp_norm([k * e[0], k * e[1]], a_max);
        let step = l.jerk_m_s3 * dt;
        let da = clamp_norm([a_des[0] - self.r.acc[0], a_des[1] - self.r.acc[1]], step);
        for i in 0..2 {
            self.jerk[i] = da[i] / dt;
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
    fn a_lagging_vehicle_reaches_cruise_without_passing_it() {
        // the acceleration follows its setpoint with a first-order lag,
        // as the tilt does: the jerk fed forward over that lag keeps the
        // speed from overshooting (without it: 5 % at 0.1 s)
        for tau in [0.05, 0.1, 0.15] {
            let l = PositionLimits::default();
            let mut pc = PositionController::new(l, [0.0, 0.0]);
            pc.set_goal(Goal::Position {
                xy: [100.0, 0.0],
                speed: l.cruise_m_s,
            });
            let dt = 0.0025;
            let (mut p, mut v, mut a) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            let (mut vmax, mut rmax) = (0.0f64, 0.0f64);
            for _ in 0..(40.0 / dt) as usize {
                let sp = pc.update(p, v, dt);
                for i in 0..2 {
                    a[i] += (sp[i] - a[i]) * dt / tau;
                    v[i] += a[i] * dt;
                    p[i] += v[i] * dt;
                }
                vmax = vmax.max(norm(v));
                rmax = rmax.max(norm(pc.reference().vel));
            }
            assert!(rmax <= l.cruise_m_s * 1.002, "reference {rmax}");
            assert!(vmax <= l.cruise_m_s * 1.03, "tau {tau}: {vmax}");
            assert!((p[0] - 100.0).abs() < 0.05 && p[1].abs() < 0.01, "{p:?}");
        }
    }

    #[test]
    fn a_waypoint_is_passed_at_the_speed_its_turn_allows() {
        let l = PositionLimits::default();
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        let target = [50.0, 0.0];
        pc.set_goal(Goal::Position {
            xy: target,
            speed: 5.0,
        });
        assert_eq!(pc.arrival_speed(target, 5.0), 0.0, "no next: a stop");
        let through = |next: [f64; 2]| Some(Through { next, radius: 2.0 });
        pc.set_through(through([100.0, 0.0]));
        assert!(
            (pc.arrival_speed(target, 5.0) - 5.0).abs() < 1e-9,
            "straight on"
        );
        pc.set_through(through([50.0, 40.0]));
        // a right angle: sqrt(0.5 * 3 * 2 * tan 45 deg)
        let v = pc.arrival_speed(target, 5.0);
        assert!((v - 3f64.sqrt()).abs() < 1e-6, "{v}");
        pc.set_through(through([50.0, 5.0]));
        // a short next leg: no faster than a stop at its end allows, and
        // no more than the turn
        assert!(pc.arrival_speed(target, 5.0) <= 3f64.sqrt() + 1e-9);
        pc.set_through(through([150.0, 0.0]));
        let v = pc.arrival_speed(target, 5.0);
        pc.set_through(through([55.0, 0.0]));
        assert!(pc.arrival_speed(target, 5.0) < v, "a 5 m leg after it");
        assert!((pc.arrival_speed(target, 5.0) - (2.0f64 * 0.4 * 3.0 * 5.0).sqrt()).abs() < 1e-9);
        pc.set_through(through([51.0, 0.0]));
        assert_eq!(pc.arrival_speed(target, 5.0), 0.0, "next inside the radius");
        // a new point forgets the next one; a new speed keeps it
        pc.set_through(through([100.0, 0.0]));
        pc.set_goal(Goal::Position {
            xy: target,
            speed: 4.0,
        });
        assert!(pc.through().is_some());
        pc.set_goal(Goal::Position {
            xy: [0.0, 9.0],
            speed: 4.0,
        });
        assert!(pc.through().is_none());
        // flown: the reference keeps its speed through a straight waypoint
        let mut pc = PositionController::new(l, [0.0, 0.0]);
        pc.set_goal(Goal::Position {
            xy: target,
            speed: 5.0,
        });
        pc.set_through(through([100.0, 0.0]));
        let dt = 0.0025;
        let mut slowest = f64::MAX;
        while pc.reference().pos[0] < 49.0 {
            pc.advance(dt);
            if pc.reference().pos[0] > 20.0 {
                slowest = slowest.min(norm(pc.reference().vel));
            }
        }
        // switched to the next leg inside the radius, as the navigator does
        pc.set_goal(Goal::Position {
            xy: [100.0, 0.0],
            speed: 5.0,
        });
        for _ in 0..(5.0 / dt) as usize {
            pc.advance(dt);
            slowest = slowest.min(norm(pc.reference().vel));
        }
        assert!(slowest > 4.99, "{slowest}");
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
