//! The commander: typed commands in, arming, modes and targets out
//! (PX4's `Commander` with the command handling of its navigator).

use super::*;
use crate::autopilot::mission::{MissionState, Step};
use crate::control::position::Goal;

/// MC_ORBIT_RAD_MAX's default (FlightTaskOrbit's radius range is [1, this]) [m].
pub const ORBIT_RADIUS_MAX_M: f64 = 1000.0;

impl Autopilot {
    /// Applies a command; on refusal nothing changes. A command that sends
    /// the vehicle elsewhere ends an orbit.
    pub fn apply(&mut self, cmd: Command) -> Result<(), Reject> {
        let ends_orbit = matches!(
            cmd,
            Command::Arm { .. }
                | Command::Disarm { .. }
                | Command::Takeoff { .. }
                | Command::Land
                | Command::ReturnToLaunch
                | Command::SetMode(_)
                | Command::Goto { .. }
                | Command::LandAt(_)
                | Command::SetMission(_)
                | Command::ClearMission
                | Command::SetMissionCurrent(_)
                | Command::MissionLanding
        );
        let needs_position = matches!(
            cmd,
            Command::Goto { xy: Some(_), .. }
                | Command::LandAt(_)
                | Command::Orbit { .. }
                | Command::ReturnToLaunch
                | Command::MissionLanding
                | Command::SetMode(
                    FlightMode::Mission
                        | FlightMode::Posctl
                        | FlightMode::Orbit
                        | FlightMode::Rtl
                        | FlightMode::FollowTarget
                )
        );
        if needs_position && self.armed && !self.est.position_valid {
            return Err(Reject::Denied(
                "refused: no position estimate (GPS lost)".into(),
            ));
        }
        if let Some(why) = self.deepens_breach(&cmd) {
            return Err(Reject::Denied(why));
        }
        let saved = self.orbit;
        if ends_orbit {
            self.orbit = None;
        }
        let r = self.apply_inner(cmd);
        if r.is_err() {
            self.orbit = saved;
        } else if ends_orbit {
            // a mode chosen explicitly takes over from the fence's action
            self.fence_hold = false;
        }
        r
    }

