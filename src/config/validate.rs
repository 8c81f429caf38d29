//! Validation: every number against its allowed range, with errors that
//! name the field, the value and the range.

use super::*;

fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(field, v, format!("allowed range [{lo}, {hi}]")))
    }
}

fn check_open(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(field, v, format!("allowed range ({lo}, {hi}]")))
    }
}

fn check_increasing(field: &str, v: &[f64]) -> Result<(), ConfigError> {
    for w in v.windows(2) {
        if !(w[1] > w[0]) {
            return Err(invalid(
                field,
                format!("{v:?}"),
                "strictly increasing values",
            ));
        }
    }
    Ok(())
}

impl Config {
    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = &self.plant;
        check_open("plant.mass_kg", p.mass_kg, 0.0, 100.0)?;
        check_open("plant.gravity_m_s2", p.gravity_m_s2, 0.0, 30.0)?;
        check_open("plant.arm_length_m", p.arm_length_m, 0.0, 5.0)?;
        check_open("plant.yaw_moment_coeff_m", p.yaw_moment_coeff_m, 0.0, 10.0)?;
        for (i, v) in p.inertia_kg_m2.iter().enumerate() {
            check_open(&format!("plant.inertia_kg_m2.{i}"), *v, 0.0, 100.0)?;
        }
        for (i, v) in p.drag_translational_n_s_m.iter().enumerate() {
            check(
                &format!("plant.drag_translational_n_s_m.{i}"),
                *v,
                0.0,
                10.0,
            )?;
        }
        for (i, v) in p.drag_rotational_n_m_s_rad.iter().enumerate() {
            check(
                &format!("plant.drag_rotational_n_m_s_rad.{i}"),
                *v,
                0.0,
                10.0,
            )?;
        }
        check_open("plant.motor_gain_n", p.motor_gain_n, 0.0, 10_000.0)?;
        check_open(
            "plant.motor_bandwidth_rad_s",
            p.motor_bandwidth_rad_s,
            0.0,
            1000.0,
        )?;
        check("plant.pwm_min", p.pwm_min, 0.0, 0.5)?;
        check("plant.pwm_max", p.pwm_max, 0.5, 1.0)?;
        check("plant.dt_s", p.dt_s, 1e-5, 0.01)?;
        check(
            "plant.ground_effect_rotor_radius_m",
            p.ground_effect_rotor_radius_m,
            0.0,
            1.0,
        )?;
        let hover = p.mass_kg * p.gravity_m_s2 / (4.0 * p.motor_gain_n);
        if hover >= p.pwm_max {
            return Err(invalid(
                "plant.mass_kg",
                p.mass_kg,
                format!(
                    "below {} (hover PWM must be below plant.pwm_max)",
                    4.0 * p.motor_gain_n * p.pwm_max / p.gravity_m_s2
                ),
            ));
        }

        let l = &self.lqr;
        check_open("lqr.design_mass_kg", l.design_mass_kg, 0.0, 100.0)?;
        for (i, v) in l.q_diag.iter().enumerate() {
            check(&format!("lqr.q_diag.{i}"), *v, 0.0, 1e9)?;
        }
        if l.q_diag[0] <= 0.0 || l.q_diag[3] <= 0.0 {
            return Err(invalid(
                "lqr.q_diag",
                format!("{:?}", l.q_diag),
                "entries 0 (height) and 3 (integral) above 0, so the pair is detectable",
            ));
        }
        check_open("lqr.r", l.r, 0.0, 1e9)?;
        check_open("lqr.kmin_q_scale", l.kmin_q_scale, 0.0, 1e4)?;
        check_open("lqr.kmax_q_scale", l.kmax_q_scale, 0.0, 1e4)?;
        if l.kmax_q_scale < l.kmin_q_scale {
            return Err(invalid(
                "lqr.kmax_q_scale",
                l.kmax_q_scale,
                format!("at least lqr.kmin_q_scale = {}", l.kmin_q_scale),
            ));
        }
        check_open("lqr.input_limit_pwm", l.input_limit_pwm, 0.0, 1.0)?;

