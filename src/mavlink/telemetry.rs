//! Telemetry streams: each outgoing message encoded from a snapshot, the
//! default stream rates, STATUSTEXT chunking.
#![allow(deprecated)]

use super::{geo::*, modes::*};
use crate::sim::vehicle::{FlightMode, LandedState, Severity, Snapshot};
use mavlink::dialects::common::*;
use mavlink::MessageData;

/// Streamed messages and their default rates [Hz] (0 = only on request).
pub const STREAMS: &[(u32, f64)] = &[
    (HEARTBEAT_DATA::ID, 1.0),
    (SYSTEM_TIME_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 1.0),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (ATTITUDE_DATA::ID, 20.0),
    (ATTITUDE_QUATERNION_DATA::ID, 10.0),
    (GLOBAL_POSITION_INT_DATA::ID, 10.0),
    (LOCAL_POSITION_NED_DATA::ID, 10.0),
    (ALTITUDE_DATA::ID, 10.0),
    (VFR_HUD_DATA::ID, 4.0),
    (GPS_RAW_INT_DATA::ID, 2.0),
    (BATTERY_STATUS_DATA::ID, 0.5),
    (SERVO_OUTPUT_RAW_DATA::ID, 10.0),
    (ACTUATOR_OUTPUT_STATUS_DATA::ID, 0.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (ORBIT_EXECUTION_STATUS_DATA::ID, 2.0),
    (MISSION_CURRENT_DATA::ID, 1.0),
    (NAMED_VALUE_FLOAT_DATA::ID, 10.0),
    (HIGHRES_IMU_DATA::ID, 10.0),
    (SCALED_IMU_DATA::ID, 2.0),
    (SCALED_PRESSURE_DATA::ID, 2.0),
    (ESTIMATOR_STATUS_DATA::ID, 1.0),
    (WIND_COV_DATA::ID, 1.0),
    (VIBRATION_DATA::ID, 0.5),
    (ODOMETRY_DATA::ID, 0.0),
    (HIL_STATE_QUATERNION_DATA::ID, 0.0),
    (DEBUG_FLOAT_ARRAY_DATA::ID, 0.0),
    (AUTOPILOT_VERSION_DATA::ID, 0.0),
    (PROTOCOL_VERSION_DATA::ID, 0.0),
];

pub(crate) fn ms(s: &Snapshot) -> u32 {
    (s.time_s * 1000.0) as u32
}
pub(crate) fn us(s: &Snapshot) -> u64 {
    (s.time_s * 1e6) as u64
}

/// Plant attitude (FLU body, z-up world) -> MAVLink FRD roll, pitch, yaw.
pub fn frd_attitude(s: &Snapshot) -> ([f32; 3], [f32; 3]) {
    let yaw = crate::model::wrap_pi(-s.att[2]);
    (
        [s.att[0] as f32, -s.att[1] as f32, yaw as f32],
        [s.rate[0] as f32, -s.rate[1] as f32, -s.rate[2] as f32],
    )
}

/// The standard atmosphere at `alt_m` AMSL: pressure [hPa], temperature [deg C].
pub(crate) fn pressure(alt_m: f64) -> (f64, f64) {
    let p = 1013.25 * (1.0 - 2.25577e-5 * alt_m).max(0.0).powf(5.25588);
    (p, 15.0 - 0.0065 * alt_m)
}

/// The attitude as an FRD/NED quaternion (w, x, y, z).
pub(crate) fn quat_frd(att: [f64; 3]) -> [f32; 4] {
    let (r, p, y) = (att[0], -att[1], crate::model::wrap_pi(-att[2]));
    let (sr, cr) = (0.5 * r).sin_cos();
    let (sp, cp) = (0.5 * p).sin_cos();
    let (sy, cy) = (0.5 * y).sin_cos();
    [
        (cr * cp * cy + sr * sp * sy) as f32,
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
    ]
}

pub(crate) fn heading_cdeg(s: &Snapshot) -> u16 {
    let y = frd_attitude(s).0[2] as f64;
    (y.to_degrees().rem_euclid(360.0) * 100.0) as u16 % 36000
}

/// Sensor bits reported present/enabled/healthy in SYS_STATUS.
pub(crate) fn sensors() -> MavSysStatusSensor {
    MavSysStatusSensor::from_bits_truncate(
        1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | 2_097_152,
    )
}

/// PX4 version of this software in AUTOPILOT_VERSION (major.minor.patch, release).
pub(crate) fn sw_version() -> u32 {
    let v: Vec<u32> = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|x| x.parse().unwrap_or(0))
        .collect();
    (v.first().copied().unwrap_or(0) << 24)
        | (v.get(1).copied().unwrap_or(0) << 16)
        | (v.get(2).copied().unwrap_or(0) << 8)
        | 255
}

