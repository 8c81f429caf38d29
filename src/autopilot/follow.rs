//! Follow Target (PX4 v1.16's `AutoFollowTarget` flight task and its
//! `TargetEstimator`, `flight_mode_manager/tasks/AutoFollowTarget/`): the
//! ground station sends FOLLOW_TARGET; an alpha-beta-gamma filter estimates
//! the target's position, velocity and acceleration; a second-order model
//! smooths it; the vehicle keeps `FLW_TGT_DST` from it at the follow angle
//! `FLW_TGT_FA` (0 in front of the target's course, clockwise positive, 180
//! behind), at `FLW_TGT_HT` by the altitude mode `FLW_TGT_ALT_M`, facing it.
//!
//! Frame: world x north, y west, z up [m]; angles about the target are
//! PX4's, in NED (0 north, clockwise positive), converted at the edges.

use crate::model::wrap_pi;

/// The FLW_TGT_* parameters (PX4's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowSettings {
    /// FLW_TGT_HT [m]
    pub height_m: f64,
    /// FLW_TGT_DST [m]
    pub distance_m: f64,
    /// FLW_TGT_FA [deg]
    pub angle_deg: f64,
    /// FLW_TGT_ALT_M: 0 constant above home, 1 above the terrain, 2 above
    /// the target's altitude
    pub alt_mode: u8,
    /// FLW_TGT_MAX_VEL: the orbit's largest tangential speed [m/s]
    pub max_vel_m_s: f64,
    /// FLW_TGT_RS: the estimator's smoothing (0.1 most responsive)
    pub responsiveness: f64,
}

impl Default for FollowSettings {
    fn default() -> Self {
        FollowSettings {
            height_m: 8.0,
            distance_m: 8.0,
            angle_deg: 180.0,
            alt_mode: 0,
            max_vel_m_s: 5.0,
            responsiveness: 0.1,
        }
    }
}

/// Position fusions at most this often, and a repeated position only after
/// this long [s] (TargetEstimator's MINIMUM_TIME_BETWEEN_POS_FUSIONS_MS and
/// its repeat window).
const POS_FUSION_MIN_S: f64 = 0.5;
const POS_REPEAT_S: f64 = 1.0;
const VEL_FUSION_MIN_S: f64 = 0.1;
const VEL_REPEAT_S: f64 = 0.2;
/// Without a message this long the target counts as stopped [s]
/// (GPS_MESSAGE_STALE_TIMEOUT_MS).
pub const STALE_S: f64 = 3.0;
/// The estimate's acceleration bound [m/s^2] (ACCELERATION_SATURATION).
const ACCEL_MAX: f64 = 20.0;
/// The smoothing model's natural frequency [rad/s] and damping.
const FILTER_WN: f64 = 1.0;
const FILTER_ZETA: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// The target's course follows its velocity only above this speed [m/s].
const COURSE_MIN_SPEED: f64 = 1.0;
/// The orbit angle's acceleration (over the distance) [m/s^2].
const ORBIT_ACCEL: f64 = 2.0;
/// Outside this height error the vehicle climbs or descends first, holding
/// its horizontal position [m] (ALT_ACCEPTANCE_THRESHOLD).
const ALT_ACCEPT_M: f64 = 3.0;
/// Below this height above the ground: climb at EMERGENCY_CLIMB_M_S, hold
/// the horizontal position (MINIMUM_SAFETY_ALTITUDE).
pub const SAFETY_ALT_M: f64 = 1.0;
pub const EMERGENCY_CLIMB_M_S: f64 = 0.5;
/// The vehicle turns to the target only farther than this [m].
const YAW_MIN_DIST_M: f64 = 1.0;
/// RC adjustment rates: height [m/s], distance [m/s], angle [rad/s]; each
/// only while the vehicle is within half a second of the setting.
const RC_HEIGHT_RATE: f64 = 1.5;
const RC_DISTANCE_RATE: f64 = 2.0;
const RC_ANGLE_RATE: f64 = 1.5;
const RC_WINDOW_S: f64 = 0.5;
/// The RC-adjusted height and distance bounds [m].
const RC_MAX_M: f64 = 100.0;

