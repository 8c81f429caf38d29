//! The navigator: takeoff, loiter, goto, missions, RTL and land, as
//! targets for the position controller and the altitude loop (PX4's
//! `navigator` and flight tasks).

use super::*;
use crate::autopilot::mission::{Heading, MissionState, Step};
use crate::control::position::{Goal, Through};

/// Phases of a return to launch (PX4's RTL).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtlPhase {
    /// climb to the return altitude (if below it and away from home)
    Climb,
    /// fly home at the return altitude
    Return,
    /// descend to RTL_DESCEND_ALT above home
    Descend,
    /// hold at RTL_DESCEND_ALT for RTL_LAND_DELAY (-1: until told otherwise)
    Wait,
    /// fly the mission's landing (RTL_TYPE 1 to 4), reported as RTL
    Mission,
    /// descend and land at home
    Land,
}

/// Where a return goes (PX4's RTL_TYPE).
#[derive(Debug, Clone, PartialEq)]
pub enum RtlPlan {
    /// straight to a point (home or a rally point), then land there
    Point([f64; 2]),
    /// straight to the first position of the mission landing (the items
    /// after DO_LAND_START), then fly them
    MissionLanding { seq: usize, xy: [f64; 2] },
    /// on along the mission from the current item to its landing
    MissionForward,
    /// back along the mission's waypoints, then home
    Reverse(Vec<[f64; 2]>),
}

/// Horizontal flight settings (PX4 parameter names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavSettings {
    /// MPC_TILTMAX_AIR [rad]
    pub max_tilt: f64,
    /// MPC_YAWRAUTO_MAX [rad/s]
    pub yaw_rate_max: f64,
    /// NAV_ACC_RAD: waypoint acceptance radius [m]
    pub acceptance_radius_m: f64,
    /// RTL_RETURN_ALT [m above home]
    pub rtl_return_alt_m: f64,
    /// below this height landing slows to MPC_LAND_SPEED [m] (MPC_LAND_ALT1)
    pub land_alt1_m: f64,
    /// RTL_DESCEND_ALT: height above home reached before the landing [m]
    pub rtl_descend_alt_m: f64,
    /// RTL_TYPE (0 to 4)
    pub rtl_type: u8,
    /// RTL_LAND_DELAY: hold at RTL_DESCEND_ALT before landing [s] (-1: no landing)
    pub rtl_land_delay_s: f64,
    /// RTL_CONE_ANG: half-angle of the return altitude cone [deg] (0: none)
    pub rtl_cone_deg: f64,
    /// RTL_MIN_DIST: within this of the destination the cone applies [m]
    pub rtl_min_dist_m: f64,
    /// MPC_YAW_MODE
    pub yaw_mode: YawMode,
}

/// Circling a point (DO_ORBIT, NAV_LOITER_TURNS), PX4 v1.16's orbit flight
/// task (`flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp`): first the
/// approach, a straight flight on the position trajectory to the nearest
/// point of the circle (facing the centre), then, once on the circle, a
/// velocity along it that ramps up at MPC_ACC_HOR from rest, with a radial
/// correction onto it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    pub center: [f64; 2],
    /// [m], positive clockwise seen from above
    pub radius: f64,
    /// tangential speed asked [m/s] (>= 0)
    pub speed: f64,
    /// angle still to fly [rad] (None: circle until told otherwise)
    pub remaining: Option<f64>,
    /// the bearing from the centre last tick, once on the circle
    last_angle: Option<f64>,
    pub yaw: OrbitYaw,
    /// still flying to the circle (PX4's `_in_circle_approach`)
    pub approach: bool,
    /// the tangential speed flown, ramping toward `speed` [m/s]
    pub along: f64,
    /// the heading when the orbit was commanded [rad] (OrbitYaw::Initial)
    pub heading0: f64,
}

/// Within this of the radius the vehicle is on the circle [m] (PX4's
/// `_horizontal_acceptance_radius`).
pub const ORBIT_ON_CIRCLE_M: f64 = 2.0;
/// ... and within this of the orbit's altitude [m] (PX4's NAV_MC_ALT_RAD
/// default).
pub const NAV_MC_ALT_RAD: f64 = 0.8;
/// Largest orbit speed [m/s] (FlightTaskOrbit's `_velocity_max`).
pub const ORBIT_SPEED_MAX: f64 = 10.0;
/// Largest centripetal acceleration of an orbit [m/s^2]
/// (FlightTaskOrbit's `_acceleration_max`): v <= sqrt(2 r).
pub const ORBIT_ACCEL_MAX: f64 = 2.0;

/// Heading while circling (MAV_CMD_DO_ORBIT param3, ORBIT_YAW_BEHAVIOUR).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrbitYaw {
    /// 0: front to the centre (the default)
    FaceCenter,
    /// 1 (also 2 and 4 here): keep the heading the orbit began with
    Initial,
    /// 3: front along the circle
    Tangent,
}

impl Orbit {
    pub fn new(center: [f64; 2], radius: f64, speed: f64, turns: Option<f64>) -> Orbit {
        Orbit {
            center,
            radius,
            speed,
            remaining: turns.map(|n| n * std::f64::consts::TAU),
            last_angle: None,
            yaw: OrbitYaw::FaceCenter,
            approach: true,
            along: 0.0,
            heading0: 0.0,
        }
    }

    /// Whether `pos` is on the circle, `z_err` [m] from its altitude (PX4's
    /// `_is_position_on_circle`).
    pub fn on_circle(&self, pos: [f64; 2], z_err: f64) -> bool {
        let d = (pos[0] - self.center[0]).hypot(pos[1] - self.center[1]);
        (d - self.radius.abs()).abs() < ORBIT_ON_CIRCLE_M && z_err.abs() < NAV_MC_ALT_RAD
    }

    /// The nearest point of the circle to `pos` (from the centre itself,
    /// the point north of it).
    pub fn nearest(&self, pos: [f64; 2]) -> [f64; 2] {
        let rel = [pos[0] - self.center[0], pos[1] - self.center[1]];
        let d = rel[0].hypot(rel[1]);
        let u = if d < 1e-6 {
            [1.0, 0.0]
        } else {
            [rel[0] / d, rel[1] / d]
        };
        let r = self.radius.abs();
        [self.center[0] + u[0] * r, self.center[1] + u[1] * r]
    }

