//! Protocol numbers by their names in the `mavlink` crate's enums, as the
//! integer types they arrive in (a COMMAND_LONG's command is a `u16`, a
//! frame a `u8`): match arms name commands, frames and failure kinds
//! instead of spelling numbers.
#![allow(deprecated)]

use mavlink::dialects::common::{FailureType, FailureUnit, MavCmd, MavFrame};

macro_rules! ids {
    ($ty:ty, $enum:ident: $($name:ident),* $(,)?) => {
        $(pub const $name: $ty = $enum::$name as $ty;)*
    };
}

/// MAV_CMD values (u16, as COMMAND_LONG and MISSION_ITEM_INT carry them).
pub mod cmd {
    use super::*;
    ids!(u16, MavCmd:
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_NAV_LOITER_UNLIM,
        MAV_CMD_NAV_LOITER_TURNS,
        MAV_CMD_NAV_LOITER_TIME,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        MAV_CMD_NAV_LAND,
        MAV_CMD_NAV_TAKEOFF,
        MAV_CMD_DO_ORBIT,
        MAV_CMD_NAV_DELAY,
        MAV_CMD_CONDITION_YAW,
        MAV_CMD_DO_SET_MODE,
        MAV_CMD_DO_JUMP,
        MAV_CMD_DO_CHANGE_SPEED,
        MAV_CMD_DO_SET_HOME,
        MAV_CMD_DO_SET_SERVO,
        MAV_CMD_DO_REPEAT_SERVO,
        MAV_CMD_DO_FLIGHTTERMINATION,
        MAV_CMD_DO_CHANGE_ALTITUDE,
        MAV_CMD_DO_LAND_START,
        MAV_CMD_DO_REPOSITION,
        MAV_CMD_DO_MOUNT_CONTROL,
        MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        MAV_CMD_MISSION_START,
        MAV_CMD_COMPONENT_ARM_DISARM,
        MAV_CMD_GET_HOME_POSITION,
        MAV_CMD_INJECT_FAILURE,
        MAV_CMD_SET_MESSAGE_INTERVAL,
        MAV_CMD_REQUEST_MESSAGE,
        MAV_CMD_PREFLIGHT_STORAGE,
        MAV_CMD_REQUEST_PROTOCOL_VERSION,
        MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        MAV_CMD_SET_CAMERA_MODE,
        MAV_CMD_SET_CAMERA_ZOOM,
        MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        MAV_CMD_IMAGE_START_CAPTURE,
        MAV_CMD_VIDEO_START_CAPTURE,
        MAV_CMD_VIDEO_STOP_CAPTURE,
        MAV_CMD_NAV_FENCE_RETURN_POINT,
        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        MAV_CMD_NAV_RALLY_POINT,
        MAV_CMD_DO_SET_ROI,
        MAV_CMD_DO_SET_ROI_LOCATION,
        MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        MAV_CMD_DO_SET_ROI_NONE,
        MAV_CMD_NAV_ROI,
        MAV_CMD_DO_TRIGGER_CONTROL,
        MAV_CMD_DO_DIGICAM_CONTROL,
        MAV_CMD_DO_MOUNT_CONFIGURE,
        MAV_CMD_IMAGE_STOP_CAPTURE,
        MAV_CMD_DO_CONTROL_VIDEO,
        MAV_CMD_OBLIQUE_SURVEY,
        MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        MAV_CMD_SET_CAMERA_SOURCE,
        MAV_CMD_SET_CAMERA_FOCUS,
        MAV_CMD_DO_WINCH,
        MAV_CMD_DO_GRIPPER,
        MAV_CMD_DO_SET_ACTUATOR,
        MAV_CMD_DO_VTOL_TRANSITION,
        MAV_CMD_NAV_VTOL_TAKEOFF,
        MAV_CMD_NAV_VTOL_LAND,
    );
}

/// MAV_FRAME values (u8).
pub mod frame {
    use super::*;
    ids!(u8, MavFrame:
        MAV_FRAME_GLOBAL,
        MAV_FRAME_LOCAL_NED,
        MAV_FRAME_MISSION,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MAV_FRAME_LOCAL_ENU,
        MAV_FRAME_GLOBAL_INT,
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        MAV_FRAME_LOCAL_OFFSET_NED,
        MAV_FRAME_BODY_NED,
        MAV_FRAME_BODY_OFFSET_NED,
        MAV_FRAME_GLOBAL_TERRAIN_ALT,
        MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        MAV_FRAME_BODY_FRD,
    );
}

/// MAV_MISSION_TYPE values (u8).
pub mod mission {
    use mavlink::dialects::common::MavMissionType;
    ids!(u8, MavMissionType:
        MAV_MISSION_TYPE_MISSION,
        MAV_MISSION_TYPE_FENCE,
        MAV_MISSION_TYPE_RALLY,
        MAV_MISSION_TYPE_ALL,
    );
}

/// FAILURE_UNIT and FAILURE_TYPE values (as the float params carry them).
pub mod failure {
    use super::*;
    ids!(u32, FailureUnit:
        FAILURE_UNIT_SENSOR_GYRO,
        FAILURE_UNIT_SENSOR_GPS,
        FAILURE_UNIT_SYSTEM_MOTOR,
    );
    ids!(i32, FailureType: FAILURE_TYPE_OK, FAILURE_TYPE_OFF, FAILURE_TYPE_SLOW);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_carry_the_protocol_numbers() {
        assert_eq!(cmd::MAV_CMD_NAV_TAKEOFF, 22);
        assert_eq!(cmd::MAV_CMD_COMPONENT_ARM_DISARM, 400);
        assert_eq!(cmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 5004);
        assert_eq!(frame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 6);
        assert_eq!(failure::FAILURE_UNIT_SYSTEM_MOTOR, 101);
        assert_eq!(failure::FAILURE_TYPE_SLOW, 5);
    }
}
