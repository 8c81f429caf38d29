//! What a log records: PX4's topics, with PX4's names and fields where the
//! quantity exists here (NED, FRD, PX4's units), and this project's own:
//! the fuzzy-LQR's T, e, e_dot, gain row, the EKF's innovation and cost,
//! the learned membership functions, the motors' effectiveness, and the
//! world's ground truth (PX4 SITL's `*_groundtruth` topics).

use super::format::{Rec, Topic};
use crate::mavlink::geo::Home;
use crate::sim::vehicle::{FlightMode, LandedState, Snapshot};

/// Every topic, in subscription (msg id) order.
pub const TOPICS: &[Topic] = &[
    Topic {
        name: "vehicle_local_position",
        fields: LOCAL_POSITION,
    },
    Topic {
        name: "vehicle_attitude",
        fields: ATTITUDE,
    },
    Topic {
        name: "vehicle_status",
        fields: &[
            ("uint64_t", "timestamp"),
            ("uint64_t", "armed_time"),
            ("uint64_t", "takeoff_time"),
            ("uint8_t", "arming_state"),
            ("uint8_t", "nav_state"),
            ("uint8_t", "vehicle_type"),
            ("bool", "failsafe"),
            ("bool", "failsafe_and_user_took_over"),
            ("bool", "is_vtol"),
            ("bool", "is_vtol_tailsitter"),
            ("bool", "in_transition_mode"),
        ],
    },
    Topic {
        name: "actuator_outputs",
        fields: &[
            ("uint64_t", "timestamp"),
            ("float[16]", "output"),
            ("uint8_t", "noutputs"),
            ("uint8_t[7]", "_padding0"),
        ],
    },
    Topic {
        name: "sensor_combined",
        fields: &[
            ("uint64_t", "timestamp"),
            ("float[3]", "gyro_rad"),
            ("uint32_t", "gyro_integral_dt"),
            ("int32_t", "accelerometer_timestamp_relative"),
            ("float[3]", "accelerometer_m_s2"),
            ("uint32_t", "accelerometer_integral_dt"),
            ("uint8_t", "accelerometer_clipping"),
            ("uint8_t", "gyro_clipping"),
            ("uint8_t", "accel_calibration_count"),
            ("uint8_t", "gyro_calibration_count"),
        ],
    },
    Topic {
        name: "vehicle_gps_position",
        fields: &[
            ("uint64_t", "timestamp"),
            ("uint64_t", "timestamp_sample"),
            ("double", "latitude_deg"),
            ("double", "longitude_deg"),
            ("double", "altitude_msl_m"),
            ("double", "altitude_ellipsoid_m"),
            ("uint64_t", "time_utc_usec"),
            ("uint32_t", "device_id"),
            ("float", "s_variance_m_s"),
            ("float", "eph"),
            ("float", "epv"),
            ("float", "hdop"),
            ("float", "vdop"),
            ("float", "vel_m_s"),
            ("float", "vel_n_m_s"),
            ("float", "vel_e_m_s"),
            ("float", "vel_d_m_s"),
            ("float", "cog_rad"),
            ("uint8_t", "fix_type"),
            ("uint8_t", "satellites_used"),
            ("bool", "vel_ned_valid"),
            ("uint8_t[1]", "_padding0"),
        ],
    },
    Topic {
        name: "battery_status",
        fields: &[
            ("uint64_t", "timestamp"),
            ("float", "voltage_v"),
            ("float", "current_a"),
            ("float", "current_average_a"),
            ("float", "discharged_mah"),
            ("float", "remaining"),
            ("float", "time_remaining_s"),
            ("float", "temperature"),
            ("uint8_t", "id"),
            ("bool", "connected"),
            ("uint8_t", "cell_count"),
            ("uint8_t", "warning"),
        ],
    },
    Topic {
        name: "estimator_status",
        fields: &[
            ("uint64_t", "timestamp"),
            ("uint64_t", "timestamp_sample"),
            ("float", "pos_horiz_accuracy"),
            ("float", "pos_vert_accuracy"),
            ("float", "vel_horiz_accuracy"),
            ("float", "vel_vert_accuracy"),
            ("float", "time_slip"),
            ("uint8_t", "health_flags"),
            ("uint8_t", "timeout_flags"),
            ("uint8_t[2]", "_padding0"),
        ],
    },
    Topic {
        name: "vehicle_land_detected",
        fields: &[
            ("uint64_t", "timestamp"),
            ("bool", "freefall"),
            ("bool", "ground_contact"),
            ("bool", "maybe_landed"),
            ("bool", "landed"),
            ("bool", "in_descend"),
            ("bool", "at_rest"),
            ("uint8_t[2]", "_padding0"),
        ],
    },
    Topic {
        name: "vehicle_local_position_groundtruth",
        fields: LOCAL_POSITION,
    },
    Topic {
        name: "vehicle_attitude_groundtruth",
        fields: ATTITUDE,
    },
    Topic {
        name: "fuzzy_lqr",
        fields: &[
            ("uint64_t", "timestamp"),
            ("float", "t"),
            ("float", "e"),
            ("float", "e_dot"),
            ("float[4]", "k"),
            ("float[4]", "x"),
            ("float", "z_m"),
            ("float", "innovation"),
            ("float", "cost"),
            ("float", "effectiveness_estimate"),
            ("float", "pwm"),
            ("float", "setpoint_z"),
            ("bool", "saturated"),
            ("bool", "learning"),
            ("uint8_t[2]", "_padding0"),
        ],
    },
    Topic {
        name: "fuzzy_membership",
        fields: &[
            ("uint64_t", "timestamp"),
            ("uint64_t", "ekf_updates"),
            ("float[42]", "theta"),
            ("uint32_t", "ekf_resets"),
            ("uint8_t[4]", "_padding0"),
        ],
    },
    Topic {
        name: "motor_effectiveness",
        fields: &[
            ("uint64_t", "timestamp"),
            ("float[4]", "effectiveness"),
            ("float[4]", "thrust_n"),
        ],
    },
];

