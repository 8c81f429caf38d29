//! The vehicle: plant + altitude loop + attitude loop + flight logic.
//! Protocol-free [`Command`]s in, [`Snapshot`]s out; advances only when
//! [`Vehicle::step`] is called (one tick of `plant.dt_s`).

use crate::config::{Config, ControllerMode};
use crate::control::altitude::{AltInput, AltOptions, AltOutput, AltitudeController};
use crate::control::attitude::AttitudeController;
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::{design_gains, GainSet, LqrError};
use crate::control::position::{tilt_for_accel, Goal, PositionController, PositionLimits};
use crate::model::{Plant, PlantParams};
use crate::sim::battery::{Battery, BatteryLevel, BatteryParams};
use crate::sim::mission::{MissionItem, MissionState, Step};
use std::sync::Arc;

/// Seconds an armed vehicle may idle on the ground before it disarms.
pub const PREFLIGHT_DISARM_S: f64 = 10.0;

/// Flight modes (encoded on the wire as PX4 custom modes by the MAVLink layer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// hold altitude and position (AUTO.LOITER)
    Hold,
    /// climb to the takeoff altitude, then hold (AUTO.TAKEOFF)
    Takeoff,
    /// descend and disarm (AUTO.LAND)
    Land,
    /// external setpoints (OFFBOARD)
    Offboard,
    /// altitude control (ALTCTL): hold, setpoints by command
    Altctl,
    /// position control (POSCTL): as Altctl (position is always held)
    Posctl,
    /// return to launch (AUTO.RTL): home is straight below a vertical
    /// flight, so it descends where it is and lands, reported as RTL
    Rtl,
    /// fly the uploaded vertical mission (AUTO.MISSION)
    Mission,
}

/// Landed state as MAVLink's EXTENDED_SYS_STATE reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandedState {
    OnGround,
    InAir,
    Takeoff,
    Landing,
}

/// Why a command was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum Reject {
    /// not allowed now or out of range (MAV_RESULT_DENIED)
    Denied(String),
    /// could not be carried out (MAV_RESULT_FAILED)
    Failed(String),
    /// try again later (MAV_RESULT_TEMPORARILY_REJECTED)
    Temporarily(String),
}

/// Protocol-free commands.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Arm {
        force: bool,
    },
    Disarm {
        force: bool,
    },
    /// climb to `altitude_m` above home (None: the configured default)
    Takeoff {
        altitude_m: Option<f64>,
    },
    Land,
    /// return to launch and land (AUTO.RTL)
    ReturnToLaunch,
    SetMode(FlightMode),
    /// altitude setpoint above home [m]
    SetAltitude(f64),
    /// climb-rate setpoint [m/s], up positive
    SetClimbRate(f64),
    /// motor 0 = all, 1..=4 one motor; effectiveness in [0, 1]
    SetEffectiveness {
        motor: u8,
        effectiveness: f64,
    },
    SetController(ControllerMode),
    SetLearning(bool),
    /// restore the initial membership functions
    ResetLearning,
    /// external setpoint (offboard stream): altitude above home or climb
    /// rate, a horizontal position or velocity, a heading or yaw rate
    Setpoint {
        altitude_m: Option<f64>,
        climb_rate: Option<f64>,
        xy: Option<XySetpoint>,
        yaw: Option<f64>,
        yaw_rate: Option<f64>,
    },
    /// fly to a horizontal position (world x north, y west [m]; None:
    /// stay), an altitude above home (None: keep) and a heading [rad]
    /// (None: face the direction of travel), then hold there (DO_REPOSITION)
    Goto {
        xy: Option<[f64; 2]>,
        altitude_m: Option<f64>,
        yaw: Option<f64>,
    },
    /// horizontal speed of goto, missions and RTL [m/s] (DO_CHANGE_SPEED)
    SetSpeed(f64),
    /// heading [rad, world: 0 north, positive toward west... see
    /// `model`] to turn to at up to `rate` [rad/s] (CONDITION_YAW)
    SetYaw {
        yaw: f64,
        rate: Option<f64>,
    },
    /// land at a horizontal position: fly there, then descend (NAV_LAND with lat/lon)
    LandAt([f64; 2]),
    /// replace the mission (validated items)
    SetMission(Vec<MissionItem>),
    ClearMission,
    /// make item `seq` the current one
    SetMissionCurrent(u16),
    /// a ground station's heartbeat arrived (data-link failsafe)
    GroundStationAlive,
}