    /// What to fly at `pos`, `z_err` [m] from the orbit's altitude, for a
    /// step of `dt` [s]: during the approach the nearest point of the
    /// circle at `cruise` [m/s]; on the circle (the approach ends there for
    /// good) a velocity along it that ramps at `accel` [m/s^2], plus the
    /// radial error at 1 /s, within `max` [m/s]. Counts the angle flown on
    /// the circle.
    pub fn goal(&mut self, pos: [f64; 2], z_err: f64, limits: (f64, f64, f64), dt: f64) -> Goal {
        let (cruise, accel, max) = limits;
        if self.approach {
            if !self.on_circle(pos, z_err) {
                self.last_angle = None;
                return Goal::Position {
                    xy: self.nearest(pos),
                    speed: cruise,
                };
            }
            self.approach = false;
        }
        let rel = [pos[0] - self.center[0], pos[1] - self.center[1]];
        let d = rel[0].hypot(rel[1]);
        let r = self.radius.abs();
        let u = if d < 1e-6 {
            [1.0, 0.0]
        } else {
            [rel[0] / d, rel[1] / d]
        };
        // clockwise from above in x north, y west
        let dir = self.radius.signum();
        let t = [dir * u[1], -dir * u[0]];
        self.along += (self.speed - self.along).clamp(-accel * dt, accel * dt);
        let radial = r - d;
        let v = [
            self.along * t[0] + radial * u[0],
            self.along * t[1] + radial * u[1],
        ];
        let a = rel[1].atan2(rel[0]);
        if let (Some(last), Some(rem)) = (self.last_angle, self.remaining.as_mut()) {
            *rem -= crate::model::wrap_pi(a - last).abs();
        }
        self.last_angle = Some(a);
        let n = v[0].hypot(v[1]);
        Goal::Velocity(if n > max {
            [v[0] * max / n, v[1] * max / n]
        } else {
            v
        })
    }

    /// All turns flown.
    pub fn done(&self) -> bool {
        self.remaining.is_some_and(|r| r <= 0.0)
    }

    /// Heading that faces the centre from `pos` [rad].
    pub fn facing(&self, pos: [f64; 2]) -> f64 {
        (self.center[1] - pos[1]).atan2(self.center[0] - pos[0])
    }
}

/// Stick deadzone (PX4's MAN_DEADZONE is 0.1 on the throttle).
pub const STICK_DEADZONE: f64 = 0.05;

/// A stick deflection in [-1, 1] past the [`STICK_DEADZONE`], rescaled to
/// [-1, 1] (0 inside it).
fn deadzone(v: f64) -> f64 {
    if v.abs() < STICK_DEADZONE {
        0.0
    } else {
        (v - STICK_DEADZONE * v.signum()) / (1.0 - STICK_DEADZONE)
    }
}
/// Largest stick velocity [m/s] (PX4's MPC_VEL_MANUAL).
pub const MPC_VEL_MANUAL: f64 = 10.0;
/// Largest stick yaw rate [deg/s] (PX4's MPC_MAN_Y_MAX).
pub const MPC_MAN_Y_MAX: f64 = 150.0;

/// Heading in auto modes (PX4's MPC_YAW_MODE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum YawMode {
    /// 0: face the next waypoint
    TowardWaypoint = 0,
    /// 4: keep the heading
    Hold = 4,
}

impl Default for NavSettings {
    fn default() -> Self {
        NavSettings {
            max_tilt: 35f64.to_radians(),
            yaw_rate_max: 45f64.to_radians(),
            acceptance_radius_m: 2.0,
            rtl_return_alt_m: 30.0,
            land_alt1_m: 10.0,
            rtl_descend_alt_m: 10.0,
            rtl_type: 0,
            rtl_land_delay_s: 0.0,
            rtl_cone_deg: 45.0,
            rtl_min_dist_m: 10.0,
            yaw_mode: YawMode::TowardWaypoint,
        }
    }
}

impl Autopilot {
    /// Heads for `xy` at the goto speed, facing it while far away.
    pub(super) fn fly_to(&mut self, xy: [f64; 2]) {
        let speed = self.speed.unwrap_or(self.pos_ctl.limits.cruise_m_s);
        self.pos_ctl.set_goal(Goal::Position { xy, speed });
        self.yaw_to_goal = self.nav.yaw_mode == YawMode::TowardWaypoint;
        self.yaw_goal = None;
        self.yaw_rate_sp = None;
    }

    pub(super) fn clear_heading(&mut self) {
        self.yaw_goal = None;
        self.yaw_rate_sp = None;
        self.yaw_to_goal = false;
    }

    /// The altitude where the current climb or descent stops when braked
    /// at the reference model's acceleration limits [m].
    pub(super) fn vertical_stop(&self) -> f64 {
        let r = &self.alt.refm;
        let a = if r.v > 0.0 { r.a_down } else { r.a_up };
        r.z + r.v * r.v.abs() / (2.0 * a.max(0.1))
    }

    /// A climb-rate setpoint (offboard, sticks, ...) stops at `max_alt_m`:
    /// when the reference would brake to a stop at the limit, it holds there.
    pub(super) fn limit_climb(&mut self) {
        if self.climb_rate.is_some_and(|v| v > 0.0) && self.vertical_stop() >= self.max_alt {
            self.climb_rate = None;
            self.setpoint_z = self.max_alt;
            if !self.alt_limited {
                self.alt_limited = true;
                self.event(
                    Severity::Warning,
                    format!("Altitude limit {:.0} m reached: holding", self.max_alt),
                );
            }
        } else if !self.climb_rate.is_some_and(|v| v > 0.0) && self.setpoint_z < self.max_alt - 1.0
        {
            // re-armed only once the climb is given up: a climb-rate
            // stream that keeps asking is told once, not at its rate
            self.alt_limited = false;
        }
    }

