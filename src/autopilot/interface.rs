//! The autopilot's interface: the typed commands it takes, the modes and
//! landed states it reports, its refusals and its announcements.

use super::OrbitYaw;
use crate::autopilot::geofence::Zone;
use crate::autopilot::mission::MissionItem;
use crate::config::ControllerMode;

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
    /// circling a point (PX4's orbit, POSCTL sub mode)
    Orbit,
    /// altitude control (ALTCTL): hold, setpoints by command
    Altctl,
    /// position control (POSCTL): as Altctl (position is always held)
    Posctl,
    /// return to launch (AUTO.RTL): climb to RTL_RETURN_ALT (below the
    /// fence ceiling), fly to the nearest of home and the rally points,
    /// descend to RTL_DESCEND_ALT and land
    Rtl,
    /// fly the uploaded mission (AUTO.MISSION)
    Mission,
    /// keep FLW_TGT_DST from the target the ground station reports in
    /// FOLLOW_TARGET (AUTO.FOLLOW_TARGET)
    FollowTarget,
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
    /// given up: nothing to do it with (MAV_RESULT_CANCELLED)
    Cancelled(String),
}

impl Reject {
    /// Why, in words.
    pub fn text(&self) -> &str {
        match self {
            Reject::Denied(s)
            | Reject::Failed(s)
            | Reject::Temporarily(s)
            | Reject::Cancelled(s) => s,
        }
    }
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
    /// external attitude or body-rate target with a collective thrust
    /// (SET_ATTITUDE_TARGET, PX4's offboard attitude and rate modes)
    BodyTarget(BodyTarget),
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
    /// back to the cruise speed (DO_CHANGE_SPEED without a positive speed)
    ResetSpeed,
    /// heading [rad, world: 0 north, positive toward west... see
    /// `model`] to turn to at up to `rate` [rad/s] (CONDITION_YAW)
    SetYaw {
        yaw: f64,
        rate: Option<f64>,
    },
    /// fly the mission's landing from its DO_LAND_START (the DO_LAND_START
    /// command; PX4 starts the mission there)
    MissionLanding,
    /// land at a horizontal position: fly there, then descend (NAV_LAND with lat/lon)
    LandAt([f64; 2]),
    /// replace the mission (validated items)
    SetMission(Vec<MissionItem>),
    ClearMission,
    /// make item `seq` the current one
    SetMissionCurrent(u16),
    /// a ground station's heartbeat arrived (data-link failsafe)
    GroundStationAlive,
    /// circle a point (None: where the vehicle is) at `radius` [m]
    /// (positive clockwise from above), `speed` [m/s] (None: cruise within
    /// the acceleration limit), for `turns` (None: until told otherwise),
    /// at an altitude above home (None: keep) (DO_ORBIT)
    Orbit {
        center: Option<[f64; 2]>,
        radius: f64,
        speed: Option<f64>,
        turns: Option<f64>,
        altitude_m: Option<f64>,
        yaw: OrbitYaw,
    },
    /// set home to a position (None: where the vehicle is) (DO_SET_HOME)
    SetHome(Option<[f64; 2]>),
    /// DO_SET_ACTUATOR: values in [-1, 1] for the six actuator-set output
    /// functions (NaN: unchanged)
    SetActuators([f64; 6]),
    /// where the target of Follow Target is (FOLLOW_TARGET): world x, y
    /// and z above home [m] and its velocity [m/s], each when known
    FollowTarget {
        pos: Option<[f64; 3]>,
        vel: Option<[f64; 3]>,
    },
    /// pilot sticks (MANUAL_CONTROL): forward, right, yaw in [-1, 1],
    /// throttle in [0, 1] with 0.5 holding the altitude
    Sticks(Sticks),
    /// replace the fence zones (validated), keeping the wire items for download
    SetFence {
        zones: Vec<Zone>,
        items: Vec<MissionItem>,
    },
    /// a sensor fault (world side: the estimator sees its effect)
    SensorFault {
        sensor: crate::world::Sensor,
        fault: crate::world::SensorFault,
    },
    /// replace the rally points (world x, y [m]), keeping the wire items
    SetRally {
        points: Vec<[f64; 2]>,
        items: Vec<MissionItem>,
    },
}

/// Pilot stick deflections (MANUAL_CONTROL normalised).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sticks {
    /// pitch: forward positive, [-1, 1]
    pub forward: f64,
    /// roll: right positive, [-1, 1]
    pub right: f64,
    /// throttle [0, 1], 0.5 centre
    pub throttle: f64,
    /// yaw: clockwise positive, [-1, 1]
    pub yaw: f64,
}

/// A horizontal setpoint (world frame: x north, y west).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum XySetpoint {
    Position([f64; 2]),
    Velocity([f64; 2]),
}

/// What SET_ATTITUDE_TARGET asks for, in this project's frames (roll about
/// x forward, pitch and yaw positive as `Snapshot::att` counts them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyAim {
    /// roll, pitch, yaw [rad]
    Attitude([f64; 3]),
    /// body roll, pitch and yaw rates [rad/s]
    Rates([f64; 3]),
}

/// An offboard attitude or rate target: the collective is PX4's normalized
/// thrust in [0, 1] (1 is the most the input constraint allows, the scale
/// MPC_THR_HOVER is given in), flown without tilt compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyTarget {
    pub aim: BodyAim,
    pub thrust: f64,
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