/// A horizontal setpoint (world frame: x north, y west).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum XySetpoint {
    Position([f64; 2]),
    Velocity([f64; 2]),
}

/// Phases of a return to launch (PX4's RTL).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtlPhase {
    /// climb to the return altitude (if below it and away from home)
    Climb,
    /// fly home at the return altitude
    Return,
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
}

impl Default for NavSettings {
    fn default() -> Self {
        NavSettings {
            max_tilt: 35f64.to_radians(),
            yaw_rate_max: 45f64.to_radians(),
            acceptance_radius_m: 2.0,
            rtl_return_alt_m: 30.0,
            land_alt1_m: 10.0,
        }
    }
}

/// A notable event for the ground station (STATUSTEXT).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub severity: Severity,
    pub text: String,
    /// a mission item reached (MISSION_ITEM_REACHED)
    pub reached: Option<u16>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    Critical,
    Warning,
    Notice,
    Info,
}

/// Everything a client may want to see, copied out each tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub tick: u64,
    pub time_s: f64,
    pub armed: bool,
    pub mode: FlightMode,
    pub landed: LandedState,
    /// world frame, z up [m]
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub accel: [f64; 3],
    /// phi, theta, psi (plant frame, see model docs)
    pub att: [f64; 3],
    pub rate: [f64; 3],
    pub pwm: [f64; 4],
    pub thrust: [f64; 4],
    pub effectiveness: [f64; 4],
    pub setpoint_z: f64,
    pub alt: AltOutput,
    pub controller: ControllerMode,
    pub learning: bool,
    pub theta: [f64; N_PARAMS],
    pub ekf_updates: u64,
    pub ekf_resets: u32,
    pub flyable: bool,
    /// horizontal hold point (world x, y) [m]
    pub hold_xy: [f64; 2],
    pub mission: Arc<Vec<MissionItem>>,
    pub mission_seq: u16,
    pub mission_state: MissionState,
    /// why the last flight ended in a crash (None: it did not)
    pub crashed: Option<String>,
    pub battery: BatteryState,
}

/// The battery as telemetry reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryState {
    pub voltage: f64,
    pub current: f64,
    /// remaining fraction in [0, 1]
    pub remaining: f64,
    pub consumed_mah: f64,
    pub consumed_j: f64,
    pub time_remaining_s: Option<f64>,
    pub cells: u32,
    pub level: BatteryLevel,
}

/// What the vehicle does on a geofence breach (PX4's GF_ACTION).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FenceAction {
    /// 0
    None,
    /// 1: announce only
    Warn,
    /// 2
    Hold,
    /// 3
    ReturnToLaunch,
    /// 4: stop the motors
    Terminate,
    /// 5
    Land,
}

/// A cylinder around home (PX4's GF_MAX_HOR_DIST and GF_MAX_VER_DIST;
/// 0 disables a limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geofence {
    pub max_hor_m: f64,
    pub max_ver_m: f64,
    pub action: FenceAction,
}

impl Geofence {
    /// Whether a world point (x, y [m] from home; z above home, None: any) is inside.
    pub fn contains(&self, xy: [f64; 2], z: Option<f64>) -> bool {
        let hor = (xy[0] * xy[0] + xy[1] * xy[1]).sqrt();
        (self.max_hor_m <= 0.0 || hor <= self.max_hor_m)
            && (self.max_ver_m <= 0.0 || z.is_none_or(|z| z <= self.max_ver_m))
    }
}