    /// Horizontal distance from the vehicle to `xy` [m].
    pub(super) fn distance_to(&self, xy: [f64; 2]) -> f64 {
        let p = self.est.pos;
        ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt()
    }

    /// Yaw setpoint for this tick: an offboard rate, a heading goal, or the
    /// direction of travel toward a far position goal, at the yaw-rate limit.
    pub(super) fn update_yaw(&mut self, dt: f64) {
        use crate::model::wrap_pi;
        if let Some(r) = self.yaw_rate_sp {
            self.yaw_sp = wrap_pi(self.yaw_sp + r * dt);
            return;
        }
        let goal = if let Some((y, rate)) = self.yaw_goal {
            Some((y, rate))
        } else if self.yaw_to_goal {
            match self.pos_ctl.goal() {
                Goal::Position { xy, .. } if self.distance_to(xy) > 2.0 => {
                    let p = self.est.pos;
                    Some(((xy[1] - p[1]).atan2(xy[0] - p[0]), self.nav.yaw_rate_max))
                }
                _ => None,
            }
        } else {
            None
        };
        if let Some((y, rate)) = goal {
            let err = wrap_pi(y - self.yaw_sp);
            let step = rate * dt;
            self.yaw_sp = wrap_pi(self.yaw_sp + err.clamp(-step, step));
        }
    }

    /// Land or RTL (which lands where it is).
    pub(super) fn landing_mode(&self) -> bool {
        matches!(self.mode, FlightMode::Land | FlightMode::Rtl)
    }

    /// Descending to land (Land or RTL mode, or a mission's land item).
    pub(super) fn is_landing(&self) -> bool {
        (self.mode == FlightMode::Land && self.land_xy.is_none())
            || (self.mode == FlightMode::Rtl && self.rtl_phase == RtlPhase::Land)
            || (self.flying_mission()
                && self.land_xy.is_none()
                && self
                    .mission
                    .get(self.mission_seq)
                    .is_some_and(|i| matches!(i.step, Step::Land(_))))
    }

    /// Mission mode, or an RTL flying the mission's landing.
    pub(super) fn flying_mission(&self) -> bool {
        self.mode == FlightMode::Mission
            || (self.mode == FlightMode::Rtl && self.rtl_phase == RtlPhase::Mission)
    }

    pub(super) fn mission_reached(&mut self) {
        self.events.push(Event {
            severity: Severity::Info,
            text: format!("Mission item {} reached", self.mission_seq),
            reached: Some(self.mission_seq as u16),
        });
        self.mission_seq += 1;
        self.item_started = false;
        self.hold_until = None;
        if self.mission_seq >= self.mission.len() {
            self.mission_seq = self.mission.len().saturating_sub(1);
            self.mission_state = MissionState::Complete;
            if self.mode == FlightMode::Mission {
                self.mode = FlightMode::Hold;
                self.climb_rate = None;
            } else if self.flying_mission() {
                // an RTL whose mission ran out before a landing lands here
                self.rtl_phase = RtlPhase::Land;
                self.climb_rate = Some(-self.land_speed);
            }
            self.event(Severity::Info, "Mission complete");
        }
    }

    /// The position of the next mission item that has one, as PX4's
    /// navigator fills the triplet's `next`: items without a position are
    /// passed over, a pending DO_JUMP is followed; None when the next
    /// position item has none of its own (it holds where it is), or is a
    /// takeoff or a return.
    fn next_position(&self) -> Option<[f64; 2]> {
        let mut seq = self.mission_seq + 1;
        // jumps taken on the way (their counters are not spent yet)
        let mut taken: Vec<usize> = Vec::new();
        for _ in 0..2 * self.mission.len() + 2 {
            let item = self.mission.get(seq)?;
            match item.step {
                Step::Waypoint { xy, .. }
                | Step::LoiterUnlimited { xy, .. }
                | Step::LoiterTurns { xy, .. } => return xy,
                Step::Land(xy) => return xy,
                Step::Takeoff(_) | Step::ReturnToLaunch => return None,
                Step::Jump { target, repeat } => {
                    let done = self.jump_counts.get(seq).copied().unwrap_or(0)
                        + taken.iter().filter(|&&j| j == seq).count() as u32;
                    if done < repeat && (target as usize) < self.mission.len() {
                        taken.push(seq);
                        seq = target as usize;
                        continue;
                    }
                }
                Step::Speed(_)
                | Step::Yaw { .. }
                | Step::SetHome(_)
                | Step::LandStart
                | Step::Actuators(_)
                | Step::Skip => {}
            }
            seq += 1;
        }
        None
    }

