//! The inertial navigation filter: the IMU predicts, GNSS, barometer,
//! magnetometer and range finder correct. A loosely coupled design in the
//! manner of PX4's local position estimator (LPE) with a complementary
//! attitude filter (Mahony, with the GNSS-measured acceleration removed
//! from the accelerometer before it levels the attitude):
//!
//! - attitude: roll, pitch, yaw and the three gyro biases; the gyro
//!   integrates, the accelerometer's gravity direction corrects roll and
//!   pitch, the magnetometer corrects yaw;
//! - horizontal, per axis: position, velocity, world-frame acceleration
//!   bias (a Kalman filter); GNSS position and velocity, delayed by the
//!   receiver's latency, are compared with the state of that moment;
//! - vertical: height, climb rate, acceleration bias, barometer offset (a
//!   Kalman filter); barometer, GNSS height and, near the ground, the range
//!   finder.
//!
//! Every measurement is gated on its normalised innovation squared (NIS
//! above 25, five sigma, is rejected); a sensor whose data stop or are
//! rejected for [`TIMEOUT_S`] is unhealthy, and without GNSS the position
//! is invalid (the failsafes act on it).

use super::estimator::{Estimate, Estimator, HeightRef};
use crate::config::SensorConfig;
use crate::model::{rotation, wrap_pi};
use crate::world::SensorData;

mod attitude;
mod kf;
use kf::{cross, heading_error, norm, Kf};

/// A sensor silent or rejected this long is unhealthy [s].
pub const TIMEOUT_S: f64 = 1.0;
/// Innovation gate on the NIS (five sigma).
pub const GATE: f64 = 25.0;
/// Largest GNSS variance multiplier (10x the standard deviation).
const R_SCALE_MAX: f64 = 1.0e4;
/// Exponent of the multiplier's geometric update per fix (about a second at
/// 10 Hz), and the largest NIS one fix may contribute to it.
const R_SCALE_RATE: f64 = 0.3;
const R_SCALE_NIS_CAP: f64 = 25.0;
/// Longest GNSS delay the history covers [s].
const HISTORY_S: f64 = 0.5;
/// Time at rest over which the gyro biases are averaged (a stationary
/// alignment) before the attitude counts as aligned [s].
pub const ALIGN_S: f64 = 2.0;
/// The largest acceleration a multicopter's fixes may show from one to the
/// next [m/s^2]: fixes further apart than that are not of one trajectory.
const FIX_ACCEL_MAX: f64 = 20.0;
/// Fixes further apart than this are not compared with each other [s].
const FIX_COMPARE_S: f64 = 2.0;
/// Magnetometer plausibility: field strength within this fraction of the
/// expected one, inclination within MAG_INCL_TOL [rad], heading innovation
/// under MAG_GATE [rad]. A flipped, garbage or wrong field never steers
/// the yaw (the gyro carries it), as EKF2 stops fusing an inconsistent one.
const MAG_NORM_TOL: f64 = 0.5;
const MAG_INCL_TOL: f64 = 0.35;
const MAG_GATE: f64 = 0.5;

/// Variance the barometer's offset takes when it stops being the height
/// origin, so the new reference can correct it [m^2].
const OFFSET_REOPEN_VAR: f64 = 0.25;

/// Time constant of the accelerometer's noise estimate [s].
const ACCEL_NOISE_TAU_S: f64 = 0.2;
/// An accelerometer whose sample-to-sample noise exceeds its specified
/// noise and vibration by this factor, plus ACCEL_NOISE_SLACK [m/s^2], has
/// failed (noise well beyond any vibration the airframe makes).
const ACCEL_NOISE_FACTOR: f64 = 5.0;
const ACCEL_NOISE_SLACK: f64 = 2.0;
/// The same for the gyro [rad/s]: garbage rates (noise far beyond the
/// specification; a manoeuvre's angular acceleration adds little from one
/// sample to the next).
const GYRO_NOISE_FACTOR: f64 = 5.0;
const GYRO_NOISE_SLACK: f64 = 0.5;
/// Time constant of the rates a failed gyro hands the rate loop [s].
const GYRO_FAILED_TAU_S: f64 = 0.03;

/// Attitude-filter gains [1/s].
const K_TILT: f64 = 0.5;
/// Time constant of the GNSS acceleration's smoothing, and of the same
/// smoothing of the accelerometer it is compared with (equal lags: a
/// manoeuvre must not read as a tilt) [s].
const REFERENCE_TAU_S: f64 = 1.0;
const KI_TILT: f64 = 0.05;
/// The tilt gain after an IMU gap [1/s], and how long it applies [s]: the
/// attitude flew on without the gyro and can be tens of degrees off.
const K_TILT_RECOVER: f64 = 0.7;
const RECOVER_S: f64 = 8.0;
const K_YAW: f64 = 0.5;
const KI_YAW: f64 = 0.02;

