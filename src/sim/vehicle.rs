//! The vehicle: a [`World`] and an [`Autopilot`] meeting at sensors and
//! motor commands. Protocol-free [`Command`]s in, [`Snapshot`]s out;
//! advances only when [`Vehicle::step`] is called (one tick of `plant.dt_s`).

use crate::autopilot::estimator::Estimate;
use crate::autopilot::mission::{MissionItem, MissionState};
use crate::autopilot::Autopilot;
use crate::config::{Config, ControllerMode};
use crate::control::altitude::{AltOptions, AltOutput};
use crate::control::fuzzy::N_PARAMS;
use crate::control::lqr::LqrError;
use crate::world::{SensorData, Truth, World};
use std::sync::Arc;

pub use crate::autopilot::detector::{CRASH_IMPACT_M_S, CRASH_TILT_RAD, CRASH_TILT_S};
pub use crate::autopilot::{
    gains_from_config, options_from_config, ActuatorFailureAction, BatteryLevel, BodyAim,
    BodyTarget, Command, DataLinkLossAction, Event, FenceAction, FlightMode, Geofence, LandedState,
    LowBatteryAction, NavSettings, OffboardLossAction, OrbitYaw, RcLossAction, Reject, RtlPhase,
    Severity, Sticks, XySetpoint, Zone, PREFLIGHT_DISARM_S,
};

/// Everything a client may want to see, copied out each tick. Position,
/// velocity, attitude and rates are the autopilot's estimate (what PX4's
/// telemetry reports); `truth` is the world's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub tick: u64,
    pub time_s: f64,
    pub armed: bool,
    pub mode: FlightMode,
    pub landed: LandedState,
    /// world frame, z up [m] (estimate)
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    /// world-frame acceleration (truth)
    pub accel: [f64; 3],
    /// phi, theta, psi (plant frame, see model docs) (estimate)
    pub att: [f64; 3],
    pub rate: [f64; 3],
    pub pwm: [f64; 4],
    /// the 16 output channels' pulse widths [us] (PWM_MAIN_FUNCn)
    pub outputs_us: [f32; 16],
    /// the orbit flown in the Orbit mode (ORBIT_EXECUTION_STATUS)
    pub orbit: Option<crate::autopilot::navigator::Orbit>,
    pub thrust: [f64; 4],
    pub effectiveness: [f64; 4],
    pub setpoint_z: f64,
    pub alt: AltOutput,
    pub controller: ControllerMode,
    pub learning: bool,
    pub theta: [f64; N_PARAMS],
    pub ekf_updates: u64,
    pub ekf_resets: u32,
    /// the learning EKF's consistency record (NIS, covariance trace, the
    /// guard's resets)
    pub ekf_health: crate::control::tuner::EkfHealth,
    /// its covariance trace over the one at start
    pub ekf_p_trace_ratio: f64,
    pub flyable: bool,
    /// horizontal hold point (world x, y) [m]
    pub hold_xy: [f64; 2],
    pub mission: Arc<Vec<MissionItem>>,
    pub mission_seq: u16,
    pub mission_state: MissionState,
    /// why the last flight ended in a crash (None: it did not)
    pub crashed: Option<String>,
    pub battery: BatteryState,
    pub estimate: Estimate,
    pub truth: Truth,
    /// home, horizontally (world x, y) [m] (DO_SET_HOME moves it)
    pub home_xy: [f64; 2],
    /// fence and rally lists as uploaded
    pub fence_items: Arc<Vec<MissionItem>>,
    /// the fence in force (cylinder and zones, world x, y [m])
    pub fence: Geofence,
    /// the collective PWM range the altitude loop may command
    pub pwm_limits: [f64; 2],
    pub rally_items: Arc<Vec<MissionItem>>,
    /// what the sensors read this tick
    pub sensors: SensorData,
    /// accelerometer vibration per body axis, RMS [m/s^2]
    pub vibration: [f64; 3],
    /// the failsafe settings in force (what the invariants hold it to)
    pub failsafe: FailsafeSettings,
}