        let f = &self.fuzzy;
        check_increasing("fuzzy.e_range", &f.e_range)?;
        check_increasing("fuzzy.e_dot_range", &f.e_dot_range)?;
        check_open("fuzzy.input_scale[0]", f.input_scale[0], 0.0, 1e4)?;
        check_open("fuzzy.input_scale[1]", f.input_scale[1], 0.0, 1e4)?;
        for v in f.e_range.iter().chain(f.e_dot_range.iter()) {
            check("fuzzy.*_range", *v, -1e6, 1e6)?;
        }
        check_increasing("fuzzy.e_centers", &f.e_centers)?;
        check_increasing("fuzzy.e_dot_centers", &f.e_dot_centers)?;
        check_increasing("fuzzy.output_centers", &f.output_centers)?;
        for (i, v) in f.e_centers.iter().enumerate() {
            check(
                &format!("fuzzy.e_centers.{i}"),
                *v,
                f.e_range[0],
                f.e_range[1],
            )?;
        }
        for (i, v) in f.e_dot_centers.iter().enumerate() {
            check(
                &format!("fuzzy.e_dot_centers.{i}"),
                *v,
                f.e_dot_range[0],
                f.e_dot_range[1],
            )?;
        }
        for (i, v) in f.output_centers.iter().enumerate() {
            check(&format!("fuzzy.output_centers.{i}"), *v, -1.0, 1.0)?;
        }
        let er = f.e_range[1] - f.e_range[0];
        let dr = f.e_dot_range[1] - f.e_dot_range[0];
        for (i, v) in f.e_half_widths.iter().enumerate() {
            check_open(&format!("fuzzy.e_half_widths.{i}"), *v, 0.0, er)?;
        }
        for (i, v) in f.e_dot_half_widths.iter().enumerate() {
            check_open(&format!("fuzzy.e_dot_half_widths.{i}"), *v, 0.0, dr)?;
        }
        for (i, v) in f.output_half_widths.iter().enumerate() {
            check_open(&format!("fuzzy.output_half_widths.{i}"), *v, 0.0, 2.0)?;
        }
        for (r, row) in f.rules.iter().enumerate() {
            for (c, s) in row.iter().enumerate() {
                if output_set_index(s).is_none() {
                    return Err(invalid(
                        &format!("fuzzy.rules.{r}.{c}"),
                        format!("{s:?}"),
                        "one of \"Z\", \"S\", \"M\", \"B\"",
                    ));
                }
            }
        }

        let k = &self.ekf;
        check_open("ekf.p0_center_frac", k.p0_center_frac, 0.0, 1.0)?;
        check_open("ekf.p0_width_frac", k.p0_width_frac, 0.0, 1.0)?;
        check("ekf.process_noise_frac", k.process_noise_frac, 0.0, 1.0)?;
        check_open("ekf.measurement_noise_m2", k.measurement_noise_m2, 0.0, 1e6)?;
        check_open(
            "ekf.reference_bandwidth_rad_s",
            k.reference_bandwidth_rad_s,
            0.0,
            100.0,
        )?;
        check(
            "ekf.update_every_ticks",
            k.update_every_ticks as f64,
            1.0,
            10_000.0,
        )?;
        check("ekf.effort_weight", k.effort_weight, 0.0, 1e6)?;
        check_open("ekf.min_half_width_frac", k.min_half_width_frac, 0.0, 1.0)?;
        check("ekf.max_half_width_frac", k.max_half_width_frac, 1.0, 100.0)?;
        check("ekf.min_center_gap_frac", k.min_center_gap_frac, 0.0, 0.9)?;
        check(
            "ekf.guard_window_updates",
            k.guard_window_updates as f64,
            10.0,
            1_000_000.0,
        )?;

        let c = &self.controller;
        check_open(
            "controller.baseline_gain_scale",
            c.baseline_gain_scale,
            0.0,
            50.0,
        )?;
        check_open(
            "controller.observer_bandwidth_rad_s",
            c.observer_bandwidth_rad_s,
            0.0,
            1000.0,
        )?;
        check_open("controller.max_climb_m_s", c.max_climb_m_s, 0.0, 50.0)?;
        check_open("controller.max_descent_m_s", c.max_descent_m_s, 0.0, 50.0)?;
        check_open(
            "controller.max_accel_up_m_s2",
            c.max_accel_up_m_s2,
            0.0,
            50.0,
        )?;
        check_open(
            "controller.max_accel_down_m_s2",
            c.max_accel_down_m_s2,
            0.0,
            p.gravity_m_s2,
        )?;
        for (i, v) in c.attitude_q_diag.iter().enumerate() {
            check(&format!("controller.attitude_q_diag.{i}"), *v, 0.0, 1e9)?;
        }
        if c.attitude_q_diag[0] <= 0.0 || c.attitude_q_diag[3] <= 0.0 {
            return Err(invalid(
                "controller.attitude_q_diag",
                format!("{:?}", c.attitude_q_diag),
                "entries 0 (angle) and 3 (integral) above 0",
            ));
        }
        check_open("controller.attitude_r", c.attitude_r, 0.0, 1e9)?;