/// The filter.
#[derive(Debug, Clone)]
pub struct Ins {
    att: [f64; 3],
    gyro_bias: [f64; 3],
    aligned: bool,
    /// gyro sums and time at rest, for the stationary alignment
    rest_sum: [f64; 3],
    rest_n: u32,
    rest_s: f64,
    /// the gyro biases were learnt at rest
    bias_aligned: bool,
    /// on the ground and still (range finder at zero, gravity alone)
    resting: bool,
    /// the barometer's last reading and how often in a row it repeated
    /// exactly (a noisy barometer never does: it is stuck)
    prev_baro: Option<f64>,
    baro_repeats: u32,
    baro_noisy: bool,
    /// the last fix received (accepted or not), for the fix-to-fix check
    last_fix_seen: Option<(crate::world::GpsFix, u64)>,
    /// fixes refused as implausible, and magnetometer samples refused
    pub implausible_fixes: u64,
    pub mag_rejected: u64,
    hor: [Kf<3>; 2],
    ver: Kf<4>,
    /// past (x, y, z, vx, vy, vz) estimates, newest last, for delayed fixes
    history: std::collections::VecDeque<[f64; 6]>,
    delay_ticks: usize,
    /// measurement noise [m], [m/s], [m]
    r_gps_h: f64,
    r_gps_v: f64,
    r_gps_vel: f64,
    r_baro: f64,
    r_range: f64,
    /// GNSS position and velocity variance multipliers in [1, R_SCALE_MAX],
    /// adapted to the innovations (a late or degraded receiver weighs less)
    pub gps_r_scale: [f64; 2],
    q_accel: f64,
    /// the barometer offset's random walk [m^2/s]: the configured drift
    /// (EKF2 learns the barometer's bias with a density of its own,
    /// `baro_bias_nsd` in `ekf2/EKF/common.h`)
    q_offset: f64,
    /// the earth's field, world frame
    field: [f64; 3],
    /// GNSS acceleration (from successive velocities), low-passed
    gps_accel: [f64; 3],
    /// the accelerometer's world-frame specific force, delayed as the
    /// receiver is and low-passed as `gps_accel` is
    fw_line: std::collections::VecDeque<[f64; 3]>,
    fw_lp: [f64; 3],
    /// the delayed specific force summed since the last accepted fix
    fw_sum: [f64; 3],
    fw_n: u32,
    last_gps_vel: Option<([f64; 3], u64)>,
    /// fresh fixes give the acceleration reference
    gps_reference: bool,
    prev_fix: Option<crate::world::GpsFix>,
    frozen_fixes: u32,
    /// rejected fixes in a row, the first of them
    rejected_run: u32,
    run_start: Option<(crate::world::GpsFix, u64)>,
    pub resets: u32,
    f_z: f64,
    tick: u64,
    last_gps_ok: Option<u64>,
    last_baro_ok: Option<u64>,
    /// the last NIS of each measurement kind (GNSS position, baro)
    pub nis_gps: f64,
    pub nis_baro: f64,
    pub rejected: u64,
    /// running sums of the accepted GNSS-position and baro NIS, and counts
    pub nis_sum: [f64; 2],
    pub nis_n: [u64; 2],
    /// mean interval between accepted fixes [s], and since when the GNSS
    /// acceleration reference has run without a break
    fix_interval: f64,
    reference_since: Option<u64>,
    /// ticks left of the recovery after an IMU gap: the tilt is levelled
    /// against the GNSS acceleration at K_TILT_RECOVER, whatever the
    /// velocity innovations say (they come from the tilt error)
    pub(super) recovering: u64,
    /// the tick [s]
    tick_s: f64,
    /// the accelerometer's noise check (failed: the thrust model predicts)
    accel_check: NoiseCheck,
    /// the gyro's (failed: the rate loop gets its rates low-passed, and
    /// until RECOVER_S after, the tilt is levelled as after an IMU gap)
    gyro_check: NoiseCheck,
    /// the bias-corrected rates low-passed at GYRO_FAILED_TAU_S
    gyro_lp: [f64; 3],
    /// EKF2_HGT_REF, and the source the height follows now (the first of
    /// its fallback order with data)
    height_ref: HeightRef,
    active_ref: HeightRef,
    /// GNSS height minus the estimate, learnt while another source is the
    /// reference (EKF2's GNSS height bias estimator) [m]
    gnss_hgt_bias: f64,
}

