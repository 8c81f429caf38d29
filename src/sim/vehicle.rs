//! The vehicle: plant + altitude loop + attitude loop + flight logic.
//! Protocol-free [`Command`]s in, [`Snapshot`]s out; advances only when
//! [`Vehicle::step`] is called (one tick of `plant.dt_s`).

use crate::config::{Config, ControllerMode};
use crate::control::altitude::{AltInput, AltOptions, AltOutput, AltitudeController};
use crate::control::attitude::AttitudeController;
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::{design_gains, GainSet, LqrError};
use crate::model::{Plant, PlantParams};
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
    /// external setpoint (offboard stream): altitude above home or climb rate
    Setpoint {
        altitude_m: Option<f64>,
        climb_rate: Option<f64>,
    },
    /// replace the mission (validated items)
    SetMission(Vec<MissionItem>),
    ClearMission,
    /// make item `seq` the current one
    SetMissionCurrent(u16),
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
}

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
    hold_xy: [f64; 2],
    yaw_sp: f64,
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
            hold_xy: [0.0; 2],
            yaw_sp: 0.0,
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
                self.armed = true;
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
                self.hold_xy = [self.plant.state.pos[0], self.plant.state.pos[1]];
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
                self.climb_rate = Some(-self.land_speed);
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
                        if self.landing_mode() || self.climb_rate.is_some() {
                            self.setpoint_z = self.plant.state.pos[2].max(0.0);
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
            } => {
                if let Some(a) = altitude_m {
                    self.check_alt(a)?;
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
                }
                Ok(())
            }
            Command::SetMission(items) => {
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

    /// Land or RTL (which lands where it is).
    fn landing_mode(&self) -> bool {
        matches!(self.mode, FlightMode::Land | FlightMode::Rtl)
    }

    /// Descending to land (Land or RTL mode, or a mission's land item).
    fn is_landing(&self) -> bool {
        self.landing_mode()
            || (self.mode == FlightMode::Mission
                && self
                    .mission
                    .get(self.mission_seq)
                    .is_some_and(|i| i.step == Step::Land))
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
                Step::Takeoff(a) => launch_to(self, a),
                Step::Waypoint(a, _) | Step::LoiterUnlimited(a) => {
                    let a = a.unwrap_or(self.setpoint_z);
                    launch_to(self, a)
                }
                Step::Land => self.climb_rate = Some(-self.land_speed),
                Step::Skip => {}
            }
        }
        match item.step {
            Step::Skip => self.mission_reached(),
            Step::Takeoff(a) | Step::Waypoint(Some(a), _) if !self.airborne && a < 0.5 => {
                self.mission_reached()
            }
            Step::Takeoff(_) | Step::Waypoint(..) => {
                let hold = match item.step {
                    Step::Waypoint(_, h) => h,
                    _ => 0.0,
                };
                let there = self.airborne && (z - self.setpoint_z).abs() < 0.15 && vz.abs() < 0.3;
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
            Step::LoiterUnlimited(_) | Step::Land => {}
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
            [self.idle_pwm; 4]
        } else {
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
            let tilt_sp = self.att.hold_setpoint(s.pos, s.vel, self.hold_xy, s.att[2]);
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
        self.tick += 1;
        self.update_flight_state();
    }

    fn update_flight_state(&mut self) {
        let z = self.plant.state.pos[2];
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
            hold_xy: self.hold_xy,
            mission: self.mission.clone(),
            mission_seq: self.mission_seq as u16,
            mission_state: self.mission_state,
        }
    }
}
