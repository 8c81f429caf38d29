//! Failsafes: battery levels, ground-station and offboard loss, a lost
//! motor, the geofence (PX4's commander failsafe checks).

use super::*;

/// What the vehicle does when the ground station falls silent for
/// COM_DL_LOSS_T (PX4's NAV_DLL_ACT; off by default, as in PX4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataLinkLossAction {
    Disabled,
    Hold,
    ReturnToLaunch,
    Land,
}

/// What the vehicle does when the pilot's manual control (MANUAL_CONTROL,
/// this vehicle's RC) falls silent for COM_RC_LOSS_T (PX4's NAV_RCL_ACT:
/// 1 hold, 2 return (default), 3 land, 5 terminate, 6 disarm; 0 and 4
/// nothing, as PX4's failsafe maps them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RcLossAction {
    Disabled,
    Hold,
    ReturnToLaunch,
    Land,
    Terminate,
    Disarm,
}

impl RcLossAction {
    /// NAV_RCL_ACT's value.
    pub fn from_param(v: i64) -> RcLossAction {
        match v {
            1 => RcLossAction::Hold,
            2 => RcLossAction::ReturnToLaunch,
            3 => RcLossAction::Land,
            5 => RcLossAction::Terminate,
            6 => RcLossAction::Disarm,
            _ => RcLossAction::Disabled,
        }
    }

    pub fn param(self) -> f64 {
        match self {
            RcLossAction::Disabled => 0.0,
            RcLossAction::Hold => 1.0,
            RcLossAction::ReturnToLaunch => 2.0,
            RcLossAction::Land => 3.0,
            RcLossAction::Terminate => 5.0,
            RcLossAction::Disarm => 6.0,
        }
    }
}

/// COM_RCL_EXCEPT's bits: the modes in which a lost RC is ignored.
pub const RCL_EXCEPT_MISSION: u8 = 1;
pub const RCL_EXCEPT_HOLD: u8 = 2;
pub const RCL_EXCEPT_OFFBOARD: u8 = 4;

/// What the vehicle does when the battery crosses a threshold
/// (PX4's COM_LOW_BAT_ACT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LowBatteryAction {
    /// 0: warnings only
    Warn,
    /// 2: land at the critical level
    Land,
    /// 3: return at the critical level, land at the emergency level
    ReturnThenLand,
}

/// Battery warning levels, as PX4 names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum BatteryLevel {
    Ok,
    Low,
    Critical,
    Emergency,
}

/// PX4's thresholds on the remaining fraction (BAT_LOW_THR,
/// BAT_CRIT_THR, BAT_EMERGEN_THR).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryThresholds {
    pub low: f64,
    pub critical: f64,
    pub emergency: f64,
}

impl Default for BatteryThresholds {
    fn default() -> Self {
        BatteryThresholds {
            low: 0.15,
            critical: 0.07,
            emergency: 0.05,
        }
    }
}

impl BatteryThresholds {
    pub fn level(&self, remaining: f64) -> BatteryLevel {
        if remaining <= self.emergency {
            BatteryLevel::Emergency
        } else if remaining <= self.critical {
            BatteryLevel::Critical
        } else if remaining <= self.low {
            BatteryLevel::Low
        } else {
            BatteryLevel::Ok
        }
    }
}

/// What the vehicle does when offboard setpoints stop for COM_OF_LOSS_T
/// (PX4's COM_OBL_RC_ACT numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffboardLossAction {
    /// 0
    Position,
    /// 1
    Altitude,
    /// 3
    ReturnToLaunch,
    /// 4
    Land,
    /// 5 (the default here: no RC to fall back to)
    Hold,
    /// 6: stop the motors
    Terminate,
}

/// What the vehicle does when the failure detector finds a failed motor
/// (PX4's COM_ACT_FAIL_ACT numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorFailureAction {
    /// 0: warning only (PX4's default)
    Warn,
    /// 1
    Hold,
    /// 2
    Land,
    /// 3
    ReturnToLaunch,
    /// 4: stop the motors
    Terminate,
}

