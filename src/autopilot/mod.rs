//! The autopilot: everything that flies the vehicle, fed only by sensor
//! readings and typed [`Command`]s, and answering only with motor PWM.
//!
//! Parts, as PX4 splits them:
//! - [`estimator`]: sensors -> estimated state (the [`ins`] filter, or the
//!   truth pass-through of ideal sensors);
//! - [`commander`]: commands, arming and modes ([`Autopilot::apply`]);
//! - [`failsafe`]: battery, data-link, offboard-loss, motor and fence failsafes;
//! - [`detector`]: land and crash detection;
//! - [`navigator`]: takeoff, loiter, goto, missions, RTL and land;
//! - [`geofence`]: the fence geometry;
//! - the controllers: [`crate::control::position`] (trajectory and
//!   cascade), [`crate::control::attitude`], [`crate::control::altitude`]
//!   (the paper's fuzzy-LQR, Eq. 16) and [`mixer`].
//!
//! The autopilot never sees the plant: [`Autopilot::update`] takes a
//! [`SensorData`], [`Autopilot::control`] returns the PWM the world applies.

pub mod commander;
pub mod detector;
pub mod estimator;
pub mod failsafe;
pub mod follow;
pub mod geofence;
pub mod ins;
mod interface;
pub mod mission;
pub mod mixer;
pub mod navigator;
pub mod outputs;

use crate::autopilot::mission::{MissionItem, MissionState};
use crate::config::Config;
use crate::control::altitude::{AltInput, AltOptions, AltitudeController};
use crate::control::attitude::AttitudeController;
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::{design_gains, GainSet, LqrError};
use crate::control::position::{tilt_for_accel, Goal, PositionController, PositionLimits};
use crate::model::PlantParams;
use crate::world::SensorData;
use detector::LandDetector;
use estimator::{Estimate, Estimator, HeightRef, TruthPassThrough};
pub use failsafe::{
    ActuatorFailureAction, BatteryLevel, BatteryThresholds, DataLinkLossAction, LowBatteryAction,
    MotorFailureDetector, OffboardLossAction, RcLossAction,
};
pub use geofence::{FenceAction, Geofence, Zone};
pub use navigator::{NavSettings, Orbit, OrbitYaw, RtlPhase, RtlPlan};
use std::sync::Arc;

pub use interface::{
    BodyAim, BodyTarget, Command, Event, FlightMode, LandedState, Reject, Severity, Sticks,
    XySetpoint,
};

/// Seconds an armed vehicle may idle on the ground before it disarms.
pub const PREFLIGHT_DISARM_S: f64 = 10.0;

/// Time constant of the vibration metric [s].
const VIBRATION_TAU_S: f64 = 1.0;

