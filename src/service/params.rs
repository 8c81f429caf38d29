//! Vehicle parameters (protocol-free): one table of definitions, each
//! with its name, type, range, and how it reads from and writes to the
//! live [`Vehicle`] (PX4 names where PX4 has the parameter).

use crate::autopilot::navigator::YawMode;
use crate::config::{Config, ControllerMode};
use crate::control::lqr::design_gains;
use crate::sim::vehicle::{
    Command, DataLinkLossAction, FenceAction, LowBatteryAction, OffboardLossAction, Vehicle,
};

/// Integer or float parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Int,
    Float,
}

/// One parameter's current value and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamValue {
    pub name: &'static str,
    pub index: u16,
    pub count: u16,
    pub kind: ParamKind,
    pub value: f64,
}

/// Reads a parameter's value.
pub type Getter = fn(&ParamState, &Vehicle) -> f64;
/// Writes a value already checked against the range; `Err` refuses it.
pub type Setter = fn(&mut ParamState, &mut Vehicle, f64) -> Result<(), String>;

/// Definition of a parameter.
#[derive(Clone, Copy)]
pub struct ParamDef {
    pub name: &'static str,
    pub kind: ParamKind,
    pub min: f64,
    pub max: f64,
    pub doc: &'static str,
    pub get: Getter,
    pub set: Setter,
}

impl std::fmt::Debug for ParamDef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamDef")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("min", &self.min)
            .field("max", &self.max)
            .finish()
    }
}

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

