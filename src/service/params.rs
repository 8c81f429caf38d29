//! Vehicle parameters (protocol-free): names, types, ranges, and how each
//! reads from and writes to the live [`Vehicle`].

use crate::config::{Config, ControllerMode};
use crate::control::lqr::design_gains;
use crate::sim::vehicle::{Command, DataLinkLossAction, FenceAction, LowBatteryAction, Vehicle};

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

/// Definition of a parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    pub name: &'static str,
    pub kind: ParamKind,
    pub min: f64,
    pub max: f64,
    pub doc: &'static str,
}

/// All parameters, in index order.
pub const PARAMS: &[ParamDef] = &[
    ParamDef {
        name: "FLQR_MODE",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "altitude controller: 0 LQR, 1 fuzzy-LQR",
    },
    ParamDef {
        name: "FLQR_LEARN",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "EKF learning of the MFs on (1) or frozen (0)",
    },
    ParamDef {
        name: "FLQR_RESET",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "write 1 to restore the initial MFs",
    },
    ParamDef {
        name: "FLQR_PREFILT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "reference prefilter on/off",
    },
    ParamDef {
        name: "FLQR_OBSERVER",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "effectiveness observer on/off",
    },
    ParamDef {
        name: "FLQR_AWU",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "anti-windup on/off",
    },
    ParamDef {
        name: "FLQR_Q_SCALE",
        kind: ParamKind::Float,
        min: 0.01,
        max: 100.0,
        doc: "scale on Q (redesigns K0, Kmin, Kmax)",
    },
    ParamDef {
        name: "FLQR_R_SCALE",
        kind: ParamKind::Float,
        min: 0.01,
        max: 100.0,
        doc: "scale on R (redesigns K0, Kmin, Kmax)",
    },
    ParamDef {
        name: "MIS_TAKEOFF_ALT",
        kind: ParamKind::Float,
        min: 0.5,
        max: 10_000.0,
        doc: "default takeoff altitude [m]",
    },
    ParamDef {
        name: "MPC_LAND_SPEED",
        kind: ParamKind::Float,
        min: 0.1,
        max: 5.0,
        doc: "landing descent speed [m/s]",
    },
    ParamDef {
        name: "MPC_Z_VEL_MAX_UP",
        kind: ParamKind::Float,
        min: 0.2,
        max: 20.0,
        doc: "maximum climb rate [m/s]",
    },
    ParamDef {
        name: "MPC_Z_VEL_MAX_DN",
        kind: ParamKind::Float,
        min: 0.2,
        max: 10.0,
        doc: "maximum descent rate [m/s]",
    },
    ParamDef {
        name: "COM_DISARM_LAND",
        kind: ParamKind::Float,
        min: 0.0,
        max: 60.0,
        doc: "auto-disarm delay after touchdown [s]",
    },
    ParamDef {
        name: "MPC_XY_CRUISE",
        kind: ParamKind::Float,
        min: 0.5,
        max: 20.0,
        doc: "horizontal cruise speed of goto, missions and RTL [m/s]",
    },
    ParamDef {
        name: "MPC_XY_VEL_MAX",
        kind: ParamKind::Float,
        min: 0.5,
        max: 20.0,
        doc: "largest horizontal speed any mode may ask for [m/s]",
    },
    ParamDef {
        name: "MPC_ACC_HOR",
        kind: ParamKind::Float,
        min: 0.5,
        max: 15.0,
        doc: "horizontal acceleration [m/s^2]",
    },
    ParamDef {
        name: "MPC_TILTMAX_AIR",
        kind: ParamKind::Float,
        min: 5.0,
        max: 60.0,
        doc: "largest tilt in flight [deg]",
    },
    ParamDef {
        name: "NAV_ACC_RAD",
        kind: ParamKind::Float,
        min: 0.1,
        max: 200.0,
        doc: "waypoint acceptance radius [m]",
    },
    ParamDef {
        name: "RTL_RETURN_ALT",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10_000.0,
        doc: "altitude RTL climbs to before returning [m above home]",
    },
    ParamDef {
        name: "BAT1_CAPACITY",
        kind: ParamKind::Float,
        min: 1.0,
        max: 100_000.0,
        doc: "battery capacity [mAh] (4S LiPo model)",
    },
    ParamDef {
        name: "BAT_LOW_THR",
        kind: ParamKind::Float,
        min: 0.12,
        max: 0.5,
        doc: "low-battery warning at this remaining fraction",
    },
    ParamDef {
        name: "BAT_CRIT_THR",
        kind: ParamKind::Float,
        min: 0.05,
        max: 0.5,
        doc: "critical level: COM_LOW_BAT_ACT acts",
    },
    ParamDef {
        name: "BAT_EMERGEN_THR",
        kind: ParamKind::Float,
        min: 0.03,
        max: 0.5,
        doc: "emergency level: lands",
    },
    ParamDef {
        name: "COM_LOW_BAT_ACT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 3.0,
        doc: "0 warn, 2 land at critical, 3 return at critical and land at emergency (1 is taken as 3)",
    },
    ParamDef {
        name: "COM_DL_LOSS_T",
        kind: ParamKind::Int,
        min: 1.0,
        max: 300.0,
        doc: "ground-station silence that counts as a lost link [s]",
    },
    ParamDef {
        name: "NAV_DLL_ACT",
        kind: ParamKind::Int,
        min: 0.0,
        max: 3.0,
        doc: "on a lost link: 0 nothing (default), 1 hold, 2 return, 3 land",
    },
    ParamDef {
        name: "GF_MAX_HOR_DIST",
        kind: ParamKind::Float,
        min: 0.0,
        max: 100_000.0,
        doc: "geofence radius around home [m] (0: off)",
    },
    ParamDef {
        name: "GF_MAX_VER_DIST",
        kind: ParamKind::Float,
        min: 0.0,
        max: 10_000.0,
        doc: "geofence height above home [m] (0: off)",
    },
    ParamDef {
        name: "GF_ACTION",
        kind: ParamKind::Int,
        min: 0.0,
        max: 5.0,
        doc: "on a breach: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land",
    },
    ParamDef {
        name: "SIM_FAULT_FRAC",
        kind: ParamKind::Float,
        min: 0.01,
        max: 0.99,
        doc: "lost fraction for INJECT_FAILURE SLOW without param4",
    },
    ParamDef {
        name: "SIM_MOT1_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 1 effectiveness (1 healthy)",
    },
    ParamDef {
        name: "SIM_MOT2_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 2 effectiveness",
    },
    ParamDef {
        name: "SIM_MOT3_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 3 effectiveness",
    },
    ParamDef {
        name: "SIM_MOT4_EFF",
        kind: ParamKind::Float,
        min: 0.0,
        max: 1.0,
        doc: "motor 4 effectiveness",
    },
    ParamDef {
        name: "SYS_FAILURE_EN",
        kind: ParamKind::Int,
        min: 0.0,
        max: 1.0,
        doc: "failure injection (MAV_CMD_INJECT_FAILURE) enabled (1, the SITL default) or refused (0)",
    },
    ParamDef {
        name: "MAV_SYS_ID",
        kind: ParamKind::Int,
        min: 1.0,
        max: 255.0,
        doc: "system id (read-only while running)",
    },
];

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

    fn read(&self, v: &Vehicle, name: &str) -> f64 {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        match name {
            "FLQR_MODE" => b(v.alt.opts.mode == ControllerMode::FuzzyLqr),
            "FLQR_LEARN" => b(v.alt.opts.learning),
            "FLQR_RESET" => 0.0,
            "FLQR_PREFILT" => b(v.alt.opts.prefilter),
            "FLQR_OBSERVER" => b(v.alt.opts.observer),
            "FLQR_AWU" => b(v.alt.opts.anti_windup),
            "FLQR_Q_SCALE" => self.q_scale,
            "FLQR_R_SCALE" => self.r_scale,
            "MIS_TAKEOFF_ALT" => v.takeoff_alt(),
            "MPC_LAND_SPEED" => v.land_speed(),
            "MPC_Z_VEL_MAX_UP" => v.alt.refm.v_up,
            "MPC_Z_VEL_MAX_DN" => v.alt.refm.v_down,
            "COM_DISARM_LAND" => v.disarm_delay(),
            "MPC_XY_CRUISE" => v.pos_ctl.limits.cruise_m_s,
            "BAT1_CAPACITY" => v.battery.params.capacity_mah,
            "COM_DL_LOSS_T" => v.dl_loss_s,
            "GF_MAX_HOR_DIST" => v.fence.max_hor_m,
            "GF_MAX_VER_DIST" => v.fence.max_ver_m,
            "GF_ACTION" => match v.fence.action {
                FenceAction::None => 0.0,
                FenceAction::Warn => 1.0,
                FenceAction::Hold => 2.0,
                FenceAction::ReturnToLaunch => 3.0,
                FenceAction::Terminate => 4.0,
                FenceAction::Land => 5.0,
            },
            "NAV_DLL_ACT" => match v.dl_loss_action {
                DataLinkLossAction::Disabled => 0.0,
                DataLinkLossAction::Hold => 1.0,
                DataLinkLossAction::ReturnToLaunch => 2.0,
                DataLinkLossAction::Land => 3.0,
            },
            "BAT_LOW_THR" => v.battery.low_thr,
            "BAT_CRIT_THR" => v.battery.crit_thr,
            "BAT_EMERGEN_THR" => v.battery.emergency_thr,
            "COM_LOW_BAT_ACT" => match v.low_battery_action {
                LowBatteryAction::Warn => 0.0,
                LowBatteryAction::Land => 2.0,
                LowBatteryAction::ReturnThenLand => 3.0,
            },
            "MPC_XY_VEL_MAX" => v.pos_ctl.limits.max_speed_m_s,
            "MPC_ACC_HOR" => v.pos_ctl.limits.accel_m_s2,
            "MPC_TILTMAX_AIR" => v.nav.max_tilt.to_degrees(),
            "NAV_ACC_RAD" => v.nav.acceptance_radius_m,
            "RTL_RETURN_ALT" => v.nav.rtl_return_alt_m,
            "SIM_FAULT_FRAC" => self.fault_fraction,
            "SYS_FAILURE_EN" => b(self.failure_enabled),
            "SIM_MOT1_EFF" => v.plant.effectiveness[0],
            "SIM_MOT2_EFF" => v.plant.effectiveness[1],
            "SIM_MOT3_EFF" => v.plant.effectiveness[2],
            "SIM_MOT4_EFF" => v.plant.effectiveness[3],
            "MAV_SYS_ID" => self.system_id as f64,
            _ => f64::NAN,
        }
    }

    fn value(&self, v: &Vehicle, index: usize) -> ParamValue {
        let d = &PARAMS[index];
        ParamValue {
            name: d.name,
            index: index as u16,
            count: PARAMS.len() as u16,
            kind: d.kind,
            value: self.read(v, d.name),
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
        let value = if d.kind == ParamKind::Int {
            if value.fract() != 0.0 {
                return refuse(format!("{name}: {value} is not an integer"));
            }
            value
        } else {
            value
        };
        let max = if d.name == "MIS_TAKEOFF_ALT" {
            v.max_alt()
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
        let on = value >= 0.5;
        let mut opts = v.alt.opts;
        match name {
            "FLQR_MODE" => {
                let m = if on {
                    ControllerMode::FuzzyLqr
                } else {
                    ControllerMode::Lqr
                };
                let _ = v.apply(Command::SetController(m));
            }
            "FLQR_LEARN" => {
                let _ = v.apply(Command::SetLearning(on));
            }
            "FLQR_RESET" => {
                if on {
                    let _ = v.apply(Command::ResetLearning);
                }
            }
            "FLQR_PREFILT" => {
                opts.prefilter = on;
                v.alt.opts = opts;
            }
            "FLQR_OBSERVER" => {
                opts.observer = on;
                v.alt.opts = opts;
            }
            "FLQR_AWU" => {
                opts.anti_windup = on;
                v.alt.opts = opts;
            }
            "FLQR_Q_SCALE" | "FLQR_R_SCALE" => {
                let (qs, rs) = if name == "FLQR_Q_SCALE" {
                    (value, self.r_scale)
                } else {
                    (self.q_scale, value)
                };
                let l = &self.cfg.lqr;
                let q = l.q_diag.map(|x| x * qs);
                match design_gains(
                    l.design_mass_kg,
                    self.cfg.plant.motor_bandwidth_rad_s,
                    q,
                    l.r * rs,
                    l.kmin_q_scale,
                    l.kmax_q_scale,
                ) {
                    Ok(g) => {
                        v.alt.set_gains(g);
                        self.q_scale = qs;
                        self.r_scale = rs;
                    }
                    Err(e) => return refuse(format!("{name}: LQR design failed: {e}")),
                }
            }
            "MIS_TAKEOFF_ALT" => v.set_takeoff_alt(value),
            "MPC_LAND_SPEED" => v.set_land_speed(value),
            "MPC_Z_VEL_MAX_UP" => v.alt.refm.v_up = value,
            "MPC_Z_VEL_MAX_DN" => v.alt.refm.v_down = value,
            "COM_DISARM_LAND" => v.set_disarm_delay(value),
            "MPC_XY_CRUISE" => {
                if value > v.pos_ctl.limits.max_speed_m_s {
                    return refuse(format!("{name}: {value} above MPC_XY_VEL_MAX"));
                }
                v.pos_ctl.limits.cruise_m_s = value
            }
            "MPC_XY_VEL_MAX" => {
                if value < v.pos_ctl.limits.cruise_m_s {
                    return refuse(format!("{name}: {value} below MPC_XY_CRUISE"));
                }
                v.pos_ctl.limits.max_speed_m_s = value
            }
            "MPC_ACC_HOR" => v.pos_ctl.limits.accel_m_s2 = value,
            "BAT1_CAPACITY" => v.battery.params.capacity_mah = value,
            "COM_DL_LOSS_T" => v.dl_loss_s = value,
            "GF_MAX_HOR_DIST" => v.fence.max_hor_m = value,
            "GF_MAX_VER_DIST" => v.fence.max_ver_m = value,
            "GF_ACTION" => {
                v.fence.action = match value as i32 {
                    0 => FenceAction::None,
                    1 => FenceAction::Warn,
                    3 => FenceAction::ReturnToLaunch,
                    4 => FenceAction::Terminate,
                    5 => FenceAction::Land,
                    _ => FenceAction::Hold,
                }
            }
            "NAV_DLL_ACT" => {
                v.dl_loss_action = match value as i32 {
                    1 => DataLinkLossAction::Hold,
                    2 => DataLinkLossAction::ReturnToLaunch,
                    3 => DataLinkLossAction::Land,
                    _ => DataLinkLossAction::Disabled,
                }
            }
            "BAT_LOW_THR" => v.battery.low_thr = value,
            "BAT_CRIT_THR" => v.battery.crit_thr = value,
            "BAT_EMERGEN_THR" => v.battery.emergency_thr = value,
            "COM_LOW_BAT_ACT" => {
                v.low_battery_action = match value as i32 {
                    0 => LowBatteryAction::Warn,
                    2 => LowBatteryAction::Land,
                    _ => LowBatteryAction::ReturnThenLand,
                }
            }
            "MPC_TILTMAX_AIR" => v.nav.max_tilt = value.to_radians(),
            "NAV_ACC_RAD" => v.nav.acceptance_radius_m = value,
            "RTL_RETURN_ALT" => v.nav.rtl_return_alt_m = value,
            "SIM_FAULT_FRAC" => self.fault_fraction = value,
            "SYS_FAILURE_EN" => self.failure_enabled = on,
            "SIM_MOT1_EFF" | "SIM_MOT2_EFF" | "SIM_MOT3_EFF" | "SIM_MOT4_EFF" => {
                let motor = name.as_bytes()[7] - b'0';
                if let Err(e) = v.apply(Command::SetEffectiveness {
                    motor,
                    effectiveness: value,
                }) {
                    return refuse(format!("{name}: {e:?}"));
                }
            }
            "MAV_SYS_ID" => {
                if value as u8 != self.system_id {
                    return refuse("MAV_SYS_ID is read-only while running".into());
                }
            }
            _ => return Err(ParamError::Unknown),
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
        assert_eq!(v.takeoff_alt(), 7.0);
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
        let k_before = v.alt.gains.k0;
        p.set(&mut v, "FLQR_Q_SCALE", 4.0).unwrap();
        assert!(v.alt.gains.k0[0] > k_before[0]);
        p.set(&mut v, "SIM_MOT3_EFF", 0.5).unwrap();
        assert_eq!(v.plant.effectiveness[2], 0.5);
        p.set(&mut v, "FLQR_MODE", 0.0).unwrap();
        assert_eq!(v.alt.opts.mode, ControllerMode::Lqr);
    }
}