pub(crate) fn name10(s: &str) -> mavlink::types::CharArray<10> {
    s.into()
}

/// How the vehicle presents itself on the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Identity {
    pub sysid: u8,
    /// the HEARTBEAT's autopilot field: PX4 (pymavlink, MAVProxy and
    /// QGroundControl then use PX4's mode names and parameter encoding) or
    /// GENERIC
    pub autopilot: MavAutopilot,
}

/// Builds one telemetry message (or several for NAMED_VALUE_FLOAT).
pub fn telemetry(id: u32, s: &Snapshot, home: &Home, ident: &Identity) -> Vec<MavMessage> {
    let sysid = ident.sysid;
    let (att, rates) = frd_attitude(s);
    let (lat, lon, amsl) = home.to_global(s.pos);
    let vn = s.vel[0];
    let ve = -s.vel[1];
    let vd = -s.vel[2];
    let one = |m: MavMessage| vec![m];
    match id {
        HEARTBEAT_DATA::ID => {
            let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
            if matches!(
                s.mode,
                FlightMode::Hold
                    | FlightMode::Takeoff
                    | FlightMode::Land
                    | FlightMode::Rtl
                    | FlightMode::Mission
                    | FlightMode::FollowTarget
            ) {
                base |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
            if s.mode == FlightMode::Offboard {
                base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
            if s.armed {
                base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
            }
            let faulted = s.effectiveness.iter().any(|e| *e < 1.0);
            let status = if s.crashed.is_some() {
                MavState::MAV_STATE_EMERGENCY
            } else if !s.armed {
                MavState::MAV_STATE_STANDBY
            } else if faulted && s.landed != LandedState::OnGround {
                MavState::MAV_STATE_CRITICAL
            } else {
                MavState::MAV_STATE_ACTIVE
            };
            one(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: custom_mode(s.mode),
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: ident.autopilot,
                base_mode: base,
                system_status: status,
                mavlink_version: 3,
            }))
        }
        SYS_STATUS_DATA::ID => {
            // geofence reported healthy (there is none to breach): MAVProxy
            // otherwise announces "fence breach"
            let mut health = sensors() | MavSysStatusSensor::from_bits_truncate(0x10_0000);
            // bit 28: pre-arm checks pass
            let mut present = sensors();
            present |= MavSysStatusSensor::from_bits_truncate(0x1000_0000);
            // pre-arm checks pass once the vehicle is flyable and its
            // estimator has aligned (arming waits for both)
            if s.flyable && s.estimate.attitude_aligned {
                health |= MavSysStatusSensor::from_bits_truncate(0x1000_0000);
            }
            if !s.flyable {
                health.remove(MavSysStatusSensor::from_bits_truncate(32768));
            }
            // the estimator's health: GPS (32) with the position (as PX4,
            // only once the estimator uses it: after its alignment), the
            // barometer (8) with the height
            if !(s.estimate.position_valid && s.estimate.attitude_aligned) {
                health.remove(MavSysStatusSensor::from_bits_truncate(32));
            }
            if !s.estimate.height_valid {
                health.remove(MavSysStatusSensor::from_bits_truncate(8));
            }
            if !s.estimate.accel_valid || s.sensors.imu_lost[1] {
                health.remove(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL);
            }
            // a lost IMU sensor: unhealthy, and arming is refused
            if s.sensors.imu_lost[0] {
                health.remove(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO);
            }
            if s.sensors.imu_lost.contains(&true) {
                health.remove(MavSysStatusSensor::from_bits_truncate(0x1000_0000));
            }
            one(MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: health,
                load: 100,
                voltage_battery: (s.battery.voltage * 1000.0).round().clamp(0.0, 65_534.0) as u16,
                current_battery: (s.battery.current * 100.0).round().clamp(0.0, 32_767.0) as i16,
                battery_remaining: (s.battery.remaining * 100.0).round() as i8,
                ..Default::default()
            }))
        }
        EXTENDED_SYS_STATE_DATA::ID => {
            one(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: match s.landed {
                    LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                    LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                    LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
                },
            }))
        }
        ATTITUDE_DATA::ID => one(MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms(s),
            roll: att[0],
            pitch: att[1],
            yaw: att[2],
            rollspeed: rates[0],
            pitchspeed: rates[1],
            yawspeed: rates[2],
        })),
        ATTITUDE_QUATERNION_DATA::ID => {
            let q = quat_frd(s.att);
            one(MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: ms(s),
                q1: q[0],
                q2: q[1],
                q3: q[2],
                q4: q[3],
                rollspeed: rates[0],
                pitchspeed: rates[1],
                yawspeed: rates[2],
                ..Default::default()
            }))
        }
        GLOBAL_POSITION_INT_DATA::ID => {
            one(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms(s),
                lat: (lat * 1e7).round() as i32,
                lon: (lon * 1e7).round() as i32,
                alt: (amsl * 1000.0).round() as i32,
                relative_alt: (s.pos[2] * 1000.0).round() as i32,
                vx: (vn * 100.0).round() as i16,
                vy: (ve * 100.0).round() as i16,
                vz: (vd * 100.0).round() as i16,
                hdg: heading_cdeg(s),
            }))
        }
        LOCAL_POSITION_NED_DATA::ID => {
            one(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms(s),
                x: s.pos[0] as f32,
                y: -s.pos[1] as f32,
                z: -s.pos[2] as f32,
                vx: vn as f32,
                vy: ve as f32,
                vz: vd as f32,
            }))
        }
        ALTITUDE_DATA::ID => one(MavMessage::ALTITUDE(ALTITUDE_DATA {
            time_usec: us(s),
            altitude_monotonic: amsl as f32,
            altitude_amsl: amsl as f32,
            altitude_local: s.pos[2] as f32,
            altitude_relative: s.pos[2] as f32,
            altitude_terrain: s.pos[2] as f32,
            bottom_clearance: s.pos[2] as f32,
        })),
        VFR_HUD_DATA::ID => {
            let thr = s.pwm.iter().sum::<f64>() / 4.0;
            one(MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: 0.0,
                groundspeed: (vn.hypot(ve)) as f32,
                alt: amsl as f32,
                climb: s.vel[2] as f32,
                heading: (heading_cdeg(s) / 100) as i16,
                throttle: (thr * 100.0).round().clamp(0.0, 100.0) as u16,
            }))
        }
        GPS_RAW_INT_DATA::ID => {
            // the receiver's latest fix, with its noise and accuracy
            let g = s.sensors.gps_last;
            let (glat, glon, galt) = home.to_global(g.pos);
            let (gn, ge) = (g.vel[0], -g.vel[1]);
            let fix = if g.fix_type >= 3 {
                GpsFixType::GPS_FIX_TYPE_3D_FIX
            } else {
                GpsFixType::GPS_FIX_TYPE_NO_FIX
            };
            let cog = if gn.hypot(ge) > 0.2 {
                (ge.atan2(gn).to_degrees().rem_euclid(360.0) * 100.0) as u16
            } else {
                u16::MAX
            };
            one(MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: us(s),
                lat: (glat * 1e7).round() as i32,
                lon: (glon * 1e7).round() as i32,
                alt: (galt * 1000.0).round() as i32,
                eph: (g.eph * 100.0).round().clamp(0.0, 65_534.0) as u16,
                epv: (g.epv * 100.0).round().clamp(0.0, 65_534.0) as u16,
                vel: (gn.hypot(ge) * 100.0) as u16,
                cog,
                fix_type: fix,
                satellites_visible: g.satellites,
                // accuracies (MAVLink 2 extensions): 1-sigma, mm and mm/s
                h_acc: (g.eph / 1.5 * 1000.0) as u32,
                v_acc: (g.epv / 1.5 * 1000.0) as u32,
                vel_acc: 50,
                // a simulated receiver without a geoid model: the
                // ellipsoid height is the MSL one (as PX4's simulated GPS)
                alt_ellipsoid: (galt * 1000.0).round() as i32,
                ..Default::default()
            }))
        }
        // no IMU data, no IMU messages (PX4's streams read vehicle_imu and
        // the sensor topics, which stop)
        HIGHRES_IMU_DATA::ID | SCALED_IMU_DATA::ID if s.sensors.imu_lost.contains(&true) => {
            Vec::new()
        }
        HIGHRES_IMU_DATA::ID => {
            let m = &s.sensors;
            let (p, t) = pressure(home.alt_m + m.baro_last());
            one(MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: us(s),
                xacc: m.accel[0] as f32,
                yacc: -m.accel[1] as f32,
                zacc: -m.accel[2] as f32,
                xgyro: m.gyro[0] as f32,
                ygyro: -m.gyro[1] as f32,
                zgyro: -m.gyro[2] as f32,
                xmag: m.mag[0] as f32,
                ymag: -m.mag[1] as f32,
                zmag: -m.mag[2] as f32,
                abs_pressure: p as f32,
                diff_pressure: 0.0,
                pressure_alt: (home.alt_m + m.baro_last()) as f32,
                temperature: t as f32,
                fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0x1fff),
                id: 0,
            }))
        }
        SCALED_IMU_DATA::ID => {
            let m = &s.sensors;
            let mg = |a: f64| (a / 9.80665 * 1000.0).round().clamp(-32_767.0, 32_767.0) as i16;
            let mr = |w: f64| (w * 1000.0).round().clamp(-32_767.0, 32_767.0) as i16;
            let mgs = |b: f64| (b * 1000.0).round().clamp(-32_767.0, 32_767.0) as i16;
            one(MavMessage::SCALED_IMU(SCALED_IMU_DATA {
                time_boot_ms: ms(s),
                xacc: mg(m.accel[0]),
                yacc: mg(-m.accel[1]),
                zacc: mg(-m.accel[2]),
                xgyro: mr(m.gyro[0]),
                ygyro: mr(-m.gyro[1]),
                zgyro: mr(-m.gyro[2]),
                xmag: mgs(m.mag[0]),
                ymag: mgs(-m.mag[1]),
                zmag: mgs(-m.mag[2]),
                temperature: 2500,
            }))
        }
        SCALED_PRESSURE_DATA::ID => {
            let (p, t) = pressure(home.alt_m + s.sensors.baro_last());
            one(MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
                time_boot_ms: ms(s),
                press_abs: p as f32,
                press_diff: 0.0,
                temperature: (t * 100.0).round() as i16,
                temperature_press_diff: 0,
            }))
        }
        ESTIMATOR_STATUS_DATA::ID => {
            let e = &s.estimate;
            let mut flags = EstimatorStatusFlags::ESTIMATOR_ATTITUDE;
            if e.position_valid {
                flags |= EstimatorStatusFlags::ESTIMATOR_VELOCITY_HORIZ
                    | EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_REL
                    | EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_ABS
                    | EstimatorStatusFlags::ESTIMATOR_PRED_POS_HORIZ_REL
                    | EstimatorStatusFlags::ESTIMATOR_PRED_POS_HORIZ_ABS;
            } else {
                flags |= EstimatorStatusFlags::ESTIMATOR_GPS_GLITCH;
            }
            if e.height_valid {
                flags |= EstimatorStatusFlags::ESTIMATOR_VELOCITY_VERT
                    | EstimatorStatusFlags::ESTIMATOR_POS_VERT_ABS;
            }
            if e.height_agl.is_some() {
                flags |= EstimatorStatusFlags::ESTIMATOR_POS_VERT_AGL;
            }
            let sd = |v: f64| v.max(0.0).sqrt() as f32;
            one(MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
                time_usec: us(s),
                vel_ratio: 0.0,
                pos_horiz_ratio: 0.0,
                pos_vert_ratio: 0.0,
                mag_ratio: 0.0,
                hagl_ratio: 0.0,
                tas_ratio: 0.0,
                pos_horiz_accuracy: sd(e.pos_var[0].max(e.pos_var[1])),
                pos_vert_accuracy: sd(e.pos_var[2]),
                flags,
            }))
        }
        WIND_COV_DATA::ID => {
            // the simulated air (the estimator does not estimate wind)
            let w = s.truth.wind;
            one(MavMessage::WIND_COV(WIND_COV_DATA {
                time_usec: us(s),
                wind_x: w[0] as f32,
                wind_y: -w[1] as f32,
                wind_z: -w[2] as f32,
                var_horiz: 0.0,
                var_vert: 0.0,
                wind_alt: amsl as f32,
                horiz_accuracy: 0.0,
                vert_accuracy: 0.0,
            }))
        }
        VIBRATION_DATA::ID => {
            let v = s.vibration;
            let c = s.sensors.accel_clipping;
            one(MavMessage::VIBRATION(VIBRATION_DATA {
                time_usec: us(s),
                vibration_x: v[0] as f32,
                vibration_y: v[1] as f32,
                vibration_z: v[2] as f32,
                clipping_0: c[0],
                clipping_1: c[1],
                clipping_2: c[2],
            }))
        }
        ODOMETRY_DATA::ID => {
            let q = quat_frd(s.att);
            one(MavMessage::ODOMETRY(ODOMETRY_DATA {
                time_usec: us(s),
                x: s.pos[0] as f32,
                y: -s.pos[1] as f32,
                z: -s.pos[2] as f32,
                q,
                vx: vn as f32,
                vy: ve as f32,
                vz: vd as f32,
                rollspeed: rates[0],
                pitchspeed: rates[1],
                yawspeed: rates[2],
                pose_covariance: [f32::NAN; 21],
                velocity_covariance: [f32::NAN; 21],
                frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
                child_frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            }))
        }
        HIL_STATE_QUATERNION_DATA::ID => {
            // ground truth, for scoring the estimator
            let t = &s.truth.state;
            let (tlat, tlon, talt) = home.to_global(t.pos);
            one(MavMessage::HIL_STATE_QUATERNION(
                HIL_STATE_QUATERNION_DATA {
                    time_usec: us(s),
                    attitude_quaternion: quat_frd(t.att),
                    rollspeed: t.rate[0] as f32,
                    pitchspeed: -t.rate[1] as f32,
                    yawspeed: -t.rate[2] as f32,
                    lat: (tlat * 1e7).round() as i32,
                    lon: (tlon * 1e7).round() as i32,
                    alt: (talt * 1000.0).round() as i32,
                    vx: (t.vel[0] * 100.0) as i16,
                    vy: (-t.vel[1] * 100.0) as i16,
                    vz: (-t.vel[2] * 100.0) as i16,
                    ind_airspeed: 0,
                    true_airspeed: 0,
                    xacc: 0,
                    yacc: 0,
                    zacc: 0,
                },
            ))
        }
        BATTERY_STATUS_DATA::ID => {
            let b = &s.battery;
            let mut v = [u16::MAX; 10];
            let cell = b.voltage / b.cells.max(1) as f64;
            for c in v.iter_mut().take((b.cells as usize).min(10)) {
                *c = (cell * 1000.0).round().clamp(0.0, 65_534.0) as u16;
            }
            use crate::autopilot::BatteryLevel;
            one(MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: b.consumed_mah.round() as i32,
                energy_consumed: (b.consumed_j / 100.0).round() as i32,
                temperature: i16::MAX,
                voltages: v,
                current_battery: (b.current * 100.0).round().clamp(0.0, 32_767.0) as i16,
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining: (b.remaining * 100.0).round() as i8,
                time_remaining: b.time_remaining_s.map(|t| t.round() as i32).unwrap_or(0),
                charge_state: match b.level {
                    BatteryLevel::Ok => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                    BatteryLevel::Low => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
                    BatteryLevel::Critical => {
                        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL
                    }
                    BatteryLevel::Emergency => {
                        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY
                    }
                },
                ..Default::default()
            }))
        }
        SERVO_OUTPUT_RAW_DATA::ID => {
            // PX4's SERVO_OUTPUT_RAW_0: its actuator_outputs (PWM_MAIN, 900
            // us disarmed)
            let o = s.outputs_us.map(|u| u.round() as u16);
            one(MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
                time_usec: us(s) as u32,
                port: 0,
                servo1_raw: o[0],
                servo2_raw: o[1],
                servo3_raw: o[2],
                servo4_raw: o[3],
                servo5_raw: o[4],
                servo6_raw: o[5],
                servo7_raw: o[6],
                servo8_raw: o[7],
                servo9_raw: o[8],
                servo10_raw: o[9],
                servo11_raw: o[10],
                servo12_raw: o[11],
                servo13_raw: o[12],
                servo14_raw: o[13],
                servo15_raw: o[14],
                servo16_raw: o[15],
            }))
        }
        ACTUATOR_OUTPUT_STATUS_DATA::ID => {
            // PX4 sends its actuator_outputs: the output values (PWM [us]
            // on a PWM output), and in `active` the number of outputs (16
            // in SITL's PWM_MAIN group), not the bitmask the spec defines
            let mut actuator = [0.0f32; 32];
            actuator[..16].copy_from_slice(&s.outputs_us);
            one(MavMessage::ACTUATOR_OUTPUT_STATUS(
                ACTUATOR_OUTPUT_STATUS_DATA {
                    time_usec: us(s),
                    active: 16,
                    actuator,
                },
            ))
        }
        // PX4's stream (mavlink/streams/ORBIT_EXECUTION_STATUS.hpp): while
        // the orbit task runs, the centre in degrees x 1e7, the radius signed
        // by the direction (positive clockwise), the setpoint's AMSL altitude
        ORBIT_EXECUTION_STATUS_DATA::ID => match s.orbit {
            Some(o) => {
                let (clat, clon, _) = home.to_global([o.center[0], o.center[1], 0.0]);
                let (_, _, z) = home.to_global([o.center[0], o.center[1], s.setpoint_z]);
                one(MavMessage::ORBIT_EXECUTION_STATUS(
                    ORBIT_EXECUTION_STATUS_DATA {
                        time_usec: us(s),
                        radius: o.radius as f32,
                        x: (clat * 1e7).round() as i32,
                        y: (clon * 1e7).round() as i32,
                        z: z as f32,
                        frame: MavFrame::MAV_FRAME_GLOBAL,
                    },
                ))
            }
            None => Vec::new(),
        },
        HOME_POSITION_DATA::ID => {
            let (lat, lon, alt) = home.to_global([s.home_xy[0], s.home_xy[1], 0.0]);
            let ned = [s.home_xy[0] as f32, -s.home_xy[1] as f32, 0.0];
            one(MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: (lat * 1e7).round() as i32,
                longitude: (lon * 1e7).round() as i32,
                altitude: (alt * 1000.0).round() as i32,
                x: ned[0],
                y: ned[1],
                z: ned[2],
                q: [1.0, 0.0, 0.0, 0.0],
                time_usec: us(s),
                ..Default::default()
            }))
        }
        NAMED_VALUE_FLOAT_DATA::ID => {
            let a = &s.alt;
            let vals: [(&str, f64); 10] = [
                ("T", a.t),
                ("e", a.e),
                ("e_dot", a.e_dot),
                ("K1", a.k[0]),
                ("K2", a.k[1]),
                ("K3", a.k[2]),
                ("K4", a.k[3]),
                ("z_m", a.z_m),
                ("eff_hat", a.eff_hat),
                ("ekf_eps", a.eps),
            ];
            vals.iter()
                .map(|(n, v)| {
                    MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                        time_boot_ms: ms(s),
                        value: *v as f32,
                        name: name10(n),
                    })
                })
                .collect()
        }
        DEBUG_FLOAT_ARRAY_DATA::ID => {
            let mut data = [0f32; 58];
            for (d, t) in data.iter_mut().zip(s.theta.iter()) {
                *d = *t as f32;
            }
            one(MavMessage::DEBUG_FLOAT_ARRAY(DEBUG_FLOAT_ARRAY_DATA {
                time_usec: us(s),
                array_id: 1,
                name: name10("mf_theta"),
                data,
            }))
        }
        AUTOPILOT_VERSION_DATA::ID => one(MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
            uid: 0x464c_5152_0000_0000 | sysid as u64,
            flight_sw_version: sw_version(),
            ..Default::default()
        })),
        MISSION_CURRENT_DATA::ID => {
            use crate::autopilot::mission::MissionState as S;
            one(MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
                seq: s.mission_seq,
                total: s.mission.len() as u16,
                mission_state: match s.mission_state {
                    S::NoMission => MissionState::MISSION_STATE_NO_MISSION,
                    S::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
                    S::Active => MissionState::MISSION_STATE_ACTIVE,
                    S::Paused => MissionState::MISSION_STATE_PAUSED,
                    S::Complete => MissionState::MISSION_STATE_COMPLETE,
                },
                mission_mode: u8::from(s.mode == FlightMode::Mission),
                ..Default::default()
            }))
        }
        PROTOCOL_VERSION_DATA::ID => one(MavMessage::PROTOCOL_VERSION(PROTOCOL_VERSION_DATA {
            version: 200,
            min_version: 100,
            max_version: 200,
            ..Default::default()
        })),
        _ => Vec::new(),
    }
}