    /// Runs the current mission item.
    pub(super) fn run_mission(&mut self) {
        let Some(item) = self.mission.get(self.mission_seq).cloned() else {
            return;
        };
        let z = self.est.pos[2];
        let vz = self.est.vel[2];
        if !self.item_started {
            self.item_started = true;
            let launch_to = |v: &mut Autopilot, a: f64| {
                if !v.airborne && !v.launching && a >= 0.5 {
                    v.alt.reset(z);
                    v.att.reset();
                    v.launching = true;
                    v.touchdown_tick = None;
                }
                v.setpoint_z = a;
                v.climb_rate = None;
            };
            match item.step {
                // a takeoff item climbs from where the vehicle is, never down
                Step::Takeoff(a) => launch_to(self, a.max(if self.airborne { z } else { 0.0 })),
                Step::Waypoint { xy, alt, .. } | Step::LoiterUnlimited { xy, alt } => {
                    let a = alt.unwrap_or(self.setpoint_z);
                    launch_to(self, a);
                    if let Some(p) = xy {
                        if self.airborne || self.launching {
                            self.fly_to(p);
                        }
                    }
                    self.mission_next = match item.step {
                        Step::Waypoint {
                            xy: Some(_),
                            hold,
                            yaw: None,
                            ..
                        } if hold <= 0.0 && item.autocontinue => self.next_position(),
                        _ => None,
                    };
                }
                Step::Land(xy) => match xy {
                    Some(p) if self.distance_to(p) > 0.5 => {
                        self.fly_to(p);
                        self.land_xy = Some(p);
                        self.climb_rate = None;
                        self.setpoint_z = z.max(0.0);
                    }
                    _ => self.climb_rate = Some(-self.land_speed),
                },
                Step::ReturnToLaunch => {
                    self.mission_reached();
                    let _ = self.apply(Command::ReturnToLaunch);
                    return;
                }
                Step::Speed(v) if v > 0.0 => {
                    let _ = self.apply(Command::SetSpeed(v.min(self.pos_ctl.limits.max_speed_m_s)));
                }
                Step::Speed(_) => {
                    let _ = self.apply(Command::ResetSpeed);
                }
                Step::LoiterTurns {
                    xy,
                    alt,
                    turns,
                    radius,
                } => {
                    let a = alt.unwrap_or(self.setpoint_z);
                    launch_to(self, a);
                    let here = [self.est.pos[0], self.est.pos[1]];
                    let speed = self.orbit_speed(None, radius);
                    self.orbit = Some(Orbit::new(xy.unwrap_or(here), radius, speed, Some(turns)));
                }
                Step::Yaw { heading, rate } => {
                    let target = match heading {
                        Heading::Absolute(y) => y,
                        Heading::Relative(d) => self.yaw_sp + d,
                    };
                    let r = rate
                        .unwrap_or(self.nav.yaw_rate_max)
                        .min(self.nav.yaw_rate_max);
                    self.yaw_goal = Some((crate::model::wrap_pi(target), r));
                    self.yaw_to_goal = false;
                    self.yaw_rate_sp = None;
                }
                Step::SetHome(xy) => {
                    let p = xy.unwrap_or([self.est.pos[0], self.est.pos[1]]);
                    self.home_xy = p;
                    self.event(Severity::Info, "Home set");
                }
                Step::Jump { target, repeat } => {
                    let seq = self.mission_seq;
                    if self.jump_counts.len() < self.mission.len() {
                        self.jump_counts.resize(self.mission.len(), 0);
                    }
                    let done = self.jump_counts[seq];
                    if done < repeat && (target as usize) < self.mission.len() {
                        self.jump_counts[seq] = done + 1;
                        self.mission_seq = target as usize;
                        self.item_started = false;
                        self.hold_until = None;
                        self.event(
                            Severity::Info,
                            format!("Mission: jump to item {target} ({}/{repeat})", done + 1),
                        );
                        return;
                    }
                }
                Step::Actuators(a) => self.outputs.set_actuators(a),
                Step::Skip | Step::LandStart => {}
            }
        }
        match item.step {
            Step::Skip
            | Step::Actuators(_)
            | Step::LandStart
            | Step::Speed(_)
            | Step::SetHome(_)
            | Step::Jump { .. } => self.mission_reached(),
            Step::Yaw { .. } => {
                let target = self.yaw_goal.map(|g| g.0).unwrap_or(self.yaw_sp);
                if crate::model::wrap_pi(self.est.att[2] - target).abs() < 3f64.to_radians() {
                    self.yaw_goal = None;
                    self.mission_reached();
                }
            }
            Step::LoiterTurns { .. } => {
                if self.orbit.is_none_or(|o| o.done()) {
                    self.orbit = None;
                    self.pos_ctl.brake();
                    self.mission_reached();
                }
            }
            Step::Takeoff(a) | Step::Waypoint { alt: Some(a), .. } if !self.airborne && a < 0.5 => {
                self.mission_reached()
            }
            Step::Waypoint { xy: Some(_), .. } if !self.airborne && !self.launching => {
                // on the ground without a climb: nothing to fly to
                self.mission_reached()
            }
            Step::Takeoff(_) | Step::Waypoint { .. } => {
                let (hold, xy, radius, yaw) = match item.step {
                    Step::Waypoint {
                        hold,
                        xy,
                        radius,
                        yaw,
                        ..
                    } => (hold, xy, radius, yaw),
                    _ => (0.0, None, None, None),
                };
                let radius = radius.unwrap_or(self.nav.acceptance_radius_m);
                let level = (z - self.setpoint_z).abs() < if xy.is_some() { 0.5 } else { 0.15 };
                let vertical = level && vz.abs() < 0.3;
                if let (Some(next), Step::Waypoint { .. }) = (self.mission_next, item.step) {
                    // through the waypoint once at its altitude, as PX4's
                    // flight task passes it at the speed the turn allows
                    let t = level.then_some(Through { next, radius });
                    self.pos_ctl.set_through(t);
                }
                let horizontal = xy.is_none_or(|p| self.distance_to(p) < radius);
                let mut there = self.airborne && vertical && horizontal;
                if let (true, Some(y)) = (there, yaw) {
                    // the item's heading is turned to at the waypoint
                    if self.yaw_goal.is_none_or(|g| g.0 != y) {
                        self.yaw_goal = Some((y, self.nav.yaw_rate_max));
                        self.yaw_to_goal = false;
                    }
                    there = crate::model::wrap_pi(self.est.att[2] - y).abs() < 5f64.to_radians();
                }
                if there && self.hold_until.is_none() {
                    // an RTL along the mission skips its holds (PX4's
                    // RtlMissionFast)
                    let hold = if self.mode == FlightMode::Rtl {
                        0.0
                    } else {
                        hold
                    };
                    self.hold_until = Some(self.tick.saturating_add((hold / self.dt) as u64));
                }
                if self.hold_until.is_some_and(|t| self.tick >= t) {
                    self.mission_reached();
                }
            }
            Step::Land(_) => {
                if let Some(p) = self.land_xy {
                    if self.distance_to(p) < 0.5 && self.pos_ctl.remaining() < 0.05 {
                        self.land_xy = None;
                        self.climb_rate = Some(-self.land_speed);
                    }
                }
            }
            Step::LoiterUnlimited { .. } | Step::ReturnToLaunch => {}
        }
    }