const LOCAL_POSITION: &[(&str, &str)] = &[
    ("uint64_t", "timestamp"),
    ("uint64_t", "ref_timestamp"),
    ("double", "ref_lat"),
    ("double", "ref_lon"),
    ("float", "x"),
    ("float", "y"),
    ("float", "z"),
    ("float", "vx"),
    ("float", "vy"),
    ("float", "vz"),
    ("float", "ax"),
    ("float", "ay"),
    ("float", "az"),
    ("float", "heading"),
    ("float", "ref_alt"),
    ("float", "eph"),
    ("float", "epv"),
    ("bool", "xy_valid"),
    ("bool", "z_valid"),
    ("bool", "v_xy_valid"),
    ("bool", "v_z_valid"),
    ("bool", "xy_global"),
    ("bool", "z_global"),
    ("uint8_t[6]", "_padding0"),
];

const ATTITUDE: &[(&str, &str)] = &[
    ("uint64_t", "timestamp"),
    ("uint64_t", "timestamp_sample"),
    ("float[4]", "q"),
    ("float[4]", "delta_q_reset"),
    ("uint8_t", "quat_reset_counter"),
    ("uint8_t[7]", "_padding0"),
];

/// PX4's nav_state of a mode (vehicle_status.msg).
pub fn nav_state(m: FlightMode) -> u8 {
    match m {
        FlightMode::Altctl => 1,
        FlightMode::Posctl => 2,
        FlightMode::Mission => 3,
        FlightMode::Hold => 4,
        FlightMode::Rtl => 5,
        FlightMode::Offboard => 14,
        FlightMode::Takeoff => 17,
        FlightMode::Land => 18,
        FlightMode::Orbit => 21,
        FlightMode::FollowTarget => 19,
    }
}