/// The autopilot's state: controllers, flight state machine, failsafes.
#[derive(Debug, Clone)]
pub struct Autopilot {
    /// the airframe as the autopilot knows it (from the config)
    airframe: PlantParams,
    dt: f64,
    estimator: Box<dyn Estimator>,
    /// the latest estimate and sensor readings
    est: Estimate,
    sens: SensorData,
    /// vibration metric: mean square of the accelerometer's first
    /// difference over two, per body axis, low-passed over about a second
    vib_ms: [f64; 3],
    accel_prev: Option<[f64; 3]>,
    detector: LandDetector,
    pub alt: AltitudeController,
    pub att: AttitudeController,
    pub armed: bool,
    pub mode: FlightMode,
    pub setpoint_z: f64,
    pub climb_rate: Option<f64>,
    /// horizontal trajectory and position cascade
    pub pos_ctl: PositionController,
    pub nav: NavSettings,
    /// speed for goto, missions, RTL [m/s] (DO_CHANGE_SPEED; None: cruise)
    speed: Option<f64>,
    yaw_sp: f64,
    /// heading being turned to, and at what rate [rad], [rad/s]
    yaw_goal: Option<(f64, f64)>,
    /// offboard yaw rate [rad/s]
    yaw_rate_sp: Option<f64>,
    /// face the direction of travel toward a position goal
    yaw_to_goal: bool,
    /// a land-at-position target: descend once there
    land_xy: Option<[f64; 2]>,
    rtl_phase: RtlPhase,
    /// the altitude limit stopped a climb (announced once)
    alt_limited: bool,
    /// a crash ended the flight (cleared by arming)
    crashed: Option<String>,
    pub battery_thr: BatteryThresholds,
    pub low_battery_action: LowBatteryAction,
    /// the battery level last announced
    battery_level: BatteryLevel,
    /// a motor failure was announced (cleared when the motors are healthy)
    motor_failed: bool,
    /// PX4's ESC-current motor failure detector and its failsafe
    pub motor_fd: MotorFailureDetector,
    /// the position estimate was lost (announced once, until it returns)
    position_lost: bool,
    /// the tick the IMU stopped delivering (gyro or accelerometer OFF or
    /// STUCK), until it delivers again
    imu_lost_tick: Option<u64>,
    /// the motor commands of the last control step (held while the IMU is
    /// lost: PX4's rate loop stops with its gyro, and the outputs repeat)
    last_motors: [f64; 4],
    /// EKF2_HGT_REF, handed to every estimator
    height_ref: HeightRef,
    /// MC_AIRMODE: how the mixer desaturates
    pub airmode: mixer::Airmode,
    /// CA_FAILURE_MODE: 0 ignore a detected motor failure, 1 remove the
    /// failed motor (and, on this quad, its opposite) from the allocation
    pub ca_failure_mode: u8,
    /// the motors out of the allocation (bit i: motor i + 1)
    pub(crate) alloc_removed: u8,
    /// Orbit refused its radius: PX4's failsafe flight task holds in the mode
    orbit_failsafe: bool,
    /// the output channels (PWM_MAIN_FUNCn) and the actuator-set values
    pub outputs: outputs::Outputs,
    /// the FLW_TGT_* parameters, and the Follow Target task while in the mode
    pub follow_cfg: follow::FollowSettings,
    follow: Option<follow::FollowTask>,
    /// the estimator has given a position since start
    had_position: bool,
    /// last ground-station heartbeat (tick), loss timeout [s], action
    last_gcs_tick: Option<u64>,
    pub dl_loss_s: f64,
    pub dl_loss_action: DataLinkLossAction,
    dl_lost: bool,
    /// COM_OF_LOSS_T [s] and COM_OBL_RC_ACT
    pub offboard_loss_s: f64,
    pub offboard_loss_action: OffboardLossAction,
    pub fence: Geofence,
    fence_breached: bool,
    /// the fence is enforced (false only in the explorer's self-test,
    /// which checks that a vehicle without it is caught)
    #[doc(hidden)]
    pub fence_enforced: bool,
    /// the brake the fence guard began (left to finish)
    fence_brake: Option<Goal>,
    /// the fence's action holds the vehicle: setpoints are ignored until a
    /// mode is chosen explicitly
    fence_hold: bool,
    /// since when the vehicle is back inside (tick)
    fence_inside_since: Option<u64>,
    /// home, horizontally (world x, y) [m]; RTL returns here (DO_SET_HOME)
    home_xy: [f64; 2],
    /// rally points (world x, y) [m]: RTL goes to the nearest of these and home
    rally: Arc<Vec<[f64; 2]>>,
    /// the fence and rally lists as uploaded (for download)
    fence_items: Arc<Vec<MissionItem>>,
    rally_items: Arc<Vec<MissionItem>>,
    /// the RTL destination
    rtl_xy: [f64; 2],
    /// the return's turn points, ending at `rtl_xy`
    rtl_route: Vec<[f64; 2]>,
    /// a return to the mission landing flies the mission from this item
    /// once at `rtl_xy`
    rtl_land_seq: Option<usize>,
    /// the orbit being flown (DO_ORBIT, NAV_LOITER_TURNS)
    orbit: Option<Orbit>,
    /// DO_JUMP counters by item
    jump_counts: Vec<u32>,
    /// latest sticks and when they came (tick); sticks steering now
    sticks: Option<(Sticks, u64)>,
    /// COM_RC_IN_MODE (0 RC only: MANUAL_CONTROL is ignored, as there is no
    /// RC; 1-3 MAVLink input is the RC; 4 no stick input)
    pub rc_in_mode: u8,
    /// COM_RC_LOSS_T: silence that counts as a lost RC [s]
    pub rc_loss_s: f64,
    /// NAV_RCL_ACT
    pub rc_loss_action: RcLossAction,
    /// COM_RCL_EXCEPT
    pub rc_except: u8,
    /// no sticks at arming: the RC loss failsafe waits for them (PX4)
    rc_lost_at_arming: bool,
    /// the RC loss failsafe acted (until sticks come again)
    rc_lost_fired: bool,
    sticks_xy: bool,
    sticks_z: bool,
    tick: u64,
    touchdown_tick: Option<u64>,
    airborne: bool,
    takeoff_alt: f64,
    max_alt: f64,
    land_speed: f64,
    disarm_delay_ticks: u64,
    idle_pwm: f64,
    initial_theta: [f64; N_PARAMS],
    last_setpoint_tick: Option<u64>,
    /// the latest offboard attitude or rate target (flown in Offboard until
    /// a position or velocity setpoint replaces it)
    body_target: Option<BodyTarget>,
    /// motors spun up to leave the ground (takeoff or offboard climb)
    launching: bool,
    mission: Arc<Vec<MissionItem>>,
    mission_seq: usize,
    mission_state: MissionState,
    /// the current item's targets are set
    item_started: bool,
    /// the position item after the current waypoint, when it is flown
    /// through (no hold time, no heading to turn to, autocontinue)
    mission_next: Option<[f64; 2]>,
    /// tick until which a reached waypoint holds
    hold_until: Option<u64>,
    pub events: Vec<Event>,
}