/// What the vehicle does when the ground station falls silent for
/// COM_DL_LOSS_T (PX4's NAV_DLL_ACT; off by default, as in PX4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataLinkLossAction {
    Disabled,
    Hold,
    ReturnToLaunch,
    Land,
}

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

/// The battery is stepped every this many physics ticks.
const BATTERY_EVERY: u64 = 10;

/// Tilt beyond which the vehicle counts as flipped [rad] (PX4's land
/// detector and failure detector use 60 deg).
pub const CRASH_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// How long a flip must last to count as a crash [s].
pub const CRASH_TILT_S: f64 = 0.3;
/// Touching the ground faster than this is an impact, not a landing [m/s].
pub const CRASH_IMPACT_M_S: f64 = 2.0;

/// Vehicle = plant + controllers + flight state machine.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub plant: Plant,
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
    /// ticks the vehicle has been tilted past the crash angle
    flipped_ticks: u64,
    /// a crash ended the flight (cleared by arming)
    crashed: Option<String>,
    pub battery: Battery,
    pub low_battery_action: LowBatteryAction,
    /// the battery level last announced
    battery_level: BatteryLevel,
    /// last ground-station heartbeat (tick), loss timeout [s], action
    last_gcs_tick: Option<u64>,
    pub dl_loss_s: f64,
    pub dl_loss_action: DataLinkLossAction,
    dl_lost: bool,
    pub fence: Geofence,
    fence_breached: bool,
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
    /// motors spun up to leave the ground (takeoff or offboard climb)
    launching: bool,
    mission: Arc<Vec<MissionItem>>,
    mission_seq: usize,
    mission_state: MissionState,
    /// the current item's targets are set
    item_started: bool,
    /// tick until which a reached waypoint holds
    hold_until: Option<u64>,
    pub events: Vec<Event>,
}

/// Options of a controller from the config's `controller` section.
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

impl Vehicle {
    /// A vehicle disarmed on the ground at home.
    pub fn new(cfg: &Config, opts: AltOptions) -> Result<Self, LqrError> {
        let gains = gains_from_config(cfg)?;
        let alt = AltitudeController::new(cfg, gains, opts);
        let att = AttitudeController::new(cfg)?;
        let mut plant = Plant::new(PlantParams::from_config(&cfg.plant));
        plant.ground = true;
        plant.on_ground = true;
        plant.specific_force_z = cfg.plant.gravity_m_s2;
        let dt = cfg.plant.dt_s;
        let initial_theta = alt.fuzzy.theta;
        Ok(Vehicle {
            idle_pwm: 0.3 * alt.pwm_hover(),
            plant,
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
            flipped_ticks: 0,
            crashed: None,
            battery: Battery::new(BatteryParams::default()),
            low_battery_action: LowBatteryAction::ReturnThenLand,
            battery_level: BatteryLevel::Ok,
            last_gcs_tick: None,
            dl_loss_s: 10.0,
            dl_loss_action: DataLinkLossAction::Disabled,
            dl_lost: false,
            fence: Geofence {
                max_hor_m: 0.0,
                max_ver_m: 0.0,
                action: FenceAction::Hold,
            },
            fence_breached: false,
            tick: 0,
            touchdown_tick: None,
            airborne: false,
            takeoff_alt: cfg.service.takeoff_alt_m,
            max_alt: cfg.service.max_alt_m,
            land_speed: cfg.service.land_speed_m_s,
            disarm_delay_ticks: (cfg.service.disarm_delay_s / dt).round() as u64,
            initial_theta,
            last_setpoint_tick: None,
            launching: false,
            mission: Arc::new(Vec::new()),
            mission_seq: 0,
            mission_state: MissionState::NoMission,
            item_started: false,
            hold_until: None,
            events: Vec::new(),
        })
    }