/// All parameters, in index order.
pub const PARAMS: &[ParamDef] = &[
    ParamDef {
        name: "FLQR_MODE",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "altitude controller: 0 LQR, 1 fuzzy-LQR",
        get: |p, v| {
            let _ = (p, v);
            b(v.autopilot.alt.opts.mode == ControllerMode::FuzzyLqr)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { let m = if x >= 0.5 { ControllerMode::FuzzyLqr } else { ControllerMode::Lqr }; v.apply(Command::SetController(m)).map_err(|e| format!("{e:?}")) }
        },
    },
    ParamDef {
        name: "FLQR_LEARN",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "EKF learning of the MFs on (1) or frozen (0)",
        get: |p, v| {
            let _ = (p, v);
            b(v.autopilot.alt.opts.learning)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            v.apply(Command::SetLearning(x >= 0.5)).map_err(|e| format!("{e:?}"))
        },
    },
    ParamDef {
        name: "FLQR_RESET",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "write 1 to restore the initial MFs",
        get: |p, v| {
            let _ = (p, v);
            0.0
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { if x >= 0.5 { let _ = v.apply(Command::ResetLearning); } Ok(()) }
        },
    },
    ParamDef {
        name: "FLQR_PREFILT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "reference prefilter on/off",
        get: |p, v| {
            let _ = (p, v);
            b(v.autopilot.alt.opts.prefilter)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.alt.opts.prefilter = x >= 0.5; Ok(()) }
        },
    },
    ParamDef {
        name: "FLQR_OBSERVER",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "effectiveness observer on/off",
        get: |p, v| {
            let _ = (p, v);
            b(v.autopilot.alt.opts.observer)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.alt.opts.observer = x >= 0.5; Ok(()) }
        },
    },
    ParamDef {
        name: "FLQR_AWU",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "anti-windup on/off",
        get: |p, v| {
            let _ = (p, v);
            b(v.autopilot.alt.opts.anti_windup)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.alt.opts.anti_windup = x >= 0.5; Ok(()) }
        },
    },
    ParamDef {
        name: "FLQR_Q_SCALE",
        kind: ParamKind::Float,
        min: 0.01,
        max: 100.0,
        doc: "scale on Q (redesigns K0, Kmin, Kmax)",
        get: |p, v| {
            let _ = (p, v);
            p.q_scale
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            p.redesign(v, x, p.r_scale)
        },
    },
    ParamDef {
        name: "FLQR_R_SCALE",
        kind: ParamKind::Float,
        min: 0.01,
        max: 100.0,
        doc: "scale on R (redesigns K0, Kmin, Kmax)",
        get: |p, v| {
            let _ = (p, v);
            p.r_scale
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            p.redesign(v, p.q_scale, x)
        },
    },
    ParamDef {
        name: "MIS_TAKEOFF_ALT",
        kind: ParamKind::Float,
        min: 0.5,
        max: 10_000.0,
        doc: "default takeoff altitude [m]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.takeoff_alt()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.set_takeoff_alt(x); Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_LAND_SPEED",
        kind: ParamKind::Float,
        min: 0.1,
        max: 5.0,
        doc: "landing descent speed [m/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.land_speed()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.set_land_speed(x); Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_Z_VEL_MAX_UP",
        kind: ParamKind::Float,
        min: 0.2,
        max: 20.0,
        doc: "maximum climb rate [m/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.alt.refm.v_up
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.alt.refm.v_up = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_Z_VEL_MAX_DN",
        kind: ParamKind::Float,
        min: 0.2,
        max: 10.0,
        doc: "maximum descent rate [m/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.alt.refm.v_down
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.alt.refm.v_down = x; Ok(()) }
        },
    },
    ParamDef {
        name: "COM_DISARM_LAND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 60.0,
        doc: "auto-disarm delay after touchdown [s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.disarm_delay()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.set_disarm_delay(x); Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_XY_CRUISE",
        kind: ParamKind::Float,
        min: 0.5,
        max: 20.0,
        doc: "horizontal cruise speed of goto, missions and RTL [m/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.pos_ctl.limits.cruise_m_s
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { let l = &mut v.autopilot.pos_ctl.limits; if x > l.max_speed_m_s { return Err(format!("{x} above MPC_XY_VEL_MAX")); } l.cruise_m_s = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_XY_VEL_MAX",
        kind: ParamKind::Float,
        min: 0.5,
        max: 20.0,
        doc: "largest horizontal speed any mode may ask for [m/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.pos_ctl.limits.max_speed_m_s
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { let l = &mut v.autopilot.pos_ctl.limits; if x < l.cruise_m_s { return Err(format!("{x} below MPC_XY_CRUISE")); } l.max_speed_m_s = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_ACC_HOR",
        kind: ParamKind::Float,
        min: 0.5,
        max: 15.0,
        doc: "horizontal acceleration [m/s^2]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.pos_ctl.limits.accel_m_s2
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.pos_ctl.limits.accel_m_s2 = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_TILTMAX_AIR",
        kind: ParamKind::Float,
        min: 5.0,
        max: 60.0,
        doc: "largest tilt in flight [deg]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.max_tilt.to_degrees()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.max_tilt = x.to_radians(); Ok(()) }
        },
    },
    ParamDef {
        name: "NAV_ACC_RAD",
        kind: ParamKind::Float,
        min: 0.1,
        max: 200.0,
        doc: "waypoint acceptance radius [m]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.acceptance_radius_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.acceptance_radius_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "RTL_RETURN_ALT",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10_000.0,
        doc: "altitude RTL climbs to before returning [m above home]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.rtl_return_alt_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.rtl_return_alt_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "COM_OF_LOSS_T",
        kind: ParamKind::Float,
        min: 0.1,
        max: 60.0,
        doc: "offboard setpoints older than this are lost [s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.offboard_loss_s
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.offboard_loss_s = x; Ok(()) }
        },
    },
    ParamDef {
        name: "COM_OBL_RC_ACT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 6.0,
        doc: "on offboard loss: 0 position, 1 altitude, 3 return, 4 land, 5 hold (default), 6 terminate (2 is taken as 5)",
        get: |p, v| {
            let _ = (p, v);
            match v.autopilot.offboard_loss_action { OffboardLossAction::Position => 0.0, OffboardLossAction::Altitude => 1.0, OffboardLossAction::ReturnToLaunch => 3.0, OffboardLossAction::Land => 4.0, OffboardLossAction::Hold => 5.0, OffboardLossAction::Terminate => 6.0 }
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.offboard_loss_action = match x as i32 { 0 => OffboardLossAction::Position, 1 => OffboardLossAction::Altitude, 3 => OffboardLossAction::ReturnToLaunch, 4 => OffboardLossAction::Land, 6 => OffboardLossAction::Terminate, _ => OffboardLossAction::Hold }; Ok(()) }
        },
    },
    ParamDef {
        name: "RTL_DESCEND_ALT",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10000.0,
        doc: "RTL descends to this height above home before landing [m]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.rtl_descend_alt_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.rtl_descend_alt_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_JERK_AUTO",
        kind: ParamKind::Float,
        min: 1.0,
        max: 80.0,
        doc: "jerk limit of the auto trajectory [m/s^3]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.pos_ctl.limits.jerk_m_s3
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.pos_ctl.limits.jerk_m_s3 = x; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_YAWRAUTO_MAX",
        kind: ParamKind::Float,
        min: 5.0,
        max: 360.0,
        doc: "auto-mode yaw rate limit [deg/s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.yaw_rate_max.to_degrees()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.yaw_rate_max = x.to_radians(); Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_YAW_MODE",
        kind: ParamKind::Int,
        min: 0.0,
        max: 4.0,
        doc: "heading in auto modes: 0 toward the waypoint (default), 3 along the trajectory (same here), 4 hold (1, 2 taken as 0)",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.yaw_mode as u8 as f64
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.yaw_mode = if x as i32 == 4 { YawMode::Hold } else { YawMode::TowardWaypoint }; Ok(()) }
        },
    },
    ParamDef {
        name: "MPC_LAND_ALT1",
        kind: ParamKind::Float,
        min: 0.0,
        max: 122.0,
        doc: "below this height landing slows to MPC_LAND_SPEED [m]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.nav.land_alt1_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.nav.land_alt1_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "BAT1_CAPACITY",
        kind: ParamKind::Float,
        min: 1.0,
        max: 100_000.0,
        doc: "battery capacity [mAh] (4S LiPo model)",
        get: |p, v| {
            let _ = (p, v);
            v.world.battery_capacity()
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.world.set_battery_capacity(x); Ok(()) }
        },
    },
    ParamDef {
        name: "BAT_LOW_THR",
        kind: ParamKind::Float,
        min: 0.12,
        max: 0.5,
        doc: "low-battery warning at this remaining fraction",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.battery_thr.low
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.battery_thr.low = x; Ok(()) }
        },
    },
    ParamDef {
        name: "BAT_CRIT_THR",
        kind: ParamKind::Float,
        min: 0.05,
        max: 0.5,
        doc: "critical level: COM_LOW_BAT_ACT acts",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.battery_thr.critical
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.battery_thr.critical = x; Ok(()) }
        },
    },
    ParamDef {
        name: "BAT_EMERGEN_THR",
        kind: ParamKind::Float,
        min: 0.03,
        max: 0.5,
        doc: "emergency level: lands",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.battery_thr.emergency
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.battery_thr.emergency = x; Ok(()) }
        },
    },
    ParamDef {
        name: "COM_LOW_BAT_ACT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 3.0,
        doc: "0 warn, 2 land at critical, 3 return at critical and land at emergency (1 is taken as 3)",
        get: |p, v| {
            let _ = (p, v);
            match v.autopilot.low_battery_action { LowBatteryAction::Warn => 0.0, LowBatteryAction::Land => 2.0, LowBatteryAction::ReturnThenLand => 3.0 }
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.low_battery_action = match x as i32 { 0 => LowBatteryAction::Warn, 2 => LowBatteryAction::Land, _ => LowBatteryAction::ReturnThenLand }; Ok(()) }
        },
    },
    ParamDef {
        name: "COM_DL_LOSS_T",
        kind: ParamKind::Int,
        min: 1.0,
        max: 300.0,
        doc: "ground-station silence that counts as a lost link [s]",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.dl_loss_s
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.dl_loss_s = x; Ok(()) }
        },
    },
    ParamDef {
        name: "NAV_DLL_ACT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 3.0,
        doc: "on a lost link: 0 nothing (default), 1 hold, 2 return, 3 land",
        get: |p, v| {
            let _ = (p, v);
            match v.autopilot.dl_loss_action { DataLinkLossAction::Disabled => 0.0, DataLinkLossAction::Hold => 1.0, DataLinkLossAction::ReturnToLaunch => 2.0, DataLinkLossAction::Land => 3.0 }
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.dl_loss_action = match x as i32 { 1 => DataLinkLossAction::Hold, 2 => DataLinkLossAction::ReturnToLaunch, 3 => DataLinkLossAction::Land, _ => DataLinkLossAction::Disabled }; Ok(()) }
        },
    },
    ParamDef {
        name: "GF_MAX_HOR_DIST",
        kind: ParamKind::Float,
        min: 0.0,
        max: 100_000.0,
        doc: "geofence radius around home [m] (0: off)",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.fence.max_hor_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.fence.max_hor_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "GF_MAX_VER_DIST",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10_000.0,
        doc: "geofence height above home [m] (0: off)",
        get: |p, v| {
            let _ = (p, v);
            v.autopilot.fence.max_ver_m
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.fence.max_ver_m = x; Ok(()) }
        },
    },
    ParamDef {
        name: "GF_ACTION",
        kind: ParamKind::Int,
        min: 0.0,
        max: 5.0,
        doc: "on a breach: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land",
        get: |p, v| {
            let _ = (p, v);
            match v.autopilot.fence.action { FenceAction::None => 0.0, FenceAction::Warn => 1.0, FenceAction::Hold => 2.0, FenceAction::ReturnToLaunch => 3.0, FenceAction::Terminate => 4.0, FenceAction::Land => 5.0 }
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { v.autopilot.fence.action = match x as i32 { 0 => FenceAction::None, 1 => FenceAction::Warn, 3 => FenceAction::ReturnToLaunch, 4 => FenceAction::Terminate, 5 => FenceAction::Land, _ => FenceAction::Hold }; Ok(()) }
        },
    },
    ParamDef {
        name: "SIM_FAULT_FRAC",
        kind: ParamKind::Float,
        min: 0.01,
        max: 0.99,
        doc: "lost fraction for INJECT_FAILURE SLOW without param4",
        get: |p, v| {
            let _ = (p, v);
            p.fault_fraction
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { p.fault_fraction = x; Ok(()) }
        },
    },
    ParamDef {
        name: "SIM_MOT1_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 1 effectiveness (1 healthy)",
        get: |p, v| {
            let _ = (p, v);
            v.world.effectiveness()[0]
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            set_motor(v, 1, x)
        },
    },
    ParamDef {
        name: "SIM_MOT2_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 2 effectiveness",
        get: |p, v| {
            let _ = (p, v);
            v.world.effectiveness()[1]
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            set_motor(v, 2, x)
        },
    },
    ParamDef {
        name: "SIM_MOT3_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 3 effectiveness",
        get: |p, v| {
            let _ = (p, v);
            v.world.effectiveness()[2]
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            set_motor(v, 3, x)
        },
    },
    ParamDef {
        name: "SIM_MOT4_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 4 effectiveness",
        get: |p, v| {
            let _ = (p, v);
            v.world.effectiveness()[3]
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            set_motor(v, 4, x)
        },
    },
    ParamDef {
        name: "SIM_WIND_SPD",
        kind: ParamKind::Float,
        min: 0.0,
        max: 30.0,
        doc: "steady wind speed [m/s]",
        get: |_, v| v.world.wind_config().speed_m_s,
        set: |_, v, x| {
            let d = v.world.wind_config().direction_deg;
            v.world.environment().set_steady(x, d);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_WIND_DIR",
        kind: ParamKind::Float,
        min: -360.0,
        max: 360.0,
        doc: "direction the wind blows from [deg, 0 north, 90 east]",
        get: |_, v| v.world.wind_config().direction_deg,
        set: |_, v, x| {
            let s = v.world.wind_config().speed_m_s;
            v.world.environment().set_steady(s, x);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_WIND_TURB",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10.0,
        doc: "turbulence intensity (Dryden, sigma) [m/s]",
        get: |_, v| v.world.wind_config().turbulence_m_s,
        set: |_, v, x| {
            v.world.environment().set_turbulence(x);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_BARO_RND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10.0,
        doc: "barometer altitude noise [m] (the estimator keeps its own tuning)",
        get: |_, v| v.world.sensor_config().baro_noise_m,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.baro_noise_m = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_GPS_NOISE",
        kind: ParamKind::Float,
        min: 0.0,
        max: 20.0,
        doc: "GNSS horizontal position noise [m]",
        get: |_, v| v.world.sensor_config().gps_noise_h_m,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.gps_noise_h_m = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_ACC_RND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "accelerometer noise density [m/s^2/sqrt(Hz)]",
        get: |_, v| v.world.sensor_config().accel_noise_density,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.accel_noise_density = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_ACC_VIB",
        kind: ParamKind::Float,
        min: 0.0,
        max: 100.0,
        doc: "accelerometer vibration while the motors turn, RMS per axis [m/s^2]",
        get: |_, v| v.world.sensor_config().accel_vibration_m_s2,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.accel_vibration_m_s2 = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_GYR_RND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 0.1,
        doc: "gyro noise density [rad/s/sqrt(Hz)]",
        get: |_, v| v.world.sensor_config().gyro_noise_density,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.gyro_noise_density = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SIM_MAG_RND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 0.5,
        doc: "magnetometer noise [gauss]",
        get: |_, v| v.world.sensor_config().mag_noise_gauss,
        set: |_, v, x| {
            let mut c = v.world.sensor_config().clone();
            c.mag_noise_gauss = x;
            v.world.set_sensor_config(&c);
            Ok(())
        },
    },
    ParamDef {
        name: "SYS_FAILURE_EN",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "failure injection (MAV_CMD_INJECT_FAILURE) enabled (1, the SITL default) or refused (0)",
        get: |p, v| {
            let _ = (p, v);
            b(p.failure_enabled)
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { p.failure_enabled = x >= 0.5; Ok(()) }
        },
    },
    ParamDef {
        name: "MAV_SYS_ID",
        kind: ParamKind::Int,
        min: 1.0,
        max: 255.0,
        doc: "system id (read-only while running)",
        get: |p, v| {
            let _ = (p, v);
            p.system_id as f64
        },
        set: |p, v, x| {
            let _ = (&p, &v, x);
            { if x as u8 != p.system_id { return Err("MAV_SYS_ID is read-only while running".into()); } Ok(()) }
        },
    },];

/// Service-side settings that parameters change besides the vehicle.
#[derive(Debug, Clone)]
pub struct ParamState {
    pub q_scale: f64,
    pub r_scale: f64,
    pub fault_fraction: f64,
    /// SYS_FAILURE_EN
    pub failure_enabled: bool,
    pub system_id: u8,
    cfg: Config,
}

/// Why a set was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamError {
    Unknown,
    /// value refused; carries the current value to echo
    Refused(ParamValue, String),
}

impl ParamState {
    pub fn new(cfg: &Config, system_id: u8) -> Self {
        ParamState {
            q_scale: 1.0,
            r_scale: 1.0,
            fault_fraction: cfg.service.fault_fraction,
            failure_enabled: true,
            system_id,
            cfg: cfg.clone(),
        }
    }

    /// Redesigns the altitude gains with Q and R scaled (FLQR_Q_SCALE,
    /// FLQR_R_SCALE) by the Riccati solver.
    fn redesign(&mut self, v: &mut Vehicle, qs: f64, rs: f64) -> Result<(), String> {
        let l = &self.cfg.lqr;
        let q = l.q_diag.map(|x| x * qs);
        let g = design_gains(
            l.design_mass_kg,
            self.cfg.plant.motor_bandwidth_rad_s,
            q,
            l.r * rs,
            l.kmin_q_scale,
            l.kmax_q_scale,
        )
        .map_err(|e| format!("LQR design failed: {e}"))?;
        v.autopilot.alt.set_gains(g);
        self.q_scale = qs;
        self.r_scale = rs;
        Ok(())
    }

    fn value(&self, v: &Vehicle, index: usize) -> ParamValue {
        let d = &PARAMS[index];
        ParamValue {
            name: d.name,
            index: index as u16,
            count: PARAMS.len() as u16,
            kind: d.kind,
            value: (d.get)(self, v),
        }
    }

    /// Every parameter's current value.
    pub fn list(&self, v: &Vehicle) -> Vec<ParamValue> {
        (0..PARAMS.len()).map(|i| self.value(v, i)).collect()
    }

    /// By index.
    pub fn get_index(&self, v: &Vehicle, index: usize) -> Option<ParamValue> {
        (index < PARAMS.len()).then(|| self.value(v, index))
    }

    /// By name.
    pub fn get(&self, v: &Vehicle, name: &str) -> Option<ParamValue> {
        PARAMS
            .iter()
            .position(|d| d.name == name)
            .map(|i| self.value(v, i))
    }

    /// Sets a parameter; on success returns the new value (the echo).
    pub fn set(
        &mut self,
        v: &mut Vehicle,
        name: &str,
        value: f64,
    ) -> Result<ParamValue, ParamError> {
        let idx = PARAMS
            .iter()
            .position(|d| d.name == name)
            .ok_or(ParamError::Unknown)?;
        let d = PARAMS[idx];
        let current = self.value(v, idx);
        let refuse = |why: String| Err(ParamError::Refused(current.clone(), why));
        if !value.is_finite() {
            return refuse(format!("{name}: value is not finite"));
        }
        if d.kind == ParamKind::Int && value.fract() != 0.0 {
            return refuse(format!("{name}: {value} is not an integer"));
        }
        let max = if d.name == "MIS_TAKEOFF_ALT" {
            v.autopilot.max_alt()
        } else {
            d.max
        };
        // MAVLink carries values as float32: a range end is reachable as
        // the float32 nearest to it (0.01 arrives as 0.009999999776)
        let f32_eq = |a: f64, b: f64| a as f32 == b as f32;
        let value = if value < d.min && f32_eq(value, d.min) {
            d.min
        } else if value > max && f32_eq(value, max) {
            max
        } else {
            value
        };
        if value < d.min || value > max {
            return refuse(format!("{name}: {value} outside [{}, {max}]", d.min));
        }
        if let Err(why) = (d.set)(self, v, value) {
            return refuse(format!("{name}: {why}"));
        }
        Ok(self.value(v, idx))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::vehicle::options_from_config;

    #[test]
    fn set_echoes_and_refuses() {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut p = ParamState::new(&cfg, 1);
        assert_eq!(p.list(&v).len(), PARAMS.len());
        let ok = p.set(&mut v, "MIS_TAKEOFF_ALT", 7.0).unwrap();
        assert_eq!(ok.value, 7.0);
        assert_eq!(v.autopilot.takeoff_alt(), 7.0);
        match p.set(&mut v, "MIS_TAKEOFF_ALT", -3.0) {
            Err(ParamError::Refused(cur, _)) => assert_eq!(cur.value, 7.0),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            p.set(&mut v, "FLQR_MODE", f64::NAN),
            Err(ParamError::Refused(..))
        ));
        assert!(matches!(
            p.set(&mut v, "NOPE", 1.0),
            Err(ParamError::Unknown)
        ));
        let k_before = v.autopilot.alt.gains.k0;
        p.set(&mut v, "FLQR_Q_SCALE", 4.0).unwrap();
        assert!(v.autopilot.alt.gains.k0[0] > k_before[0]);
        p.set(&mut v, "SIM_MOT3_EFF", 0.5).unwrap();
        assert_eq!(v.world.effectiveness()[2], 0.5);
        p.set(&mut v, "FLQR_MODE", 0.0).unwrap();
        assert_eq!(v.autopilot.alt.opts.mode, ControllerMode::Lqr);
    }

    #[test]
    fn every_parameter_reads_back_what_was_set() {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut p = ParamState::new(&cfg, 1);
        for d in PARAMS {
            if matches!(d.name, "FLQR_RESET" | "MAV_SYS_ID") {
                continue;
            }
            // a value inside the range that is not the current one
            let cur = (d.get)(&p, &v);
            let mut want = if d.kind == ParamKind::Int {
                d.max
            } else {
                0.5 * (d.min + d.max)
            };
            if want == cur {
                want = d.min;
            }
            // enumerations whose numbers alias: pick the canonical ones
            let want = match d.name {
                "COM_LOW_BAT_ACT" => 2.0,
                "COM_OBL_RC_ACT" => 4.0,
                "MPC_YAW_MODE" => 4.0,
                "MPC_XY_CRUISE" => 4.0,
                "MIS_TAKEOFF_ALT" => 12.0,
                _ => want,
            };
            let got = p.set(&mut v, d.name, want);
            let got = got.unwrap_or_else(|e| panic!("{}: {e:?}", d.name));
            assert!(
                (got.value - want).abs() < 1e-9,
                "{}: set {want}, read {}",
                d.name,
                got.value
            );
        }
    }

    #[test]
    fn names_are_unique_and_ranges_ordered() {
        for (i, d) in PARAMS.iter().enumerate() {
            assert!(d.min <= d.max, "{}", d.name);
            assert!(
                d.name.len() <= 16,
                "{} is longer than MAVLink allows",
                d.name
            );
            assert!(
                PARAMS[..i].iter().all(|e| e.name != d.name),
                "{} twice",
                d.name
            );
        }
    }
}