    /// Pilot sticks in Position and Altitude modes (PX4's manual flight
    /// tasks): forward/right command a body-frame velocity up to
    /// MPC_VEL_MANUAL, throttle a climb rate up to MPC_Z_VEL_MAX_UP/DN,
    /// yaw a rate up to MPC_MAN_Y_MAX. Centred sticks hold: Position mode
    /// brakes and locks the position, Altitude mode holds zero velocity.
    /// Sticks older than COM_RC_LOSS_T count as centred.
    /// The sticks, if they came within COM_RC_LOSS_T.
    pub(super) fn fresh_sticks(&self) -> Option<Sticks> {
        self.sticks
            .filter(|(_, t)| (self.tick.saturating_sub(*t) as f64) * self.dt <= self.rc_loss_s)
            .map(|(s, _)| s)
    }

    /// MANUAL_CONTROL counts as the RC (COM_RC_IN_MODE 1, 2 or 3).
    pub(super) fn rc_input_on(&self) -> bool {
        matches!(self.rc_in_mode, 1..=3)
    }

    /// Armed on the ground in Position or Altitude mode, a throttle stick
    /// that asks to climb faster than 0.3 m/s takes off (PX4's manual
    /// takeoff: FlightTaskManualAltitude's takeoff check).
    pub(super) fn sticks_launch(&mut self) {
        let manual = matches!(self.mode, FlightMode::Posctl | FlightMode::Altctl);
        if !manual || self.launching || !self.flyable() {
            return;
        }
        let Some(s) = self.fresh_sticks() else {
            return;
        };
        if deadzone(2.0 * (s.throttle - 0.5)) * self.alt.refm.v_up > 0.3 {
            let z = self.est.pos[2];
            self.alt.reset(z);
            self.att.reset();
            self.setpoint_z = z;
            self.launching = true;
            self.touchdown_tick = None;
        }
    }

    pub(super) fn run_sticks(&mut self) {
        let manual = matches!(self.mode, FlightMode::Posctl | FlightMode::Altctl);
        let fresh = self.fresh_sticks();
        if !manual || fresh.is_none() && !self.sticks_xy && !self.sticks_z {
            if !manual {
                self.sticks_xy = false;
                self.sticks_z = false;
            }
            return;
        }
        let s = fresh.unwrap_or(Sticks {
            throttle: 0.5,
            ..Default::default()
        });
        let dead = deadzone;
        let (f, r) = (dead(s.forward), dead(s.right));
        let vmax = MPC_VEL_MANUAL.min(self.pos_ctl.limits.max_speed_m_s);
        let psi = self.est.att[2];
        let (sn, cs) = psi.sin_cos();
        // forward (cos, sin) and right (sin, -cos) in x north, y west
        let v = [vmax * (f * cs + r * sn), vmax * (f * sn - r * cs)];
        // outside the fence, sticks that lead further out count as centred
        // (the brake holds), whatever manual mode flies them
        let (f, r) = if self.fence_refuses_velocity(v) {
            (0.0, 0.0)
        } else {
            (f, r)
        };
        if f != 0.0 || r != 0.0 {
            self.pos_ctl.set_goal(Goal::Velocity(v));
            self.clear_heading();
            self.sticks_xy = true;
        } else if self.sticks_xy {
            self.sticks_xy = false;
            if self.mode == FlightMode::Posctl {
                self.pos_ctl.brake();
            } else {
                self.pos_ctl.set_goal(Goal::Velocity([0.0; 2]));
            }
        }
        let climb = dead(2.0 * (s.throttle - 0.5));
        if climb != 0.0 {
            let v = if climb > 0.0 {
                climb * self.alt.refm.v_up
            } else {
                climb * self.alt.refm.v_down
            };
            self.climb_rate = Some(v);
            self.sticks_z = true;
        } else if self.sticks_z {
            self.sticks_z = false;
            self.setpoint_z = self.vertical_stop().clamp(0.0, self.max_alt);
            self.climb_rate = None;
        }
        let yaw = dead(s.yaw);
        // stick yaw is clockwise (NED) positive; plant yaw counter-clockwise
        self.yaw_rate_sp = (yaw != 0.0).then(|| -yaw * MPC_MAN_Y_MAX.to_radians());
    }

    /// Flies Follow Target: the task's position with its velocity fed
    /// forward (a position error closes at MPC_XY_P), its height, facing
    /// the target; the sticks adjust distance, angle and height.
    pub(super) fn run_follow(&mut self) {
        use super::follow::{FollowOutput, Ownship, EMERGENCY_CLIMB_M_S};
        let Some(mut task) = self.follow else { return };
        let now = self.tick as f64 * self.dt;
        let sticks = self.fresh_sticks().map(|s| {
            [
                deadzone(s.forward),
                deadzone(s.right),
                deadzone(2.0 * (s.throttle - 0.5)),
            ]
        });
        let me = Ownship {
            pos: self.est.pos,
            agl: self.est.height_agl,
            z_sp: self.setpoint_z,
        };
        let out = task.update(self.dt, now, &self.follow_cfg, me, sticks);
        self.follow = Some(task);
        match out {
            FollowOutput::Hover => {
                if !matches!(self.pos_ctl.goal(), Goal::Velocity(v) if v == [0.0; 2]) {
                    self.pos_ctl.set_goal(Goal::Velocity([0.0; 2]));
                }
                self.climb_rate = None;
            }
            FollowOutput::EmergencyAscent => {
                self.pos_ctl.set_goal(Goal::Velocity([0.0; 2]));
                self.climb_rate = Some(EMERGENCY_CLIMB_M_S);
            }
            FollowOutput::Track { xy, vel, z, yaw } => {
                let l = self.pos_ctl.limits;
                let v = match vel {
                    Some(ff) => {
                        let p = self.est.pos;
                        let v = [
                            ff[0] + l.kp_pos * (xy[0] - p[0]),
                            ff[1] + l.kp_pos * (xy[1] - p[1]),
                        ];
                        let n = v[0].hypot(v[1]);
                        if n > l.max_speed_m_s {
                            [v[0] * l.max_speed_m_s / n, v[1] * l.max_speed_m_s / n]
                        } else {
                            v
                        }
                    }
                    // the height first, holding where the vehicle is
                    None => [0.0; 2],
                };
                self.pos_ctl.set_goal(Goal::Velocity(v));
                self.climb_rate = None;
                self.setpoint_z = z.clamp(0.0, self.max_alt);
                if let Some(y) = yaw {
                    self.yaw_goal = Some((y, self.nav.yaw_rate_max));
                }
                self.yaw_to_goal = false;
                self.yaw_rate_sp = None;
            }
        }
    }

