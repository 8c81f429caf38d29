//! The parameter table: every parameter declared once, PX4's name where
//! PX4 has the parameter, with its range, unit, description and how it
//! reads from and writes to the live vehicle.

use super::ParamDef;
use crate::autopilot::estimator::HeightRef;
use crate::autopilot::navigator::YawMode;
use crate::config::ControllerMode;
use crate::sim::vehicle::{
    ActuatorFailureAction, Command, DataLinkLossAction, FenceAction, LowBatteryAction,
    OffboardLossAction, RcLossAction, Vehicle,
};

fn b(x: bool) -> f64 {
    if x {
        1.0
    } else {
        0.0
    }
}

fn set_motor(v: &mut Vehicle, motor: u8, x: f64) -> Result<(), String> {
    v.apply(Command::SetEffectiveness {
        motor,
        effectiveness: x,
    })
    .map_err(|e| format!("{e:?}"))
}

/// Changes the FLW_TGT_* settings; a task in flight takes a changed
/// distance, height or angle at once (PX4's `updateParams`).
fn set_follow(v: &mut Vehicle, f: impl FnOnce(&mut crate::autopilot::follow::FollowSettings)) {
    let old = v.autopilot.follow_cfg;
    f(&mut v.autopilot.follow_cfg);
    let new = v.autopilot.follow_cfg;
    v.autopilot.follow_settings_changed(&old, &new);
}

/// PWM_MAIN_FUNC`n` for output `n` (channel `ch` = n - 1): its function,
/// in force from the next disarm when written armed.
macro_rules! pwm_main_func {
    ($n:literal, $ch:literal) => {
        ParamDef::int(
            concat!("PWM_MAIN_FUNC", $n),
            [0.0, 453.0],
            "",
            concat!(
                "output ",
                $n,
                "'s function: 0 disabled, 1 constant min, 2 constant max, 101-104 motors, \
                 301-306 DO_SET_ACTUATOR's actuator set 1-6 (others not emulated: 900 us); \
                 in force from the next disarm when written armed"
            ),
        )
        .get(|_, v| f64::from(v.autopilot.outputs.function($ch)))
        .set(|_, v, x| {
            let armed = v.autopilot.armed;
            v.autopilot
                .outputs
                .set_function($ch, x.round() as u16, armed);
            Ok(())
        })
    };
}