/// The failsafe settings in force, as parameters set them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeSettings {
    /// COM_DL_LOSS_T [s], NAV_DLL_ACT
    pub dl_loss_s: f64,
    pub dl_loss_action: DataLinkLossAction,
    /// COM_OF_LOSS_T [s], COM_OBL_RC_ACT
    pub offboard_loss_s: f64,
    pub offboard_loss_action: OffboardLossAction,
    /// COM_LOW_BAT_ACT
    pub low_battery_action: LowBatteryAction,
    /// decelerations of a horizontal brake and a vertical stop [m/s^2]
    pub brake_accel: [f64; 2],
    /// time to ramp into that deceleration (the jerk limit) [s]
    pub brake_ramp_s: [f64; 2],
    /// what dead reckoning cannot see without GNSS, three sigma of the
    /// sensors' specification: the horizontal acceleration error (the
    /// accelerometer bias, which levelling hides in the attitude) [m/s^2]
    /// and the residual gyro bias after the stationary alignment [rad/s]
    pub blind_error: [f64; 2],
    /// the fence is enforced (false only in the explorer's self-test)
    pub fence_enforced: bool,
    /// the estimator fuses GNSS (a GPS fault can lose the position); the
    /// `truth` estimator of ideal sensors never loses it
    pub gps_fusion: bool,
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

/// Shortest interval between two announcements of the same text [s]
/// (the vehicle's promise: at most one STATUSTEXT per event per second).
pub const EVENT_REPEAT_S: f64 = 1.0;

/// World + autopilot.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub world: World,
    pub autopilot: Autopilot,
    /// announcements of both (STATUSTEXT), drained by the service
    pub events: Vec<Event>,
    /// texts announced within the last [`EVENT_REPEAT_S`], with their tick
    recent: Vec<(String, u64)>,
}

impl Vehicle {
    /// A vehicle disarmed on the ground at home.
    pub fn new(cfg: &Config, opts: AltOptions) -> Result<Self, LqrError> {
        let world = World::new(cfg);
        let autopilot = Autopilot::new(cfg, opts, &world.sensors())?;
        Ok(Vehicle {
            world,
            autopilot,
            events: Vec::new(),
            recent: Vec::new(),
        })
    }

    /// A vehicle armed and hovering at `z` without ground contact, as the
    /// paper's experiments start.
    pub fn new_airborne(cfg: &Config, opts: AltOptions, z: f64) -> Result<Self, LqrError> {
        let mut v = Vehicle::new(cfg, opts)?;
        v.world.set_hover(z);
        v.autopilot.start_airborne(&v.world.sensors());
        Ok(v)
    }

    pub fn dt(&self) -> f64 {
        self.world.dt()
    }

    pub fn time_s(&self) -> f64 {
        self.autopilot.tick() as f64 * self.world.dt()
    }

    pub fn tick(&self) -> u64 {
        self.autopilot.tick()
    }

    pub fn in_air(&self) -> bool {
        self.autopilot.in_air()
    }

    pub fn flyable(&self) -> bool {
        self.autopilot.flyable()
    }

    /// Applies a command; on refusal nothing changes. Fault injection acts
    /// on the world (the autopilot learns of it from ESC telemetry on the
    /// next tick); everything else goes to the autopilot.
    pub fn apply(&mut self, cmd: Command) -> Result<(), Reject> {
        let r = match cmd {
            Command::SetEffectiveness {
                motor,
                effectiveness,
            } => self.inject_fault(motor, effectiveness),
            Command::SensorFault { sensor, fault } => {
                if !sensor.supports(fault) {
                    return Err(Reject::Denied(format!(
                        "{} failure '{}' not simulated",
                        sensor.name(),
                        fault.name()
                    )));
                }
                let mut f = self.world.sensor_faults();
                f.set(sensor, fault);
                self.world.set_sensor_faults(f);
                let (severity, text) = if fault == crate::world::SensorFault::None {
                    (
                        Severity::Notice,
                        format!("Sensor fault cleared: {} healthy", sensor.name()),
                    )
                } else {
                    (
                        Severity::Critical,
                        format!("Sensor fault injected: {} {}", sensor.name(), fault.name()),
                    )
                };
                self.push_event(Event {
                    severity,
                    text,
                    reached: None,
                });
                Ok(())
            }
            other => self.autopilot.apply(other),
        };
        self.take_autopilot_events();
        r
    }

    /// Moves the autopilot's announcements to [`Self::events`], dropping a
    /// text announced less than [`EVENT_REPEAT_S`] ago (a mission item
    /// reached keeps its MISSION_ITEM_REACHED, without the text).
    fn take_autopilot_events(&mut self) {
        if self.autopilot.events.is_empty() {
            return;
        }
        let mut evs = std::mem::take(&mut self.autopilot.events);
        for e in evs.drain(..) {
            self.push_event(e);
        }
        self.autopilot.events = evs;
    }