    /// A vehicle armed and hovering at `z` without ground contact, as the
    /// paper's experiments start.
    pub fn new_airborne(cfg: &Config, opts: AltOptions, z: f64) -> Result<Self, LqrError> {
        let mut v = Vehicle::new(cfg, opts)?;
        v.plant.ground = false;
        v.plant.set_hover(z);
        v.alt.reset(z);
        v.armed = true;
        v.airborne = true;
        v.setpoint_z = z;
        v.mode = FlightMode::Hold;
        Ok(v)
    }

    pub fn dt(&self) -> f64 {
        self.plant.params.dt
    }

    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.plant.params.dt
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// True if the vehicle is off the ground (or flying an airborne run).
    pub fn in_air(&self) -> bool {
        self.airborne
    }

    /// A motor set is flyable if the healthy thrust within the input limit
    /// can carry the weight and no motor is fully lost.
    pub fn flyable(&self) -> bool {
        let (_, hi) = self.alt.pwm_bounds();
        let k = self.plant.params.k_motor;
        let weight = self.plant.params.mass * self.plant.params.g;
        let min_eff = self.plant.effectiveness.iter().cloned().fold(1.0, f64::min);
        let thrust: f64 = self.plant.effectiveness.iter().map(|e| e * k * hi).sum();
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

    /// Applies a command; on refusal nothing changes.
    pub fn apply(&mut self, cmd: Command) -> Result<(), Reject> {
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
                if !self.plant.on_ground && !force {
                    return Err(Reject::Denied("arming refused: not on the ground".into()));
                }
                if !force && self.battery.level() >= BatteryLevel::Critical {
                    return Err(Reject::Denied(format!(
                        "arming refused: battery at {:.0} %",
                        self.battery.remaining() * 100.0
                    )));
                }
                self.armed = true;
                self.crashed = None;
                // armed on the ground without taking off: disarm after
                // PREFLIGHT_DISARM_S (PX4's COM_DISARM_PRFLT)
                let preflight = (PREFLIGHT_DISARM_S / self.plant.params.dt) as u64;
                self.touchdown_tick = Some(
                    self.tick
                        .saturating_add(preflight.saturating_sub(self.disarm_delay_ticks)),
                );
                self.mode = FlightMode::Hold;
                self.setpoint_z = 0.0;
                self.climb_rate = None;
                self.yaw_sp = self.plant.state.att[2];
                self.clear_heading();
                self.pos_ctl
                    .reset([self.plant.state.pos[0], self.plant.state.pos[1]]);
                self.event(Severity::Info, "Armed");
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
                if !self.armed {
                    return Err(Reject::Denied("takeoff refused: not armed".into()));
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
                    self.alt.reset(self.plant.state.pos[2]);
                    self.att.reset();
                    self.launching = true;
                }
                // a takeoff climbs from where it is and never descends
                let z = self.plant.state.pos[2];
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
                    let what = if rtl { "return" } else { "land" };
                    return Err(Reject::Denied(format!("{what} refused: not armed")));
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
                    let here = [self.plant.state.pos[0], self.plant.state.pos[1]];
                    let far =
                        (here[0].powi(2) + here[1].powi(2)).sqrt() > self.nav.acceptance_radius_m;
                    self.rtl_phase = if far { RtlPhase::Climb } else { RtlPhase::Land };
                    self.climb_rate = None;
                    if far {
                        self.pos_ctl.brake();
                        let z = self.plant.state.pos[2];
                        self.setpoint_z = z.max(self.nav.rtl_return_alt_m.min(self.max_alt));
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
                        "Returning to launch (home is below): landing"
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
                        if !self.armed {
                            return Err(Reject::Denied("mission refused: not armed".into()));
                        }
                        if !self.flyable() {
                            return Err(Reject::Denied(
                                "mission refused: motor fault makes the vehicle unflyable".into(),
                            ));
                        }
                        if self.mission_state == MissionState::Complete {
                            self.mission_seq = 0;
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
                    self.setpoint_z = self.plant.state.pos[2].max(0.0);
                }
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
            Command::SetEffectiveness {
                motor,
                effectiveness,
            } => {
                if !effectiveness.is_finite() || !(0.0..=1.0).contains(&effectiveness) {
                    return Err(Reject::Denied(format!(
                        "effectiveness {effectiveness} outside [0, 1]"
                    )));
                }
                if motor > 4 {
                    return Err(Reject::Denied(format!("motor {motor} outside 0..=4")));
                }
                let which: Vec<usize> = if motor == 0 {
                    (0..4).collect()
                } else {
                    vec![motor as usize - 1]
                };
                for i in &which {
                    self.plant.effectiveness[*i] = effectiveness;
                }
                let name = if motor == 0 {
                    "all motors".to_string()
                } else {
                    format!("motor {motor}")
                };
                if self.armed && self.airborne && !self.flyable() && !self.landing_mode() {
                    self.event(
                        Severity::Critical,
                        format!("Motor failure in flight ({name}): emergency landing"),
                    );
                    let _ = self.apply(Command::Land);
                }
                if effectiveness >= 1.0 {
                    self.event(Severity::Notice, format!("Fault cleared: {name} healthy"));
                } else {
                    self.event(
                        Severity::Critical,
                        format!(
                            "Fault injected: {name} at {:.0} % effectiveness",
                            effectiveness * 100.0
                        ),
                    );
                }
                Ok(())
            }
            Command::SetController(m) => {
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
                    self.alt.reset(self.plant.state.pos[2]);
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
                for it in items.iter() {
                    let (xy, alt) = match it.step {
                        Step::Waypoint { xy, alt, .. } | Step::LoiterUnlimited { xy, alt } => {
                            (xy, alt)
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
                    self.setpoint_z = self.plant.state.pos[2].max(0.0);
                }
                let n = items.len();
                self.mission = Arc::new(items);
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

    /// Heads for `xy` at the goto speed, facing it while far away.
    fn fly_to(&mut self, xy: [f64; 2]) {
        let speed = self.speed.unwrap_or(self.pos_ctl.limits.cruise_m_s);
        self.pos_ctl.set_goal(Goal::Position { xy, speed });
        self.yaw_to_goal = true;
        self.yaw_goal = None;
        self.yaw_rate_sp = None;
    }

    fn clear_heading(&mut self) {
        self.yaw_goal = None;
        self.yaw_rate_sp = None;
        self.yaw_to_goal = false;
    }

    /// The altitude where the current climb or descent stops when braked
    /// at the reference model's acceleration limits [m].
    fn vertical_stop(&self) -> f64 {
        let r = &self.alt.refm;
        let a = if r.v > 0.0 { r.a_down } else { r.a_up };
        r.z + r.v * r.v.abs() / (2.0 * a.max(0.1))
    }

    /// A climb-rate setpoint (offboard, sticks, ...) stops at `max_alt_m`:
    /// when the reference would brake to a stop at the limit, it holds there.
    fn limit_climb(&mut self) {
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
        } else if self.plant.state.pos[2] < self.max_alt - 1.0 {
            self.alt_limited = false;
        }
    }

    /// Horizontal distance from the vehicle to `xy` [m].
    fn distance_to(&self, xy: [f64; 2]) -> f64 {
        let p = self.plant.state.pos;
        ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt()
    }

    /// Yaw setpoint for this tick: an offboard rate, a heading goal, or the
    /// direction of travel toward a far position goal, at the yaw-rate limit.
    fn update_yaw(&mut self, dt: f64) {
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
                    let p = self.plant.state.pos;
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
    fn landing_mode(&self) -> bool {
        matches!(self.mode, FlightMode::Land | FlightMode::Rtl)
    }

    /// Descending to land (Land or RTL mode, or a mission's land item).
    fn is_landing(&self) -> bool {
        (self.mode == FlightMode::Land && self.land_xy.is_none())
            || (self.mode == FlightMode::Rtl && self.rtl_phase == RtlPhase::Land)
            || (self.mode == FlightMode::Mission
                && self.land_xy.is_none()
                && self
                    .mission
                    .get(self.mission_seq)
                    .is_some_and(|i| matches!(i.step, Step::Land(_))))
    }

    fn mission_reached(&mut self) {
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
    fn run_mission(&mut self) {
        let Some(item) = self.mission.get(self.mission_seq).cloned() else {
            return;
        };
        let z = self.plant.state.pos[2];
        let vz = self.plant.state.vel[2];
        if !self.item_started {
            self.item_started = true;
            let launch_to = |v: &mut Vehicle, a: f64| {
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
                    self.hold_until = Some(
                        self.tick
                            .saturating_add((hold / self.plant.params.dt) as u64),
                    );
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
    fn check_fence(&self, xy: Option<[f64; 2]>, z: Option<f64>) -> Result<(), Reject> {
        let p = self.plant.state.pos;
        let xy = xy.unwrap_or([p[0], p[1]]);
        if self.fence.contains(xy, z) {
            Ok(())
        } else {
            Err(Reject::Denied(
                "target outside the geofence (GF_MAX_HOR_DIST, GF_MAX_VER_DIST)".into(),
            ))
        }
    }

    /// Acts once on leaving the geofence (GF_ACTION); re-armed inside.
    fn fence_failsafe(&mut self) {
        let p = self.plant.state.pos;
        let inside = self.fence.contains([p[0], p[1]], Some(p[2]));
        if inside || !(self.armed && self.airborne) {
            if inside {
                self.fence_breached = false;
            }
            return;
        }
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
            let _ = self.apply(c);
        }
    }

    /// Acts once when no ground-station heartbeat came for `dl_loss_s`
    /// while flying (only after a ground station was heard at all).
    fn data_link_failsafe(&mut self) {
        if self.dl_lost || self.dl_loss_action == DataLinkLossAction::Disabled {
            return;
        }
        let Some(t) = self.last_gcs_tick else { return };
        let silent = self.tick.saturating_sub(t) as f64 * self.plant.params.dt;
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

    /// Announces each battery level once and acts on the critical and
    /// emergency levels in flight (COM_LOW_BAT_ACT).
    fn battery_failsafe(&mut self) {
        let level = self.battery.level();
        if level <= self.battery_level {
            return;
        }
        self.battery_level = level;
        let pct = self.battery.remaining() * 100.0;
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

    /// RTL phases, landing at a position, and the landing descent rate
    /// (MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below).
    fn run_return_and_land(&mut self) {
        let z = self.plant.state.pos[2];
        if self.mode == FlightMode::Rtl {
            match self.rtl_phase {
                RtlPhase::Climb => {
                    if z >= self.setpoint_z - 0.5 {
                        self.rtl_phase = RtlPhase::Return;
                        self.fly_to([0.0, 0.0]);
                        self.event(Severity::Info, "RTL: returning home");
                    }
                }
                RtlPhase::Return => {
                    if self.distance_to([0.0, 0.0]) < 0.5 && self.pos_ctl.remaining() < 0.05 {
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

    fn setpoint_fresh(&self) -> bool {
        let window = (1.0 / self.plant.params.dt) as u64;
        self.last_setpoint_tick
            .is_some_and(|t| self.tick.saturating_sub(t) <= window)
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
        self.disarm_delay_ticks = (s / self.plant.params.dt).round() as u64;
    }
    pub fn disarm_delay(&self) -> f64 {
        self.disarm_delay_ticks as f64 * self.plant.params.dt
    }
    pub fn max_alt(&self) -> f64 {
        self.max_alt
    }

    fn disarm(&mut self, why: &str) {
        self.armed = false;
        self.launching = false;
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

    /// One tick: controllers, then the plant.
    pub fn step(&mut self) {
        let s = self.plant.state;
        let pwm = if !self.armed {
            [0.0; 4]
        } else if !self.airborne && !self.launching {
            // armed on the ground: idle
            self.alt.reset(s.pos[2]);
            self.att.reset();
            if self.pos_ctl.reference().pos != [s.pos[0], s.pos[1]] {
                self.pos_ctl.reset([s.pos[0], s.pos[1]]);
            }
            self.yaw_sp = s.att[2];
            [self.idle_pwm; 4]
        } else {
            self.limit_climb();
            let (rate, r) = (self.climb_rate, self.setpoint_z);
            let bz = crate::model::body_z(&s.att);
            let inp = AltInput {
                r,
                rate,
                z: s.pos[2],
                z_dot: s.vel[2],
                specific_force: self.plant.specific_force_z,
                tilt: bz[2],
                pwm_applied: self.plant.pwm,
            };
            let out = self.alt.step(&inp);
            if rate.is_some() {
                // a rate setpoint moves the altitude setpoint with the model
                self.setpoint_z = self.alt.refm.z;
            }
            let dt = self.plant.params.dt;
            let a_sp = self
                .pos_ctl
                .update([s.pos[0], s.pos[1]], [s.vel[0], s.vel[1]], dt);
            self.update_yaw(dt);
            let tilt_sp = tilt_for_accel(a_sp, s.att[2], self.plant.params.g, self.nav.max_tilt);
            let sp = [tilt_sp[0], tilt_sp[1], self.yaw_sp];
            let tau = self.att.step(s.att, s.rate, sp, self.airborne);
            let df = self.att.mix(tau);
            let (lo, hi) = self.alt.pwm_bounds();
            let k = self.plant.params.k_motor * out.eff_hat;
            let mut p = [0.0; 4];
            for i in 0..4 {
                p[i] = (out.pwm + df[i] / k).clamp(lo, hi);
            }
            p
        };
        self.plant.set_pwm(pwm);
        self.plant.step();
        // the pack changes slowly: integrated at a tenth of the physics rate
        if self.tick % BATTERY_EVERY == 0 {
            let dt = self.plant.params.dt * BATTERY_EVERY as f64;
            self.battery.step(&self.plant.state.thrust, dt);
        }
        self.tick += 1;
        self.update_flight_state();
        self.battery_failsafe();
        self.data_link_failsafe();
        self.fence_failsafe();
    }

    /// Crash detection: a flip past [`CRASH_TILT_RAD`] for [`CRASH_TILT_S`],
    /// or touching the ground faster than [`CRASH_IMPACT_M_S`]. The motors
    /// stop, the flight is reported as a crash, never as a landing.
    fn detect_crash(&mut self) -> bool {
        if !self.armed || !self.airborne {
            self.flipped_ticks = 0;
            return false;
        }
        let bz = crate::model::body_z(&self.plant.state.att);
        let tilt = bz[2].clamp(-1.0, 1.0).acos();
        self.flipped_ticks = if tilt > CRASH_TILT_RAD {
            self.flipped_ticks + 1
        } else {
            0
        };
        let why = if self.flipped_ticks as f64 * self.plant.params.dt >= CRASH_TILT_S {
            Some(format!(
                "Crash: flipped ({:.0} deg tilt)",
                tilt.to_degrees()
            ))
        } else if self.plant.impact_speed > CRASH_IMPACT_M_S {
            Some(format!(
                "Crash: ground impact at {:.1} m/s",
                self.plant.impact_speed
            ))
        } else {
            None
        };
        let Some(why) = why else {
            return false;
        };
        self.events.push(Event {
            severity: Severity::Critical,
            text: why.clone(),
            reached: None,
        });
        self.crashed = Some(why);
        self.armed = false;
        self.launching = false;
        self.airborne = !self.plant.on_ground;
        self.mode = FlightMode::Hold;
        self.climb_rate = None;
        self.touchdown_tick = None;
        self.land_xy = None;
        self.flipped_ticks = 0;
        true
    }

    fn update_flight_state(&mut self) {
        let z = self.plant.state.pos[2];
        if self.detect_crash() {
            return;
        }
        if !self.armed {
            self.airborne = !self.plant.on_ground && self.plant.ground && z > 0.0;
            if !self.plant.ground {
                self.airborne = true;
            }
            return;
        }
        if self.plant.ground {
            if self.airborne {
                let landing = self.is_landing();
                let touching = self.plant.on_ground
                    || (z < 0.03 && self.plant.state.vel[2].abs() < 0.2 && landing);
                if touching && (landing || self.plant.on_ground) {
                    if self.mode == FlightMode::Mission && landing {
                        self.mission_reached();
                    }
                    self.airborne = false;
                    self.launching = false;
                    self.touchdown_tick = Some(self.tick);
                    self.event(Severity::Info, "Landed");
                    let p = self.plant.state.pos;
                    self.pos_ctl.reset([p[0], p[1]]);
                    self.land_xy = None;
                    self.mode = FlightMode::Hold;
                    self.climb_rate = None;
                    self.setpoint_z = 0.0;
                }
            } else if z > 0.05 {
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
        if self.mode == FlightMode::Mission && self.armed {
            self.run_mission();
        }
        if self.armed && self.airborne {
            self.run_return_and_land();
        }
        if self.mode == FlightMode::Offboard && self.airborne && !self.setpoint_fresh() {
            self.mode = FlightMode::Hold;
            self.climb_rate = None;
            self.setpoint_z = z.max(0.0);
            self.event(
                Severity::Warning,
                "Offboard setpoints lost: holding altitude",
            );
        }
        if self.mode == FlightMode::Takeoff
            && self.airborne
            && (z - self.setpoint_z).abs() < 0.1 * self.setpoint_z.max(1.0)
        {
            self.mode = FlightMode::Hold;
            self.event(Severity::Info, "Takeoff complete");
        }
    }

    /// Copies out the current state.
    pub fn snapshot(&self) -> Snapshot {
        let s = &self.plant.state;
        Snapshot {
            tick: self.tick,
            time_s: self.time_s(),
            armed: self.armed,
            mode: self.mode,
            landed: self.landed_state(),
            pos: s.pos,
            vel: s.vel,
            accel: self.plant.accel,
            att: s.att,
            rate: s.rate,
            pwm: self.plant.pwm,
            thrust: s.thrust,
            effectiveness: self.plant.effectiveness,
            setpoint_z: self.setpoint_z,
            alt: self.alt.last,
            controller: self.alt.opts.mode,
            learning: self.alt.opts.learning,
            theta: self.alt.fuzzy.theta,
            ekf_updates: self.alt.tuner.updates,
            ekf_resets: self.alt.tuner.resets,
            flyable: self.flyable(),
            hold_xy: match self.pos_ctl.goal() {
                Goal::Position { xy, .. } => xy,
                Goal::Velocity(_) => self.pos_ctl.reference().pos,
            },
            mission: self.mission.clone(),
            mission_seq: self.mission_seq as u16,
            mission_state: self.mission_state,
            crashed: self.crashed.clone(),
            battery: BatteryState {
                voltage: self.battery.voltage,
                current: self.battery.current,
                remaining: self.battery.remaining(),
                consumed_mah: self.battery.consumed_mah,
                consumed_j: self.battery.consumed_j,
                time_remaining_s: self.battery.time_remaining_s(),
                cells: self.battery.params.cells,
                level: self.battery.level(),
            },
        }
    }
}