/// All parameters, in index order.
pub const PARAMS: &[ParamDef] = &[
    ParamDef::int(
        "FLQR_MODE",
        [0.0, 5.0],
        "",
        "altitude controller: 0 LQR, 1 fuzzy-LQR; baselines 2 PX4's cascade, 3 INDI, \
         4 ArduCopter's, 5 L1 adaptive (controller.mode)",
    )
    .get(|_, v| match v.autopilot.alt.opts.mode {
        ControllerMode::Lqr => 0.0,
        ControllerMode::FuzzyLqr => 1.0,
        ControllerMode::Px4 => 2.0,
        ControllerMode::Indi => 3.0,
        ControllerMode::Ardupilot => 4.0,
        ControllerMode::L1 => 5.0,
    })
    .set(|_, v, x| {
        let m = match x.round() as i64 {
            0 => ControllerMode::Lqr,
            1 => ControllerMode::FuzzyLqr,
            2 => ControllerMode::Px4,
            3 => ControllerMode::Indi,
            4 => ControllerMode::Ardupilot,
            _ => ControllerMode::L1,
        };
        v.apply(Command::SetController(m))
            .map_err(|e| format!("{e:?}"))
    }),
    ParamDef::int(
        "FLQR_LEARN",
        [0.0, 1.0],
        "",
        "EKF learning of the MFs on (1) or frozen (0)",
    )
    .get(|_, v| b(v.autopilot.alt.opts.learning))
    .set(|_, v, x| {
        v.apply(Command::SetLearning(x >= 0.5))
            .map_err(|e| format!("{e:?}"))
    }),
    ParamDef::int(
        "FLQR_RESET",
        [0.0, 1.0],
        "",
        "write 1 to restore the initial MFs",
    )
    .get(|_, _| 0.0)
    .set(|_, v, x| {
        if x >= 0.5 {
            let _ = v.apply(Command::ResetLearning);
        }
        Ok(())
    }),
    ParamDef::int("FLQR_PREFILT", [0.0, 1.0], "", "reference prefilter on/off")
        .get(|_, v| b(v.autopilot.alt.opts.prefilter))
        .set(|_, v, x| {
            v.autopilot.alt.opts.prefilter = x >= 0.5;
            Ok(())
        }),
    ParamDef::int(
        "FLQR_OBSERVER",
        [0.0, 1.0],
        "",
        "effectiveness observer on/off",
    )
    .get(|_, v| b(v.autopilot.alt.opts.observer))
    .set(|_, v, x| {
        v.autopilot.alt.opts.observer = x >= 0.5;
        Ok(())
    }),
    ParamDef::int("FLQR_AWU", [0.0, 1.0], "", "anti-windup on/off")
        .get(|_, v| b(v.autopilot.alt.opts.anti_windup))
        .set(|_, v, x| {
            v.autopilot.alt.opts.anti_windup = x >= 0.5;
            Ok(())
        }),
    ParamDef::float(
        "FLQR_Q_SCALE",
        [0.01, 100.0],
        "",
        "scale on Q (redesigns K0, Kmin, Kmax)",
    )
    .get(|p, _| p.q_scale)
    .set(|p, v, x| p.redesign(v, x, p.r_scale)),
    ParamDef::float(
        "FLQR_R_SCALE",
        [0.01, 100.0],
        "",
        "scale on R (redesigns K0, Kmin, Kmax)",
    )
    .get(|p, _| p.r_scale)
    .set(|p, v, x| p.redesign(v, p.q_scale, x)),
    ParamDef::float(
        "MIS_TAKEOFF_ALT",
        [0.5, 10_000.0],
        "m",
        "default takeoff altitude [m]",
    )
    .get(|_, v| v.autopilot.takeoff_alt())
    .set(|_, v, x| {
        v.autopilot.set_takeoff_alt(x);
        Ok(())
    }),
    ParamDef::float(
        "MPC_LAND_SPEED",
        [0.1, 5.0],
        "m/s",
        "landing descent speed [m/s]",
    )
    .get(|_, v| v.autopilot.land_speed())
    .set(|_, v, x| {
        v.autopilot.set_land_speed(x);
        Ok(())
    }),
    ParamDef::float(
        "MPC_Z_VEL_MAX_UP",
        [0.2, 20.0],
        "m/s",
        "maximum climb rate [m/s]",
    )
    .get(|_, v| v.autopilot.alt.refm.v_up)
    .set(|_, v, x| {
        v.autopilot.alt.refm.v_up = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_Z_VEL_MAX_DN",
        [0.2, 10.0],
        "m/s",
        "maximum descent rate [m/s]",
    )
    .get(|_, v| v.autopilot.alt.refm.v_down)
    .set(|_, v, x| {
        v.autopilot.alt.refm.v_down = x;
        Ok(())
    }),
    ParamDef::float(
        "COM_DISARM_LAND",
        [0.0, 60.0],
        "s",
        "auto-disarm delay after touchdown [s]",
    )
    .get(|_, v| v.autopilot.disarm_delay())
    .set(|_, v, x| {
        v.autopilot.set_disarm_delay(x);
        Ok(())
    }),
    ParamDef::float(
        "MPC_XY_CRUISE",
        [0.5, 20.0],
        "m/s",
        "horizontal cruise speed of goto, missions and RTL [m/s]",
    )
    .get(|_, v| v.autopilot.pos_ctl.limits.cruise_m_s)
    .set(|_, v, x| {
        let l = &mut v.autopilot.pos_ctl.limits;
        if x > l.max_speed_m_s {
            return Err(format!("{x} above MPC_XY_VEL_MAX"));
        }
        l.cruise_m_s = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_XY_VEL_MAX",
        [0.5, 20.0],
        "m/s",
        "largest horizontal speed any mode may ask for [m/s]",
    )
    .get(|_, v| v.autopilot.pos_ctl.limits.max_speed_m_s)
    .set(|_, v, x| {
        let l = &mut v.autopilot.pos_ctl.limits;
        if x < l.cruise_m_s {
            return Err(format!("{x} below MPC_XY_CRUISE"));
        }
        l.max_speed_m_s = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_ACC_HOR",
        [0.5, 15.0],
        "m/s^2",
        "horizontal acceleration [m/s^2]",
    )
    .get(|_, v| v.autopilot.pos_ctl.limits.accel_m_s2)
    .set(|_, v, x| {
        v.autopilot.pos_ctl.limits.accel_m_s2 = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_XY_TRAJ_P",
        [0.1, 1.0],
        "",
        "share of MPC_ACC_HOR a mission turns through a waypoint with: the speed at \
         the waypoint is sqrt(MPC_XY_TRAJ_P MPC_ACC_HOR NAV_ACC_RAD tan(alpha/2))",
    )
    .get(|_, v| v.autopilot.pos_ctl.limits.traj_p)
    .set(|_, v, x| {
        v.autopilot.pos_ctl.limits.traj_p = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_TILTMAX_AIR",
        [5.0, 60.0],
        "deg",
        "largest tilt in flight [deg]",
    )
    .get(|_, v| v.autopilot.nav.max_tilt.to_degrees())
    .set(|_, v, x| {
        v.autopilot.nav.max_tilt = x.to_radians();
        Ok(())
    }),
    ParamDef::float(
        "NAV_ACC_RAD",
        [0.05, 200.0],
        "m",
        "waypoint acceptance radius [m]",
    )
    .get(|_, v| v.autopilot.nav.acceptance_radius_m)
    .set(|_, v, x| {
        v.autopilot.nav.acceptance_radius_m = x;
        Ok(())
    }),
    ParamDef::float(
        "RTL_RETURN_ALT",
        [0.0, 10_000.0],
        "m",
        "altitude RTL climbs to before returning [m above home]",
    )
    .get(|_, v| v.autopilot.nav.rtl_return_alt_m)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_return_alt_m = x;
        Ok(())
    }),
    ParamDef::float(
        "COM_OF_LOSS_T",
        [0.1, 60.0],
        "s",
        "offboard setpoints older than this are lost [s]",
    )
    .get(|_, v| v.autopilot.offboard_loss_s)
    .set(|_, v, x| {
        v.autopilot.offboard_loss_s = x;
        Ok(())
    }),
    ParamDef::int(
        "COM_OBL_RC_ACT",
        [0.0, 6.0],
        "",
        "on offboard loss: 0 position (default; hold without manual control, as PX4 \
         falls back), 1 altitude (likewise), 3 return, 4 land, 5 hold, 6 terminate \
         (2 is taken as 5)",
    )
    .get(|_, v| match v.autopilot.offboard_loss_action {
        OffboardLossAction::Position => 0.0,
        OffboardLossAction::Altitude => 1.0,
        OffboardLossAction::ReturnToLaunch => 3.0,
        OffboardLossAction::Land => 4.0,
        OffboardLossAction::Hold => 5.0,
        OffboardLossAction::Terminate => 6.0,
    })
    .set(|_, v, x| {
        v.autopilot.offboard_loss_action = match x as i32 {
            0 => OffboardLossAction::Position,
            1 => OffboardLossAction::Altitude,
            3 => OffboardLossAction::ReturnToLaunch,
            4 => OffboardLossAction::Land,
            6 => OffboardLossAction::Terminate,
            _ => OffboardLossAction::Hold,
        };
        Ok(())
    }),
    ParamDef::float(
        "RTL_DESCEND_ALT",
        [0.0, 10000.0],
        "m",
        "RTL descends to this height above home before landing [m]",
    )
    .get(|_, v| v.autopilot.nav.rtl_descend_alt_m)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_descend_alt_m = x;
        Ok(())
    }),
    ParamDef::int(
        "RTL_TYPE",
        [0.0, 4.0],
        "",
        "return destination and path: 0 nearest of home and rally points; 1 nearest of \
         rally points and the mission landing (else home); 2 the mission landing along \
         the mission, else home back along it; 3 nearest of home, rally points and the \
         mission landing; 4 as 2, whichever way has fewer waypoints",
    )
    .get(|_, v| v.autopilot.nav.rtl_type as f64)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_type = x as u8;
        Ok(())
    }),
    ParamDef::float(
        "RTL_LAND_DELAY",
        [-1.0, 86_400.0],
        "s",
        "hold at RTL_DESCEND_ALT this long before landing [s] (-1: hold, no landing)",
    )
    .get(|_, v| v.autopilot.nav.rtl_land_delay_s)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_land_delay_s = x;
        Ok(())
    }),
    ParamDef::int(
        "RTL_CONE_ANG",
        [0.0, 90.0],
        "deg",
        "half-angle of the return altitude cone within RTL_MIN_DIST [deg] (0: always \
         RTL_RETURN_ALT)",
    )
    .get(|_, v| v.autopilot.nav.rtl_cone_deg)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_cone_deg = x;
        Ok(())
    }),
    ParamDef::float(
        "RTL_MIN_DIST",
        [0.5, 10_000.0],
        "m",
        "within this distance of the destination the return altitude follows the cone [m]",
    )
    .get(|_, v| v.autopilot.nav.rtl_min_dist_m)
    .set(|_, v, x| {
        v.autopilot.nav.rtl_min_dist_m = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_JERK_AUTO",
        [1.0, 80.0],
        "m/s^3",
        "jerk limit of the auto trajectory [m/s^3]",
    )
    .get(|_, v| v.autopilot.pos_ctl.limits.jerk_m_s3)
    .set(|_, v, x| {
        v.autopilot.pos_ctl.limits.jerk_m_s3 = x;
        Ok(())
    }),
    ParamDef::float(
        "MPC_YAWRAUTO_MAX",
        [5.0, 360.0],
        "deg/s",
        "auto-mode yaw rate limit [deg/s]",
    )
    .get(|_, v| v.autopilot.nav.yaw_rate_max.to_degrees())
    .set(|_, v, x| {
        v.autopilot.nav.yaw_rate_max = x.to_radians();
        Ok(())
    }),
    ParamDef::int(
        "MPC_YAW_MODE",
        [0.0, 4.0],
        "",
        "heading in auto modes: 0 toward the waypoint (default), 3 along the \
         trajectory (same here), 4 hold (1, 2 taken as 0)",
    )
    .get(|_, v| v.autopilot.nav.yaw_mode as u8 as f64)
    .set(|_, v, x| {
        v.autopilot.nav.yaw_mode = if x as i32 == 4 {
            YawMode::Hold
        } else {
            YawMode::TowardWaypoint
        };
        Ok(())
    }),
    ParamDef::float(
        "MPC_LAND_ALT1",
        [0.0, 122.0],
        "m",
        "below this height landing slows to MPC_LAND_SPEED [m]",
    )
    .get(|_, v| v.autopilot.nav.land_alt1_m)
    .set(|_, v, x| {
        v.autopilot.nav.land_alt1_m = x;
        Ok(())
    }),
    ParamDef::float(
        "BAT1_CAPACITY",
        [1.0, 100_000.0],
        "",
        "battery capacity [mAh] (4S LiPo model)",
    )
    .get(|_, v| v.world.battery_capacity())
    .set(|_, v, x| {
        v.world.set_battery_capacity(x);
        Ok(())
    }),
    ParamDef::float(
        "BAT_LOW_THR",
        [0.12, 0.5],
        "",
        "low-battery warning at this remaining fraction",
    )
    .get(|_, v| v.autopilot.battery_thr.low)
    .set(|_, v, x| {
        v.autopilot.battery_thr.low = x;
        Ok(())
    }),
    ParamDef::float(
        "BAT_CRIT_THR",
        [0.05, 0.5],
        "",
        "critical level: COM_LOW_BAT_ACT acts",
    )
    .get(|_, v| v.autopilot.battery_thr.critical)
    .set(|_, v, x| {
        v.autopilot.battery_thr.critical = x;
        Ok(())
    }),
    ParamDef::float("BAT_EMERGEN_THR", [0.03, 0.5], "", "emergency level: lands")
        .get(|_, v| v.autopilot.battery_thr.emergency)
        .set(|_, v, x| {
            v.autopilot.battery_thr.emergency = x;
            Ok(())
        }),
    ParamDef::int(
        "COM_LOW_BAT_ACT",
        [0.0, 3.0],
        "",
        "0 warn, 2 land at critical, 3 return at critical and land at emergency (1 is\
          taken as 3)",
    )
    .get(|_, v| match v.autopilot.low_battery_action {
        LowBatteryAction::Warn => 0.0,
        LowBatteryAction::Land => 2.0,
        LowBatteryAction::ReturnThenLand => 3.0,
    })
    .set(|_, v, x| {
        v.autopilot.low_battery_action = match x as i32 {
            0 => LowBatteryAction::Warn,
            2 => LowBatteryAction::Land,
            _ => LowBatteryAction::ReturnThenLand,
        };
        Ok(())
    }),
    ParamDef::int(
        "COM_DL_LOSS_T",
        [1.0, 300.0],
        "s",
        "ground-station silence that counts as a lost link [s]",
    )
    .get(|_, v| v.autopilot.dl_loss_s)
    .set(|_, v, x| {
        v.autopilot.dl_loss_s = x;
        Ok(())
    }),
    ParamDef::int(
        "NAV_DLL_ACT",
        [0.0, 3.0],
        "",
        "on a lost link: 0 nothing (default), 1 hold, 2 return, 3 land",
    )
    .get(|_, v| match v.autopilot.dl_loss_action {
        DataLinkLossAction::Disabled => 0.0,
        DataLinkLossAction::Hold => 1.0,
        DataLinkLossAction::ReturnToLaunch => 2.0,
        DataLinkLossAction::Land => 3.0,
    })
    .set(|_, v, x| {
        v.autopilot.dl_loss_action = match x as i32 {
            1 => DataLinkLossAction::Hold,
            2 => DataLinkLossAction::ReturnToLaunch,
            3 => DataLinkLossAction::Land,
            _ => DataLinkLossAction::Disabled,
        };
        Ok(())
    }),
    ParamDef::int(
        "COM_RC_IN_MODE",
        [0.0, 4.0],
        "",
        "manual control source: 0 RC only (none is simulated: MANUAL_CONTROL ignored), \
         1 MAVLink (PX4 SITL's default), 2 RC or MAVLink with fallback, 3 RC or MAVLink, \
         keep first (1-3 take MANUAL_CONTROL), 4 no stick input (no RC loss failsafe)",
    )
    .get(|_, v| v.autopilot.rc_in_mode as f64)
    .set(|_, v, x| {
        v.autopilot.rc_in_mode = x as u8;
        Ok(())
    }),
    ParamDef::float(
        "COM_RC_LOSS_T",
        [0.1, 35.0],
        "s",
        "manual control (MANUAL_CONTROL) silence that counts as lost [s]; older sticks \
         count as centred",
    )
    .get(|_, v| v.autopilot.rc_loss_s)
    .set(|_, v, x| {
        v.autopilot.rc_loss_s = x;
        Ok(())
    }),
    ParamDef::int(
        "NAV_RCL_ACT",
        [0.0, 6.0],
        "",
        "on lost manual control in flight: 1 hold, 2 return (default), 3 land, 5 terminate, \
         6 disarm (0, 4: nothing)",
    )
    .get(|_, v| v.autopilot.rc_loss_action.param())
    .set(|_, v, x| {
        v.autopilot.rc_loss_action = RcLossAction::from_param(x as i64);
        Ok(())
    }),
    ParamDef::int(
        "COM_RCL_EXCEPT",
        [0.0, 7.0],
        "",
        "modes where lost manual control is ignored (bits): 1 Mission, 2 Hold and Takeoff, \
         4 Offboard",
    )
    .get(|_, v| v.autopilot.rc_except as f64)
    .set(|_, v, x| {
        v.autopilot.rc_except = x as u8;
        Ok(())
    }),
    ParamDef::int(
        "FD_ACT_EN",
        [0.0, 1.0],
        "",
        "motor failure detection from the ESC current (1, PX4's default) or off (0)",
    )
    .get(|_, v| v.autopilot.motor_fd.enabled as u8 as f64)
    .set(|_, v, x| {
        v.autopilot.motor_fd.enabled = x != 0.0;
        Ok(())
    }),
    ParamDef::float(
        "FD_ACT_MOT_THR",
        [0.0, 1.0],
        "norm",
        "motor command (0-1) above which the ESC current is checked",
    )
    .get(|_, v| v.autopilot.motor_fd.throttle_thr)
    .set(|_, v, x| {
        v.autopilot.motor_fd.throttle_thr = x;
        Ok(())
    }),
    ParamDef::float(
        "FD_ACT_MOT_C2T",
        [0.0, 50.0],
        "A/%",
        "a motor drawing less than its command (0-1) times this [A] has failed",
    )
    .get(|_, v| v.autopilot.motor_fd.current_per_throttle)
    .set(|_, v, x| {
        v.autopilot.motor_fd.current_per_throttle = x;
        Ok(())
    }),
    ParamDef::int(
        "FD_ACT_MOT_TOUT",
        [10.0, 10_000.0],
        "ms",
        "time the current must stay too low before the motor counts as failed [ms]",
    )
    .get(|_, v| v.autopilot.motor_fd.timeout_ms)
    .set(|_, v, x| {
        v.autopilot.motor_fd.timeout_ms = x;
        Ok(())
    }),
    ParamDef::int(
        "COM_ACT_FAIL_ACT",
        [0.0, 4.0],
        "",
        "on a detected motor failure: 0 warning only (PX4's default), 1 hold, 2 land, \
         3 return, 4 terminate",
    )
    .get(|_, v| match v.autopilot.motor_fd.action {
        ActuatorFailureAction::Warn => 0.0,
        ActuatorFailureAction::Hold => 1.0,
        ActuatorFailureAction::Land => 2.0,
        ActuatorFailureAction::ReturnToLaunch => 3.0,
        ActuatorFailureAction::Terminate => 4.0,
    })
    .set(|_, v, x| {
        v.autopilot.motor_fd.action = match x as i32 {
            1 => ActuatorFailureAction::Hold,
            2 => ActuatorFailureAction::Land,
            3 => ActuatorFailureAction::ReturnToLaunch,
            4 => ActuatorFailureAction::Terminate,
            _ => ActuatorFailureAction::Warn,
        };
        Ok(())
    }),
    pwm_main_func!(1, 0),
    pwm_main_func!(2, 1),
    pwm_main_func!(3, 2),
    pwm_main_func!(4, 3),
    pwm_main_func!(5, 4),
    pwm_main_func!(6, 5),
    pwm_main_func!(7, 6),
    pwm_main_func!(8, 7),
    pwm_main_func!(9, 8),
    pwm_main_func!(10, 9),
    pwm_main_func!(11, 10),
    pwm_main_func!(12, 11),
    pwm_main_func!(13, 12),
    pwm_main_func!(14, 13),
    pwm_main_func!(15, 14),
    pwm_main_func!(16, 15),
    ParamDef::float(
        "FLW_TGT_HT",
        [8.0, f32::MAX as f64],
        "m",
        "Follow Target: height (above home, the terrain or the target by FLW_TGT_ALT_M)",
    )
    .get(|_, v| v.autopilot.follow_cfg.height_m)
    .set(|_, v, x| {
        set_follow(v, |c| c.height_m = x);
        Ok(())
    }),
    ParamDef::float(
        "FLW_TGT_DST",
        [1.0, f32::MAX as f64],
        "m",
        "Follow Target: horizontal distance from the target",
    )
    .get(|_, v| v.autopilot.follow_cfg.distance_m)
    .set(|_, v, x| {
        set_follow(v, |c| c.distance_m = x);
        Ok(())
    }),
    ParamDef::float(
        "FLW_TGT_FA",
        [-180.0, 180.0],
        "deg",
        "Follow Target: angle from the target's course (0 in front, 90 right, 180 behind)",
    )
    .get(|_, v| v.autopilot.follow_cfg.angle_deg)
    .set(|_, v, x| {
        set_follow(v, |c| c.angle_deg = x);
        Ok(())
    }),
    ParamDef::int(
        "FLW_TGT_ALT_M",
        [0.0, 2.0],
        "",
        "Follow Target altitude: 0 constant above home, 1 above the terrain, 2 above the target",
    )
    .get(|_, v| f64::from(v.autopilot.follow_cfg.alt_mode))
    .set(|_, v, x| {
        set_follow(v, |c| c.alt_mode = x.round() as u8);
        Ok(())
    }),
    ParamDef::float(
        "FLW_TGT_MAX_VEL",
        [0.0, 20.0],
        "m/s",
        "Follow Target: largest speed around the target when its course or FLW_TGT_FA changes",
    )
    .get(|_, v| v.autopilot.follow_cfg.max_vel_m_s)
    .set(|_, v, x| {
        set_follow(v, |c| c.max_vel_m_s = x);
        Ok(())
    }),
    ParamDef::float(
        "FLW_TGT_RS",
        [0.0, 1.0],
        "",
        "Follow Target: the target filter's smoothing (lower more responsive; below 0.1 as 0.1)",
    )
    .get(|_, v| v.autopilot.follow_cfg.responsiveness)
    .set(|_, v, x| {
        set_follow(v, |c| c.responsiveness = x);
        Ok(())
    }),
    ParamDef::int(
        "MC_AIRMODE",
        [0.0, 2.0],
        "",
        "mixer desaturation: 0 off (PX4's default: the collective only drops, yaw gives way \
         first), 1 roll and pitch airmode, 2 roll, pitch and yaw airmode",
    )
    .get(|_, v| f64::from(v.autopilot.airmode.code()))
    .set(|_, v, x| {
        v.autopilot.airmode = crate::autopilot::mixer::Airmode::from_code(x.round() as i64)
            .ok_or("MC_AIRMODE: 0-2")?;
        Ok(())
    }),
    ParamDef::int(
        "CA_FAILURE_MODE",
        [0.0, 1.0],
        "",
        "a motor the failure detector finds failed: 0 ignored (PX4's default), 1 removed from \
         the allocation (the first and only one; on this quad with its opposite, and yaw \
         given up)",
    )
    .get(|_, v| f64::from(v.autopilot.ca_failure_mode))
    .set(|_, v, x| {
        v.autopilot.ca_failure_mode = x.round() as u8;
        Ok(())
    }),
    ParamDef::int(
        "EKF2_HGT_REF",
        [0.0, 3.0],
        "",
        "height reference: 0 barometer, 1 GNSS (PX4's default), 2 range finder, \
         3 vision (none here: EKF2's fallback order takes the next source)",
    )
    .get(|_, v| f64::from(v.autopilot.height_ref().0.code()))
    .set(|_, v, x| {
        let r = HeightRef::from_code(x.round() as i64).ok_or("EKF2_HGT_REF: 0-3")?;
        v.autopilot.set_height_ref(r);
        Ok(())
    }),
    ParamDef::float(
        "GF_MAX_HOR_DIST",
        [0.0, 100_000.0],
        "",
        "geofence radius around home [m] (0: off)",
    )
    .get(|_, v| v.autopilot.fence.max_hor_m)
    .set(|_, v, x| {
        v.autopilot.fence.max_hor_m = x;
        Ok(())
    }),
    ParamDef::float(
        "GF_MAX_VER_DIST",
        [0.0, 10_000.0],
        "",
        "geofence height above home [m] (0: off)",
    )
    .get(|_, v| v.autopilot.fence.max_ver_m)
    .set(|_, v, x| {
        v.autopilot.fence.max_ver_m = x;
        Ok(())
    }),
    ParamDef::int(
        "GF_ACTION",
        [0.0, 5.0],
        "",
        "on a breach: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land",
    )
    .get(|_, v| match v.autopilot.fence.action {
        FenceAction::None => 0.0,
        FenceAction::Warn => 1.0,
        FenceAction::Hold => 2.0,
        FenceAction::ReturnToLaunch => 3.0,
        FenceAction::Terminate => 4.0,
        FenceAction::Land => 5.0,
    })
    .set(|_, v, x| {
        v.autopilot.fence.action = match x as i32 {
            0 => FenceAction::None,
            1 => FenceAction::Warn,
            3 => FenceAction::ReturnToLaunch,
            4 => FenceAction::Terminate,
            5 => FenceAction::Land,
            _ => FenceAction::Hold,
        };
        Ok(())
    }),
    ParamDef::float(
        "SIM_FAULT_FRAC",
        [0.01, 0.99],
        "",
        "lost fraction for INJECT_FAILURE SLOW without param4",
    )
    .get(|p, _| p.fault_fraction)
    .set(|p, _, x| {
        p.fault_fraction = x;
        Ok(())
    }),
    ParamDef::float(
        "SIM_MOT1_EFF",
        [0.0, 1.0],
        "",
        "motor 1 effectiveness (1 healthy)",
    )
    .get(|_, v| v.world.effectiveness()[0])
    .set(|_, v, x| set_motor(v, 1, x)),
    ParamDef::float("SIM_MOT2_EFF", [0.0, 1.0], "", "motor 2 effectiveness")
        .get(|_, v| v.world.effectiveness()[1])
        .set(|_, v, x| set_motor(v, 2, x)),
    ParamDef::float("SIM_MOT3_EFF", [0.0, 1.0], "", "motor 3 effectiveness")
        .get(|_, v| v.world.effectiveness()[2])
        .set(|_, v, x| set_motor(v, 3, x)),
    ParamDef::float("SIM_MOT4_EFF", [0.0, 1.0], "", "motor 4 effectiveness")
        .get(|_, v| v.world.effectiveness()[3])
        .set(|_, v, x| set_motor(v, 4, x)),
    ParamDef::float(
        "SIM_WIND_SPD",
        [0.0, 30.0],
        "m/s",
        "steady wind speed [m/s]",
    )
    .get(|_, v| v.world.wind_config().speed_m_s)
    .set(|_, v, x| {
        let d = v.world.wind_config().direction_deg;
        v.world.environment().set_steady(x, d);
        Ok(())
    }),
    ParamDef::float(
        "SIM_WIND_DIR",
        [-360.0, 360.0],
        "deg, 0 north, 90 east",
        "direction the wind blows from [deg, 0 north, 90 east]",
    )
    .get(|_, v| v.world.wind_config().direction_deg)
    .set(|_, v, x| {
        let s = v.world.wind_config().speed_m_s;
        v.world.environment().set_steady(s, x);
        Ok(())
    }),
    ParamDef::float(
        "SIM_WIND_TURB",
        [0.0, 10.0],
        "m/s",
        "turbulence intensity (Dryden, sigma) [m/s]",
    )
    .get(|_, v| v.world.wind_config().turbulence_m_s)
    .set(|_, v, x| {
        v.world.environment().set_turbulence(x);
        Ok(())
    }),
    ParamDef::float(
        "SIM_BARO_RND",
        [0.0, 10.0],
        "",
        "barometer altitude noise [m] (the estimator keeps its own tuning)",
    )
    .get(|_, v| v.world.sensor_config().baro_noise_m)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.baro_noise_m = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::float(
        "SIM_GPS_NOISE",
        [0.0, 20.0],
        "m",
        "GNSS horizontal position noise [m]",
    )
    .get(|_, v| v.world.sensor_config().gps_noise_h_m)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.gps_noise_h_m = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::float(
        "SIM_ACC_RND",
        [0.0, 1.0],
        "m/s^2/sqrt(Hz)",
        "accelerometer noise density [m/s^2/sqrt(Hz)]",
    )
    .get(|_, v| v.world.sensor_config().accel_noise_density)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.accel_noise_density = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::float(
        "SIM_ACC_VIB",
        [0.0, 100.0],
        "m/s^2",
        "accelerometer vibration while the motors turn, RMS per axis [m/s^2]",
    )
    .get(|_, v| v.world.sensor_config().accel_vibration_m_s2)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.accel_vibration_m_s2 = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::float(
        "SIM_GYR_RND",
        [0.0, 0.1],
        "rad/s/sqrt(Hz)",
        "gyro noise density [rad/s/sqrt(Hz)]",
    )
    .get(|_, v| v.world.sensor_config().gyro_noise_density)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.gyro_noise_density = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::float(
        "SIM_MAG_RND",
        [0.0, 0.5],
        "gauss",
        "magnetometer noise [gauss]",
    )
    .get(|_, v| v.world.sensor_config().mag_noise_gauss)
    .set(|_, v, x| {
        let mut c = v.world.sensor_config().clone();
        c.mag_noise_gauss = x;
        v.world.set_sensor_config(&c);
        Ok(())
    }),
    ParamDef::int(
        "SYS_FAILURE_EN",
        [0.0, 1.0],
        "",
        "failure injection (MAV_CMD_INJECT_FAILURE) enabled (1) or refused with DENIED \
         (0, PX4's default; service.failure_injection sets the start value)",
    )
    .get(|p, _| b(p.failure_enabled))
    .set(|p, _, x| {
        p.failure_enabled = x >= 0.5;
        Ok(())
    }),
    ParamDef::int(
        "MAV_SYS_ID",
        [1.0, 255.0],
        "",
        "system id (read-only while running)",
    )
    .get(|p, _| p.system_id as f64)
    .set(|p, _, x| {
        if x as u8 != p.system_id {
            return Err("MAV_SYS_ID is read-only while running".into());
        }
        Ok(())
    }),
];