    fn push_event(&mut self, mut e: Event) {
        let tick = self.tick();
        let window = (EVENT_REPEAT_S / self.dt()).round() as u64;
        self.recent
            .retain(|(_, t)| tick.saturating_sub(*t) < window);
        if self.recent.iter().any(|(text, _)| *text == e.text) {
            if e.reached.is_none() {
                return;
            }
            e.text.clear();
        } else if !e.text.is_empty() {
            self.recent.push((e.text.clone(), tick));
        }
        self.events.push(e);
    }

    fn inject_fault(&mut self, motor: u8, effectiveness: f64) -> Result<(), Reject> {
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
        self.world.set_effectiveness(&which, effectiveness);
        self.autopilot.esc_telemetry(self.world.sensors().esc);
        let name = if motor == 0 {
            "all motors".to_string()
        } else {
            format!("motor {motor}")
        };
        let (severity, text) = if effectiveness >= 1.0 {
            (Severity::Notice, format!("Fault cleared: {name} healthy"))
        } else {
            (
                Severity::Critical,
                format!(
                    "Fault injected: {name} at {:.0} % effectiveness",
                    effectiveness * 100.0
                ),
            )
        };
        self.push_event(Event {
            severity,
            text,
            reached: None,
        });
        Ok(())
    }

    /// One tick: the autopilot's motor commands drive the world one step,
    /// then the autopilot reads the sensors.
    pub fn step(&mut self) {
        let pwm = self.autopilot.control();
        self.world.step(pwm);
        self.autopilot.update(self.world.sensors_ref());
        self.take_autopilot_events();
    }

    /// Copies out the current state.
    pub fn snapshot(&self) -> Snapshot {
        let ap = &self.autopilot;
        let e = *ap.estimate();
        let t = self.world.truth();
        let b = ap.battery();
        Snapshot {
            tick: ap.tick(),
            time_s: self.time_s(),
            armed: ap.armed,
            mode: ap.mode,
            landed: ap.landed_state(),
            pos: e.pos,
            vel: e.vel,
            accel: t.accel,
            att: e.att,
            rate: e.rate,
            pwm: t.pwm,
            outputs_us: ap.outputs.pulse_widths(),
            orbit: ap.orbit().copied().filter(|_| ap.mode == FlightMode::Orbit),
            thrust: t.state.thrust,
            effectiveness: t.effectiveness,
            setpoint_z: ap.setpoint_z,
            alt: ap.alt.last,
            controller: ap.alt.opts.mode,
            learning: ap.alt.opts.learning,
            theta: ap.alt.fuzzy.theta,
            ekf_updates: ap.alt.tuner.updates,
            ekf_resets: ap.alt.tuner.resets,
            ekf_health: ap.alt.tuner.health,
            ekf_p_trace_ratio: ap.alt.tuner.ekf.trace() / ap.alt.tuner.initial_trace(),
            flyable: ap.flyable(),
            hold_xy: ap.hold_xy(),
            mission: ap.mission().clone(),
            mission_seq: ap.mission_seq(),
            mission_state: ap.mission_state(),
            crashed: ap.crashed().cloned(),
            battery: BatteryState {
                voltage: b.voltage,
                current: b.current,
                remaining: b.remaining,
                consumed_mah: b.consumed_mah,
                consumed_j: b.consumed_j,
                time_remaining_s: b.time_remaining_s,
                cells: b.cells,
                level: ap.battery_warning(),
            },
            estimate: e,
            truth: t,
            home_xy: ap.home_xy(),
            fence_items: ap.fence_items().clone(),
            fence: ap.fence.clone(),
            pwm_limits: {
                let (lo, hi) = ap.alt.pwm_bounds();
                [lo, hi]
            },
            rally_items: ap.rally_items().clone(),
            sensors: self.world.sensors(),
            vibration: self.autopilot.vibration(),
            failsafe: FailsafeSettings {
                dl_loss_s: ap.dl_loss_s,
                dl_loss_action: ap.dl_loss_action,
                offboard_loss_s: ap.offboard_loss_s,
                offboard_loss_action: ap.offboard_loss_action,
                low_battery_action: ap.low_battery_action,
                brake_accel: [
                    ap.pos_ctl.brake_accel(),
                    ap.alt.refm.a_up.min(ap.alt.refm.a_down),
                ],
                brake_ramp_s: [ap.pos_ctl.brake_ramp_s(), 0.0],
                blind_error: {
                    let c = self.world.sensor_config();
                    [
                        3.0 * std::f64::consts::SQRT_2 * c.accel_bias_sigma,
                        3.0 * c.gyro_noise_density / crate::autopilot::ins::ALIGN_S.sqrt(),
                    ]
                },
                fence_enforced: ap.fence_enforced,
                gps_fusion: ap.estimator_name() != "truth",
            },
        }
    }
}
