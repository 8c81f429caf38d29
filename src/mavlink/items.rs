//! Mission, fence and rally items: the MAV_CMD numbers, frames and
//! params of MISSION_ITEM_INT read into the autopilot's [`Step`]s and
//! fence [`Zone`]s (the only place that knows those numbers).

use super::ids::{cmd::*, frame::*, mission::*};
use crate::autopilot::geofence::Zone;
use crate::autopilot::mission::{Heading, MissionItem, Step};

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
    /// Interprets and validates one mission item (MAV_MISSION_TYPE_MISSION).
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
        let nav = matches!(
            command,
            MAV_CMD_NAV_WAYPOINT
                | MAV_CMD_NAV_LOITER_UNLIM
                | MAV_CMD_NAV_LOITER_TURNS
                | MAV_CMD_NAV_LOITER_TIME
                | MAV_CMD_NAV_LAND
                | MAV_CMD_NAV_TAKEOFF
                | MAV_CMD_DO_SET_HOME
                | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
                | MAV_CMD_NAV_RALLY_POINT
        );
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
                MAV_FRAME_GLOBAL_RELATIVE_ALT
                | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                | MAV_FRAME_GLOBAL_TERRAIN_ALT
                | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => z as f64,
                MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT => z as f64 - g.home_alt_m,
                f => {
                    return Err(ItemError::UnsupportedFrame(format!(
                        "item {seq}: frame {f} not supported"
                    )))
                }
            };
            // below home is accepted at upload, as PX4 v1.16's feasibility
            // checker does (it refuses only a takeoff below home)
            if !a.is_finite() || a < -MAX_BELOW_HOME_M || a > g.max_alt_m {
                return Err(ItemError::InvalidAltitude(format!(
                    "item {seq}: altitude {a:.1} m outside [-{MAX_BELOW_HOME_M}, {}]",
                    g.max_alt_m
                )));
            }
            Ok(Some(a))
        };
        let step = match command {
            MAV_CMD_NAV_WAYPOINT | MAV_CMD_NAV_LOITER_TIME => {
                // NAV_WAYPOINT param2 is the acceptance radius; NAV_LOITER_TIME param2 a heading flag
                let radius =
                    (command == MAV_CMD_NAV_WAYPOINT && params[1].is_finite() && params[1] > 0.0)
                        .then(|| (params[1] as f64).min(1000.0));
                // NAV_WAYPOINT param4: heading at the waypoint [deg] (NaN: none)
                let yaw = (command == MAV_CMD_NAV_WAYPOINT && params[3].is_finite())
                    .then(|| crate::mavlink::geo::plant_yaw(params[3] as f64));
                Step::Waypoint {
                    xy,
                    alt: alt()?,
                    hold: hold_time(seq, params[0])?,
                    radius,
                    yaw,
                }
            }
            // NAV_LOITER_TURNS: param1 turns, param3 radius [m] (negative:
            // counter-clockwise; 0 or NaN: NAV_ACC_RAD's default of 2 m is too
            // tight to circle, so 10 m)
            MAV_CMD_NAV_LOITER_TURNS => {
                let turns = params[0];
                if !turns.is_finite() || turns <= 0.0 || turns > 1000.0 {
                    return Err(ItemError::InvalidParam1(format!(
                        "item {seq}: {turns} turns outside (0, 1000]"
                    )));
                }
                let r = params[2];
                let radius = if r.is_finite() && r != 0.0 {
                    (r as f64).clamp(-1000.0, 1000.0)
                } else {
                    10.0
                };
                if radius.abs() < 1.0 {
                    return Err(ItemError::Denied(format!(
                        "item {seq}: loiter radius {radius} m below 1 m"
                    )));
                }
                Step::LoiterTurns {
                    xy,
                    alt: alt()?,
                    turns: turns as f64,
                    radius,
                }
            }
            // CONDITION_YAW: param1 angle [deg], param2 rate [deg/s], param3
            // direction (-1 counter-clockwise), param4 1 relative
            MAV_CMD_CONDITION_YAW => {
                let (angle, rate) = (params[0] as f64, params[1] as f64);
                if !angle.is_finite() {
                    return Err(ItemError::InvalidParam1(format!(
                        "item {seq}: yaw angle is not finite"
                    )));
                }
                let rate = (rate.is_finite() && rate > 0.0).then(|| rate.to_radians());
                let heading = if params[3] == 1.0 {
                    let sign = if params[2] == -1.0 { -1.0 } else { 1.0 };
                    // NED clockwise degrees -> yaw (counter-clockwise) radians
                    Heading::Relative(-(sign * angle).to_radians())
                } else {
                    Heading::Absolute(crate::mavlink::geo::plant_yaw(angle))
                };
                Step::Yaw { heading, rate }
            }
            // DO_JUMP: param1 target item, param2 repeat count
            MAV_CMD_DO_JUMP => {
                let (target, repeat) = (params[0], params[1]);
                if !target.is_finite() || target < 0.0 || target.fract() != 0.0 || target > 65535.0
                {
                    return Err(ItemError::InvalidParam1(format!(
                        "item {seq}: jump target {target} is not an item number"
                    )));
                }
                if !repeat.is_finite() || !(0.0..=10_000.0).contains(&repeat) {
                    return Err(ItemError::Denied(format!(
                        "item {seq}: jump repeat {repeat} outside [0, 10000]"
                    )));
                }
                Step::Jump {
                    target: target as u16,
                    repeat: repeat as u32,
                }
            }
            // DO_SET_HOME: param1 1 = where the vehicle is, else x/y
            MAV_CMD_DO_SET_HOME => {
                if params[0] == 1.0 || xy.is_none() {
                    Step::SetHome(None)
                } else {
                    Step::SetHome(xy)
                }
            }
            MAV_CMD_NAV_LOITER_UNLIM => Step::LoiterUnlimited { xy, alt: alt()? },
            // NAV_DELAY (MAVSDK's loiter time): hold where it is for param1
            // seconds; as PX4, the time-of-day fields are ignored and a
            // negative delay (-1) is none
            MAV_CMD_NAV_DELAY => Step::Waypoint {
                xy: None,
                alt: None,
                hold: if params[0] < 0.0 {
                    0.0
                } else {
                    hold_time(seq, params[0])?
                },
                radius: None,
                yaw: None,
            },
            MAV_CMD_NAV_TAKEOFF => match alt()? {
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
            MAV_CMD_NAV_LAND => Step::Land(xy),
            MAV_CMD_NAV_RETURN_TO_LAUNCH => Step::ReturnToLaunch,
            // DO_LAND_START: the marker where a mission landing begins
            // (RTL_TYPE, the DO_LAND_START command); passed at once
            MAV_CMD_DO_LAND_START => Step::LandStart,
            // PX4's feasibility checker: "Mission rejected: Mission
            // contains VTOL items but vehicle is not a VTOL"
            MAV_CMD_DO_VTOL_TRANSITION | MAV_CMD_NAV_VTOL_TAKEOFF | MAV_CMD_NAV_VTOL_LAND => {
                return Err(ItemError::Denied(format!(
                    "item {seq}: Mission rejected: Mission contains VTOL items but vehicle is not a VTOL"
                )))
            }
            // DO_SET_ROI: PX4 takes the modes none, next waypoint and
            // waypoint index, and refuses the others (INVALID_PARAM1)
            MAV_CMD_DO_SET_ROI | MAV_CMD_NAV_ROI => {
                if !matches!(params[0] as i32, 0..=2) || params[0].fract() != 0.0 {
                    return Err(ItemError::InvalidParam1(format!(
                        "item {seq}: ROI mode {} not supported",
                        params[0]
                    )));
                }
                Step::Skip
            }
            // DO_CHANGE_SPEED: param2 speed [m/s]; as PX4's mission, any
            // other value (-1, 0, NaN) is back to the cruise speed (Speed(0))
            MAV_CMD_DO_CHANGE_SPEED => {
                let v = params[1];
                if v.is_finite() && v > 0.0 {
                    Step::Speed((v as f64).min(100.0))
                } else {
                    Step::Speed(0.0)
                }
            }
            // DO_SET_ACTUATOR: PX4 takes it in MAV_FRAME_MISSION only;
            // actuators 5 and 6 are x and y as integers (PX4's
            // MISSION_ITEM_INT reading: no 1e-7 scaling), param7 (z) the
            // index, of which only 0 sets anything (others are accepted)
            MAV_CMD_DO_SET_ACTUATOR => {
                if frame != MAV_FRAME_MISSION {
                    return Err(ItemError::Unsupported(format!(
                        "item {seq}: DO_SET_ACTUATOR in frame {frame} (PX4 takes frame 2)"
                    )));
                }
                // an infinite value sets nothing, as NaN (the outputs latch
                // finite values only)
                let p = |v: f32| if v.is_finite() { v as f64 } else { f64::NAN };
                if (z + 0.5).floor() as i64 == 0 {
                    Step::Actuators([
                        p(params[0]),
                        p(params[1]),
                        p(params[2]),
                        p(params[3]),
                        x as f64,
                        y as f64,
                    ])
                } else {
                    Step::Skip
                }
            }
            // DO_ items that change nothing on this vehicle (camera, gimbal, servo, ...)
            MAV_CMD_DO_SET_CAM_TRIGG_DIST
            | MAV_CMD_IMAGE_START_CAPTURE
            | MAV_CMD_VIDEO_START_CAPTURE
            | MAV_CMD_VIDEO_STOP_CAPTURE
            | MAV_CMD_SET_CAMERA_MODE
            | MAV_CMD_SET_CAMERA_ZOOM
            | MAV_CMD_DO_MOUNT_CONTROL
            | MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
            | MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
            | MAV_CMD_DO_SET_SERVO
            | MAV_CMD_DO_REPEAT_SERVO
            | MAV_CMD_DO_SET_ROI_LOCATION
            | MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET
            | MAV_CMD_DO_SET_ROI_NONE
            | MAV_CMD_DO_TRIGGER_CONTROL
            | MAV_CMD_DO_DIGICAM_CONTROL
            | MAV_CMD_DO_MOUNT_CONFIGURE
            | MAV_CMD_IMAGE_STOP_CAPTURE
            | MAV_CMD_DO_CONTROL_VIDEO
            | MAV_CMD_OBLIQUE_SURVEY
            | MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL
            | MAV_CMD_SET_CAMERA_SOURCE
            | MAV_CMD_SET_CAMERA_FOCUS
            | MAV_CMD_DO_WINCH
            | MAV_CMD_DO_GRIPPER => Step::Skip,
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

/// Which list an item belongs to (MAV_MISSION_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ListKind {
    Mission,
    Fence,
    Rally,
}

impl ListKind {
    pub fn from_wire(t: u8) -> Option<ListKind> {
        match t {
            MAV_MISSION_TYPE_MISSION => Some(ListKind::Mission),
            MAV_MISSION_TYPE_FENCE => Some(ListKind::Fence),
            MAV_MISSION_TYPE_RALLY => Some(ListKind::Rally),
            _ => None,
        }
    }

    pub fn wire(self) -> u8 {
        match self {
            ListKind::Mission => 0,
            ListKind::Fence => 1,
            ListKind::Rally => 2,
        }
    }
}

/// Reads the (lat, lon) of a fence or rally item as a world position.
fn fence_point(seq: u16, x: i32, y: i32, g: &Geometry) -> Result<[f64; 2], ItemError> {
    let (lat, lon) = (x as f64 * 1e-7, y as f64 * 1e-7);
    if lat.abs() > 90.0 || lon.abs() > 180.0 {
        return Err(ItemError::Denied(format!(
            "item {seq}: latitude/longitude {lat}, {lon} out of range"
        )));
    }
    let p = (g.to_world)(lat, lon);
    if !p.iter().all(|v| v.is_finite()) || p[0].hypot(p[1]) > MAX_DISTANCE_M {
        return Err(ItemError::Denied(format!(
            "item {seq}: further than {} km from home",
            MAX_DISTANCE_M / 1000.0
        )));
    }
    Ok(p)
}

/// Checks one fence (5000-5004) or rally (5100) item and stores it as
/// uploaded; its meaning is read by [`fence_zones`] and [`rally_points`].
#[allow(clippy::too_many_arguments)]
pub fn list_item(
    kind: ListKind,
    seq: u16,
    command: u16,
    frame: u8,
    params: [f32; 4],
    x: i32,
    y: i32,
    z: f32,
    g: &Geometry,
) -> Result<MissionItem, ItemError> {
    let ok = match kind {
        ListKind::Mission => false,
        ListKind::Fence => matches!(
            command,
            MAV_CMD_NAV_FENCE_RETURN_POINT
                | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        ),
        ListKind::Rally => command == MAV_CMD_NAV_RALLY_POINT,
    };
    if !ok {
        return Err(ItemError::Unsupported(format!(
            "item {seq}: command {command} does not belong in a {kind:?} list"
        )));
    }
    // a circle of radius 0 covers nothing (MAVSDK sends one at 0, 0 as the
    // placeholder of "no circle"); PX4 takes it wherever it is
    let placeholder = matches!(
        command,
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    ) && params[0] == 0.0;
    if !placeholder {
        fence_point(seq, x, y, g)?;
    }
    match command {
        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
            let n = params[0];
            if !n.is_finite() || n < 3.0 || n.fract() != 0.0 || n > 1000.0 {
                return Err(ItemError::InvalidParam1(format!(
                    "item {seq}: polygon of {n} vertices (at least 3)"
                )));
            }
        }
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => {
            let r = params[0];
            if !r.is_finite() || r < 0.0 || r as f64 > MAX_DISTANCE_M {
                return Err(ItemError::InvalidParam1(format!(
                    "item {seq}: circle radius {r} m outside [0, {MAX_DISTANCE_M}]"
                )));
            }
        }
        _ => {}
    }
    Ok(MissionItem {
        seq,
        command,
        frame,
        params,
        x,
        y,
        z,
        autocontinue: false,
        step: Step::Skip,
    })
}