/// A sensor's noise: half the mean squared sample-to-sample difference,
/// low-passed over ACCEL_NOISE_TAU_S, against a limit. Far noisier than its
/// specification (and vibration), the sensor has failed; it recovers once
/// its noise is back under half the limit.
#[derive(Debug, Clone, Copy)]
struct NoiseCheck {
    noise2: f64,
    lim2: f64,
    prev: Option<[f64; 3]>,
    failed: bool,
}

impl NoiseCheck {
    fn new(limit: f64) -> NoiseCheck {
        NoiseCheck {
            noise2: 0.0,
            lim2: limit * limit,
            prev: None,
            failed: false,
        }
    }

    fn update(&mut self, x: [f64; 3], dt: f64) {
        if let Some(p) = self.prev {
            let d2: f64 = (0..3).map(|i| (x[i] - p[i]).powi(2)).sum::<f64>() / 6.0;
            if d2.is_finite() {
                let k = (dt / ACCEL_NOISE_TAU_S).min(1.0);
                self.noise2 += k * (d2 - self.noise2);
            }
        }
        self.prev = Some(x);
        if self.noise2 > self.lim2 {
            self.failed = true;
        } else if self.noise2 < 0.25 * self.lim2 {
            self.failed = false;
        }
    }
}

impl Ins {
    pub fn new(cfg: &SensorConfig, dt: f64) -> Ins {
        let hist = ((HISTORY_S / dt).round() as usize).max(2);
        Ins {
            att: [0.0; 3],
            gyro_bias: [0.0; 3],
            aligned: false,
            rest_sum: [0.0; 3],
            rest_n: 0,
            rest_s: 0.0,
            bias_aligned: false,
            resting: false,
            prev_baro: None,
            baro_repeats: 0,
            baro_noisy: cfg.baro_noise_m >= 0.05,
            last_fix_seen: None,
            implausible_fixes: 0,
            mag_rejected: 0,
            hor: [Kf::new([1.0, 0.25, 0.1]); 2],
            ver: Kf::new([1.0, 0.25, 0.1, 1.0]),
            history: std::collections::VecDeque::with_capacity(hist + 1),
            delay_ticks: ((cfg.gps_delay_s / dt).round() as usize).min(hist - 1),
            r_gps_h: cfg.gps_noise_h_m.max(0.05),
            r_gps_v: cfg.gps_noise_v_m.max(0.05),
            r_gps_vel: cfg.gps_noise_vel_m_s.max(0.02),
            r_baro: cfg.baro_noise_m.max(0.02),
            r_range: cfg.range_noise_m.max(0.01),
            gps_r_scale: [1.0; 2],
            q_accel: (cfg.accel_noise_density.powi(2) + 0.02).max(0.02),
            q_offset: cfg.baro_drift_m_per_sqrt_s.powi(2).max(1e-5),
            field: cfg.earth_field(),
            gps_accel: [0.0; 3],
            fw_line: std::collections::VecDeque::with_capacity(hist + 1),
            fw_lp: [0.0, 0.0, 9.81],
            fw_sum: [0.0; 3],
            fw_n: 0,
            last_gps_vel: None,
            gps_reference: false,
            prev_fix: None,
            frozen_fixes: 0,
            rejected_run: 0,
            run_start: None,
            resets: 0,
            f_z: 0.0,
            tick: 0,
            last_gps_ok: None,
            last_baro_ok: None,
            nis_gps: 0.0,
            nis_baro: 0.0,
            rejected: 0,
            nis_sum: [0.0; 2],
            nis_n: [0; 2],
            fix_interval: 1.0 / cfg.gps_rate_hz.max(0.1),
            reference_since: None,
            recovering: 0,
            tick_s: dt,
            accel_check: NoiseCheck::new(
                ACCEL_NOISE_FACTOR
                    * (cfg.accel_noise_density / dt.sqrt()).hypot(cfg.accel_vibration_m_s2)
                    + ACCEL_NOISE_SLACK,
            ),
            gyro_check: NoiseCheck::new(
                GYRO_NOISE_FACTOR * cfg.gyro_noise_density / dt.sqrt() + GYRO_NOISE_SLACK,
            ),
            gyro_lp: [0.0; 3],
            height_ref: HeightRef::default(),
            active_ref: HeightRef::default(),
            gnss_hgt_bias: 0.0,
        }
    }
}

impl Ins {
    /// Squared turn rate [rad^2/s^2] (turning makes heading errors matter).
    fn gyro_rate2(&self, s: &SensorData) -> f64 {
        (0..3)
            .map(|i| (s.gyro[i] - self.gyro_bias[i]).powi(2))
            .sum()
    }