pub fn options_from_config(cfg: &Config) -> AltOptions {
    let c = &cfg.controller;
    AltOptions {
        mode: c.mode,
        learning: c.learning,
        prefilter: c.prefilter,
        observer: c.effectiveness_observer,
        anti_windup: c.anti_windup,
    }
}

/// Solves the altitude design of the config.
pub fn gains_from_config(cfg: &Config) -> Result<GainSet, LqrError> {
    design_gains(
        cfg.lqr.design_mass_kg,
        cfg.plant.motor_bandwidth_rad_s,
        cfg.lqr.q_diag,
        cfg.lqr.r,
        cfg.lqr.kmin_q_scale,
        cfg.lqr.kmax_q_scale,
    )
}
impl Autopilot {
    /// An autopilot, disarmed, reading the world's first sensor readings.
    pub fn new(cfg: &Config, opts: AltOptions, sens: &SensorData) -> Result<Self, LqrError> {
        let gains = gains_from_config(cfg)?;
        let alt = AltitudeController::new(cfg, gains, opts);
        let att = AttitudeController::new(cfg)?;
        let airframe = PlantParams::from_config(&cfg.plant);
        let dt = cfg.plant.dt_s;
        let initial_theta = alt.fuzzy.theta;
        let mut estimator: Box<dyn Estimator> = match cfg.sensors.estimator {
            crate::config::EstimatorKind::Truth => Box::new(TruthPassThrough),
            crate::config::EstimatorKind::Ekf => Box::new(ins::Ins::new(&cfg.sensors, dt)),
        };
        let est = estimator.update(sens, dt);
        Ok(Autopilot {
            idle_pwm: 0.3 * alt.pwm_hover(),
            airframe,
            dt,
            estimator,
            est,
            sens: *sens,
            vib_ms: [0.0; 3],
            accel_prev: None,
            detector: LandDetector::new(&est),
            alt,
            att,
            armed: false,
            mode: FlightMode::Hold,
            setpoint_z: 0.0,
            climb_rate: None,
            pos_ctl: PositionController::new(PositionLimits::default(), [0.0; 2]),
            nav: NavSettings::default(),
            speed: None,
            yaw_sp: 0.0,
            yaw_goal: None,
            yaw_rate_sp: None,
            yaw_to_goal: false,
            land_xy: None,
            rtl_phase: RtlPhase::Climb,
            alt_limited: false,
            crashed: None,
            battery_thr: BatteryThresholds::default(),
            low_battery_action: LowBatteryAction::ReturnThenLand,
            battery_level: BatteryLevel::Ok,
            motor_failed: false,
            motor_fd: MotorFailureDetector::default(),
            position_lost: false,
            imu_lost_tick: None,
            last_motors: [0.0; 4],
            height_ref: HeightRef::default(),
            follow_cfg: follow::FollowSettings::default(),
            outputs: outputs::Outputs::default(),
            airmode: mixer::Airmode::default(),
            ca_failure_mode: cfg.controller.motor_failure.code(),
            alloc_removed: 0,
            orbit_failsafe: false,
            follow: None,
            had_position: false,
            last_gcs_tick: None,
            dl_loss_s: 10.0,
            dl_loss_action: DataLinkLossAction::Disabled,
            dl_lost: false,
            offboard_loss_s: 1.0,
            offboard_loss_action: OffboardLossAction::Position,
            fence: Geofence::default(),
            fence_breached: false,
            fence_enforced: true,
            fence_brake: None,
            fence_hold: false,
            fence_inside_since: None,
            home_xy: [0.0; 2],
            rally: Arc::new(Vec::new()),
            fence_items: Arc::new(Vec::new()),
            rally_items: Arc::new(Vec::new()),
            rtl_xy: [0.0; 2],
            rtl_route: Vec::new(),
            rtl_land_seq: None,
            orbit: None,
            jump_counts: Vec::new(),
            sticks: None,
            rc_in_mode: 1,
            rc_loss_s: 0.5,
            rc_loss_action: RcLossAction::ReturnToLaunch,
            rc_except: 0,
            rc_lost_at_arming: true,
            rc_lost_fired: false,
            sticks_xy: false,
            sticks_z: false,
            tick: sens.tick,
            touchdown_tick: None,
            airborne: false,
            takeoff_alt: cfg.service.takeoff_alt_m,
            max_alt: cfg.service.max_alt_m,
            land_speed: cfg.service.land_speed_m_s,
            disarm_delay_ticks: (cfg.service.disarm_delay_s / dt).round() as u64,
            initial_theta,
            last_setpoint_tick: None,
            body_target: None,
            launching: false,
            mission: Arc::new(Vec::new()),
            mission_seq: 0,
            mission_state: MissionState::NoMission,
            item_started: false,
            mission_next: None,
            hold_until: None,
            events: Vec::new(),
        })
    }