/// PX4 v1.16's motor failure detector (`FailureDetector::updateMotorStatus`)
/// with its parameters: a motor whose ESC once drew current, commanded
/// above FD_ACT_MOT_THR, drawing less than its command times
/// FD_ACT_MOT_C2T [A] for FD_ACT_MOT_TOUT [ms] has failed, until disarmed.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorFailureDetector {
    /// FD_ACT_EN
    pub enabled: bool,
    /// FD_ACT_MOT_THR: command (0-1) above which the current is checked
    pub throttle_thr: f64,
    /// FD_ACT_MOT_C2T: current per unit command below which a motor has failed [A]
    pub current_per_throttle: f64,
    /// FD_ACT_MOT_TOUT [ms]
    pub timeout_ms: f64,
    /// COM_ACT_FAIL_ACT
    pub action: ActuatorFailureAction,
    had_current: [bool; 4],
    low_since: [Option<u64>; 4],
    /// the motors found failed (bit i: motor i + 1)
    pub failed: u8,
    reported: u8,
}

impl Default for MotorFailureDetector {
    fn default() -> Self {
        MotorFailureDetector {
            enabled: true,
            throttle_thr: 0.2,
            current_per_throttle: 2.0,
            timeout_ms: 100.0,
            action: ActuatorFailureAction::Warn,
            had_current: [false; 4],
            low_since: [None; 4],
            failed: 0,
            reported: 0,
        }
    }
}

/// Seconds back inside the fence before a new breach is announced and acted on.
pub const FENCE_REARM_S: f64 = 1.0;

/// How long after its last IMU sample the attitude is invalid [s] (PX4's
/// `estimatorCheck.cpp`: vehicle_attitude older than 1 s).
pub const IMU_ATTITUDE_TIMEOUT_S: f64 = 1.0;

