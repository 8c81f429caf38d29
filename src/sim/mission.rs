//! Vertical missions: takeoff, waypoints and loiters above the hold point,
//! land. Items keep their generic fields (command id, frame, params,
//! x, y, z) so they can be downloaded as they were uploaded; the vehicle
//! executes the interpreted [`Step`].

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
    /// take off to altitude above home [m]
    Takeoff(f64),
    /// fly to altitude [m] (None: keep) and hold for the given seconds
    Waypoint(Option<f64>, f64),
    /// hold until the mission is changed
    LoiterUnlimited(Option<f64>),
    Land,
    /// DO_ items without effect on a vertical flight (e.g. change speed)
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

/// Geometry the interpretation needs: home altitude AMSL and a function
/// giving the horizontal distance [m] of a lat/lon from the hold point.
pub struct Geometry<'a> {
    pub home_alt_m: f64,
    pub max_alt_m: f64,
    pub distance_m: &'a dyn Fn(f64, f64) -> f64,
}

const TOL_M: f64 = 1.0;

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
        if nav && !(x == 0 && y == 0) {
            let (lat, lon) = (x as f64 * 1e-7, y as f64 * 1e-7);
            let d = (g.distance_m)(lat, lon);
            if !d.is_finite() || d > TOL_M {
                return Err(ItemError::Denied(format!(
                    "item {seq}: {d:.0} m away: vertical flight only"
                )));
            }
        }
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
            16 | 19 => Step::Waypoint(alt()?, hold_time(seq, params[0])?),
            17 => Step::LoiterUnlimited(alt()?),
            // NAV_DELAY (MAVSDK's loiter time): hold where it is for param1 seconds
            93 => {
                if params[0].is_nan() || params[0] >= 0.0 {
                    Step::Waypoint(None, hold_time(seq, params[0])?)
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
            21 | 20 => Step::Land,
            // DO_CHANGE_SPEED, DO_JUMP-free DO_ items that change nothing here
            178 | 206 | 2000 | 2500 | 2501 | 530 | 531 | 205 | 1000 | 1001 => Step::Skip,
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
