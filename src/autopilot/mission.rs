//! Missions as the autopilot flies them: each item is a [`Step`] whose
//! positions are in the world frame (x north, y west from home [m]). Items
//! also keep their wire fields (command id, frame, params, x, y, z),
//! opaque here, so they download as they were uploaded; the MAVLink layer
//! (`mavlink::items`) is the only place that reads those numbers.

/// One stored mission item.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionItem {
    pub seq: u16,
    pub command: u16,
    pub frame: u8,
    pub params: [f32; 4],
    /// latitude / longitude [degE7] (0, 0: here)
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub autocontinue: bool,
    pub step: Step,
}

impl MissionItem {
    /// An item that is `step` alone (no wire fields: command 0, local
    /// frame, autocontinue), as tests and in-process callers build them.
    pub fn of_step(seq: u16, step: Step) -> Self {
        MissionItem {
            seq,
            command: 0,
            frame: 3,
            params: [0.0; 4],
            x: 0,
            y: 0,
            z: 0.0,
            autocontinue: true,
            step,
        }
    }
}

/// What an item makes the vehicle do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// take off to altitude above home [m], where the vehicle is
    Takeoff(f64),
    /// fly to a position (None: stay) and altitude [m] (None: keep), count
    /// it reached within `radius` [m] (None: NAV_ACC_RAD), turn to `yaw`
    /// [rad] (None: keep the heading of travel), hold `hold` [s]
    Waypoint {
        xy: Option<[f64; 2]>,
        alt: Option<f64>,
        hold: f64,
        radius: Option<f64>,
        yaw: Option<f64>,
    },
    /// fly there, then circle it `turns` times at `radius` [m] (positive
    /// clockwise seen from above)
    LoiterTurns {
        xy: Option<[f64; 2]>,
        alt: Option<f64>,
        turns: f64,
        radius: f64,
    },
    /// turn to a heading [rad] at up to `rate` [rad/s] (None: the limit)
    Yaw { heading: Heading, rate: Option<f64> },
    /// continue at item `target`, `repeat` more times
    Jump { target: u16, repeat: u32 },
    /// set home to a position (None: where the vehicle is)
    SetHome(Option<[f64; 2]>),
    /// fly there and hold until the mission is changed
    LoiterUnlimited {
        xy: Option<[f64; 2]>,
        alt: Option<f64>,
    },
    /// land (at a position, or where the vehicle is)
    Land(Option<[f64; 2]>),
    /// return to launch and land
    ReturnToLaunch,
    /// DO_CHANGE_SPEED: horizontal speed [m/s] (0: back to the cruise speed)
    Speed(f64),
    /// DO_LAND_START: a mission landing begins after it
    LandStart,
    /// DO_SET_ACTUATOR: latch the actuator-set outputs (NaN: unchanged)
    Actuators([f64; 6]),
    /// DO_ items without effect here (camera, gimbal, servo ...)
    Skip,
}

/// A heading, absolute or relative to the present one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Heading {
    /// world yaw [rad]
    Absolute(f64),
    /// turn by this much [rad] (positive counter-clockwise, as yaw)
    Relative(f64),
}

/// MISSION_CURRENT's mission_state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissionState {
    NoMission,
    NotStarted,
    Active,
    Paused,
    Complete,
}