    /// FLW_TGT_* changed: a task in flight takes the new setting.
    pub fn follow_settings_changed(
        &mut self,
        old: &super::follow::FollowSettings,
        new: &super::follow::FollowSettings,
    ) {
        if let Some(t) = self.follow.as_mut() {
            t.settings_changed(old, new);
        }
    }

    /// The Follow Target task, while in the mode.
    pub fn follow_task(&self) -> Option<&super::follow::FollowTask> {
        self.follow.as_ref()
    }

    /// Tangential speed of an orbit of `radius` [m]: the asked speed (None:
    /// MPC_XY_CRUISE) within FlightTaskOrbit's limits, 10 m/s and a
    /// centripetal acceleration of 2 m/s^2 (`_sanitizeParams`).
    pub(super) fn orbit_speed(&self, asked: Option<f64>, radius: f64) -> f64 {
        let v = asked.unwrap_or(self.pos_ctl.limits.cruise_m_s).abs();
        v.min(ORBIT_SPEED_MAX)
            .min((ORBIT_ACCEL_MAX * radius.abs()).sqrt())
    }

    /// Flies the orbit, if one is active: the approach to the circle or the
    /// velocity along it, and the heading (toward the centre during the
    /// approach whatever the behaviour, as PX4's).
    pub(super) fn run_orbit(&mut self) {
        let Some(mut o) = self.orbit else { return };
        let pos = [self.est.pos[0], self.est.pos[1]];
        let l = self.pos_ctl.limits;
        let z_err = self.est.pos[2] - self.setpoint_z;
        let goal = o.goal(
            pos,
            z_err,
            (l.cruise_m_s, l.accel_m_s2, l.max_speed_m_s),
            self.dt,
        );
        self.pos_ctl.set_goal(goal);
        let v = match goal {
            Goal::Velocity(v) => v,
            Goal::Position { .. } => [0.0; 2],
        };
        match o.yaw {
            _ if o.approach => {
                if (pos[0] - o.center[0]).hypot(pos[1] - o.center[1]) > 0.5 {
                    self.yaw_goal = Some((o.facing(pos), self.nav.yaw_rate_max));
                }
            }
            OrbitYaw::FaceCenter => {
                self.yaw_goal = Some((o.facing(pos), self.nav.yaw_rate_max));
            }
            OrbitYaw::Tangent if v[0].hypot(v[1]) > 0.3 => {
                let t = [pos[1] - o.center[1], -(pos[0] - o.center[0])];
                let s = o.radius.signum();
                self.yaw_goal = Some(((s * t[1]).atan2(s * t[0]), self.nav.yaw_rate_max));
            }
            OrbitYaw::Initial => self.yaw_goal = Some((o.heading0, self.nav.yaw_rate_max)),
            OrbitYaw::Tangent => {}
        }
        self.yaw_to_goal = false;
        self.yaw_rate_sp = None;
        self.orbit = Some(o);
    }

    /// At RTL_DESCEND_ALT over the destination: hold RTL_LAND_DELAY
    /// seconds (none: land at once; negative: hold until told otherwise).
    fn rtl_wait(&mut self) {
        let d = self.nav.rtl_land_delay_s;
        if d == 0.0 {
            self.rtl_phase = RtlPhase::Land;
            self.climb_rate = Some(-self.land_speed);
            self.event(Severity::Info, "RTL: landing");
            return;
        }
        self.rtl_phase = RtlPhase::Wait;
        self.climb_rate = None;
        self.hold_until = (d > 0.0).then(|| self.tick.saturating_add((d / self.dt) as u64));
        self.event(
            Severity::Info,
            if d > 0.0 {
                format!("RTL: holding {d:.1} s before landing")
            } else {
                "RTL: holding (RTL_LAND_DELAY -1)".to_string()
            },
        );
    }

    /// The mission landing: the first position of the items after
    /// DO_LAND_START, and the index to fly them from.
    pub(super) fn mission_landing(&self) -> Option<(usize, [f64; 2])> {
        let start = self
            .mission
            .iter()
            .position(|i| i.step == Step::LandStart)?;
        self.mission[start..].iter().find_map(|i| match i.step {
            Step::Waypoint { xy: Some(p), .. }
            | Step::LoiterUnlimited { xy: Some(p), .. }
            | Step::LoiterTurns { xy: Some(p), .. }
            | Step::Land(Some(p)) => Some((start, p)),
            _ => None,
        })
    }

    /// The positions of the mission's items before the current one,
    /// nearest first (RTL_TYPE 2 and 4's reverse path).
    fn mission_back(&self) -> Vec<[f64; 2]> {
        let end = self.mission_seq.min(self.mission.len());
        self.mission[..end]
            .iter()
            .rev()
            .filter_map(|i| match i.step {
                Step::Waypoint { xy, .. }
                | Step::LoiterUnlimited { xy, .. }
                | Step::LoiterTurns { xy, .. } => xy,
                _ => None,
            })
            .collect()
    }

    /// Position items from the current one to the mission's landing, or
    /// None without a landing after it.
    fn items_to_landing(&self) -> Option<usize> {
        let rest = self.mission.get(self.mission_seq..)?;
        let land = rest.iter().position(|i| matches!(i.step, Step::Land(_)))?;
        Some(
            rest[..=land]
                .iter()
                .filter(|i| {
                    matches!(
                        i.step,
                        Step::Waypoint { xy: Some(_), .. }
                            | Step::LoiterTurns { .. }
                            | Step::LoiterUnlimited { .. }
                            | Step::Land(_)
                    )
                })
                .count(),
        )
    }