    /// Armed and holding at the estimated altitude, as the paper's
    /// experiments start (the world has just been placed in hover).
    pub fn start_airborne(&mut self, sens: &SensorData) {
        self.estimator.realign();
        self.est = self.estimator.update(sens, self.dt);
        self.sens = *sens;
        self.detector = LandDetector::new(&self.est);
        let z = self.est.pos[2];
        self.alt.reset(z);
        self.armed = true;
        self.airborne = true;
        self.setpoint_z = z;
        self.mode = FlightMode::Hold;
    }

    /// ESC telemetry arriving between ticks (a fault shows at once).
    pub fn esc_telemetry(&mut self, esc: [crate::world::EscReading; 4]) {
        self.sens.esc = esc;
    }

    /// Replaces the state estimator.
    pub fn set_estimator(&mut self, e: Box<dyn Estimator>) {
        self.estimator = e;
        self.estimator.set_height_ref(self.height_ref);
    }

    /// Chooses the estimator's height reference (EKF2_HGT_REF).
    pub fn set_height_ref(&mut self, r: HeightRef) {
        self.height_ref = r;
        self.estimator.set_height_ref(r);
    }

    /// The height reference chosen (EKF2_HGT_REF), and the source the
    /// estimate follows now (None: the estimator fuses no height sources).
    pub fn height_ref(&self) -> (HeightRef, Option<HeightRef>) {
        (self.height_ref, self.estimator.active_height_ref())
    }