    fn apply_inner(&mut self, cmd: Command) -> Result<(), Reject> {
        match cmd {
            Command::Arm { force } => {
                if self.armed {
                    return Ok(());
                }
                if !force && !self.flyable() {
                    return Err(Reject::Denied(
                        "arming refused: a motor fault makes the vehicle unflyable".into(),
                    ));
                }
                // PX4's gyro and accelerometer checks: "No valid data"
                if !force && self.imu_lost_tick.is_some() {
                    let which = if self.sens.imu_lost[0] {
                        "Gyro"
                    } else {
                        "Accel"
                    };
                    return Err(Reject::Denied(format!(
                        "arming refused: no valid data from {which} 0"
                    )));
                }
                // PX4 arms only once EKF2 has aligned (a refused arm is
                // TEMPORARILY_REJECTED there): here, once the attitude
                // filter has learnt its gyro biases at rest
                if !force && !self.est.attitude_aligned {
                    return Err(Reject::Temporarily(
                        "arming refused: attitude estimate still aligning (keep the vehicle still)"
                            .into(),
                    ));
                }
                // the land detector's verdict, not one noisy range reading
                if self.airborne && !force {
                    return Err(Reject::Denied("arming refused: not on the ground".into()));
                }
                // PX4's modes that prevent arming (mode_requirements.cpp):
                // choosing them on the ground is allowed, arming in them not
                if !force && prevents_arming(self.mode) {
                    return Err(Reject::Temporarily(format!(
                        "arming refused: mode not suitable for arming ({:?})",
                        self.mode
                    )));
                }
                if !force && self.battery_level() >= BatteryLevel::Critical {
                    return Err(Reject::Denied(format!(
                        "arming refused: battery at {:.0} %",
                        self.sens.battery.remaining * 100.0
                    )));
                }
                self.armed = true;
                self.crashed = None;
                // PX4 ignores a lost RC that was already lost at arming,
                // until it comes back
                self.rc_lost_at_arming = self.fresh_sticks().is_none();
                // armed on the ground without taking off: disarm after
                // PREFLIGHT_DISARM_S (PX4's COM_DISARM_PRFLT)
                let preflight = (PREFLIGHT_DISARM_S / self.dt) as u64;
                self.touchdown_tick = Some(
                    self.tick
                        .saturating_add(preflight.saturating_sub(self.disarm_delay_ticks)),
                );
                // arming keeps the mode (PX4's commander changes only the
                // arming state); a takeoff or mission chosen on the ground
                // starts now
                let pending_takeoff = (self.mode == FlightMode::Takeoff).then_some(self.setpoint_z);
                if force && prevents_arming(self.mode) {
                    self.mode = FlightMode::Hold;
                }
                self.setpoint_z = 0.0;
                self.climb_rate = None;
                self.yaw_sp = self.est.att[2];
                self.clear_heading();
                self.pos_ctl.reset([self.est.pos[0], self.est.pos[1]]);
                self.event(Severity::Info, "Armed");
                if let Some(a) = pending_takeoff {
                    // Hold unless the takeoff starts
                    self.mode = FlightMode::Hold;
                    let a = (a >= 0.5).then_some(a);
                    let _ = self.apply_inner(Command::Takeoff { altitude_m: a });
                }
                Ok(())
            }
            Command::Disarm { force } => {
                if !self.armed {
                    return Ok(());
                }
                if self.airborne && !force {
                    return Err(Reject::Denied(
                        "disarm refused: vehicle is in the air (force with 21196)".into(),
                    ));
                }
                self.disarm(if force && self.airborne {
                    "Disarmed in the air (forced)"
                } else {
                    "Disarmed"
                });
                Ok(())
            }
            Command::Takeoff { altitude_m } => {
                let a = self.check_alt(altitude_m.unwrap_or(self.takeoff_alt))?;
                if self.fence.max_ver_m > 0.0 && a > self.fence.max_ver_m {
                    return Err(Reject::Denied(format!(
                        "takeoff altitude {a:.1} m above the geofence (GF_MAX_VER_DIST {} m)",
                        self.fence.max_ver_m
                    )));
                }
                if !self.armed {
                    // chosen on the ground (PX4 allows any mode while
                    // disarmed): the takeoff starts on arming
                    self.mode = FlightMode::Takeoff;
                    self.setpoint_z = a;
                    self.climb_rate = None;
                    return Ok(());
                }
                if a < 0.5 {
                    return Err(Reject::Denied(format!(
                        "takeoff altitude {a:.2} m below 0.5 m"
                    )));
                }
                if !self.flyable() {
                    return Err(Reject::Denied(
                        "takeoff refused: motor fault makes the vehicle unflyable".into(),
                    ));
                }
                if !self.airborne {
                    self.alt.reset(self.est.pos[2]);
                    self.att.reset();
                    self.launching = true;
                }
                // a takeoff climbs from where it is and never descends
                let z = self.est.pos[2];
                if self.airborne && a <= z {
                    self.mode = FlightMode::Hold;
                    self.climb_rate = None;
                    self.setpoint_z = self.setpoint_z.max(z);
                    self.event(
                        Severity::Info,
                        format!(
                            "Already at {z:.1} m, above the takeoff altitude {a:.1} m: holding"
                        ),
                    );
                    return Ok(());
                }
                self.mode = FlightMode::Takeoff;
                self.setpoint_z = a;
                self.climb_rate = None;
                self.touchdown_tick = None;
                self.event(Severity::Info, format!("Takeoff to {a:.1} m"));
                Ok(())
            }
            Command::Land | Command::ReturnToLaunch => {
                let rtl = cmd == Command::ReturnToLaunch;
                if !self.armed {
                    // PX4 accepts any mode while disarmed (and refuses to
                    // arm in these two)
                    self.mode = if rtl {
                        FlightMode::Rtl
                    } else {
                        FlightMode::Land
                    };
                    self.climb_rate = None;
                    return Ok(());
                }
                if self.mode == FlightMode::Mission {
                    self.mission_state = MissionState::Paused;
                }
                self.mode = if rtl {
                    FlightMode::Rtl
                } else {
                    FlightMode::Land
                };
                self.land_xy = None;
                self.speed = self.speed.filter(|_| rtl);
                if rtl && self.airborne {
                    self.rtl_land_seq = None;
                    self.climb_rate = None;
                    match self.rtl_plan() {
                        RtlPlan::MissionForward => {
                            // the mission flies on (its holds skipped) to its landing
                            self.rtl_phase = RtlPhase::Mission;
                            self.item_started = false;
                            self.hold_until = None;
                            self.event(Severity::Info, "RTL: on along the mission to its landing");
                            return Ok(());
                        }
                        RtlPlan::Point(p) => {
                            self.rtl_xy = p;
                            self.rtl_route = vec![p];
                        }
                        RtlPlan::MissionLanding { seq, xy } => {
                            self.rtl_xy = xy;
                            self.rtl_route = vec![xy];
                            self.rtl_land_seq = Some(seq);
                        }
                        RtlPlan::Reverse(route) => {
                            self.rtl_xy = *route.last().unwrap_or(&self.home_xy);
                            self.rtl_route = route;
                        }
                    }
                    let far = self.distance_to(self.rtl_xy) > self.nav.acceptance_radius_m
                        || self.rtl_route.len() > 1
                        || self.rtl_land_seq.is_some();
                    self.rtl_phase = if far { RtlPhase::Climb } else { RtlPhase::Land };
                    if far {
                        self.pos_ctl.brake();
                        let z = self.est.pos[2];
                        // never above the fence's ceiling (PX4's RTL keeps
                        // the return altitude below GF_MAX_VER_DIST)
                        self.setpoint_z = z
                            .max(self.rtl_return_alt(self.rtl_xy).min(self.max_alt))
                            .min(self.fence_ceiling());
                    } else {
                        self.climb_rate = Some(-self.land_speed);
                    }
                } else {
                    self.rtl_phase = RtlPhase::Land;
                    self.pos_ctl.brake();
                    self.climb_rate = Some(-self.land_speed);
                }
                if !self.airborne {
                    // already down: the landed timer starts now
                    self.launching = false;
                    self.touchdown_tick = Some(self.tick);
                }
                self.event(
                    Severity::Info,
                    if rtl {
                        "Returning to launch"
                    } else {
                        "Landing"
                    },
                );
                Ok(())
            }
            Command::SetMode(m) => {
                match m {
                    FlightMode::Takeoff => {
                        return self.apply(Command::Takeoff { altitude_m: None })
                    }
                    FlightMode::Land => return self.apply(Command::Land),
                    FlightMode::Rtl => return self.apply(Command::ReturnToLaunch),
                    FlightMode::Orbit => {
                        // a mode switch without DO_ORBIT's parameters circles
                        // where the vehicle is at 1 m and 1 m/s (PX4's
                        // FlightTaskOrbit defaults)
                        return self.apply(Command::Orbit {
                            center: None,
                            radius: f64::NAN,
                            speed: None,
                            turns: None,
                            altitude_m: None,
                            yaw: OrbitYaw::FaceCenter,
                        });
                    }
                    FlightMode::Offboard if !self.setpoint_fresh() => {
                        return Err(Reject::Denied(
                            "offboard refused: no setpoint received in the last second".into(),
                        ))
                    }
                    FlightMode::Mission => {
                        if self.mission.is_empty() {
                            return Err(Reject::Denied(
                                "mission refused: no mission uploaded".into(),
                            ));
                        }
                        if self.armed && !self.flyable() {
                            return Err(Reject::Denied(
                                "mission refused: motor fault makes the vehicle unflyable".into(),
                            ));
                        }
                        if self.mission_state == MissionState::Complete {
                            self.mission_seq = 0;
                            self.jump_counts = vec![0; self.mission.len()];
                        }
                        self.mode = FlightMode::Mission;
                        self.mission_state = MissionState::Active;
                        self.item_started = false;
                        self.hold_until = None;
                        self.event(
                            Severity::Info,
                            format!("Mission started at item {}", self.mission_seq),
                        );
                    }
                    FlightMode::FollowTarget => {
                        // PX4 needs a local position for it (checked
                        // above when armed; on the ground too)
                        if !self.est.position_valid {
                            return Err(Reject::Denied(
                                "follow target refused: no position estimate".into(),
                            ));
                        }
                        if self.mode == FlightMode::Mission {
                            self.mission_state = MissionState::Paused;
                        }
                        if self.mode != FlightMode::FollowTarget {
                            self.follow = Some(follow::FollowTask::new(&self.follow_cfg));
                        }
                        self.land_xy = None;
                        self.climb_rate = None;
                        self.clear_heading();
                        self.mode = m;
                    }
                    FlightMode::Hold
                    | FlightMode::Altctl
                    | FlightMode::Posctl
                    | FlightMode::Offboard => {
                        if self.mode == FlightMode::Mission {
                            self.mission_state = MissionState::Paused;
                        }
                        if m != FlightMode::Offboard {
                            // pause: brake and hold where the vehicle stops
                            self.pos_ctl.brake();
                            self.clear_heading();
                            self.land_xy = None;
                        }
                        let moving = self.landing_mode()
                            || self.climb_rate.is_some()
                            || matches!(self.mode, FlightMode::Mission | FlightMode::Takeoff);
                        if moving && m != FlightMode::Offboard {
                            // brake vertically too: hold where the climb or descent stops
                            self.setpoint_z = self.vertical_stop().clamp(0.0, self.max_alt);
                        }
                        self.climb_rate = None;
                        self.mode = m;
                    }
                }
                Ok(())
            }
            Command::SetAltitude(a) => {
                let a = self.check_alt(a)?;
                if !self.armed {
                    return Err(Reject::Denied("not armed".into()));
                }
                if !self.airborne {
                    return Err(Reject::Denied(
                        "altitude change refused: take off first".into(),
                    ));
                }
                if self.landing_mode() || self.mode == FlightMode::Takeoff {
                    self.mode = FlightMode::Hold;
                }
                self.setpoint_z = a;
                self.climb_rate = None;
                Ok(())
            }
            Command::Goto {
                xy,
                altitude_m,
                yaw,
            } => {
                if let Some(a) = altitude_m {
                    self.check_alt(a)?;
                }
                if let Some(p) = xy {
                    if !p.iter().all(|v| v.is_finite()) {
                        return Err(Reject::Denied("goto target is not finite".into()));
                    }
                }
                if yaw.is_some_and(|y| !y.is_finite()) {
                    return Err(Reject::Denied("goto heading is not finite".into()));
                }
                if !self.armed || !self.airborne {
                    return Err(Reject::Denied("goto refused: take off first".into()));
                }
                self.check_fence(xy, altitude_m)?;
                if self.mode == FlightMode::Mission {
                    self.mission_state = MissionState::Paused;
                }
                self.mode = FlightMode::Hold;
                self.land_xy = None;
                if let Some(a) = altitude_m {
                    self.setpoint_z = a;
                    self.climb_rate = None;
                } else if self.climb_rate.is_some() {
                    self.setpoint_z = self.vertical_stop().clamp(0.0, self.max_alt);
                    self.climb_rate = None;
                }
                if let Some(p) = xy {
                    self.fly_to(p);
                }
                if let Some(y) = yaw {
                    self.yaw_goal = Some((crate::model::wrap_pi(y), self.nav.yaw_rate_max));
                    self.yaw_to_goal = false;
                }
                Ok(())
            }
            Command::ResetSpeed => {
                self.speed = None;
                let cruise = self.pos_ctl.limits.cruise_m_s;
                if let Goal::Position { xy, .. } = self.pos_ctl.goal() {
                    self.pos_ctl.set_goal(Goal::Position { xy, speed: cruise });
                }
                Ok(())
            }
            Command::SetSpeed(v) => {
                if !v.is_finite() || v <= 0.0 || v > self.pos_ctl.limits.max_speed_m_s {
                    return Err(Reject::Denied(format!(
                        "speed {v} m/s outside (0, {}] m/s",
                        self.pos_ctl.limits.max_speed_m_s
                    )));
                }
                self.speed = Some(v);
                if let Goal::Position { xy, .. } = self.pos_ctl.goal() {
                    self.pos_ctl.set_goal(Goal::Position { xy, speed: v });
                }
                Ok(())
            }
            Command::SetYaw { yaw, rate } => {
                if !yaw.is_finite() || rate.is_some_and(|r| !r.is_finite() || r <= 0.0) {
                    return Err(Reject::Denied("heading or yaw rate is not valid".into()));
                }
                if !self.armed || !self.airborne {
                    return Err(Reject::Denied("yaw refused: not flying".into()));
                }
                let r = rate
                    .unwrap_or(self.nav.yaw_rate_max)
                    .min(self.nav.yaw_rate_max);
                self.yaw_goal = Some((crate::model::wrap_pi(yaw), r));
                self.yaw_to_goal = false;
                self.yaw_rate_sp = None;
                Ok(())
            }
            Command::LandAt(xy) => {
                if !xy.iter().all(|v| v.is_finite()) {
                    return Err(Reject::Denied("land position is not finite".into()));
                }
                self.check_fence(Some(xy), None)?;
                self.apply(Command::Land)?;
                if self.airborne {
                    self.fly_to(xy);
                    self.land_xy = Some(xy);
                    // hold the altitude until above the landing point
                    self.climb_rate = None;
                    self.setpoint_z = self.est.pos[2].max(0.0);
                }
                Ok(())
            }
            Command::Orbit {
                center,
                radius,
                speed,
                turns,
                altitude_m,
                yaw,
            } => {
                // FlightTaskOrbit: NaN keeps the orbit's radius and speed
                // (its direction too), a new one is 1 m at 1 m/s clockwise;
                // a negative speed reverses the direction
                let prev = self.orbit.filter(|_| self.mode == FlightMode::Orbit);
                // (PX4_ISFINITE: an infinite radius is kept as NaN is)
                let radius = if radius.is_finite() {
                    radius
                } else {
                    prev.map_or(1.0, |o| o.radius)
                };
                if speed.is_some_and(|v| !v.is_finite()) {
                    return Err(Reject::Denied("orbit speed is not valid".into()));
                }
                if turns.is_some_and(|n| !n.is_finite() || n <= 0.0) {
                    return Err(Reject::Denied("orbit turns are not valid".into()));
                }
                if center.is_some_and(|c| !c.iter().all(|v| v.is_finite())) {
                    return Err(Reject::Denied("orbit centre is not finite".into()));
                }
                if let Some(a) = altitude_m {
                    self.check_alt(a)?;
                }
                if !self.armed {
                    // any mode may be chosen while disarmed (arming in it is refused)
                    self.mode = FlightMode::Orbit;
                    return Ok(());
                }
                if !self.airborne {
                    return Err(Reject::Denied("orbit refused: take off first".into()));
                }
                if !(1.0..=ORBIT_RADIUS_MAX_M).contains(&radius.abs()) {
                    // PX4: the commander's switch to Orbit is ACCEPTED, then
                    // FlightTaskOrbit refuses the radius ("Orbit radius limit
                    // exceeded") and FlightModeManager runs the failsafe
                    // task, which holds the position and altitude in Orbit
                    self.event(Severity::Critical, "Orbit radius limit exceeded");
                    if self.mode == FlightMode::Mission {
                        self.mission_state = MissionState::Paused;
                    }
                    self.orbit = None;
                    self.orbit_failsafe = true;
                    self.pos_ctl.brake();
                    self.climb_rate = None;
                    self.setpoint_z = self.est.pos[2];
                    self.land_xy = None;
                    self.mode = FlightMode::Orbit;
                    return Ok(());
                }
                let here = [self.est.pos[0], self.est.pos[1]];
                let c = center.or(prev.map(|o| o.center)).unwrap_or(here);
                // the whole circle must be inside the fence
                let on_circle = (0..16).all(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    let p = [c[0] + radius.abs() * a.cos(), c[1] + radius.abs() * a.sin()];
                    self.fence.contains(p, altitude_m)
                });
                if !on_circle {
                    return Err(Reject::Denied(
                        "orbit refused: the circle leaves the geofence".into(),
                    ));
                }
                if self.mode == FlightMode::Mission {
                    self.mission_state = MissionState::Paused;
                }
                if let Some(a) = altitude_m {
                    self.setpoint_z = a;
                    self.climb_rate = None;
                }
                self.land_xy = None;
                let asked = speed.unwrap_or(prev.map_or(1.0, |o| o.speed));
                let radius = if asked < 0.0 { -radius } else { radius };
                let v = self.orbit_speed(Some(asked), radius);
                let mut o = Orbit::new(c, radius, v, turns);
                o.yaw = yaw;
                o.heading0 = self.yaw_sp;
                // a new circle the vehicle is still on is flown on at the
                // speed it has (PX4 updates the running task), else the
                // approach starts again
                if let Some(p) = prev.filter(|p| !p.approach) {
                    let z_err = self.est.pos[2] - self.setpoint_z;
                    if o.on_circle(here, z_err) {
                        o.approach = false;
                        o.along = p.along * (p.radius.signum() * radius.signum());
                    }
                }
                self.orbit = Some(o);
                self.orbit_failsafe = false;
                self.mode = FlightMode::Orbit;
                self.event(
                    Severity::Info,
                    format!("Orbit: radius {:.1} m at {v:.1} m/s", radius.abs()),
                );
                Ok(())
            }
            Command::SetHome(xy) => {
                if xy.is_some_and(|p| !p.iter().all(|v| v.is_finite())) {
                    return Err(Reject::Denied("home position is not finite".into()));
                }
                self.home_xy = xy.unwrap_or([self.est.pos[0], self.est.pos[1]]);
                self.event(Severity::Info, "Home set");
                Ok(())
            }
            Command::BodyTarget(b) => {
                let finite = match b.aim {
                    BodyAim::Attitude(a) | BodyAim::Rates(a) => a.iter().all(|v| v.is_finite()),
                };
                if !finite || !b.thrust.is_finite() {
                    return Err(Reject::Denied("attitude target is not finite".into()));
                }
                if !(0.0..=1.0).contains(&b.thrust) {
                    return Err(Reject::Denied(format!(
                        "attitude target thrust {} outside [0, 1]",
                        b.thrust
                    )));
                }
                let rate_max = 20.0;
                if let BodyAim::Rates(r) = b.aim {
                    if r.iter().any(|v| v.abs() > rate_max) {
                        return Err(Reject::Denied(format!(
                            "body rate target outside [-{rate_max}, {rate_max}] rad/s"
                        )));
                    }
                }
                // leaving the ground: more than 80 % of the hover thrust
                // (below it the vehicle sits armed, and disarms as PX4's
                // land detector lets it)
                let launch = self.armed
                    && !self.airborne
                    && self.mode == FlightMode::Offboard
                    && self.alt.thrust_pwm(b.thrust) > 0.8 * self.alt.pwm_hover();
                if launch && !self.launching {
                    if !self.flyable() {
                        return Err(Reject::Denied(
                            "offboard thrust refused: motor fault makes the vehicle unflyable"
                                .into(),
                        ));
                    }
                    self.att.reset();
                    self.launching = true;
                }
                self.last_setpoint_tick = Some(self.tick);
                self.body_target = Some(b);
                Ok(())
            }
            Command::SetActuators(v) => {
                // PX4's commander accepts it whatever the state; the
                // outputs latch each finite value
                self.outputs.set_actuators(v);
                Ok(())
            }
            Command::FollowTarget { pos, vel } => {
                // a ground station's report: kept only while following
                // (PX4's estimator lives with the flight task); what is not
                // finite is dropped, as PX4's estimate drops it
                let finite = |v: &Option<[f64; 3]>| {
                    v.is_none_or(|v| v.iter().all(|x| x.is_finite() && x.abs() < 1e7))
                };
                if !finite(&pos) || !finite(&vel) || (pos.is_none() && vel.is_none()) {
                    return Err(Reject::Denied(
                        "follow target: no finite position or velocity".into(),
                    ));
                }
                let now = self.tick as f64 * self.dt;
                let rs = self.follow_cfg.responsiveness;
                if let Some(f) = self.follow.as_mut() {
                    f.target.measure(now, pos, vel, rs);
                }
                Ok(())
            }
            Command::Sticks(s) => {
                let ok = |v: f64, lo: f64| v.is_finite() && (lo..=1.0).contains(&v);
                if !(ok(s.forward, -1.0)
                    && ok(s.right, -1.0)
                    && ok(s.yaw, -1.0)
                    && ok(s.throttle, 0.0))
                {
                    return Err(Reject::Denied("stick input out of range".into()));
                }
                if !self.rc_input_on() {
                    return Err(Reject::Denied(format!(
                        "manual control ignored: COM_RC_IN_MODE {} takes no MAVLink input",
                        self.rc_in_mode
                    )));
                }
                self.sticks = Some((s, self.tick));
                self.rc_lost_at_arming = false;
                self.rc_lost_fired = false;
                Ok(())
            }
            Command::SetFence { zones, items } => {
                let fence = Geofence {
                    zones: Arc::new(zones),
                    ..self.fence.clone()
                };
                let n = fence.zones.len();
                self.fence = fence;
                self.fence_items = Arc::new(items);
                self.fence_breached = false;
                self.event(Severity::Info, format!("Geofence of {n} zones accepted"));
                Ok(())
            }
            Command::SetRally { points, items } => {
                if !points.iter().flatten().all(|v| v.is_finite()) {
                    return Err(Reject::Denied("rally point is not finite".into()));
                }
                let n = points.len();
                self.rally = Arc::new(points);
                self.rally_items = Arc::new(items);
                self.event(Severity::Info, format!("{n} rally points accepted"));
                Ok(())
            }
            Command::GroundStationAlive => {
                self.last_gcs_tick = Some(self.tick);
                if self.dl_lost {
                    self.dl_lost = false;
                    self.event(Severity::Info, "Ground station link regained");
                }
                Ok(())
            }
            Command::SetClimbRate(v) => {
                if !v.is_finite() || v.abs() > 20.0 {
                    return Err(Reject::Denied(format!(
                        "climb rate {v} outside [-20, 20] m/s"
                    )));
                }
                if !self.armed || !self.airborne {
                    return Err(Reject::Denied("climb rate refused: not flying".into()));
                }
                self.climb_rate = Some(v);
                Ok(())
            }
            Command::SetEffectiveness { .. } | Command::SensorFault { .. } => Err(Reject::Failed(
                "fault injection acts on the world, not the autopilot".into(),
            )),
            Command::SetController(m) => {
                if m != self.alt.opts.mode {
                    // a baseline taken over in flight starts from hover
                    // (its integrators and filters at rest)
                    self.alt.reset_baselines();
                }
                self.alt.opts.mode = m;
                Ok(())
            }
            Command::SetLearning(on) => {
                self.alt.opts.learning = on;
                Ok(())
            }
            Command::Setpoint {
                altitude_m,
                climb_rate,
                xy,
                yaw,
                yaw_rate,
            } => {
                if let Some(a) = altitude_m {
                    self.check_alt(a)?;
                }
                let finite = |v: &[f64; 2]| v.iter().all(|x| x.is_finite());
                match xy {
                    Some(XySetpoint::Position(p)) if !finite(&p) => {
                        return Err(Reject::Denied("setpoint position is not finite".into()))
                    }
                    Some(XySetpoint::Velocity(v)) if !finite(&v) => {
                        return Err(Reject::Denied("setpoint velocity is not finite".into()))
                    }
                    _ => {}
                }
                if yaw.is_some_and(|y| !y.is_finite()) || yaw_rate.is_some_and(|r| !r.is_finite()) {
                    return Err(Reject::Denied("setpoint yaw is not finite".into()));
                }
                if let Some(XySetpoint::Position(p)) = xy {
                    self.check_fence(Some(p), altitude_m)?;
                } else if altitude_m.is_some() {
                    self.check_fence(None, altitude_m)?;
                }
                if let Some(v) = climb_rate {
                    if !v.is_finite() || v.abs() > 20.0 {
                        return Err(Reject::Denied(format!(
                            "climb rate {v} outside [-20, 20] m/s"
                        )));
                    }
                }
                self.last_setpoint_tick = Some(self.tick);
                self.body_target = None;
                let applies = self.armed
                    && self.airborne
                    && matches!(
                        self.mode,
                        FlightMode::Offboard
                            | FlightMode::Hold
                            | FlightMode::Altctl
                            | FlightMode::Posctl
                    );
                let launch = self.armed
                    && !self.airborne
                    && self.mode == FlightMode::Offboard
                    && (altitude_m.is_some_and(|a| a >= 0.5)
                        || climb_rate.is_some_and(|v| v > 0.1));
                if launch && !self.launching {
                    if !self.flyable() {
                        return Err(Reject::Denied(
                            "offboard climb refused: motor fault makes the vehicle unflyable"
                                .into(),
                        ));
                    }
                    self.alt.reset(self.est.pos[2]);
                    self.att.reset();
                    self.launching = true;
                }
                if applies || launch {
                    if let Some(v) = climb_rate {
                        self.climb_rate = Some(v);
                    } else if let Some(a) = altitude_m {
                        self.climb_rate = None;
                        self.setpoint_z = a;
                    }
                    if self.mode == FlightMode::Offboard {
                        let max = self.pos_ctl.limits.max_speed_m_s;
                        match xy {
                            Some(XySetpoint::Position(p)) => {
                                self.pos_ctl.set_goal(Goal::Position { xy: p, speed: max })
                            }
                            Some(XySetpoint::Velocity(v)) => {
                                self.pos_ctl.set_goal(Goal::Velocity(v))
                            }
                            None => {}
                        }
                        if let Some(y) = yaw {
                            self.yaw_goal = Some((crate::model::wrap_pi(y), self.nav.yaw_rate_max));
                            self.yaw_rate_sp = None;
                            self.yaw_to_goal = false;
                        } else if let Some(r) = yaw_rate {
                            self.yaw_goal = None;
                            self.yaw_to_goal = false;
                            self.yaw_rate_sp =
                                Some(r.clamp(-self.nav.yaw_rate_max, self.nav.yaw_rate_max));
                        }
                    }
                }
                Ok(())
            }
            Command::SetMission(items) => {
                land_pattern_valid(&items)?;
                for it in items.iter() {
                    let (xy, alt) = match it.step {
                        Step::Waypoint { xy, alt, .. }
                        | Step::LoiterUnlimited { xy, alt }
                        | Step::LoiterTurns { xy, alt, .. } => (xy, alt),
                        Step::SetHome(xy) => (xy, None),
                        Step::Jump { target, .. } if target as usize >= items.len() => {
                            return Err(Reject::Denied(format!(
                                "item {}: jump to item {target} of {}",
                                it.seq,
                                items.len()
                            )))
                        }
                        Step::Land(xy) => (xy, None),
                        Step::Takeoff(a) => (None, Some(a)),
                        _ => (None, None),
                    };
                    self.check_fence(xy, alt).map_err(|e| match e {
                        Reject::Denied(m) => Reject::Denied(format!("item {}: {m}", it.seq)),
                        other => other,
                    })?;
                }
                if self.mode == FlightMode::Mission {
                    self.mode = FlightMode::Hold;
                    self.climb_rate = None;
                    self.setpoint_z = self.est.pos[2].max(0.0);
                }
                let n = items.len();
                self.mission = Arc::new(items);
                self.jump_counts = vec![0; n];
                self.mission_seq = 0;
                self.mission_state = if n == 0 {
                    MissionState::NoMission
                } else {
                    MissionState::NotStarted
                };
                self.event(Severity::Info, format!("Mission of {n} items accepted"));
                Ok(())
            }
            Command::ClearMission => self.apply(Command::SetMission(Vec::new())),
            Command::MissionLanding => {
                let Some((seq, _)) = self.mission_landing() else {
                    return Err(Reject::Cancelled(
                        "planned mission landing not available".into(),
                    ));
                };
                self.apply(Command::SetMissionCurrent(seq as u16))?;
                self.apply(Command::SetMode(FlightMode::Mission))
            }
            Command::SetMissionCurrent(seq) => {
                if seq as usize >= self.mission.len() {
                    return Err(Reject::Denied(format!(
                        "mission item {seq} does not exist ({} items)",
                        self.mission.len()
                    )));
                }
                self.mission_seq = seq as usize;
                self.item_started = false;
                self.hold_until = None;
                if self.mission_state == MissionState::Complete {
                    self.mission_state = MissionState::NotStarted;
                }
                Ok(())
            }
            Command::ResetLearning => {
                self.alt.fuzzy.theta = self.initial_theta;
                self.alt.tuner.ekf.x = self.initial_theta;
                self.alt.tuner.ekf.reset_covariance();
                self.event(Severity::Info, "Fuzzy membership functions reset");
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests;

/// PX4 v1.16's `FeasibilityChecker::checkLandPatternValidity`: one
/// DO_LAND_START at most, a landing after it, and no RTL item after it.
fn land_pattern_valid(items: &[MissionItem]) -> Result<(), Reject> {
    let starts: Vec<usize> = (0..items.len())
        .filter(|&i| items[i].step == Step::LandStart)
        .collect();
    let Some(&start) = starts.first() else {
        return Ok(());
    };
    let rejected = |why: &str| Err(Reject::Denied(format!("Mission rejected: {why}")));
    if starts.len() > 1 {
        return rejected("more than one land start");
    }
    if items[start..]
        .iter()
        .any(|i| i.step == Step::ReturnToLaunch)
    {
        return rejected("land start item before RTL item not possible");
    }
    if !items[start..]
        .iter()
        .any(|i| matches!(i.step, Step::Land(_)))
    {
        return rejected("invalid land start");
    }
    Ok(())
}

/// PX4's modes in which arming is refused (mode_requirements.cpp's
/// `mode_req_prevent_arming`), as far as this vehicle has them.
fn prevents_arming(m: FlightMode) -> bool {
    matches!(
        m,
        FlightMode::Land | FlightMode::Rtl | FlightMode::Orbit | FlightMode::FollowTarget
    )
}