    /// PX4 v1.16's RTL_TYPE (navigator/rtl_params.c): 0 the nearest of home
    /// and the rally points; 1 the nearest of the rally points and the
    /// mission landing (home without either); 2 the mission's landing
    /// along the mission, else home back along it; 3 the nearest of home,
    /// the rally points and the mission landing; 4 the mission landing or
    /// home along the mission, whichever has fewer waypoints.
    pub(super) fn rtl_plan(&self) -> RtlPlan {
        let here = [self.est.pos[0], self.est.pos[1]];
        let dist = |p: &[f64; 2]| (here[0] - p[0]).hypot(here[1] - p[1]);
        let nearest = |mut c: Vec<RtlPlan>| {
            let at = |p: &RtlPlan| match p {
                RtlPlan::Point(x) | RtlPlan::MissionLanding { xy: x, .. } => dist(x),
                _ => f64::INFINITY,
            };
            c.sort_by(|a, b| at(a).total_cmp(&at(b)));
            c.into_iter().next().unwrap_or(RtlPlan::Point(self.home_xy))
        };
        let rally = || self.rally.iter().map(|&p| RtlPlan::Point(p));
        let landing = self
            .mission_landing()
            .map(|(seq, xy)| RtlPlan::MissionLanding { seq, xy });
        let reverse = || {
            let mut back = self.mission_back();
            back.push(self.home_xy);
            RtlPlan::Reverse(back)
        };
        match self.nav.rtl_type {
            1 => nearest(rally().chain(landing).collect()),
            2 => match self.items_to_landing() {
                Some(_) => RtlPlan::MissionForward,
                None => reverse(),
            },
            3 => nearest(
                std::iter::once(RtlPlan::Point(self.home_xy))
                    .chain(rally())
                    .chain(landing)
                    .collect(),
            ),
            4 => match self.items_to_landing() {
                Some(n) if n <= self.mission_back().len() + 1 => RtlPlan::MissionForward,
                _ => reverse(),
            },
            _ => nearest(
                std::iter::once(RtlPlan::Point(self.home_xy))
                    .chain(rally())
                    .collect(),
            ),
        }
    }

    /// PX4 v1.16's return altitude (rtl.cpp
    /// `calculate_return_alt_from_cone_half_angle`), above the destination
    /// [m]: RTL_RETURN_ALT, lowered within RTL_MIN_DIST to the cone of
    /// half-angle RTL_CONE_ANG, never below twice NAV_ACC_RAD, and never
    /// below the present altitude.
    pub(super) fn rtl_return_alt(&self, dest: [f64; 2]) -> f64 {
        let d = self.distance_to(dest);
        let r = self.nav.acceptance_radius_m;
        let max = self.nav.rtl_return_alt_m;
        let mut alt = max;
        if d <= r {
            alt = 2.0 * d;
        } else {
            if d <= self.nav.rtl_min_dist_m && self.nav.rtl_cone_deg > 0.0 {
                let cone = self.nav.rtl_cone_deg.clamp(1.0, 89.0).to_radians();
                alt = alt.min(d / cone.tan());
            }
            alt = alt.max(2.0 * r);
        }
        let z = self.est.pos[2];
        // PX4's constrain(alt, z, max): the present altitude wins
        if alt < z {
            z
        } else {
            alt.min(max)
        }
    }

    /// The return leg: straight to the RTL point, or around the geofence's
    /// zones where the straight line leaves the fence.
    fn plan_return(&mut self) {
        if self.rtl_route.len() > 1 {
            // back along the mission: its legs were flown on the way out
            self.fly_route();
            return;
        }
        let here = [self.est.pos[0], self.est.pos[1]];
        let margin = (1.5 * self.nav.acceptance_radius_m).max(3.0);
        self.rtl_route = match self.fence.route(here, self.rtl_xy, margin) {
            Some(r) => r,
            None => {
                self.event(
                    Severity::Warning,
                    "RTL: no path inside the geofence, returning directly",
                );
                vec![self.rtl_xy]
            }
        };
        if self.rtl_route.len() > 1 {
            self.event(
                Severity::Info,
                format!(
                    "RTL: around the geofence, {} turn points",
                    self.rtl_route.len() - 1
                ),
            );
        }
        self.fly_route();
    }

    /// Heads for the route's next point, through it toward the one after.
    fn fly_route(&mut self) {
        let Some(&p) = self.rtl_route.first() else {
            return;
        };
        self.fly_to(p);
        if let Some(&next) = self.rtl_route.get(1) {
            self.pos_ctl.set_through(Some(Through {
                next,
                radius: self.nav.acceptance_radius_m,
            }));
        }
    }

    /// RTL phases, landing at a position, and the landing descent rate
    /// (MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below).
    pub(super) fn run_return_and_land(&mut self) {
        let z = self.est.pos[2];
        if self.mode == FlightMode::Rtl {
            match self.rtl_phase {
                RtlPhase::Climb => {
                    if z >= self.setpoint_z - 0.5 {
                        self.rtl_phase = RtlPhase::Return;
                        self.event(
                            Severity::Info,
                            if self.rtl_land_seq.is_some() {
                                "RTL: returning to the mission landing"
                            } else if self.rtl_route.len() > 1 {
                                "RTL: returning home along the mission"
                            } else if self.rtl_xy == self.home_xy {
                                "RTL: returning home"
                            } else {
                                "RTL: returning to a rally point"
                            },
                        );
                        self.plan_return();
                    }
                }
                RtlPhase::Return => {
                    if self.rtl_route.len() > 1
                        && self.distance_to(self.rtl_route[0]) < self.nav.acceptance_radius_m
                    {
                        self.rtl_route.remove(0);
                        self.fly_route();
                    }
                    if self.rtl_route.len() <= 1
                        && self.distance_to(self.rtl_xy) < 0.5
                        && self.pos_ctl.remaining() < 0.05
                    {
                        if let Some(seq) = self.rtl_land_seq.take() {
                            // at the landing pattern: fly it
                            self.rtl_phase = RtlPhase::Mission;
                            self.mission_seq = seq;
                            self.item_started = false;
                            self.hold_until = None;
                            self.event(Severity::Info, "RTL: flying the mission landing");
                        } else if z > self.nav.rtl_descend_alt_m + 0.5 {
                            self.rtl_phase = RtlPhase::Descend;
                            self.climb_rate = None;
                            self.setpoint_z = self.nav.rtl_descend_alt_m;
                            self.event(Severity::Info, "RTL: descending");
                        } else {
                            self.rtl_wait();
                        }
                    }
                }
                RtlPhase::Descend => {
                    if z < self.nav.rtl_descend_alt_m + 0.3 {
                        self.rtl_wait();
                    }
                }
                RtlPhase::Wait => {
                    if self.hold_until.is_some_and(|t| self.tick >= t) {
                        self.hold_until = None;
                        self.rtl_phase = RtlPhase::Land;
                        self.climb_rate = Some(-self.land_speed);
                        self.event(Severity::Info, "RTL: landing");
                    }
                }
                RtlPhase::Mission | RtlPhase::Land => {}
            }
        }
        if self.mode == FlightMode::Land {
            if let Some(xy) = self.land_xy {
                if self.distance_to(xy) < 0.5 && self.pos_ctl.remaining() < 0.05 {
                    self.land_xy = None;
                    self.climb_rate = Some(-self.land_speed);
                }
            }
        }
        let descending = (self.mode == FlightMode::Land && self.land_xy.is_none())
            || (self.mode == FlightMode::Rtl && self.rtl_phase == RtlPhase::Land);
        if descending {
            let fast = self.alt.refm.v_down.max(self.land_speed);
            let v = if z > self.nav.land_alt1_m {
                fast
            } else {
                self.land_speed
            };
            self.climb_rate = Some(-v);
        }
    }

