//! The attitude filter (Mahony): the gyro integrates, the accelerometer
//! levels against the GNSS-measured acceleration (or gravity at rest),
//! the magnetometer corrects the yaw; and the stationary alignment.

use super::*;

impl Ins {
    pub(super) fn align(&mut self, s: &SensorData) {
        let a = s.accel;
        self.att[0] = a[1].atan2(a[2]);
        self.att[1] = (-a[0]).atan2((a[1] * a[1] + a[2] * a[2]).sqrt());
        self.att[2] = 0.0;
        // yaw from the magnetometer at that tilt
        let m = self.mag_world(s.mag);
        self.att[2] = wrap_pi(heading_error(m, self.field));
        // the height from the range finder near the ground, else the
        // barometer (an airborne start, as the paper's experiments begin)
        if let Some(h) = s.range_m.filter(|h| *h < 5.0).or(s.baro) {
            self.ver.x[0] = h;
        }
        if let Some(g) = s.gps.filter(|g| g.fix_type >= 3) {
            self.hor[0].x[0] = g.pos[0];
            self.hor[1].x[0] = g.pos[1];
        }
        self.f_z = a[2];
        self.aligned = true;
    }

    pub(super) fn mag_world(&self, m: [f64; 3]) -> [f64; 3] {
        let r = rotation(&self.att);
        std::array::from_fn(|i| r[i][0] * m[0] + r[i][1] * m[1] + r[i][2] * m[2])
    }

    pub(super) fn attitude(&mut self, s: &SensorData, dt: f64) {
        self.recovering = self.recovering.saturating_sub(1);
        for i in 0..3 {
            self.att[i] += (s.gyro[i] - self.gyro_bias[i]) * dt;
        }
        let r = rotation(&self.att);
        let f_b = s.accel;
        let f_w: [f64; 3] =
            std::array::from_fn(|i| r[i][0] * f_b[0] + r[i][1] * f_b[1] + r[i][2] * f_b[2]);
        let g = 9.81;
        self.fw_line.push_back(f_w);
        while self.fw_line.len() > self.delay_ticks + 1 {
            self.fw_line.pop_front();
        }
        let f_late = self.fw_line.front().copied().unwrap_or(f_w);
        // summed until the next fix, whose velocity difference it is
        // compared with (the same interval, so the same average)
        for i in 0..3 {
            self.fw_sum[i] += f_late[i];
        }
        self.fw_n += 1;
        let exp = [self.gps_accel[0], self.gps_accel[1], self.gps_accel[2] + g];
        let nf = norm(f_w);
        // A multirotor's accelerometer reads its thrust direction, so it
        // levels the attitude only against a known acceleration: GNSS
        // measures it in flight, and at rest on the ground it is zero.
        // Without either the gyro alone carries the attitude (with the
        // biases learnt while it could). Never in a hard manoeuvre or on a
        // failing accelerometer.
        let resting = s.range_m.is_some_and(|h| h < 0.02) && (nf - g).abs() < 0.15 * g;
        self.resting = resting;
        // stationary alignment: at rest the gyros read their biases (the
        // earth's rotation is below their noise); each ALIGN_S of rest sets
        // them to the mean, and the first makes the attitude aligned
        // (the range finder's noise may read a few centimetres at rest)
        let still = s.range_m.is_some_and(|h| h < 0.1) && (nf - g).abs() < 0.15 * g;
        if still {
            for i in 0..3 {
                self.rest_sum[i] += s.gyro[i];
            }
            self.rest_n += 1;
            self.rest_s += dt;
            if self.rest_s >= ALIGN_S {
                let n = f64::from(self.rest_n);
                self.gyro_bias = std::array::from_fn(|i| self.rest_sum[i] / n);
                self.bias_aligned = true;
                self.rest_sum = [0.0; 3];
                self.rest_n = 0;
                self.rest_s = 0.0;
            }
        } else if s.range_m.is_none_or(|h| h > 0.1) {
            self.rest_sum = [0.0; 3];
            self.rest_n = 0;
            self.rest_s = 0.0;
        }
        let reference = self.gps_reference || resting;
        // in flight the smoothed, delayed specific force is compared with
        // the GNSS acceleration smoothed alike; at rest the instant one
        // with gravity
        let (f_cmp, exp) = if self.gps_reference {
            (self.fw_lp, exp)
        } else {
            (f_w, [0.0, 0.0, g])
        };
        let (nc, ne) = (norm(f_cmp), norm(exp));
        let sane = |n: f64| n > 0.5 * g && n < 1.5 * g;
        if reference && sane(nf) && sane(nc) && ne > 0.0 {
            let nf = nc;
            let e_w = cross(f_cmp, exp);
            let e_w = [e_w[0] / (nf * ne), e_w[1] / (nf * ne), e_w[2] / (nf * ne)];
            let e_b: [f64; 3] =
                std::array::from_fn(|i| r[0][i] * e_w[0] + r[1][i] * e_w[1] + r[2][i] * e_w[2]);
            // after an IMU gap: fast, and no bias learnt from the error
            let (kp, ki) = if self.recovering > 0 {
                (K_TILT_RECOVER, 0.0)
            } else {
                (K_TILT, KI_TILT)
            };
            for i in 0..2 {
                self.att[i] += kp * e_b[i] * dt;
                self.gyro_bias[i] -= ki * e_b[i] * dt;
            }
        }
        let m = self.mag_world(s.mag);
        if norm([m[0], m[1], 0.0]) > 0.05 {
            let e = heading_error(m, self.field);
            let (nm, nfield) = (norm(m), norm(self.field));
            let incl = |v: [f64; 3]| v[2].atan2(norm([v[0], v[1], 0.0]));
            let plausible = (nm - nfield).abs() <= MAG_NORM_TOL * nfield
                && (incl(m) - incl(self.field)).abs() <= MAG_INCL_TOL
                && e.abs() <= MAG_GATE;
            if plausible {
                self.att[2] += K_YAW * e * dt;
                self.gyro_bias[2] -= KI_YAW * e * dt;
            } else {
                self.mag_rejected += 1;
            }
        }
        self.att[2] = wrap_pi(self.att[2]);
    }
}