    /// Tracks the IMU's noise: a failed gyro holds the tilt recovery open
    /// until RECOVER_S after it is healthy again; its rates low-passed
    /// feed the rate loop meanwhile.
    fn check_imu(&mut self, s: &SensorData, dt: f64) {
        self.accel_check.update(s.accel, dt);
        self.gyro_check.update(s.gyro, dt);
        let k = (dt / GYRO_FAILED_TAU_S).min(1.0);
        for i in 0..3 {
            let w = s.gyro[i] - self.gyro_bias[i];
            if w.is_finite() {
                self.gyro_lp[i] += k * (w - self.gyro_lp[i]);
            }
        }
        if self.gyro_check.failed {
            self.recovering = self.recovering.max((RECOVER_S / dt).round() as u64);
        }
    }

    /// Resets the position and velocity to a fix (after a run of
    /// consistent rejected fixes: the estimate, not the receiver, was wrong).
    /// The height and climb rate follow the fix only without a healthy
    /// barometer, the height reference (as EKF2's EKF2_HGT_REF = baro): a
    /// late receiver must not drag the height loop into an oscillation.
    fn reset_to(&mut self, g: &crate::world::GpsFix, delay_s: f64, baro_ok: bool) {
        for i in 0..2 {
            let k = &mut self.hor[i];
            k.x[0] = g.pos[i] + g.vel[i] * delay_s;
            k.x[1] = g.vel[i];
            k.p[0][0] = self.r_gps_h.powi(2);
            k.p[1][1] = self.r_gps_vel.powi(2) * 4.0;
            k.p[0][1] = 0.0;
            k.p[1][0] = 0.0;
        }
        if !baro_ok {
            self.ver.x[0] = g.pos[2] - self.gnss_hgt_bias + g.vel[2] * delay_s;
            self.ver.x[1] = g.vel[2];
        }
        self.history.clear();
        self.resets += 1;
    }

    /// The barometer's offset is the fixed height origin: the barometer is
    /// the reference now (chosen, or fallen back to from a range finder or
    /// vision) and the vehicle is off the ground. With GNSS chosen, a
    /// barometer standing in for a lost receiver keeps learning its offset
    /// as slowly as ever.
    fn baro_is_origin(&self) -> bool {
        self.active_ref == HeightRef::Baro && self.height_ref != HeightRef::Gnss && !self.resting
    }

    /// Picks the height source of EKF2's fallback order (the chosen
    /// reference first) that has data; the barometer's offset is frozen
    /// when it becomes the reference (EKF2 keeps the reference's origin).
    fn choose_height_ref(&mut self, baro: bool, gnss: bool, range: bool) {
        let has = |r: HeightRef| match r {
            HeightRef::Baro => baro,
            HeightRef::Gnss => gnss,
            HeightRef::Range => range,
            HeightRef::Vision => false,
        };
        let next = self
            .height_ref
            .fallback()
            .into_iter()
            .find(|r| has(*r))
            .unwrap_or(self.active_ref);
        let was = self.baro_is_origin();
        self.active_ref = next;
        if self.baro_is_origin() {
            for i in 0..4 {
                self.ver.p[3][i] = 0.0;
                self.ver.p[i][3] = 0.0;
            }
        } else if was {
            // no longer the origin: its offset is learnt again
            self.ver.p[3][3] = OFFSET_REOPEN_VAR;
        }
    }

    /// Learns the GNSS height's bias against the estimate while another
    /// source is the reference (a time constant of 10 fixes' worth of a
    /// second each); with GNSS chosen as the reference it decays to zero,
    /// so a change of reference in flight moves the height smoothly.
    fn learn_gnss_bias(&mut self, innovation: f64, baro_ok: bool) {
        const K: f64 = 0.01;
        if self.height_ref == HeightRef::Gnss {
            self.gnss_hgt_bias -= K * self.gnss_hgt_bias;
        } else if self.active_ref != HeightRef::Gnss && baro_ok && innovation.is_finite() {
            self.gnss_hgt_bias += K * (innovation - self.gnss_hgt_bias);
        }
    }
}