        let s = &self.scenario;
        check("scenario.step_m", s.step_m, 0.05, 50.0)?;
        check("scenario.duration_s", s.duration_s, 1.0, 3600.0)?;
        check("scenario.episodes", s.episodes as f64, 1.0, 100.0)?;
        check("scenario.seeds", s.seeds as f64, 1.0, 100.0)?;
        let d = &self.dashboard;
        if !d.bind.is_empty() {
            match d.bind.parse::<std::net::SocketAddr>() {
                Err(_) => {
                    return Err(invalid(
                        "dashboard.bind",
                        &d.bind,
                        "an IP:port address, or \"\" for no dashboard",
                    ))
                }
                Ok(a)
                    if a.port() != 0 && a.port() as u32 + self.service.instance as u32 > 65_535 =>
                {
                    return Err(invalid(
                        "dashboard.bind",
                        &d.bind,
                        format!(
                            "a port that stays <= 65535 when shifted by service.instance = {}",
                            self.service.instance
                        ),
                    ))
                }
                Ok(_) => {}
            }
        }
        check("dashboard.rate_hz", d.rate_hz, 1.0, 50.0)?;
        check("dashboard.max_clients", d.max_clients as f64, 1.0, 64.0)?;
        check("tlog.max_file_mb", self.tlog.max_file_mb, 0.001, 1.0e5)?;
        check("tlog.max_files", self.tlog.max_files as f64, 1.0, 10_000.0)?;
        check("ulog.max_file_mb", self.ulog.max_file_mb, 0.01, 1.0e5)?;
        check("ulog.max_files", self.ulog.max_files as f64, 1.0, 10_000.0)?;
        if self.tlog.dir.as_deref().is_some_and(str::is_empty) {
            return Err(invalid("tlog.dir", "\"\"", "a folder, or null for no logs"));
        }
        check("scenario.fault.time_s", s.fault.time_s, 0.0, 3600.0)?;
        check(
            "scenario.fault.effectiveness",
            s.fault.effectiveness,
            0.0,
            1.0,
        )?;
        if s.fault.motors.is_empty() || s.fault.motors.len() > 4 {
            return Err(invalid(
                "scenario.fault.motors",
                format!("{:?}", s.fault.motors),
                "1 to 4 motor numbers in 1..=4",
            ));
        }
        for m in &s.fault.motors {
            if !(1..=4).contains(m) {
                return Err(invalid(
                    "scenario.fault.motors",
                    format!("{:?}", s.fault.motors),
                    "motor numbers in 1..=4",
                ));
            }
        }