/// The zones of a complete fence list: runs of polygon vertices (each
/// vertex's param1 is the polygon's vertex count) and circles.
pub fn fence_zones(items: &[MissionItem], g: &Geometry) -> Result<Vec<Zone>, ItemError> {
    let mut zones = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let it = &items[i];
        let circle = matches!(
            it.command,
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        );
        if circle && it.params[0] == 0.0 {
            // radius 0: no zone (MAVSDK's placeholder for "no circle")
            i += 1;
            continue;
        }
        let p = fence_point(it.seq, it.x, it.y, g)?;
        match it.command {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
                let n = it.params[0] as usize;
                let run = items.get(i..i + n).unwrap_or(&[]);
                if run.len() != n
                    || run
                        .iter()
                        .any(|v| v.command != it.command || v.params[0] != it.params[0])
                {
                    return Err(ItemError::InvalidParam1(format!(
                        "item {}: polygon of {n} vertices is not followed by {n} vertices",
                        it.seq
                    )));
                }
                let mut verts = Vec::with_capacity(n);
                for v in run {
                    verts.push(fence_point(v.seq, v.x, v.y, g)?);
                }
                zones.push(
                    if it.command == MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION {
                        Zone::InclusionPolygon(verts)
                    } else {
                        Zone::ExclusionPolygon(verts)
                    },
                );
                i += n;
                continue;
            }
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION => zones.push(Zone::InclusionCircle {
                center: p,
                radius: it.params[0] as f64,
            }),
            MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => zones.push(Zone::ExclusionCircle {
                center: p,
                radius: it.params[0] as f64,
            }),
            _ => {}
        }
        i += 1;
    }
    Ok(zones)
}