    pub(super) fn setpoint_fresh(&self) -> bool {
        let window = (self.offboard_loss_s / self.dt).round() as u64;
        self.last_setpoint_tick
            .is_some_and(|t| self.tick.saturating_sub(t) <= window)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: (f64, f64, f64) = (5.0, 3.0, 12.0);

    fn vel(g: Goal) -> [f64; 2] {
        match g {
            Goal::Velocity(v) => v,
            other => panic!("not on the circle: {other:?}"),
        }
    }

    #[test]
    fn on_the_circle_the_speed_ramps_from_rest_clockwise_from_above() {
        let mut o = Orbit::new([0.0, 0.0], 10.0, 2.0, None);
        // on the circle at once: no approach, and the speed along it starts
        // from rest at MPC_ACC_HOR (3 m/s^2: 0.03 m/s in 10 ms)
        let v = vel(o.goal([10.0, 0.0], 0.0, LIM, 0.01));
        assert!(!o.approach);
        assert!(v[0].abs() < 1e-9 && (v[1] + 0.03).abs() < 1e-9, "{v:?}");
        for _ in 0..100 {
            o.goal([10.0, 0.0], 0.0, LIM, 0.01);
        }
        // north of the centre, clockwise (north -> east) heads east: -y here
        let v = vel(o.goal([10.0, 0.0], 0.0, LIM, 0.01));
        assert!(v[0].abs() < 1e-9 && (v[1] + 2.0).abs() < 1e-9, "{v:?}");
        // counter-clockwise heads west
        let mut ccw = Orbit::new([0.0, 0.0], -10.0, 2.0, None);
        ccw.along = 2.0;
        let v = vel(ccw.goal([10.0, 0.0], 0.0, LIM, 0.01));
        assert!((v[1] - 2.0).abs() < 1e-9, "{v:?}");
        // 1 m off the radius: the radial error at 1 /s
        let v = vel(ccw.goal([11.0, 0.0], 0.0, LIM, 0.01));
        assert!((v[0] + 1.0).abs() < 1e-9, "{v:?}");
    }

    #[test]
    fn off_the_circle_the_approach_flies_to_its_nearest_point() {
        let mut o = Orbit::new([0.0, 0.0], 10.0, 2.0, None);
        let g = o.goal([40.0, 30.0], 0.0, LIM, 0.01);
        assert_eq!(
            g,
            Goal::Position {
                xy: [8.0, 6.0],
                speed: 5.0
            }
        );
        // inside: straight out
        let g = o.goal([0.0, -2.0], 0.0, LIM, 0.01);
        assert_eq!(
            g,
            Goal::Position {
                xy: [0.0, -10.0],
                speed: 5.0
            }
        );
        // at the centre itself: the point north of it
        let g = o.goal([0.0, 0.0], 0.0, LIM, 0.01);
        assert_eq!(
            g,
            Goal::Position {
                xy: [10.0, 0.0],
                speed: 5.0
            }
        );
        // on the radius but 1 m below the orbit's altitude: still approaching
        assert!(matches!(
            o.goal([10.0, 0.0], -1.0, LIM, 0.01),
            Goal::Position { .. }
        ));
        assert!(o.approach);
        // within 2 m of the radius and 0.8 m of the altitude: on it for good
        o.goal([11.9, 0.0], 0.5, LIM, 0.01);
        assert!(!o.approach);
        assert!(matches!(
            o.goal([30.0, 0.0], 0.0, LIM, 0.01),
            Goal::Velocity(_)
        ));
    }

    #[test]
    fn turns_are_counted_on_the_circle_only() {
        let mut o = Orbit::new([0.0, 0.0], 10.0, 2.0, Some(1.0));
        // far away, sweeping round does not count
        for k in 0..100 {
            let a = k as f64 * 0.1;
            o.goal([50.0 * a.cos(), 50.0 * a.sin()], 0.0, LIM, 0.01);
        }
        assert!(!o.done());
        // on the circle: not done just before a full turn, done just after
        let at = |k: usize| {
            let a = -(k as f64) * std::f64::consts::TAU / 100.0;
            [10.0 * a.cos(), 10.0 * a.sin()]
        };
        for k in 0..=98 {
            o.goal(at(k), 0.0, LIM, 0.01);
        }
        assert!(!o.done());
        for k in 99..=102 {
            o.goal(at(k), 0.0, LIM, 0.01);
        }
        assert!(o.done());
        assert!((o.facing([10.0, 0.0]).abs() - std::f64::consts::PI).abs() < 1e-12);
        assert!(!Orbit::new([0.0; 2], 10.0, 2.0, None).done());
    }
}