        let v = &self.service;
        check("service.speed", v.speed, 0.01, 1000.0)?;
        check("service.vehicles", v.vehicles as f64, 1.0, 250.0)?;
        if v.vehicles > 1 && v.system_id as u32 + v.instance as u32 + v.vehicles - 1 > 255 {
            return Err(invalid(
                "service.vehicles",
                v.vehicles,
                format!(
                    "at most {} (the last vehicle's system id, service.system_id {} + service.instance {} + vehicles - 1, must stay <= 255)",
                    256 - v.system_id as u32 - v.instance as u32,
                    v.system_id,
                    v.instance
                ),
            ));
        }
        let s = &self.sensors;
        for (f, x, hi) in [
            ("sensors.accel_noise_density", s.accel_noise_density, 1.0),
            ("sensors.accel_random_walk", s.accel_random_walk, 1.0),
            ("sensors.accel_bias_sigma", s.accel_bias_sigma, 2.0),
            ("sensors.gyro_noise_density", s.gyro_noise_density, 0.1),
            ("sensors.gyro_random_walk", s.gyro_random_walk, 0.1),
            ("sensors.gyro_bias_sigma", s.gyro_bias_sigma, 0.2),
            ("sensors.baro_noise_m", s.baro_noise_m, 10.0),
            (
                "sensors.baro_drift_m_per_sqrt_s",
                s.baro_drift_m_per_sqrt_s,
                1.0,
            ),
            ("sensors.baro_quantum_m", s.baro_quantum_m, 1.0),
            ("sensors.gps_noise_h_m", s.gps_noise_h_m, 20.0),
            ("sensors.gps_noise_v_m", s.gps_noise_v_m, 20.0),
            ("sensors.gps_noise_vel_m_s", s.gps_noise_vel_m_s, 5.0),
            ("sensors.gps_delay_s", s.gps_delay_s, 0.5),
            ("sensors.mag_noise_gauss", s.mag_noise_gauss, 0.5),
            ("sensors.range_noise_m", s.range_noise_m, 1.0),
            (
                "sensors.accel_vibration_m_s2",
                s.accel_vibration_m_s2,
                100.0,
            ),
            ("wind.speed_m_s", self.wind.speed_m_s, 30.0),
            ("wind.turbulence_m_s", self.wind.turbulence_m_s, 10.0),
            ("wind.gust_m_s", self.wind.gust_m_s, 20.0),
            ("wind.gust_period_s", self.wind.gust_period_s, 3600.0),
        ] {
            check(f, x, 0.0, hi)?;
        }
        check("sensors.baro_rate_hz", s.baro_rate_hz, 1.0, 200.0)?;
        check("sensors.gps_rate_hz", s.gps_rate_hz, 1.0, 50.0)?;
        check("sensors.accel_range_m_s2", s.accel_range_m_s2, 20.0, 1000.0)?;
        check("sensors.gps_satellites", s.gps_satellites as f64, 0.0, 40.0)?;
        check("sensors.mag_field_gauss", s.mag_field_gauss, 0.1, 1.0)?;
        check(
            "sensors.mag_declination_deg",
            s.mag_declination_deg,
            -180.0,
            180.0,
        )?;
        check(
            "sensors.mag_inclination_deg",
            s.mag_inclination_deg,
            -90.0,
            90.0,
        )?;
        check("wind.direction_deg", self.wind.direction_deg, -360.0, 360.0)?;
        check("service.system_id", v.system_id as f64, 1.0, 255.0)?;
        check("service.component_id", v.component_id as f64, 1.0, 255.0)?;
        check("service.home_lat_deg", v.home_lat_deg, -90.0, 90.0)?;
        check("service.home_lon_deg", v.home_lon_deg, -180.0, 180.0)?;
        check("service.home_alt_m", v.home_alt_m, -500.0, 10_000.0)?;
        check_open("service.max_alt_m", v.max_alt_m, 0.0, 10_000.0)?;
        check("service.takeoff_alt_m", v.takeoff_alt_m, 0.1, v.max_alt_m)?;
        check_open("service.fault_fraction", v.fault_fraction, 0.0, 1.0)?;
        check_open("service.land_speed_m_s", v.land_speed_m_s, 0.0, 10.0)?;
        check("service.disarm_delay_s", v.disarm_delay_s, 0.0, 60.0)?;
        for (name, addr) in [
            ("service.gcs_bind", &v.gcs_bind),
            ("service.gcs_target", &v.gcs_target),
            ("service.api_bind", &v.api_bind),
            ("service.api_target", &v.api_target),
            ("service.payload_bind", &v.payload_bind),
            ("service.payload_target", &v.payload_target),
        ] {
            if !addr.is_empty() && addr.parse::<std::net::SocketAddr>().is_err() {
                return Err(invalid(
                    name,
                    addr,
                    "an IP:port address, or \"\" to disable",
                ));
            }
        }
        check_signing(v)?;
        for id in &v.command_sysids {
            if *id == 0 {
                return Err(invalid(
                    "service.command_sysids",
                    format!("{:?}", v.command_sysids),
                    "system ids in 1..=255 (0 is the broadcast id), or [] for every sender",
                ));
            }
        }
        if v.system_id as u16 + v.instance as u16 > 255 {
            return Err(invalid(
                "service.instance",
                v.instance,
                format!(
                    "at most {} (system id = service.system_id {} + instance must stay <= 255)",
                    255 - v.system_id,
                    v.system_id
                ),
            ));
        }
        for (name, addr) in [
            ("service.gcs_bind", &v.gcs_bind),
            ("service.gcs_target", &v.gcs_target),
            ("service.api_bind", &v.api_bind),
            ("service.api_target", &v.api_target),
            ("service.payload_bind", &v.payload_bind),
            ("service.payload_target", &v.payload_target),
        ] {
            if let Ok(a) = addr.parse::<std::net::SocketAddr>() {
                if a.port() != 0 && a.port() as u32 + v.instance as u32 + v.vehicles - 1 > 65_535 {
                    return Err(invalid(
                        name,
                        addr,
                        format!(
                            "a port that stays <= 65535 when shifted by service.instance = {} (+ service.vehicles - 1 = {})",
                            v.instance,
                            v.vehicles.saturating_sub(1)
                        ),
                    ));
                }
            }
        }
        if let Some(path) = &c.mf_file {
            if path.is_empty() {
                return Err(invalid("controller.mf_file", "\"\"", "a file path or null"));
            }
        }
        Ok(())
    }
}