/// The target estimator: an alpha-beta-gamma filter per axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TargetEstimate {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub acc: [f64; 3],
    /// a position has been fused
    pub valid: bool,
    /// no message for STALE_S: velocity and acceleration held at zero
    pub stale: bool,
    last_msg_s: Option<f64>,
    last_pos_fuse_s: Option<f64>,
    last_vel_fuse_s: Option<f64>,
    pos_old: [f64; 3],
    vel_old: Option<[f64; 3]>,
}

/// The filter's gains for FLW_TGT_RS (clamped to [0.1, 1]): position
/// (G_p, H_p, K_p) and velocity (G_v, H_v).
pub fn gains(rs: f64) -> ([f64; 3], [f64; 2]) {
    let b = rs.clamp(0.1, 1.0).cbrt();
    let p = [
        1.0 - b * b * b,
        1.5 * (1.0 - b).powi(2) * (1.0 + b),
        0.5 * (1.0 - b).powi(3),
    ];
    let bv = 0.9 * b;
    (p, [1.0 - bv * bv, (1.0 - bv).powi(2)])
}

/// A measurement is fused at most every `min` [s], and one that repeats
/// the last fused value only after `repeat` [s] (QGC sends the same fix
/// several times a second); `last`: the last fusion's time.
fn fusion_due(now: f64, last: Option<f64>, min: f64, repeat: f64, moved: bool) -> bool {
    last.is_none_or(|t| now - t >= min && (moved || now - t > repeat))
}

/// Two measurements differ.
fn moved(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).any(|i| (a[i] - b[i]).abs() > 1e-6)
}

/// The time since the last fusion, for the gains' rates (20 s at the first).
fn since(now: f64, last: Option<f64>) -> f64 {
    last.map_or(20.0, |t| (now - t).clamp(1e-3, 20.0))
}

impl TargetEstimate {
    /// Moves the estimate to `now` [s] (constant acceleration); a target
    /// silent for STALE_S stops where it was.
    pub fn predict(&mut self, dt: f64, now: f64) {
        if !self.valid {
            return;
        }
        let dt = dt.clamp(1e-3, 2.0);
        for i in 0..3 {
            self.pos[i] += self.vel[i] * dt + 0.5 * self.acc[i] * dt * dt;
            self.vel[i] += self.acc[i] * dt;
        }
        self.stale = self.last_msg_s.is_none_or(|t| now - t >= STALE_S);
        if self.stale {
            self.vel = [0.0; 3];
            self.acc = [0.0; 3];
        }
    }

    /// Folds in one FOLLOW_TARGET at `now` [s]: a position (world, above
    /// home) and, when all three components are finite, a velocity. A
    /// report of the velocity alone moves an estimate that has a position
    /// (and keeps it from going stale); before a position it is dropped.
    pub fn measure(&mut self, now: f64, pos: Option<[f64; 3]>, vel: Option<[f64; 3]>, rs: f64) {
        let vel = vel.filter(|v| v.iter().all(|x| x.is_finite()));
        let Some(pos) = pos.filter(|p| p.iter().all(|x| x.is_finite())) else {
            if self.valid && vel.is_some() {
                self.last_msg_s = Some(now);
                self.fuse_velocity(now, vel, rs);
                self.stale = false;
            }
            return;
        };
        if self.last_msg_s.is_none() {
            self.pos = pos;
            self.vel = vel.unwrap_or([0.0; 3]);
            self.acc = [0.0; 3];
            self.pos_old = pos;
            self.vel_old = vel;
        }
        self.last_msg_s = Some(now);
        let (gp, _) = gains(rs);
        let last = self.last_pos_fuse_s;
        if fusion_due(
            now,
            last,
            POS_FUSION_MIN_S,
            POS_REPEAT_S,
            moved(pos, self.pos_old),
        ) {
            let dt = since(now, last);
            self.last_pos_fuse_s = Some(now);
            for i in 0..3 {
                let e = pos[i] - self.pos[i];
                self.pos[i] += gp[0] * e;
                self.vel[i] += gp[1] / dt * e;
                self.acc[i] += 2.0 * gp[2] / (dt * dt) * e;
            }
            self.pos_old = pos;
            self.valid = true;
        }
        self.fuse_velocity(now, vel, rs);
        self.stale = false;
    }