/// SYSTEM_TIME: host Unix time and simulated time since boot.
pub fn system_time(s: &Snapshot, unix_us: u64) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: unix_us,
        time_boot_ms: ms(s),
    })
}

/// STATUSTEXT for an event; texts over 50 bytes go out in chunks sharing
/// a non-zero id (MAVLink 2 chunking).
pub fn statustext(sev: Severity, text: &str) -> Vec<MavMessage> {
    use std::sync::atomic::{AtomicU16, Ordering};
    static NEXT_ID: AtomicU16 = AtomicU16::new(1);
    let severity = match sev {
        Severity::Critical => MavSeverity::MAV_SEVERITY_CRITICAL,
        Severity::Warning => MavSeverity::MAV_SEVERITY_WARNING,
        Severity::Notice => MavSeverity::MAV_SEVERITY_NOTICE,
        Severity::Info => MavSeverity::MAV_SEVERITY_INFO,
    };
    let t = text.as_bytes();
    let chunks: Vec<&[u8]> = if t.is_empty() {
        vec![t]
    } else {
        t.chunks(50).collect()
    };
    let id = if chunks.len() > 1 {
        NEXT_ID.fetch_add(1, Ordering::Relaxed).max(1)
    } else {
        0
    };
    chunks
        .iter()
        .enumerate()
        .map(|(i, ch)| {
            let mut bytes = [0u8; 50];
            bytes[..ch.len()].copy_from_slice(ch);
            MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: bytes.into(),
                id,
                chunk_seq: i as u8,
            })
        })
        .collect()
}
