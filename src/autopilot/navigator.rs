//! The navigator: takeoff, loiter, goto, missions, RTL and land, as
//! targets for the position controller and the altitude loop (PX4's
//! `navigator` and flight tasks).

use super::*;
use crate::control::position::Goal;
use crate::sim::mission::{MissionState, Step};

/// Phases of a return to launch (PX4's RTL).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtlPhase {
    /// climb to the return altitude (if below it and away from home)
    Climb,
    /// fly home at the return altitude
    Return,
    /// descend to RTL_DESCEND_ALT above home
    Descend,
    /// descend and land at home
    Land,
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
    /// MPC_YAW_MODE
    pub yaw_mode: YawMode,
}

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
        } else if self.est.pos[2] < self.max_alt - 1.0 {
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
            || (self.mode == FlightMode::Mission
                && self.land_xy.is_none()
                && self
                    .mission
                    .get(self.mission_seq)
                    .is_some_and(|i| matches!(i.step, Step::Land(_))))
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
            }
            self.event(Severity::Info, "Mission complete");
        }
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
                Step::Speed(v) => {
                    let _ = self.apply(Command::SetSpeed(v.min(self.pos_ctl.limits.max_speed_m_s)));
                }
                Step::Skip => {}
            }
        }
        match item.step {
            Step::Skip | Step::Speed(_) => self.mission_reached(),
            Step::Takeoff(a) | Step::Waypoint { alt: Some(a), .. } if !self.airborne && a < 0.5 => {
                self.mission_reached()
            }
            Step::Waypoint { xy: Some(_), .. } if !self.airborne && !self.launching => {
                // on the ground without a climb: nothing to fly to
                self.mission_reached()
            }
            Step::Takeoff(_) | Step::Waypoint { .. } => {
                let (hold, xy, radius) = match item.step {
                    Step::Waypoint {
                        hold, xy, radius, ..
                    } => (hold, xy, radius),
                    _ => (0.0, None, None),
                };
                let radius = radius.unwrap_or(self.nav.acceptance_radius_m);
                let vertical = (z - self.setpoint_z).abs() < if xy.is_some() { 0.5 } else { 0.15 }
                    && vz.abs() < 0.3;
                let horizontal = xy.is_none_or(|p| self.distance_to(p) < radius);
                let there = self.airborne && vertical && horizontal;
                if there && self.hold_until.is_none() {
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

    /// Refuses a target outside the geofence.
    /// (MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below).
    pub(super) fn run_return_and_land(&mut self) {
        let z = self.est.pos[2];
        if self.mode == FlightMode::Rtl {
            match self.rtl_phase {
                RtlPhase::Climb => {
                    if z >= self.setpoint_z - 0.5 {
                        self.rtl_phase = RtlPhase::Return;
                        self.fly_to(self.home_xy);
                        self.event(Severity::Info, "RTL: returning home");
                    }
                }
                RtlPhase::Return => {
                    if self.distance_to(self.home_xy) < 0.5 && self.pos_ctl.remaining() < 0.05 {
                        if z > self.nav.rtl_descend_alt_m + 0.5 {
                            self.rtl_phase = RtlPhase::Descend;
                            self.climb_rate = None;
                            self.setpoint_z = self.nav.rtl_descend_alt_m;
                            self.event(Severity::Info, "RTL: descending");
                        } else {
                            self.rtl_phase = RtlPhase::Land;
                            self.climb_rate = Some(-self.land_speed);
                            self.event(Severity::Info, "RTL: landing at home");
                        }
                    }
                }
                RtlPhase::Descend => {
                    if z < self.nav.rtl_descend_alt_m + 0.3 {
                        self.rtl_phase = RtlPhase::Land;
                        self.climb_rate = Some(-self.land_speed);
                        self.event(Severity::Info, "RTL: landing at home");
                    }
                }
                RtlPhase::Land => {}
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