    /// The velocity part of a report (at most every VEL_FUSION_MIN_S, a
    /// repeated value only after VEL_REPEAT_S).
    fn fuse_velocity(&mut self, now: f64, vel: Option<[f64; 3]>, rs: f64) {
        let (_, gv) = gains(rs);
        if let Some(v) = vel {
            let last = self.last_vel_fuse_s;
            let changed = self.vel_old.is_none_or(|o| moved(v, o));
            if self.valid && fusion_due(now, last, VEL_FUSION_MIN_S, VEL_REPEAT_S, changed) {
                let dt = since(now, last);
                self.last_vel_fuse_s = Some(now);
                for i in 0..3 {
                    let e = v[i] - self.vel[i];
                    self.vel[i] += gv[0] * e;
                    self.acc[i] += gv[1] / dt * e;
                }
                self.vel_old = Some(v);
            }
        }
        for a in self.acc.iter_mut() {
            *a = a.clamp(-ACCEL_MAX, ACCEL_MAX);
        }
    }
}

/// What the task asks of the vehicle this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FollowOutput {
    /// no target yet: brake and hold the altitude
    Hover,
    /// too low: climb at EMERGENCY_CLIMB_M_S, horizontally braking
    EmergencyAscent,
    /// fly to `xy` with the feed-forward velocity `vel` (None: hold the
    /// horizontal position, the height comes first), at `z` above home,
    /// heading `yaw` (None: keep)
    Track {
        xy: [f64; 2],
        vel: Option<[f64; 2]>,
        z: f64,
        yaw: Option<f64>,
    },
}

/// The flight task, built on entering the mode (PX4 builds its task and
/// estimator on entry, so targets sent before it are not kept).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowTask {
    pub target: TargetEstimate,
    /// the smoothed target position and velocity (None: not yet)
    filtered: Option<([f64; 3], [f64; 3])>,
    /// the target's course, NED [rad]
    pub course: f64,
    /// the orbit angle setpoint (NED, unwrapped) and its rate [rad], [rad/s]
    pub orbit_angle: f64,
    orbit_rate: f64,
    /// the settings as the sticks have adjusted them
    pub distance_m: f64,
    pub height_m: f64,
    pub angle_rad: f64,
}

/// Where the vehicle is, for the task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ownship {
    pub pos: [f64; 3],
    /// height above the ground (the range finder; None: above home)
    pub agl: Option<f64>,
    /// the altitude setpoint [m above home]
    pub z_sp: f64,
}

impl FollowTask {
    pub fn new(s: &FollowSettings) -> FollowTask {
        FollowTask {
            target: TargetEstimate::default(),
            filtered: None,
            course: 0.0,
            orbit_angle: 0.0,
            orbit_rate: 0.0,
            distance_m: s.distance_m,
            height_m: s.height_m,
            angle_rad: wrap_pi(s.angle_deg.to_radians()),
        }
    }

    /// A parameter was written while following: it replaces the setting.
    pub fn settings_changed(&mut self, old: &FollowSettings, new: &FollowSettings) {
        if old.distance_m != new.distance_m {
            self.distance_m = new.distance_m;
        }
        if old.height_m != new.height_m {
            self.height_m = new.height_m;
        }
        if old.angle_deg != new.angle_deg {
            self.angle_rad = wrap_pi(new.angle_deg.to_radians());
        }
    }