    pub fn estimator_name(&self) -> &'static str {
        self.estimator.name()
    }

    /// The estimator's mean NIS of GNSS position and barometer.
    pub fn estimator_consistency(&self) -> Option<[f64; 2]> {
        self.estimator.consistency()
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }

    /// The sensor readings of the last update.
    pub fn sensors(&self) -> &SensorData {
        &self.sens
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Touching the ground, as the range finder shows it.
    pub fn on_ground(&self) -> bool {
        self.est
            .height_agl
            .is_some_and(|h| h <= detector::CONTACT_M)
    }

    /// True if the vehicle is off the ground (or flying an airborne run).
    pub fn in_air(&self) -> bool {
        self.airborne
    }

    /// Home, horizontally (world x, y) [m].
    pub fn home_xy(&self) -> [f64; 2] {
        self.home_xy
    }

    /// Starts from the membership functions `theta` (a `controller.mf_file`):
    /// they fly, the EKF starts from them and FLQR_RESET restores them.
    pub fn set_initial_theta(&mut self, theta: [f64; N_PARAMS]) {
        self.alt.fuzzy.theta = theta;
        self.alt.tuner.ekf.x = theta;
        self.initial_theta = theta;
    }

    /// The membership functions FLQR_RESET restores.
    pub fn initial_theta(&self) -> &[f64; N_PARAMS] {
        &self.initial_theta
    }

    /// The fence and rally lists as uploaded.
    pub fn fence_items(&self) -> &Arc<Vec<MissionItem>> {
        &self.fence_items
    }

    pub fn rally_items(&self) -> &Arc<Vec<MissionItem>> {
        &self.rally_items
    }

    /// The orbit being flown, if any.
    pub fn orbit(&self) -> Option<&Orbit> {
        self.orbit.as_ref()
    }

    pub fn crashed(&self) -> Option<&String> {
        self.crashed.as_ref()
    }

    pub fn yaw_setpoint(&self) -> f64 {
        self.yaw_sp
    }

    pub fn mission(&self) -> &Arc<Vec<MissionItem>> {
        &self.mission
    }

    pub fn mission_seq(&self) -> u16 {
        self.mission_seq as u16
    }

    pub fn mission_state(&self) -> MissionState {
        self.mission_state
    }

    /// The battery as the monitor reads it.
    pub fn battery(&self) -> &crate::world::BatteryReading {
        &self.sens.battery
    }

    pub fn battery_level(&self) -> BatteryLevel {
        self.battery_thr.level(self.sens.battery.remaining)
    }

    /// The battery warning as reported: the highest level reached in this
    /// flight (a charge that reads higher again under less load does not
    /// clear a warning that acted, as in PX4).
    pub fn battery_warning(&self) -> BatteryLevel {
        self.battery_level.max(self.battery_level())
    }

    /// A motor set is flyable if the healthy thrust within the input limit
    /// can carry the weight and no motor is fully lost (ESC telemetry).
    pub fn flyable(&self) -> bool {
        let (_, hi) = self.alt.pwm_bounds();
        let k = self.airframe.k_motor;
        let weight = self.airframe.mass * self.airframe.g;
        let ratio = self.sens.esc.map(|e| e.thrust_ratio);
        let min_eff = ratio.iter().cloned().fold(1.0, f64::min);
        let thrust: f64 = ratio.iter().map(|e| e * k * hi).sum();
        min_eff > 0.05 && thrust > 1.2 * weight
    }

    fn event(&mut self, severity: Severity, text: impl Into<String>) {
        self.events.push(Event {
            severity,
            text: text.into(),
            reached: None,
        });
    }

    fn check_alt(&self, a: f64) -> Result<f64, Reject> {
        if !a.is_finite() {
            return Err(Reject::Denied("altitude is not a finite number".into()));
        }
        if a < 0.0 || a > self.max_alt {
            return Err(Reject::Denied(format!(
                "altitude {a:.2} m outside [0, {}] m",
                self.max_alt
            )));
        }
        Ok(a)
    }

    /// Sets the takeoff altitude used when a takeoff names none [m].
    pub fn set_takeoff_alt(&mut self, a: f64) {
        self.takeoff_alt = a;
    }
    pub fn takeoff_alt(&self) -> f64 {
        self.takeoff_alt
    }
    pub fn set_land_speed(&mut self, v: f64) {
        self.land_speed = v;
        if self.landing_mode() {
            self.climb_rate = Some(-v);
        }
    }
    pub fn land_speed(&self) -> f64 {
        self.land_speed
    }
    pub fn set_disarm_delay(&mut self, s: f64) {
        self.disarm_delay_ticks = (s / self.dt).round() as u64;
    }
    pub fn disarm_delay(&self) -> f64 {
        self.disarm_delay_ticks as f64 * self.dt
    }
    pub fn max_alt(&self) -> f64 {
        self.max_alt
    }

    fn disarm(&mut self, why: &str) {
        self.armed = false;
        self.outputs.disarmed();
        self.launching = false;
        self.fence_hold = false;
        self.mode = FlightMode::Hold;
        self.climb_rate = None;
        self.touchdown_tick = None;
        self.event(Severity::Info, why);
    }

    /// Landed state for EXTENDED_SYS_STATE.
    pub fn landed_state(&self) -> LandedState {
        if !self.airborne {
            LandedState::OnGround
        } else if self.mode == FlightMode::Takeoff {
            LandedState::Takeoff
        } else if self.is_landing() {
            LandedState::Landing
        } else {
            LandedState::InAir
        }
    }

    /// The horizontal point being held or flown to (world x, y) [m].
    pub fn hold_xy(&self) -> [f64; 2] {
        match self.pos_ctl.goal() {
            Goal::Position { xy, .. } => xy,
            Goal::Velocity(_) => self.pos_ctl.reference().pos,
        }
    }

    /// The controllers for this tick, from the latest estimate: the
    /// position cascade gives the tilt, the altitude loop (Eq. 16) the
    /// collective, the attitude loop the torques; the mixer makes PWM.
    /// The rotors' commands this tick: the motor commands through the
    /// output channels' functions (PWM_MAIN_FUNCn).
    pub fn control(&mut self) -> [f64; 4] {
        let m = if self.imu_lost_tick.is_some() && self.armed {
            self.last_motors
        } else {
            self.control_motors()
        };
        self.last_motors = m;
        self.outputs.route(m, self.armed)
    }

    fn control_motors(&mut self) -> [f64; 4] {
        let s = self.est;
        if !self.armed {
            return [0.0; 4];
        }
        if let Some(b) = self.flown_body_target() {
            return self.control_body(b);
        }
        if !self.airborne && !self.launching {
            // armed on the ground: idle
            self.alt.reset(s.pos[2]);
            self.att.reset();
            if self.pos_ctl.reference().pos != [s.pos[0], s.pos[1]] {
                self.pos_ctl.reset([s.pos[0], s.pos[1]]);
            }
            self.yaw_sp = s.att[2];
            return [self.idle_pwm; 4];
        }
        self.limit_climb();
        let (rate, r) = (self.climb_rate, self.setpoint_z);
        let bz = crate::model::body_z(&s.att);
        let inp = AltInput {
            r,
            rate,
            z: s.pos[2],
            z_dot: s.vel[2],
            specific_force: s.specific_force_z,
            tilt: bz[2],
            pwm_applied: self.sens.esc.map(|e| e.pwm),
            z_var: s.pos_var[2],
            force_measured: s.accel_valid,
        };
        self.alt.in_air = self.airborne;
        let out = self.alt.step(&inp);
        if rate.is_some() {
            // a rate setpoint moves the altitude setpoint with the model
            self.setpoint_z = self.alt.refm.z;
        }
        let dt = self.dt;
        let a_sp = self
            .pos_ctl
            .update([s.pos[0], s.pos[1]], [s.vel[0], s.vel[1]], dt);
        self.update_yaw(dt);
        if self.att.given_up[2] {
            self.yaw_sp = s.att[2];
        }
        let tilt_sp = tilt_for_accel(a_sp, s.att[2], self.airframe.g, self.nav.max_tilt);
        let sp = [tilt_sp[0], tilt_sp[1], self.yaw_sp];
        let tau = self.att.step(s.att, s.rate, sp, self.airborne);
        let k = self.airframe.k_motor * out.eff_hat;
        self.mix(out.pwm, tau, k, self.alt.pwm_bounds())
    }

    /// The offboard attitude or rate target being flown, if any.
    pub fn flown_body_target(&self) -> Option<BodyTarget> {
        self.body_target
            .filter(|_| self.armed && self.mode == FlightMode::Offboard)
    }

    /// PX4's offboard attitude and rate modes: the target's collective
    /// (normalized thrust, on the scale of MPC_THR_HOVER) straight to the
    /// motors, the attitude loop on the target; the position and height
    /// loops follow the vehicle so that a mode taken next starts from here.
    fn control_body(&mut self, b: BodyTarget) -> [f64; 4] {
        let s = self.est;
        self.alt.reset(s.pos[2]);
        self.setpoint_z = s.pos[2];
        self.climb_rate = None;
        self.pos_ctl.reset([s.pos[0], s.pos[1]]);
        let integrate = self.airborne;
        let tau = match b.aim {
            BodyAim::Attitude(sp) => {
                self.yaw_sp = sp[2];
                self.att.step(s.att, s.rate, sp, integrate)
            }
            BodyAim::Rates(r) => {
                self.yaw_sp = s.att[2];
                self.att.step_rates(s.rate, r, integrate)
            }
        };
        let bounds = self.alt.pwm_bounds();
        let pwm = self.alt.thrust_pwm(b.thrust).clamp(bounds.0, bounds.1);
        self.mix(pwm, tau, self.airframe.k_motor, bounds)
    }

    /// Motor PWM for the collective `pwm` and the attitude loop's torques
    /// `tau` (motor gain `k` [N per unit PWM]), desaturated by MC_AIRMODE;
    /// the attitude loop learns which torques were made.
    fn mix(&mut self, pwm: f64, tau: [f64; 3], k: f64, bounds: (f64, f64)) -> [f64; 4] {
        let axis = |i: usize| {
            let mut t = [0.0; 3];
            t[i] = tau[i];
            self.att.mix(t).map(|f| f / k)
        };
        let p = mixer::mix_without(
            pwm,
            [axis(0), axis(1), axis(2)],
            bounds,
            self.airmode,
            self.alloc_removed,
        );
        self.att.allocated(self.att.unmix(p.map(|x| x * k)));
        p
    }

    /// Takes the sensor readings after a physics step: estimate, then the
    /// land and crash detector, the flight state machine and failsafes.
    /// Accelerometer vibration per body axis, RMS [m/s^2] (as PX4's
    /// VIBRATION reports it: high-passed, white noise of sigma reads sigma).
    pub fn vibration(&self) -> [f64; 3] {
        self.vib_ms.map(f64::sqrt)
    }

    pub fn update(&mut self, sens: &SensorData) {
        self.tick = sens.tick;
        // without IMU samples the estimator publishes nothing (PX4's EKF2
        // runs on sensor_combined): the estimate stays as it was
        if !self.imu_failsafe(sens) {
            self.est = self.estimator.update(sens, self.dt);
        }
        self.sens = *sens;
        if let Some(p) = self.accel_prev {
            let alpha = (self.dt / VIBRATION_TAU_S).min(1.0);
            for i in 0..3 {
                let d = sens.accel[i] - p[i];
                if d.is_finite() {
                    self.vib_ms[i] += alpha * (0.5 * d * d - self.vib_ms[i]);
                }
            }
        }
        self.accel_prev = Some(sens.accel);
        self.update_flight_state();
        self.motor_failure_detector();
        self.motor_failsafe();
        self.estimator_failsafe();
        self.battery_failsafe();
        self.data_link_failsafe();
        self.rc_loss_failsafe();
        self.fence_failsafe();
        self.fence_guard();
    }

    /// A crash ends the flight: the motors stop, the flight is reported as
    /// a crash, never as a landing.
    fn crash(&mut self, why: String, contact: bool) {
        self.event(Severity::Critical, why.clone());
        self.crashed = Some(why);
        self.armed = false;
        self.outputs.disarmed();
        self.launching = false;
        self.airborne = !contact;
        self.mode = FlightMode::Hold;
        self.climb_rate = None;
        self.touchdown_tick = None;
        self.land_xy = None;
    }

    /// The land detector's verdict drives the flight state: takeoff,
    /// touchdown, the disarm timer, crashes; then the navigator runs.
    fn update_flight_state(&mut self) {
        let z = self.est.pos[2];
        let flying = self.armed && self.airborne;
        let d = self.detector.update(&self.est, flying, self.dt);
        if flying {
            if let Some(why) = d.crash() {
                self.crash(why, d.contact);
                return;
            }
        }
        if !self.armed {
            self.airborne = d.clear && !d.contact;
            return;
        }
        if self.est.height_agl.is_some() {
            if self.airborne {
                let landing = self.is_landing();
                let touching = d.contact || (d.settled && landing);
                if touching {
                    if self.flying_mission() && landing {
                        self.mission_reached();
                    }
                    self.airborne = false;
                    self.launching = false;
                    self.touchdown_tick = Some(self.tick);
                    self.event(Severity::Info, "Landed");
                    let p = self.est.pos;
                    self.pos_ctl.reset([p[0], p[1]]);
                    self.land_xy = None;
                    // a manual or offboard landing keeps its mode (PX4);
                    // an automatic one ends in Hold
                    if !matches!(
                        self.mode,
                        FlightMode::Posctl | FlightMode::Altctl | FlightMode::Offboard
                    ) {
                        self.mode = FlightMode::Hold;
                    }
                    self.climb_rate = None;
                    self.setpoint_z = 0.0;
                }
            } else if d.clear {
                self.airborne = true;
                self.launching = false;
                self.touchdown_tick = None;
            }
            if !self.airborne {
                if let Some(t0) = self.touchdown_tick {
                    if !self.launching
                        && self.tick.saturating_sub(t0) >= self.disarm_delay_ticks.max(1)
                    {
                        self.disarm("Disarmed after landing");
                    }
                }
            }
        }
        if self.flying_mission() && self.armed {
            self.run_mission();
        }
        if self.armed && !self.airborne {
            self.sticks_launch();
        }
        if self.armed && (self.airborne || self.launching) {
            self.run_sticks();
            if self.mode != FlightMode::Orbit {
                self.orbit_failsafe = false;
            }
            if self.mode == FlightMode::Orbit
                && !self.orbit_failsafe
                && self.orbit.is_none_or(|o| o.done())
            {
                self.orbit = None;
                self.pos_ctl.brake();
                self.mode = FlightMode::Hold;
                self.event(Severity::Info, "Orbit complete: holding");
            }
            self.run_orbit();
        }
        if self.mode != FlightMode::FollowTarget {
            self.follow = None;
        } else if self.armed && self.airborne {
            self.run_follow();
        }
        if self.armed && self.airborne {
            self.run_return_and_land();
        }
        self.offboard_failsafe(z);
        if self.mode == FlightMode::Takeoff
            && self.airborne
            && (z - self.setpoint_z).abs() < 0.1 * self.setpoint_z.max(1.0)
        {
            self.mode = FlightMode::Hold;
            self.event(Severity::Info, "Takeoff complete");
        }
    }
}