impl Autopilot {
    /// PX4's motor failure detector on the ESC telemetry, and its failsafe
    /// (COM_ACT_FAIL_ACT), announced once per newly failed motor: "Motor
    /// failure detected", as PX4's health check says it.
    pub(super) fn motor_failure_detector(&mut self) {
        let fd = &mut self.motor_fd;
        if !self.armed || !fd.enabled {
            fd.low_since = [None; 4];
            fd.failed = 0;
            fd.reported = 0;
            self.restore_allocation();
            return;
        }
        let (_, hi) = self.alt.pwm_bounds();
        for i in 0..4 {
            let e = self.sens.esc[i];
            if e.current_a > f64::EPSILON {
                fd.had_current[i] = true;
            }
            if !fd.had_current[i] {
                continue;
            }
            let throttle = if hi > 0.0 {
                (e.pwm / hi).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let low =
                throttle > fd.throttle_thr && e.current_a < throttle * fd.current_per_throttle;
            if !low {
                fd.low_since[i] = None;
                continue;
            }
            let since = *fd.low_since[i].get_or_insert(self.tick);
            if (self.tick - since) as f64 * self.dt * 1000.0 > fd.timeout_ms {
                fd.failed |= 1 << i;
            }
        }
        let new = self.motor_fd.failed & !self.motor_fd.reported;
        if new == 0 {
            return;
        }
        self.motor_fd.reported |= new;
        self.remove_from_allocation();
        let which: Vec<String> = (0..4)
            .filter(|i| new & (1 << i) != 0)
            .map(|i| (i + 1).to_string())
            .collect();
        let action = self.motor_fd.action;
        let what = match action {
            ActuatorFailureAction::Warn => "",
            ActuatorFailureAction::Hold => ": holding",
            ActuatorFailureAction::Land => ": landing",
            ActuatorFailureAction::ReturnToLaunch => ": returning",
            ActuatorFailureAction::Terminate => ": terminating",
        };
        self.event(
            Severity::Critical,
            format!("Motor failure detected (motor {}){what}", which.join(", ")),
        );
        if !self.airborne {
            return;
        }
        let _ = match action {
            ActuatorFailureAction::Warn => Ok(()),
            ActuatorFailureAction::Hold => self.apply(Command::SetMode(FlightMode::Hold)),
            ActuatorFailureAction::Land if !self.landing_mode() => self.apply(Command::Land),
            ActuatorFailureAction::ReturnToLaunch if self.mode != FlightMode::Rtl => {
                self.apply(Command::ReturnToLaunch)
            }
            ActuatorFailureAction::Terminate => self.apply(Command::Disarm { force: true }),
            _ => Ok(()),
        };
    }

    /// CA_FAILURE_MODE 1 (PX4's `ControlAllocator::check_for_motor_failures`):
    /// the first motor the detector finds failed, if it is the only one, is
    /// taken out of the allocation. On this plus quad (Eq. 18) its axis
    /// then has torque one way only, so its opposite is taken out too, and
    /// the two left carry the collective and the other tilt axis; yaw, which
    /// two rotors turning the same way cannot hold, is given up and the
    /// vehicle spins (Mueller and D'Andrea, ICRA 2014). PX4's pseudo-inverse
    /// on three rotors of a quad has no such answer; see docs/commands.md.
    fn remove_from_allocation(&mut self) {
        let failed = self.motor_fd.failed & 0xf;
        if self.ca_failure_mode != 1 || self.alloc_removed != 0 || failed.count_ones() != 1 {
            return;
        }
        let m = failed.trailing_zeros() as usize;
        let opposite = (m + 2) % 4;
        self.alloc_removed = failed | (1 << opposite);
        // motors 1 and 3 make roll, 2 and 4 pitch (Eq. 18)
        self.att.given_up = [m.is_multiple_of(2), !m.is_multiple_of(2), true];
        self.event(
            Severity::Warning,
            format!(
                "Removing motor from allocation (0x{failed:x}): motor {} and its opposite {} \
                 stop, yaw given up",
                m + 1,
                opposite + 1
            ),
        );
    }

    /// PX4's "Restoring all motors", once the detector has cleared (here, as
    /// in PX4 where a stopped motor's flag is never cleared in flight, at
    /// disarm).
    fn restore_allocation(&mut self) {
        if self.alloc_removed == 0 {
            return;
        }
        self.alloc_removed = 0;
        self.att.given_up = [false; 3];
        self.event(Severity::Info, "Restoring all motors");
    }

    /// A motor whose ESC reports it cannot carry its share is announced
    /// once, and the vehicle lands while the remaining thrust allows.
    pub(super) fn motor_failsafe(&mut self) {
        if self.flyable() {
            if self.motor_failed && self.sens.esc.iter().all(|e| e.thrust_ratio >= 1.0) {
                self.motor_failed = false;
            }
            return;
        }
        if self.motor_failed || !(self.armed && self.airborne) {
            return;
        }
        self.motor_failed = true;
        let weak: Vec<String> = (0..4)
            .filter(|&i| self.sens.esc[i].thrust_ratio < 1.0)
            .map(|i| (i + 1).to_string())
            .collect();
        let name = match weak.len() {
            4 => "all motors".to_string(),
            1 => format!("motor {}", weak[0]),
            _ => format!("motors {}", weak.join(", ")),
        };
        if self.landing_mode() {
            self.event(
                Severity::Critical,
                format!("Motor failure in flight ({name}): landing"),
            );
            return;
        }
        self.event(
            Severity::Critical,
            format!("Motor failure in flight ({name}): emergency landing"),
        );
        let _ = self.apply(Command::Land);
    }

    /// A lost position estimate (GNSS failed or rejected for
    /// `ins::TIMEOUT_S`) while flying: announced, and the vehicle lands
    /// holding zero velocity on what the IMU still tells, as PX4 does
    /// without a position; it never flies on toward a stale target.
    /// PX4 SITL's single IMU lost (gyro or accelerometer OFF or STUCK;
    /// `sensors/voted_sensors_update.cpp` has no other to fail over to):
    /// "Gyro #0 fail: TIMEOUT!", the estimate and the control loops stop,
    /// the outputs repeat; a second later the attitude is invalid, and with
    /// no mode left that flies without it the failsafe terminates
    /// (`failsafe/framework.cpp`'s fallback RTL, Land, Descend, Terminate).
    /// Returns whether the IMU is lost this tick.
    pub(super) fn imu_failsafe(&mut self, sens: &SensorData) -> bool {
        let [gyro, accel] = sens.imu_lost;
        if !(gyro || accel) {
            if let Some(t0) = self.imu_lost_tick.take() {
                self.event(Severity::Notice, "IMU data regained");
                let gap = self.tick.saturating_sub(t0) as f64 * self.dt;
                self.estimator.imu_resumed(gap);
            }
            return false;
        }
        let t0 = *self.imu_lost_tick.get_or_insert(self.tick);
        if t0 == self.tick {
            let which = if gyro { "Gyro" } else { "Accel" };
            self.event(Severity::Critical, format!("{which} #0 fail: TIMEOUT!"));
        }
        let invalid = (IMU_ATTITUDE_TIMEOUT_S / self.dt).round() as u64;
        if self.armed && self.tick.saturating_sub(t0) == invalid {
            self.event(
                Severity::Critical,
                "Attitude estimate invalid (no IMU data): flight termination",
            );
            let _ = self.apply(Command::Disarm { force: true });
        }
        true
    }

    pub(super) fn estimator_failsafe(&mut self) {
        let valid = self.est.position_valid;
        if valid {
            self.had_position = true;
            if self.position_lost {
                self.position_lost = false;
                self.event(Severity::Notice, "Position estimate regained");
            }
            return;
        }
        // only a position that was had can be lost (an airborne start
        // waits for its first fix)
        if self.position_lost || !self.had_position || !(self.armed && self.airborne) {
            return;
        }
        self.position_lost = true;
        self.orbit = None;
        if self.mode == FlightMode::Mission {
            self.mission_state = MissionState::Paused;
        }
        self.event(
            Severity::Critical,
            "Position estimate lost (GPS): landing without position",
        );
        if !self.landing_mode() || self.rtl_phase != RtlPhase::Land {
            self.mode = FlightMode::Land;
            self.rtl_phase = RtlPhase::Land;
            self.land_xy = None;
            self.climb_rate = Some(-self.land_speed);
        }
        self.pos_ctl.set_goal(Goal::Velocity([0.0; 2]));
        self.clear_heading();
    }

    /// Offboard setpoints older than COM_OF_LOSS_T: the configured action.
    pub(super) fn offboard_failsafe(&mut self, z: f64) {
        if self.mode != FlightMode::Offboard || !self.airborne || self.setpoint_fresh() {
            return;
        }
        let t = self.offboard_loss_s;
        // Position and Altitude need manual control; without it (no
        // MANUAL_CONTROL lately) PX4 falls back to Hold
        let sticks = self.fresh_sticks().is_some();
        let action = match self.offboard_loss_action {
            OffboardLossAction::Position | OffboardLossAction::Altitude if !sticks => {
                OffboardLossAction::Hold
            }
            a => a,
        };
        let (what, cmd) = match action {
            OffboardLossAction::Hold => ("holding", Command::SetMode(FlightMode::Hold)),
            OffboardLossAction::Position => ("position mode", Command::SetMode(FlightMode::Posctl)),
            OffboardLossAction::Altitude => ("altitude mode", Command::SetMode(FlightMode::Altctl)),
            OffboardLossAction::ReturnToLaunch => ("returning to launch", Command::ReturnToLaunch),
            OffboardLossAction::Land => ("landing", Command::Land),
            OffboardLossAction::Terminate => ("terminating", Command::Disarm { force: true }),
        };
        self.event(
            Severity::Warning,
            format!("Offboard setpoints lost for {t:.1} s: {what}"),
        );
        if self.apply(cmd).is_err() {
            self.mode = FlightMode::Hold;
            self.climb_rate = None;
            self.setpoint_z = z.max(0.0);
        }
    }
    /// Refuses a target outside the geofence.
    pub(super) fn check_fence(&self, xy: Option<[f64; 2]>, z: Option<f64>) -> Result<(), Reject> {
        let p = self.est.pos;
        let xy = xy.unwrap_or([p[0], p[1]]);
        if self.fence.contains(xy, z) {
            Ok(())
        } else {
            Err(Reject::Denied(
                "target outside the geofence (GF_MAX_HOR_DIST, GF_MAX_VER_DIST)".into(),
            ))
        }
    }

    /// The highest altitude the fence allows, a metre below
    /// GF_MAX_VER_DIST (infinite without a ceiling) [m].
    pub(super) fn fence_ceiling(&self) -> f64 {
        if self.fence.max_ver_m > 0.0 {
            (self.fence.max_ver_m - 1.0).max(0.0)
        } else {
            f64::INFINITY
        }
    }

    /// Outside the fence with a GF_ACTION that acts (hold, RTL, land,
    /// terminate): the vehicle is kept from going deeper.
    fn fence_holds(&self) -> bool {
        self.fence_enforced
            && self.fence_breached
            && self.armed
            && self.airborne
            && !matches!(self.fence.action, FenceAction::None | FenceAction::Warn)
    }

    /// How far a point is outside the fence [m]: horizontal, vertical.
    /// Outside the fence with an acting GF_ACTION, a horizontal velocity
    /// that leads further out is not flown (the pilot's sticks included).
    pub(super) fn fence_refuses_velocity(&self, v: [f64; 2]) -> bool {
        if !self.fence_holds() {
            return false;
        }
        let p = self.est.pos;
        self.fence_excess([p[0], p[1]], p[2])[0] > 0.0 && self.deeper_along(v)
    }

    fn fence_excess(&self, xy: [f64; 2], z: f64) -> [f64; 2] {
        self.fence.excess(xy, z)
    }

    /// Whether heading from here toward `dir` (a horizontal direction)
    /// takes the vehicle further outside the fence.
    fn deeper_along(&self, dir: [f64; 2]) -> bool {
        let n = dir[0].hypot(dir[1]);
        if !(n > 1e-3) {
            return false;
        }
        let p = self.est.pos;
        let here = self.fence_excess([p[0], p[1]], p[2])[0];
        let probe = [p[0] + dir[0] / n, p[1] + dir[1] / n];
        self.fence_excess(probe, p[2])[0] > here + 1e-6
    }

    /// After a breach, a command that would take the vehicle further out
    /// is refused (why), until the vehicle is back inside; a mode chosen
    /// explicitly is accepted, and the fence still keeps it from going
    /// deeper ([`Self::fence_guard`]).
    pub(super) fn deepens_breach(&self, cmd: &Command) -> Option<String> {
        if self.fence_hold && self.armed && matches!(cmd, Command::Setpoint { .. }) {
            return Some(
                "setpoint ignored: the geofence action holds the vehicle (choose a mode to take over)"
                    .into(),
            );
        }
        if matches!(cmd, Command::BodyTarget(_))
            && self.armed
            && (self.fence_hold || self.fence_holds())
        {
            return Some(
                "attitude target ignored: outside the geofence the fence action flies the vehicle"
                    .into(),
            );
        }
        if !self.fence_holds() {
            return None;
        }
        let p = self.est.pos;
        let e = self.fence_excess([p[0], p[1]], p[2]);
        let up = |a: Option<f64>| e[1] > 0.0 && a.is_some_and(|a| a > p[2]);
        let toward = |xy: Option<[f64; 2]>| {
            e[0] > 0.0 && xy.is_some_and(|t| self.deeper_along([t[0] - p[0], t[1] - p[1]]))
        };
        let deeper = match cmd {
            Command::SetAltitude(a) => up(Some(*a)),
            Command::SetClimbRate(v) => e[1] > 0.0 && *v > 0.0,
            Command::Takeoff { altitude_m } => up(Some(altitude_m.unwrap_or(self.takeoff_alt))),
            Command::Setpoint {
                altitude_m,
                climb_rate,
                xy,
                ..
            } => {
                up(*altitude_m)
                    || (e[1] > 0.0 && climb_rate.is_some_and(|v| v > 0.0))
                    || match xy {
                        Some(XySetpoint::Position(t)) => toward(Some(*t)),
                        Some(XySetpoint::Velocity(v)) => e[0] > 0.0 && self.deeper_along(*v),
                        None => false,
                    }
            }
            Command::Goto { xy, altitude_m, .. } => up(*altitude_m) || toward(*xy),
            Command::LandAt(xy) => toward(Some(*xy)),
            // an orbit circles: outside, it would cross further out
            Command::Orbit { altitude_m, .. } => up(*altitude_m) || e[0] > 0.0,
            _ => false,
        };
        deeper.then(|| "refused: would take the vehicle further outside the geofence".to_string())
    }

    /// Outside the fence with an acting GF_ACTION, whatever flies the
    /// vehicle (setpoints, sticks, missions, orbit, RTL), a goal that
    /// leads further out is braked and a climb above the ceiling stopped.
    pub(super) fn fence_guard(&mut self) {
        if !self.fence_holds() {
            return;
        }
        if self.body_target.take().is_some() {
            // an attitude target cannot be braked: the position loop takes
            // over where the vehicle is
            let p = self.est.pos;
            self.pos_ctl.reset([p[0], p[1]]);
            self.setpoint_z = p[2];
            self.event(
                Severity::Warning,
                "Geofence: offboard attitude target dropped, holding",
            );
        }
        let p = self.est.pos;
        let e = self.fence_excess([p[0], p[1]], p[2]);
        if e[1] > 0.0 {
            if self.climb_rate.is_some_and(|v| v > 0.0) {
                self.climb_rate = Some(0.0);
            }
            if self.climb_rate.is_none() && self.setpoint_z > p[2] {
                self.setpoint_z = p[2];
            }
        }
        if e[0] > 0.0 {
            let goal = self.pos_ctl.goal();
            // a brake already under way is left to finish (braking again
            // every tick would chase a stopping point that moves ahead)
            let braking = self.fence_brake == Some(goal);
            let deeper = match goal {
                Goal::Position { xy, .. } => {
                    self.distance_to(xy) > 0.5 && self.deeper_along([xy[0] - p[0], xy[1] - p[1]])
                }
                Goal::Velocity(v) => self.deeper_along(v),
            };
            if deeper && !braking {
                self.pos_ctl.brake();
                self.fence_brake = Some(self.pos_ctl.goal());
            }
        }
    }

    /// Acts once on leaving the geofence (GF_ACTION); re-armed inside.
    pub(super) fn fence_failsafe(&mut self) {
        if !self.fence_enforced {
            return;
        }
        if self.fence.is_open() {
            self.fence_breached = false;
            return;
        }
        let p = self.est.pos;
        let inside = self.fence.contains([p[0], p[1]], Some(p[2]));
        if inside || !(self.armed && self.airborne) {
            // re-armed after a second back inside, so that hovering on the
            // boundary is one breach, not one per crossing
            let since = *self.fence_inside_since.get_or_insert(self.tick);
            if !inside || self.tick.saturating_sub(since) as f64 * self.dt >= FENCE_REARM_S {
                self.fence_breached = false;
            }
            return;
        }
        self.fence_inside_since = None;
        if self.fence_breached || self.fence.action == FenceAction::None {
            return;
        }
        self.fence_breached = true;
        let (what, cmd) = match self.fence.action {
            FenceAction::None | FenceAction::Warn => ("", None),
            FenceAction::Hold => (": holding", Some(Command::SetMode(FlightMode::Hold))),
            FenceAction::ReturnToLaunch => (": returning to launch", Some(Command::ReturnToLaunch)),
            FenceAction::Land => (": landing", Some(Command::Land)),
            FenceAction::Terminate => (": terminating", Some(Command::Disarm { force: true })),
        };
        self.event(Severity::Critical, format!("Geofence breached{what}"));
        if let Some(c) = cmd {
            let hold = c == Command::SetMode(FlightMode::Hold);
            if self.apply(c).is_ok() && self.fence_enforced {
                // the action holds until a mode is chosen explicitly
                self.fence_hold = true;
                if hold && self.fence_excess([p[0], p[1]], p[2])[1] > 0.0 {
                    // back under the ceiling, not hovering on it
                    self.setpoint_z = self.setpoint_z.min(self.fence_ceiling());
                }
            }
        }
    }

    /// Acts once when no ground-station heartbeat came for `dl_loss_s`
    /// while flying (only after a ground station was heard at all).
    pub(super) fn data_link_failsafe(&mut self) {
        if self.dl_lost || self.dl_loss_action == DataLinkLossAction::Disabled {
            return;
        }
        let Some(t) = self.last_gcs_tick else { return };
        let silent = self.tick.saturating_sub(t) as f64 * self.dt;
        if !(self.armed && self.airborne) || silent < self.dl_loss_s {
            return;
        }
        self.dl_lost = true;
        let (what, cmd) = match self.dl_loss_action {
            DataLinkLossAction::Hold => ("holding", Command::SetMode(FlightMode::Hold)),
            DataLinkLossAction::ReturnToLaunch => ("returning to launch", Command::ReturnToLaunch),
            DataLinkLossAction::Land | DataLinkLossAction::Disabled => ("landing", Command::Land),
        };
        self.event(
            Severity::Critical,
            format!("Ground station link lost for {silent:.1} s: {what}"),
        );
        let _ = self.apply(cmd);
    }

    /// PX4's manual-control-loss failsafe (commander/failsafe/failsafe.cpp):
    /// MANUAL_CONTROL is the RC (COM_RC_IN_MODE 1-3 take MAVLink input, as
    /// PX4's SITL default 1 does); once it has been heard since arming, a
    /// silence of COM_RC_LOSS_T in flight acts on NAV_RCL_ACT, unless the
    /// mode is excepted by COM_RCL_EXCEPT (Mission; Hold and Takeoff;
    /// Offboard). It acts once, until sticks are heard again.
    pub(super) fn rc_loss_failsafe(&mut self) {
        if self.rc_lost_fired
            || self.rc_lost_at_arming
            || !self.rc_input_on()
            || self.rc_loss_action == RcLossAction::Disabled
            || !(self.armed && self.airborne)
        {
            return;
        }
        let Some((_, t)) = self.sticks else { return };
        let silent = self.tick.saturating_sub(t) as f64 * self.dt;
        if silent <= self.rc_loss_s {
            return;
        }
        let ex = self.rc_except;
        let excepted = match self.mode {
            FlightMode::Mission => ex & RCL_EXCEPT_MISSION != 0,
            FlightMode::Hold | FlightMode::Takeoff => ex & RCL_EXCEPT_HOLD != 0,
            FlightMode::Offboard => ex & RCL_EXCEPT_OFFBOARD != 0,
            _ => false,
        };
        if excepted {
            return;
        }
        self.rc_lost_fired = true;
        let (what, cmd) = match self.rc_loss_action {
            RcLossAction::Hold => ("holding", Some(Command::SetMode(FlightMode::Hold))),
            RcLossAction::ReturnToLaunch => ("returning to launch", Some(Command::ReturnToLaunch)),
            RcLossAction::Land => ("landing", Some(Command::Land)),
            RcLossAction::Terminate => ("terminating", Some(Command::Disarm { force: true })),
            RcLossAction::Disarm => ("disarming", Some(Command::Disarm { force: true })),
            RcLossAction::Disabled => ("", None),
        };
        // already returning or landing: a return or a landing goes on
        let going = matches!(self.mode, FlightMode::Rtl | FlightMode::Land)
            && matches!(
                self.rc_loss_action,
                RcLossAction::ReturnToLaunch | RcLossAction::Land | RcLossAction::Hold
            );
        self.event(
            Severity::Critical,
            format!("Manual control lost for {silent:.1} s: {what}"),
        );
        if let (Some(c), false) = (cmd, going) {
            let _ = self.apply(c);
        }
    }

    /// Announces each battery level once and acts on the critical and
    /// emergency levels in flight (COM_LOW_BAT_ACT).
    pub(super) fn battery_failsafe(&mut self) {
        let level = self.battery_level();
        if !self.armed && level < self.battery_level {
            // the warning only rises in flight (PX4's battery warning); on
            // the ground a recharged or reconfigured battery lowers it
            self.battery_level = level;
        }
        if level <= self.battery_level {
            return;
        }
        self.battery_level = level;
        let pct = self.sens.battery.remaining * 100.0;
        let flying = self.armed && self.airborne;
        let act = self.low_battery_action;
        let (sev, what, then) = match level {
            BatteryLevel::Ok => return,
            BatteryLevel::Low => (Severity::Warning, "low", None),
            BatteryLevel::Critical => (
                Severity::Critical,
                "critical",
                match act {
                    LowBatteryAction::Warn => None,
                    LowBatteryAction::Land => Some(Command::Land),
                    LowBatteryAction::ReturnThenLand => Some(Command::ReturnToLaunch),
                },
            ),
            BatteryLevel::Emergency => (
                Severity::Critical,
                "emergency",
                (act != LowBatteryAction::Warn).then_some(Command::Land),
            ),
        };
        let then = then.filter(|_| flying);
        let doing = match &then {
            Some(Command::Land) => ": landing",
            Some(Command::ReturnToLaunch) => ": returning to launch",
            _ => "",
        };
        self.event(sev, format!("Battery {what}: {pct:.0} % remaining{doing}"));
        if let Some(c) = then {
            if !(c == Command::Land && self.landing_mode()) {
                let _ = self.apply(c);
            }
        }
    }
}