    /// The desired position's offset from the target at orbit angle `a`
    /// (world frame).
    fn offset(&self, a: f64) -> [f64; 2] {
        [self.distance_m * a.cos(), -self.distance_m * a.sin()]
    }

    /// One tick: sticks (forward, right, throttle centred at 0, each in
    /// [-1, 1] after the deadzone), then the setpoints.
    pub fn update(
        &mut self,
        dt: f64,
        now: f64,
        s: &FollowSettings,
        me: Ownship,
        sticks: Option<[f64; 3]>,
    ) -> FollowOutput {
        self.target.predict(dt, now);
        if !self.target.valid {
            self.filtered = None;
            return FollowOutput::Hover;
        }
        let t = &self.target;
        // the second-order model on the estimate, its velocity fed forward
        let (mut fp, mut fv) = self.filtered.unwrap_or((t.pos, t.vel));
        if !fp.iter().chain(fv.iter()).all(|x| x.is_finite()) {
            (fp, fv) = (t.pos, t.vel);
        }
        for i in 0..3 {
            let a = FILTER_WN * FILTER_WN * (t.pos[i] - fp[i])
                + 2.0 * FILTER_ZETA * FILTER_WN * (t.vel[i] - fv[i]);
            fv[i] += a * dt;
            fp[i] += fv[i] * dt;
        }
        self.filtered = Some((fp, fv));
        if fv[0].hypot(fv[1]) >= COURSE_MIN_SPEED && t.vel[0].hypot(t.vel[1]) >= COURSE_MIN_SPEED {
            self.course = (-fv[1]).atan2(fv[0]);
        }
        let rel = [me.pos[0] - fp[0], me.pos[1] - fp[1]];
        let dist = rel[0].hypot(rel[1]);
        // the sticks adjust height, distance and angle while the vehicle
        // is close to what they set
        if let Some([fwd, right, thr]) = sticks {
            if (me.z_sp - me.pos[2]).abs() < RC_HEIGHT_RATE * RC_WINDOW_S {
                self.height_m =
                    (self.height_m + RC_HEIGHT_RATE * thr * dt).clamp(SAFETY_ALT_M, RC_MAX_M);
            }
            if (dist - self.distance_m).abs() < RC_DISTANCE_RATE * RC_WINDOW_S {
                self.distance_m =
                    (self.distance_m + RC_DISTANCE_RATE * fwd * dt).clamp(YAW_MIN_DIST_M, RC_MAX_M);
            }
            let measured = (-rel[1]).atan2(rel[0]);
            if wrap_pi(measured - self.orbit_angle).abs() < RC_ANGLE_RATE * RC_WINDOW_S {
                let rate = RC_ANGLE_RATE.min(s.max_vel_m_s / self.distance_m);
                self.angle_rad = wrap_pi(self.angle_rad + rate * right * dt);
            }
        }
        // the orbit angle moves to course + follow angle within the rate
        // MAX_VEL / DST and the acceleration 2 / DST (PX4 also bounds its jerk)
        let goal = self.orbit_angle + wrap_pi(self.course + self.angle_rad - self.orbit_angle);
        let amax = ORBIT_ACCEL / self.distance_m;
        let vmax = s.max_vel_m_s.max(0.0) / self.distance_m;
        let err = goal - self.orbit_angle;
        let want = err.signum() * vmax.min((2.0 * amax * err.abs()).sqrt());
        self.orbit_rate += (want - self.orbit_rate).clamp(-amax * dt, amax * dt);
        self.orbit_angle += self.orbit_rate * dt;
        let a = self.orbit_angle;
        let off = self.offset(a);
        let xy = [fp[0] + off[0], fp[1] + off[1]];
        let agl = me.agl.unwrap_or(me.pos[2]);
        let z = match s.alt_mode {
            1 => me.pos[2] - agl + self.height_m,
            2 => fp[2] + self.height_m,
            _ => self.height_m,
        };
        if agl < SAFETY_ALT_M {
            return FollowOutput::EmergencyAscent;
        }
        // d/dt of the offset: the orbit's tangential velocity
        let r = self.orbit_rate * self.distance_m;
        let tangential = [-r * a.sin(), -r * a.cos()];
        let vel = ((z - me.pos[2]).abs() < ALT_ACCEPT_M)
            .then(|| [fv[0] + tangential[0], fv[1] + tangential[1]]);
        let yaw = (dist > YAW_MIN_DIST_M).then(|| (-rel[1]).atan2(-rel[0]));
        FollowOutput::Track { xy, vel, z, yaw }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_pxs_at_the_ends_of_the_responsiveness_range() {
        let (p, v) = gains(0.1);
        assert!((p[0] - 0.9).abs() < 1e-3 && (p[1] - 0.631).abs() < 1e-3);
        assert!((p[2] - 0.077).abs() < 1e-3);
        assert!((v[0] - 0.826).abs() < 1e-3 && (v[1] - 0.339).abs() < 1e-3);
        let (p, v) = gains(1.0);
        assert_eq!(p, [0.0, 0.0, 0.0]);
        assert!((v[0] - 0.19).abs() < 1e-9 && (v[1] - 0.01).abs() < 1e-9);
        // below 0.1 it is clamped (MAVSDK's example asks for 0.02)
        assert_eq!(gains(0.02), gains(0.1));
    }

    /// A target moving north at 2 m/s, reported at 1 Hz with its
    /// velocity: the estimate converges onto it within a few messages.
    #[test]
    fn the_estimate_tracks_a_moving_target() {
        let mut e = TargetEstimate::default();
        let dt = 0.01;
        let mut t = 0.0;
        for k in 0..2000 {
            t = k as f64 * dt;
            e.predict(dt, t);
            if k % 100 == 0 {
                e.measure(t, Some([2.0 * t, 5.0, 0.0]), Some([2.0, 0.0, 0.0]), 0.1);
            }
        }
        assert!(e.valid && !e.stale);
        assert!((e.pos[0] - 2.0 * t).abs() < 0.3, "{:?} at {t}", e.pos);
        assert!((e.vel[0] - 2.0).abs() < 0.1, "{:?}", e.vel);
        // silent: after STALE_S it stops where it was
        for k in 0..400 {
            e.predict(dt, t + (k + 1) as f64 * dt);
        }
        assert!(e.stale && e.vel == [0.0; 3]);
    }

    #[test]
    fn non_finite_positions_are_ignored_and_nan_velocity_is_none() {
        let mut e = TargetEstimate::default();
        e.measure(0.0, Some([f64::NAN, 0.0, 0.0]), None, 0.1);
        assert!(!e.valid);
        // a velocity alone before any position: dropped
        e.measure(0.0, None, Some([1.0, 0.0, 0.0]), 0.1);
        assert!(!e.valid);
        e.measure(0.0, Some([1.0, 2.0, 3.0]), Some([f64::NAN, 0.0, 0.0]), 0.1);
        assert!(e.valid && e.vel == [0.0; 3] && e.pos == [1.0, 2.0, 3.0]);
        // then a velocity alone moves it
        e.measure(1.0, None, Some([1.0, 0.0, 0.0]), 0.1);
        assert!(e.vel[0] > 0.5, "{:?}", e.vel);
    }

    /// A stationary target: its course stays north, so at FLW_TGT_FA 180
    /// the vehicle is placed south of it at FLW_TGT_DST, facing north,
    /// at FLW_TGT_HT above home.
    #[test]
    fn a_stationary_target_is_followed_from_behind_its_course() {
        let s = FollowSettings::default();
        let mut task = FollowTask::new(&s);
        let me = Ownship {
            pos: [-5.0, 0.0, 8.0],
            agl: None,
            z_sp: 8.0,
        };
        let mut out = FollowOutput::Hover;
        for k in 0..3000 {
            let t = k as f64 * 0.01;
            if k % 100 == 0 {
                task.target
                    .measure(t, Some([10.0, 0.0, 0.0]), Some([0.0; 3]), 0.1);
            }
            out = task.update(0.01, t, &s, me, None);
        }
        let FollowOutput::Track { xy, vel, z, yaw } = out else {
            panic!("{out:?}");
        };
        assert!((xy[0] - 2.0).abs() < 0.05 && xy[1].abs() < 0.05, "{xy:?}");
        assert!(vel.is_some_and(|v| v[0].hypot(v[1]) < 0.05), "{vel:?}");
        assert_eq!(z, 8.0);
        assert!(yaw.is_some_and(|y| y.abs() < 0.01), "{yaw:?}");
        // too low: the emergency ascent
        let low = Ownship {
            pos: [2.0, 0.0, 0.5],
            ..me
        };
        assert_eq!(
            task.update(0.01, 30.0, &s, low, None),
            FollowOutput::EmergencyAscent
        );
    }

    /// Moving east at 3 m/s (world -y), FLW_TGT_FA 90: the vehicle is to
    /// the right of the course (south), and flies with the target.
    #[test]
    fn a_moving_target_sets_the_course_and_the_follow_angle_turns_from_it() {
        let s = FollowSettings {
            angle_deg: 90.0,
            distance_m: 5.0,
            ..Default::default()
        };
        let mut task = FollowTask::new(&s);
        let mut out = FollowOutput::Hover;
        for k in 0..4000 {
            let t = k as f64 * 0.01;
            if k % 100 == 0 {
                task.target
                    .measure(t, Some([0.0, -3.0 * t, 0.0]), Some([0.0, -3.0, 0.0]), 0.1);
            }
            let me = Ownship {
                pos: [0.0, -3.0 * t, 8.0],
                agl: Some(8.0),
                z_sp: 8.0,
            };
            out = task.update(0.01, t, &s, me, None);
        }
        let FollowOutput::Track { xy, vel, .. } = out else {
            panic!("{out:?}");
        };
        let ty = -3.0 * 39.99;
        assert!(
            (task.course - std::f64::consts::FRAC_PI_2).abs() < 0.01,
            "{}",
            task.course
        );
        assert!(
            (xy[0] + 5.0).abs() < 0.3 && (xy[1] - ty).abs() < 0.5,
            "{xy:?} vs {ty}"
        );
        let v = vel.unwrap();
        assert!(v[0].abs() < 0.1 && (v[1] + 3.0).abs() < 0.1, "{v:?}");
    }

    #[test]
    fn the_sticks_adjust_distance_height_and_angle_within_bounds() {
        let s = FollowSettings::default();
        let mut task = FollowTask::new(&s);
        task.target
            .measure(0.0, Some([0.0; 3]), Some([0.0; 3]), 0.1);
        // on station: south of the target at 8 m, height reached
        task.orbit_angle = std::f64::consts::PI;
        let me = Ownship {
            pos: [-8.0, 0.0, 8.0],
            agl: None,
            z_sp: 8.0,
        };
        for k in 0..100 {
            task.update(0.01, k as f64 * 0.01, &s, me, Some([0.5, 0.5, 1.0]));
        }
        assert!((task.distance_m - 9.0).abs() < 0.05, "{}", task.distance_m);
        assert!((task.height_m - 9.5).abs() < 0.05, "{}", task.height_m);
        assert!(
            task.angle_rad < 0.0 && task.angle_rad > -3.0,
            "{}",
            task.angle_rad
        );
        // far from the setting, no adjustment
        let far = Ownship {
            pos: [-20.0, 0.0, 20.0],
            ..me
        };
        let before = (task.distance_m, task.height_m);
        task.update(0.01, 1.0, &s, far, Some([1.0, 0.0, 1.0]));
        assert_eq!((task.distance_m, task.height_m), before);
    }
}