/// Roll, pitch, yaw (FRD body, NED world) as PX4's quaternion w, x, y, z.
pub fn quaternion(rpy: [f64; 3]) -> [f64; 4] {
    let (sr, cr) = (rpy[0] / 2.0).sin_cos();
    let (sp, cp) = (rpy[1] / 2.0).sin_cos();
    let (sy, cy) = (rpy[2] / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// Plant attitude (FLU body, z-up world) -> FRD roll, pitch, yaw.
fn frd(att: [f64; 3]) -> [f64; 3] {
    [att[0], -att[1], crate::model::wrap_pi(-att[2])]
}

fn local_position(
    ts: u64,
    home: &Home,
    pos: [f64; 3],
    vel: [f64; 3],
    acc: [f64; 3],
    yaw_frd: f64,
    var: ([f64; 3], bool, bool),
) -> Rec {
    let (pv, xy_ok, z_ok) = var;
    Rec::new(ts)
        .u64(0)
        .f64(home.lat_deg)
        .f64(home.lon_deg)
        .f32s(&[pos[0], -pos[1], -pos[2], vel[0], -vel[1], -vel[2]])
        .f32s(&[acc[0], -acc[1], -acc[2], yaw_frd, home.alt_m])
        .f32((pv[0] + pv[1]).max(0.0).sqrt())
        .f32(pv[2].max(0.0).sqrt())
        .bool(xy_ok)
        .bool(z_ok)
        .bool(xy_ok)
        .bool(z_ok)
        .bool(true)
        .bool(true)
}

fn attitude(ts: u64, rpy: [f64; 3]) -> Rec {
    Rec::new(ts)
        .u64(ts)
        .f32s(&quaternion(rpy))
        .f32s(&[0.0; 4])
        .u8(0)
}

/// One record of every topic for snapshot `s` (msg id = position in
/// [`TOPICS`]); `armed_us`/`takeoff_us` are when this flight began.
pub fn records(s: &Snapshot, home: &Home, armed_us: u64, takeoff_us: u64) -> Vec<Rec> {
    let ts = (s.time_s.max(0.0) * 1e6) as u64;
    let e = &s.estimate;
    let t = &s.truth.state;
    let est_rpy = frd(e.att);
    let g = &s.sensors.gps_last;
    let (lat, lon, amsl) = home.to_global(g.pos);
    let (vn, ve, vd) = (g.vel[0], -g.vel[1], -g.vel[2]);
    let speed = vn.hypot(ve);
    let landed = s.landed == LandedState::OnGround;
    let outputs: Vec<f64> = (0..16)
        .map(|i| {
            if i < 4 {
                1000.0 + 1000.0 * s.pwm[i]
            } else {
                0.0
            }
        })
        .collect();
    let health = u8::from(e.position_valid) | (u8::from(e.height_valid) << 1);
    let a = &s.alt;
    vec![
        local_position(
            ts,
            home,
            e.pos,
            e.vel,
            s.accel,
            est_rpy[2],
            (e.pos_var, e.position_valid, e.height_valid),
        ),
        attitude(ts, est_rpy),
        Rec::new(ts)
            .u64(armed_us)
            .u64(takeoff_us)
            .u8(if s.armed { 2 } else { 1 })
            .u8(nav_state(s.mode))
            .u8(1)
            .bool(!e.position_valid && s.armed)
            .bool(false)
            .bool(false)
            .bool(false)
            .bool(false),
        Rec::new(ts).f32s(&outputs).u8(4),
        Rec::new(ts)
            .f32s(&[s.sensors.gyro[0], -s.sensors.gyro[1], -s.sensors.gyro[2]])
            .u32(1000)
            .i32(0)
            .f32s(&[s.sensors.accel[0], -s.sensors.accel[1], -s.sensors.accel[2]])
            .u32(1000)
            .u8(s.sensors.accel_clipping.iter().sum::<u32>().min(255) as u8)
            .u8(0)
            .u8(1)
            .u8(1),
        Rec::new(ts)
            .u64(ts)
            .f64(lat)
            .f64(lon)
            .f64(amsl)
            .f64(amsl)
            .u64(0)
            .u32(0)
            .f32(0.05)
            .f32(g.eph)
            .f32(g.epv)
            .f32(g.eph / 1.5)
            .f32(g.epv / 1.5)
            .f32(speed)
            .f32(vn)
            .f32(ve)
            .f32(vd)
            .f32(ve.atan2(vn))
            .u8(g.fix_type)
            .u8(g.satellites)
            .bool(g.fix_type >= 3),
        Rec::new(ts)
            .f32(s.battery.voltage)
            .f32(s.battery.current)
            .f32(s.battery.current)
            .f32(s.battery.consumed_mah)
            .f32(s.battery.remaining)
            .f32(s.battery.time_remaining_s.unwrap_or(f64::NAN))
            .f32(f64::NAN)
            .u8(0)
            .bool(true)
            .u8(s.battery.cells.min(255) as u8)
            .u8(s.battery.level as u8),
        Rec::new(ts)
            .u64(ts)
            .f32((e.pos_var[0] + e.pos_var[1]).max(0.0).sqrt())
            .f32(e.pos_var[2].max(0.0).sqrt())
            .f32((e.vel_var[0] + e.vel_var[1]).max(0.0).sqrt())
            .f32(e.vel_var[2].max(0.0).sqrt())
            .f32(0.0)
            .u8(health)
            .u8(!health & 3),
        Rec::new(ts)
            .bool(false)
            .bool(landed)
            .bool(landed)
            .bool(landed)
            .bool(s.landed == LandedState::Landing)
            .bool(landed && !s.armed),
        local_position(
            ts,
            home,
            t.pos,
            t.vel,
            s.accel,
            frd(t.att)[2],
            ([0.0; 3], true, true),
        ),
        attitude(ts, frd(t.att)),
        Rec::new(ts)
            .f32(a.t)
            .f32(a.e)
            .f32(a.e_dot)
            .f32s(&a.k)
            .f32s(&a.x)
            .f32(a.z_m)
            .f32(a.eps)
            .f32(a.cost)
            .f32(a.eff_hat)
            .f32(a.pwm)
            .f32(s.setpoint_z)
            .bool(a.saturated)
            .bool(s.learning),
        Rec::new(ts)
            .u64(s.ekf_updates)
            .f32s(&s.theta)
            .u32(s.ekf_resets),
        Rec::new(ts).f32s(&s.effectiveness).f32s(&s.thrust),
    ]
}

#[cfg(test)]
mod tests {
    use super::super::format::type_size;
    use super::*;

    #[test]
    fn every_topic_is_well_formed_and_its_records_fit_its_format() {
        let cfg = crate::config::Config::default();
        let v =
            crate::sim::vehicle::Vehicle::new(&cfg, crate::sim::vehicle::options_from_config(&cfg))
                .unwrap();
        let home = Home {
            lat_deg: 47.4,
            lon_deg: 8.5,
            alt_m: 488.0,
        };
        let recs = records(&v.snapshot(), &home, 0, 0);
        assert_eq!(recs.len(), TOPICS.len());
        for (t, r) in TOPICS.iter().zip(&recs) {
            assert_eq!(t.fields[0], ("uint64_t", "timestamp"), "{}", t.name);
            let total: usize = t.fields.iter().map(|(ty, _)| type_size(ty).unwrap()).sum();
            assert_eq!(total % 8, 0, "{} is {total} bytes", t.name);
            // largest first, as PX4's generator orders them
            let sizes: Vec<usize> = t
                .fields
                .iter()
                .filter(|(_, f)| !f.starts_with("_padding"))
                .map(|(ty, _)| {
                    let base = ty.split('[').next().unwrap();
                    type_size(base).unwrap()
                })
                .collect();
            assert!(
                sizes.windows(2).all(|w| w[0] >= w[1]),
                "{}: {sizes:?}",
                t.name
            );
            assert_eq!(r.0.len(), t.data_size(), "{}", t.name);
        }
        assert_eq!(
            TOPICS[12].fields[2].0,
            format!("float[{}]", crate::control::fuzzy::N_PARAMS)
        );
    }

    #[test]
    fn the_quaternion_is_px4s() {
        let q = quaternion([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((q[0] - q[3]).abs() < 1e-12 && (q[0] - 0.5f64.sqrt()).abs() < 1e-12);
        let q = quaternion([0.3, -0.2, 1.0]);
        let n: f64 = q.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-12);
    }
}