/// The rally points of a rally list (world x, y [m]).
pub fn rally_points(items: &[MissionItem], g: &Geometry) -> Result<Vec<[f64; 2]>, ItemError> {
    items
        .iter()
        .map(|it| fence_point(it.seq, it.x, it.y, g))
        .collect()
}

/// The deepest a mission item may lie below home [m] (PX4 sets no bound;
/// 10 km below is no place to fly).
pub const MAX_BELOW_HOME_M: f64 = 10_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    /// PX4 accepts waypoints below home at upload; a takeoff must climb.
    #[test]
    fn a_waypoint_below_home_is_accepted_a_takeoff_below_home_refused() {
        let wp = |cmd: u16, frame: u8, z: f32| {
            MissionItem::new(
                0,
                cmd,
                frame,
                [0.0, 0.0, 0.0, f32::NAN],
                0,
                0,
                z,
                true,
                &geo(),
            )
        };
        for frame in [0, 3, 6] {
            let it = wp(16, frame, -5.0).unwrap();
            assert!(
                matches!(it.step, Step::Waypoint { alt: Some(a), .. } if a == -5.0),
                "{:?}",
                it.step
            );
        }
        assert!(matches!(
            wp(22, 3, -5.0),
            Err(ItemError::InvalidAltitude(_))
        ));
        assert!(matches!(
            wp(16, 3, 150.0),
            Err(ItemError::InvalidAltitude(_))
        ));
        assert!(matches!(
            wp(16, 3, -20_000.0),
            Err(ItemError::InvalidAltitude(_))
        ));
    }

    /// The items PX4 v1.16 parses and flies or passes over, and the VTOL
    /// items its feasibility checker refuses on a multicopter.
    #[test]
    fn land_start_camera_and_vtol_items_are_read_as_px4_reads_them() {
        let it = |cmd: u16, p1: f32| {
            MissionItem::new(2, cmd, 2, [p1, 0.0, 0.0, 0.0], 0, 0, 0.0, true, &geo())
        };
        assert_eq!(
            it(MAV_CMD_DO_LAND_START, 0.0).unwrap().step,
            Step::LandStart
        );
        // DO_SET_ACTUATOR in PX4's frame 2: param1-4, x, y; index 1 sets
        // nothing; another frame is refused
        assert_eq!(
            MissionItem::new(
                2,
                MAV_CMD_DO_SET_ACTUATOR,
                2,
                [0.5, 0.25, -1.0, 0.0],
                1,
                0,
                0.0,
                true,
                &geo()
            )
            .unwrap()
            .step,
            Step::Actuators([0.5, 0.25, -1.0, 0.0, 1.0, 0.0])
        );
        // an infinite value sets nothing, as NaN does (found by the fuzzer)
        match MissionItem::new(
            2,
            MAV_CMD_DO_SET_ACTUATOR,
            2,
            [f32::INFINITY, f32::NEG_INFINITY, 0.5, f32::NAN],
            0,
            0,
            0.0,
            true,
            &geo(),
        )
        .unwrap()
        .step
        {
            Step::Actuators(a) => {
                assert!(a[0].is_nan() && a[1].is_nan() && a[3].is_nan(), "{a:?}");
                assert_eq!(a[2], 0.5);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            MissionItem::new(
                2,
                MAV_CMD_DO_SET_ACTUATOR,
                2,
                [0.5; 4],
                0,
                0,
                1.0,
                true,
                &geo()
            )
            .unwrap()
            .step,
            Step::Skip
        );
        assert!(matches!(
            MissionItem::new(
                2,
                MAV_CMD_DO_SET_ACTUATOR,
                3,
                [0.5; 4],
                0,
                0,
                0.0,
                true,
                &geo()
            ),
            Err(ItemError::Unsupported(_))
        ));
        for cmd in [
            MAV_CMD_DO_TRIGGER_CONTROL,
            MAV_CMD_DO_DIGICAM_CONTROL,
            MAV_CMD_DO_SET_ROI_NONE,
            MAV_CMD_DO_SET_ROI_LOCATION,
            MAV_CMD_DO_GRIPPER,
            MAV_CMD_DO_WINCH,
            MAV_CMD_SET_CAMERA_FOCUS,
            MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        ] {
            assert_eq!(it(cmd, 1.0).unwrap().step, Step::Skip, "{cmd}");
        }
        assert_eq!(it(MAV_CMD_DO_SET_ROI, 2.0).unwrap().step, Step::Skip);
        assert!(matches!(
            it(MAV_CMD_DO_SET_ROI, 3.0),
            Err(ItemError::InvalidParam1(_))
        ));
        for cmd in [
            MAV_CMD_DO_VTOL_TRANSITION,
            MAV_CMD_NAV_VTOL_TAKEOFF,
            MAV_CMD_NAV_VTOL_LAND,
        ] {
            match it(cmd, 3.0) {
                Err(ItemError::Denied(m)) => assert!(m.contains("not a VTOL"), "{m}"),
                other => panic!("{cmd}: {other:?}"),
            }
        }
        // PX4 takes neither CONDITION_DELAY nor arming in a mission
        assert!(matches!(it(112, 1.0), Err(ItemError::Unsupported(_))));
        assert!(matches!(
            it(MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
            Err(ItemError::Unsupported(_))
        ));
    }

    fn flat(lat: f64, lon: f64) -> [f64; 2] {
        // 1e-5 deg = 1 m, north and west
        [lat * 1e5, -lon * 1e5]
    }

    fn geo() -> Geometry<'static> {
        Geometry {
            home_alt_m: 0.0,
            max_alt_m: 100.0,
            to_world: &flat,
        }
    }

    fn e7(m: f64) -> i32 {
        (m * 1e-5 * 1e7) as i32
    }

    fn fence(cmd: u16, seq: u16, p1: f32, n: f64, e: f64) -> MissionItem {
        list_item(
            ListKind::Fence,
            seq,
            cmd,
            0,
            [p1, 0.0, 0.0, 0.0],
            e7(n),
            e7(-e),
            0.0,
            &geo(),
        )
        .unwrap()
    }

    #[test]
    fn a_fence_list_becomes_polygons_and_circles() {
        let items = vec![
            fence(5001, 0, 4.0, -50.0, -50.0),
            fence(5001, 1, 4.0, 50.0, -50.0),
            fence(5001, 2, 4.0, 50.0, 50.0),
            fence(5001, 3, 4.0, -50.0, 50.0),
            fence(5004, 4, 5.0, 10.0, 10.0),
        ];
        let z = fence_zones(&items, &geo()).unwrap();
        assert_eq!(z.len(), 2);
        assert!(matches!(&z[0], Zone::InclusionPolygon(v) if v.len() == 4));
        match z[1] {
            Zone::ExclusionCircle { center, radius } => {
                assert!((center[0] - 10.0).abs() < 0.01 && (center[1] - 10.0).abs() < 0.01);
                assert_eq!(radius, 5.0);
            }
            ref other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_short_polygon_and_foreign_commands_are_refused() {
        let items = vec![
            fence(5001, 0, 4.0, 0.0, 0.0),
            fence(5001, 1, 4.0, 10.0, 0.0),
            fence(5001, 2, 4.0, 10.0, 10.0),
        ];
        assert!(fence_zones(&items, &geo()).is_err());
        let bad = list_item(ListKind::Fence, 0, 16, 0, [0.0; 4], 0, 0, 0.0, &geo());
        assert!(matches!(bad, Err(ItemError::Unsupported(_))));
        let bad = list_item(
            ListKind::Fence,
            0,
            5001,
            0,
            [2.0, 0., 0., 0.],
            0,
            0,
            0.0,
            &geo(),
        );
        assert!(matches!(bad, Err(ItemError::InvalidParam1(_))));
        let bad = list_item(
            ListKind::Fence,
            0,
            5003,
            0,
            [f32::NAN, 0., 0., 0.],
            0,
            0,
            0.0,
            &geo(),
        );
        assert!(matches!(bad, Err(ItemError::InvalidParam1(_))));
        let bad = list_item(
            ListKind::Rally,
            0,
            5001,
            0,
            [4.0, 0., 0., 0.],
            0,
            0,
            0.0,
            &geo(),
        );
        assert!(matches!(bad, Err(ItemError::Unsupported(_))));
    }

    #[test]
    fn jumps_loiters_and_yaw_items_are_read() {
        let g = geo();
        let it =
            |cmd: u16, p: [f32; 4]| MissionItem::new(1, cmd, 3, p, e7(20.0), 0, 10.0, true, &g);
        assert_eq!(
            it(177, [2.0, 3.0, 0.0, 0.0]).unwrap().step,
            Step::Jump {
                target: 2,
                repeat: 3
            }
        );
        assert!(it(177, [-1.0, 3.0, 0.0, 0.0]).is_err());
        match it(18, [2.0, 0.0, 15.0, 0.0]).unwrap().step {
            Step::LoiterTurns {
                turns,
                radius,
                xy: Some(p),
                ..
            } => {
                assert_eq!((turns, radius), (2.0, 15.0));
                assert!((p[0] - 20.0).abs() < 0.01);
            }
            other => panic!("{other:?}"),
        }
        assert!(it(18, [0.0, 0.0, 15.0, 0.0]).is_err());
        match it(115, [90.0, 30.0, 1.0, 0.0]).unwrap().step {
            Step::Yaw {
                heading: Heading::Absolute(y),
                rate,
            } => {
                assert!((y + std::f64::consts::FRAC_PI_2).abs() < 1e-9);
                assert!((rate.unwrap() - 30f64.to_radians()).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        match it(16, [0.0, 0.0, 0.0, 180.0]).unwrap().step {
            Step::Waypoint { yaw: Some(y), .. } => {
                assert!((y.abs() - std::f64::consts::PI).abs() < 1e-9)
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            it(179, [1.0, 0.0, 0.0, 0.0]).unwrap().step,
            Step::SetHome(None)
        );
    }
}
