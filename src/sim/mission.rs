//! Missions: takeoff, waypoints, loiters, speed changes, land and return.
//! Items keep their generic fields (command id, frame, params, x, y, z) so
//! they can be downloaded as they were uploaded; the vehicle executes the
//! interpreted [`Step`], whose positions are in the world frame (x north,
//! y west from home [m]).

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

/// What an item makes the vehicle do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// take off to altitude above home [m], where the vehicle is
    Takeoff(f64),
    /// fly to a position (None: stay) and altitude [m] (None: keep), count
    /// it reached within `radius` [m] (None: NAV_ACC_RAD), hold `hold` [s]
    Waypoint {
        xy: Option<[f64; 2]>,
        alt: Option<f64>,
        hold: f64,
        radius: Option<f64>,
    },
    /// fly there and hold until the mission is changed
    LoiterUnlimited {
        xy: Option<[f64; 2]>,
        alt: Option<f64>,
    },
    /// land (at a position, or where the vehicle is)
    Land(Option<[f64; 2]>),
    /// return to launch and land
    ReturnToLaunch,
    /// DO_CHANGE_SPEED: horizontal speed [m/s]
    Speed(f64),
    /// DO_ items without effect here (camera, gimbal, servo ...)
    Skip,
}

/// Why an item is refused (maps to MAV_MISSION_RESULT).
#[derive(Debug, Clone, PartialEq)]
pub enum ItemError {
    Unsupported(String),
    UnsupportedFrame(String),
    InvalidAltitude(String),
    /// param1 (a hold or delay time) out of range
    InvalidParam1(String),
    Denied(String),
}

/// Geometry the interpretation needs: home altitude AMSL, the altitude
/// limit and a function giving the world position (x north, y west from
/// home [m]) of a latitude/longitude [deg].
pub struct Geometry<'a> {
    pub home_alt_m: f64,
    pub max_alt_m: f64,
    pub to_world: &'a dyn Fn(f64, f64) -> [f64; 2],
}

/// Items further than this from home are refused [m] (PX4 checks the first
/// waypoint against MIS_DIST_1WP; a SITL mission that far is a typo).
pub const MAX_DISTANCE_M: f64 = 10_000.0;

/// Longest hold or delay an item may ask for [s] (a day).
pub const MAX_HOLD_S: f64 = 86_400.0;

/// A hold time from param1: NaN (unused) or negative is 0; more than
/// [`MAX_HOLD_S`] or infinite is refused, so no item can hold forever.
fn hold_time(seq: u16, p: f32) -> Result<f64, ItemError> {
    if p.is_nan() {
        return Ok(0.0);
    }
    let v = p as f64;
    if !v.is_finite() || v > MAX_HOLD_S {
        return Err(ItemError::InvalidParam1(format!(
            "item {seq}: hold time {v} s outside [0, {MAX_HOLD_S}]"
        )));
    }
    Ok(v.max(0.0))
}

impl MissionItem {
    /// Interprets and validates one item.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        seq: u16,
        command: u16,
        frame: u8,
        params: [f32; 4],
        x: i32,
        y: i32,
        z: f32,
        autocontinue: bool,
        g: &Geometry,
    ) -> Result<MissionItem, ItemError> {
        let nav = matches!(command, 16 | 17 | 19 | 21 | 22);
        // (0, 0) means "here" (MAVSDK, QGroundControl send it for items without a position)
        let xy = if nav && !(x == 0 && y == 0) {
            let (lat, lon) = (x as f64 * 1e-7, y as f64 * 1e-7);
            if lat.abs() > 90.0 || lon.abs() > 180.0 {
                return Err(ItemError::Denied(format!(
                    "item {seq}: latitude/longitude {lat}, {lon} out of range"
                )));
            }
            let p = (g.to_world)(lat, lon);
            let d = (p[0] * p[0] + p[1] * p[1]).sqrt();
            if !d.is_finite() || d > MAX_DISTANCE_M {
                return Err(ItemError::Denied(format!(
                    "item {seq}: {:.1} km from home (limit {} km)",
                    d / 1000.0,
                    MAX_DISTANCE_M / 1000.0
                )));
            }
            Some(p)
        } else {
            None
        };
        let alt = || -> Result<Option<f64>, ItemError> {
            if z.is_nan() {
                return Ok(None);
            }
            let a = match frame {
                3 | 6 | 10 | 11 => z as f64,
                0 | 5 => z as f64 - g.home_alt_m,
                f => {
                    return Err(ItemError::UnsupportedFrame(format!(
                        "item {seq}: frame {f} not supported"
                    )))
                }
            };
            if !a.is_finite() || a < 0.0 || a > g.max_alt_m {
                return Err(ItemError::InvalidAltitude(format!(
                    "item {seq}: altitude {a:.1} m outside [0, {}]",
                    g.max_alt_m
                )));
            }
            Ok(Some(a))
        };
        let step = match command {
            16 | 19 => {
                // NAV_WAYPOINT param2 is the acceptance radius; NAV_LOITER_TIME param2 a heading flag
                let radius = (command == 16 && params[1].is_finite() && params[1] > 0.0)
                    .then(|| (params[1] as f64).min(1000.0));
                Step::Waypoint {
                    xy,
                    alt: alt()?,
                    hold: hold_time(seq, params[0])?,
                    radius,
                }
            }
            17 => Step::LoiterUnlimited { xy, alt: alt()? },
            // NAV_DELAY (MAVSDK's loiter time): hold where it is for param1 seconds
            93 => {
                if params[0].is_nan() || params[0] >= 0.0 {
                    Step::Waypoint {
                        xy: None,
                        alt: None,
                        hold: hold_time(seq, params[0])?,
                        radius: None,
                    }
                } else {
                    return Err(ItemError::Unsupported(format!(
                        "item {seq}: delay until a time of day not supported"
                    )));
                }
            }
            22 => match alt()? {
                Some(a) if a >= 0.5 => Step::Takeoff(a),
                Some(a) => {
                    return Err(ItemError::InvalidAltitude(format!(
                        "item {seq}: takeoff altitude {a:.1} m below 0.5 m"
                    )))
                }
                None => {
                    return Err(ItemError::InvalidAltitude(format!(
                        "item {seq}: takeoff without altitude"
                    )))
                }
            },
            21 => Step::Land(xy),
            20 => Step::ReturnToLaunch,
            // DO_CHANGE_SPEED: param2 speed [m/s] (-1 or NaN: no change)
            178 => {
                let v = params[1];
                if v.is_finite() && v > 0.0 {
                    Step::Speed((v as f64).min(100.0))
                } else {
                    Step::Skip
                }
            }
            // DO_ items that change nothing on this vehicle (camera, gimbal, servo, ...)
            206 | 2000 | 2500 | 2501 | 530 | 531 | 205 | 1000 | 1001 | 183 | 184 => Step::Skip,
            c => {
                return Err(ItemError::Unsupported(format!(
                    "item {seq}: command {c} not supported"
                )))
            }
        };
        Ok(MissionItem {
            seq,
            command,
            frame,
            params,
            x,
            y,
            z,
            autocontinue,
            step,
        })
    }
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