impl Estimator for Ins {
    fn update(&mut self, s: &SensorData, dt: f64) -> Estimate {
        self.tick = s.tick;
        if !self.aligned {
            self.align(s);
        }
        self.attitude(s, dt);
        self.check_imu(s, dt);
        let r = rotation(&self.att);
        let a_w: [f64; 3] = if self.accel_check.failed {
            // a failed accelerometer is not integrated: a multicopter's
            // thrust points along body z, so at constant height its
            // horizontal acceleration is g tan(tilt) (drag neglected)
            let c = r[2][2].clamp(0.5, 1.0);
            [9.81 * r[0][2] / c, 9.81 * r[1][2] / c, 0.0]
        } else {
            let a: [f64; 3] = std::array::from_fn(|i| {
                r[i][0] * s.accel[0] + r[i][1] * s.accel[1] + r[i][2] * s.accel[2]
            });
            [a[0], a[1], a[2] - 9.81]
        };
        let dt2 = 0.5 * dt * dt;
        // attitude errors grow in manoeuvres: the acceleration's process
        // noise grows with the acceleration (a tilt error of 2 % of it);
        // the thrust model's errors (drag, climbs) are a few m/s^2
        let a_h2 = a_w[0] * a_w[0] + a_w[1] * a_w[1];
        let model = if self.accel_check.failed { 4.0 } else { 0.0 };
        let q = self.q_accel + model + 0.05 * a_h2 + 0.05 * self.gyro_rate2(s);
        for i in 0..2 {
            let k = &mut self.hor[i];
            let a = a_w[i] - k.x[2];
            k.x[0] += k.x[1] * dt + a * dt2;
            k.x[1] += a * dt;
            let f = [[1.0, dt, -dt2], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]];
            k.propagate(&f, &[0.0, q * dt, 1e-5 * dt]);
        }
        {
            // the barometer as the reference in flight: its offset is
            // the height origin, fixed (learnt on the ground, where the
            // range finder and rest pin the height)
            let q_offset = if self.baro_is_origin() {
                0.0
            } else {
                self.q_offset * dt
            };
            let k = &mut self.ver;
            let a = a_w[2] - k.x[2];
            k.x[0] += k.x[1] * dt + a * dt2;
            k.x[1] += a * dt;
            let f = [
                [1.0, dt, -dt2, 0.0],
                [0.0, 1.0, -dt, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ];
            k.propagate(&f, &[0.0, q * dt, 1e-5 * dt, q_offset]);
        }
        let now = [
            self.hor[0].x[0],
            self.hor[1].x[0],
            self.ver.x[0],
            self.hor[0].x[1],
            self.hor[1].x[1],
            self.ver.x[1],
        ];
        self.history.push_back(now);
        while self.history.len() > self.delay_ticks + 1 {
            self.history.pop_front();
        }
        let then = self.history.front().copied().unwrap_or(now);
        // a receiver that repeats a fix exactly in flight has frozen (real
        // fixes always carry noise and motion)
        let flying = s.range_m.is_none_or(|h| h > 0.05);
        if let Some(g) = s.gps.filter(|g| g.fix_type >= 3) {
            if flying
                && self
                    .prev_fix
                    .is_some_and(|p| p.pos == g.pos && p.vel == g.vel)
            {
                self.frozen_fixes += 1;
            } else {
                self.frozen_fixes = 0;
            }
            self.prev_fix = Some(g);
        }
        let frozen = self.frozen_fixes >= 2;
        // fix to fix: a fix must follow from the one before it (its
        // position moved as their velocities say, its velocity changed no
        // faster than the vehicle can accelerate), within the receiver's
        // stated accuracy. Garbage fixes never follow from each other, so
        // they are refused however wide the filter's own gate has grown.
        let mut plausible = true;
        if let Some(g) = s.gps.filter(|g| g.fix_type >= 3) {
            if let Some((g0, t0)) = self.last_fix_seen {
                let t = (s.tick - t0) as f64 * dt;
                if t <= FIX_COMPARE_S {
                    let sig_h = self.r_gps_h.max(g.eph.max(g0.eph) / 1.5);
                    let sig_v = self.r_gps_v.max(g.epv.max(g0.epv) / 1.5);
                    let sig_vel = self.r_gps_vel;
                    let slack = 0.5 * FIX_ACCEL_MAX * t * t;
                    plausible = (0..3).all(|i| {
                        let sig = if i < 2 { sig_h } else { sig_v };
                        let moved = g.pos[i] - g0.pos[i] - 0.5 * (g.vel[i] + g0.vel[i]) * t;
                        let dv = g.vel[i] - g0.vel[i];
                        moved.abs() <= 5.0 * std::f64::consts::SQRT_2 * sig + slack
                            && dv.abs()
                                <= 5.0 * std::f64::consts::SQRT_2 * sig_vel + FIX_ACCEL_MAX * t
                    });
                }
            }
            self.last_fix_seen = Some((g, s.tick));
            if !plausible {
                self.implausible_fixes += 1;
                self.rejected += 1;
                self.last_gps_vel = None;
            }
        }
        if let Some(g) = s.gps.filter(|g| g.fix_type >= 3 && !frozen && plausible) {
            // the whole fix passes its gates or none of it is used: one
            // wild component marks the receiver as wrong (a fix whose
            // velocity slips through alone would pull the estimate away)
            let hp = [1.0, 0.0, 0.0];
            let hv = [0.0, 1.0, 0.0];
            // innovation-based adaptive noise: when the fixes' innovations
            // stay larger than their predicted spread (a receiver later or
            // noisier than configured), their variance grows geometrically,
            // up to 10x the standard deviation; a consistent stream keeps
            // it at 1 (the mean of log NIS is below zero)
            {
                let [sp, sv] = self.gps_r_scale;
                let mut np = 0.0;
                let mut nv = 0.0;
                for i in 0..2 {
                    np += (g.pos[i] - then[i]).powi(2)
                        / (self.hor[i].p[0][0] + self.r_gps_h.powi(2) * sp);
                    nv += (g.vel[i] - then[3 + i]).powi(2)
                        / (self.hor[i].p[1][1] + self.r_gps_vel.powi(2) * sv);
                }
                np += (g.pos[2] - then[2]).powi(2) / (self.ver.p[0][0] + self.r_gps_v.powi(2) * sp);
                nv +=
                    (g.vel[2] - then[5]).powi(2) / (self.ver.p[1][1] + self.r_gps_vel.powi(2) * sv);
                let step = |s: f64, nis: f64| {
                    if nis.is_finite() {
                        (s * nis.clamp(1e-3, R_SCALE_NIS_CAP).powf(R_SCALE_RATE))
                            .clamp(1.0, R_SCALE_MAX)
                    } else {
                        s
                    }
                };
                self.gps_r_scale = [step(sp, np / 3.0), step(sv, nv / 3.0)];
            }
            let [sp, sv] = self.gps_r_scale;
            let rh = self.r_gps_h.powi(2) * sp;
            let rv = self.r_gps_vel.powi(2) * sv;
            let rz = self.r_gps_v.powi(2) * sp;
            let nis3 = |k: &Kf<3>, h: &[f64; 3], y: f64, r: f64| {
                let s: f64 = (0..3)
                    .map(|i| h[i] * (0..3).map(|j| k.p[i][j] * h[j]).sum::<f64>())
                    .sum::<f64>()
                    + r;
                y * y / s
            };
            let nis4 = |k: &Kf<4>, i: usize, y: f64, r: f64| y * y / (k.p[i][i] + r);
            let mut worst: f64 = 0.0;
            for i in 0..2 {
                worst = worst.max(nis3(&self.hor[i], &hp, g.pos[i] - then[i], rh));
                worst = worst.max(nis3(&self.hor[i], &hv, g.vel[i] - then[3 + i], rv));
            }
            // a receiver whose velocities disagree with the IMU (variance
            // multiplier past 10) is not used for the height while the
            // barometer is healthy: late climb rates would drive the height
            // loop into an oscillation through the accelerometer bias
            let baro_ok = self
                .last_baro_ok
                .is_some_and(|t| (s.tick - t) as f64 * dt < TIMEOUT_S);
            let vertical = sv < 10.0 || !baro_ok;
            // GNSS height enters the height only as the reference (chosen
            // or fallen back to); otherwise its bias is learnt from it
            let gnss_height = vertical && self.active_ref == HeightRef::Gnss;
            let y_hgt = g.pos[2] - self.gnss_hgt_bias - then[2];
            if gnss_height {
                worst = worst.max(nis4(&self.ver, 0, y_hgt, rz));
            }
            if vertical {
                worst = worst.max(nis4(&self.ver, 1, g.vel[2] - then[5], rv));
            }
            let ok = worst.is_finite() && worst <= GATE;
            if ok {
                for i in 0..2 {
                    let (nis, _) = self.hor[i].update(&hp, g.pos[i] - then[i], rh);
                    self.nis_gps = nis;
                    self.nis_sum[0] += nis;
                    self.nis_n[0] += 1;
                    let _ = self.hor[i].update(&hv, g.vel[i] - then[3 + i], rv);
                }
                if gnss_height {
                    let _ = self.ver.update(&[1.0, 0.0, 0.0, 0.0], y_hgt, rz);
                }
                self.learn_gnss_bias(g.pos[2] - then[2], baro_ok);
                if vertical {
                    let _ = self
                        .ver
                        .update(&[0.0, 1.0, 0.0, 0.0], g.vel[2] - then[5], rv);
                }
                if let Some(t0) = self.last_gps_ok {
                    // the receiver's rate, as it delivers (a slow one
                    // is not stale between its fixes)
                    let gap = (s.tick - t0) as f64 * dt;
                    self.fix_interval += 0.2 * (gap.min(1.0) - self.fix_interval);
                }
                self.last_gps_ok = Some(s.tick);
                self.rejected_run = 0;
                self.run_start = None;
            } else {
                self.nis_gps = worst;
                self.rejected += 1;
                self.rejected_run += 1;
                // fixes that agree with each other (the position moved as
                // the first fix's velocity says, within 5 sigma) but not
                // with the estimate: after half a second of them, the
                // estimate has diverged; reset to the receiver (EKF2 does
                // the same). Wild fixes never agree, so they never reset.
                match self.run_start {
                    None => self.run_start = Some((g, s.tick)),
                    Some((g0, t0)) => {
                        let t = (s.tick - t0) as f64 * dt;
                        let tol = 5.0 * (self.r_gps_h * 2f64.sqrt() + self.r_gps_vel * t);
                        let agree = (0..2).all(|i| {
                            let pred = g0.pos[i] + 0.5 * (g0.vel[i] + g.vel[i]) * t;
                            (g.pos[i] - pred).abs() < tol + 0.5 * t * t
                        });
                        if !agree {
                            self.run_start = Some((g, s.tick));
                        } else if t >= 0.5 {
                            self.reset_to(&g, self.delay_ticks as f64 * dt, baro_ok);
                            self.last_gps_ok = Some(s.tick);
                            self.rejected_run = 0;
                            self.run_start = None;
                        }
                    }
                }
            }
            // the acceleration GNSS sees, to take out of the attitude's
            // gravity reference (only from fixes that passed the gates)
            if !ok {
                self.last_gps_vel = None;
            } else if let Some((v0, t0)) = self.last_gps_vel {
                let t = (s.tick - t0) as f64 * dt;
                if t > 0.0 && self.fw_n > 0 {
                    // differentiated GNSS velocity is noisy: averaged over
                    // about a second, by time (an intermittent receiver's
                    // average lags no more than a steady one's); the
                    // accelerometer's mean over the same interval is
                    // averaged alike, so a slow receiver's coarse steps
                    // do not read as a tilt
                    let k = 1.0 - (-t / REFERENCE_TAU_S).exp();
                    let n = f64::from(self.fw_n);
                    for i in 0..3 {
                        let a = (g.vel[i] - v0[i]) / t;
                        self.gps_accel[i] += k * (a - self.gps_accel[i]);
                        self.fw_lp[i] += k * (self.fw_sum[i] / n - self.fw_lp[i]);
                    }
                }
            }
            if ok {
                self.fw_sum = [0.0; 3];
                self.fw_n = 0;
                self.last_gps_vel = Some((g.vel, s.tick));
            }
        }
        // without fresh fixes there is no acceleration reference: level on
        // gravity alone (a stale one would tilt the attitude); nor from a
        // receiver whose velocities disagree with the IMU (a late one would
        // tilt the attitude with its lag and drive the position loop into
        // a growing oscillation)
        let stale_s = (2.5 * self.fix_interval).clamp(0.3, 1.0);
        if self
            .last_gps_ok
            .is_none_or(|t| (s.tick - t) as f64 * dt > stale_s)
            || (self.gps_r_scale[1] >= 10.0 && self.recovering == 0)
        {
            self.gps_accel = [0.0; 3];
            // both averages start again from rest together
            self.fw_lp = [0.0, 0.0, 9.81];
            self.fw_sum = [0.0; 3];
            self.fw_n = 0;
            self.last_gps_vel = None;
            self.gps_reference = false;
            self.reference_since = None;
        } else {
            // a reference only once both averages have settled: freshly
            // restarted, they would both read rest and level a turning
            // vehicle against gravity alone
            let t0 = *self.reference_since.get_or_insert(s.tick);
            self.gps_reference = (s.tick - t0) as f64 * dt >= REFERENCE_TAU_S;
        }
        if let Some(b) = s.baro {
            if self.prev_baro == Some(b) {
                self.baro_repeats = self.baro_repeats.saturating_add(1);
            } else {
                self.baro_repeats = 0;
            }
            self.prev_baro = Some(b);
        }
        let stuck = self.baro_noisy && self.baro_repeats >= 4;
        if stuck && s.baro.is_some() {
            self.rejected += 1;
        }
        if let Some(b) = s.baro.filter(|_| !stuck) {
            let y = b - (self.ver.x[0] + self.ver.x[3]);
            let (nis, ok) = self
                .ver
                .update(&[1.0, 0.0, 0.0, 1.0], y, self.r_baro.powi(2));
            self.nis_baro = nis;
            if ok {
                self.nis_sum[1] += nis;
                self.nis_n[1] += 1;
                self.last_baro_ok = Some(s.tick);
            } else {
                self.rejected += 1;
            }
        }
        if let Some(h) = s.range_m.filter(|h| *h < 5.0) {
            let y = h - self.ver.x[0];
            let (_, ok) = self
                .ver
                .update(&[1.0, 0.0, 0.0, 0.0], y, self.r_range.powi(2));
            if !ok && self.resting {
                // standing on the ground the height is the range finder's,
                // whatever the filter made of a fall or an impact
                self.ver.reset_state(0, h, self.r_range.powi(2));
            }
        }
        if self.resting {
            // at rest the velocity is zero (EKF2's zero-velocity update on
            // the ground); a filter that disagrees by more than the gate
            // (after a crash, clipped accelerometer) is reset to it
            const R_ZUPT: f64 = 0.05;
            for k in self.hor.iter_mut() {
                if !k.update(&[0.0, 1.0, 0.0], -k.x[1], R_ZUPT * R_ZUPT).1 {
                    k.reset_state(1, 0.0, R_ZUPT * R_ZUPT);
                }
            }
            let k = &mut self.ver;
            if !k.update(&[0.0, 1.0, 0.0, 0.0], -k.x[1], R_ZUPT * R_ZUPT).1 {
                k.reset_state(1, 0.0, R_ZUPT * R_ZUPT);
            }
        }
        // the altitude loop's thrust measurement: the body-z specific force,
        // low-passed at about 30 Hz against the accelerometer's noise
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * 30.0 * dt).exp();
        let f = if self.accel_check.failed {
            // the thrust that holds the height at this tilt
            9.81 / r[2][2].clamp(0.5, 1.0)
        } else {
            s.accel[2]
        };
        self.f_z += alpha * (f - self.f_z);
        let fresh = |t: Option<u64>| t.is_some_and(|t| (s.tick - t) as f64 * dt <= TIMEOUT_S);
        let gps_ok = fresh(self.last_gps_ok);
        self.choose_height_ref(
            fresh(self.last_baro_ok),
            gps_ok,
            s.range_m.is_some_and(|h| h < 5.0),
        );
        Estimate {
            pos: [self.hor[0].x[0], self.hor[1].x[0], self.ver.x[0]],
            vel: [self.hor[0].x[1], self.hor[1].x[1], self.ver.x[1]],
            att: self.att,
            // a failed gyro's rates reach the rate loop low-passed (its
            // noise would otherwise hold the motors at their limits and
            // leave no thrust for the height)
            rate: if self.gyro_check.failed {
                self.gyro_lp
            } else {
                std::array::from_fn(|i| s.gyro[i] - self.gyro_bias[i])
            },
            specific_force_z: self.f_z,
            height_agl: s.range_m,
            pos_var: [self.hor[0].p[0][0], self.hor[1].p[0][0], self.ver.p[0][0]],
            vel_var: [self.hor[0].p[1][1], self.hor[1].p[1][1], self.ver.p[1][1]],
            position_valid: gps_ok,
            height_valid: fresh(self.last_baro_ok) || gps_ok,
            attitude_aligned: self.bias_aligned,
            accel_valid: !self.accel_check.failed,
        }
    }

    fn box_clone(&self) -> Box<dyn Estimator> {
        Box::new(self.clone())
    }

    fn realign(&mut self) {
        let keep = (
            self.r_gps_h,
            self.r_gps_v,
            self.r_gps_vel,
            self.r_baro,
            self.r_range,
        );
        self.aligned = false;
        self.bias_aligned = false;
        self.rest_sum = [0.0; 3];
        self.rest_n = 0;
        self.rest_s = 0.0;
        self.last_fix_seen = None;
        self.att = [0.0; 3];
        self.gyro_bias = [0.0; 3];
        self.hor = [Kf::new([1.0, 0.25, 0.1]); 2];
        self.ver = Kf::new([1.0, 0.25, 0.1, 1.0]);
        self.history.clear();
        self.last_gps_vel = None;
        self.gps_reference = false;
        self.prev_fix = None;
        self.frozen_fixes = 0;
        self.rejected_run = 0;
        self.run_start = None;
        (
            self.r_gps_h,
            self.r_gps_v,
            self.r_gps_vel,
            self.r_baro,
            self.r_range,
        ) = keep;
    }

    fn imu_resumed(&mut self, gap_s: f64) {
        // the horizontal velocity went unpredicted through the gap: open
        // its variance to what the gap could have made of it (a tilt of up
        // to 45 deg), so that the next fixes set it
        let dv = 9.81 * gap_s;
        for h in self.hor.iter_mut() {
            let (x, var) = (h.x[1], h.p[1][1] + dv * dv);
            h.reset_state(1, x, var);
        }
        self.gps_r_scale = [1.0; 2];
        self.recovering = (RECOVER_S / self.tick_s).round() as u64;
    }

    fn name(&self) -> &'static str {
        "ins"
    }

    fn set_height_ref(&mut self, r: HeightRef) {
        self.height_ref = r;
    }

    fn active_height_ref(&self) -> Option<HeightRef> {
        Some(self.active_ref)
    }

    fn consistency(&self) -> Option<[f64; 2]> {
        let m = |i: usize| {
            if self.nis_n[i] > 0 {
                self.nis_sum[i] / self.nis_n[i] as f64
            } else {
                0.0
            }
        };
        Some([m(0), m(1)])
    }
}
