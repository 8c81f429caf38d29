//! What the autopilot can measure: IMU (gyro, accelerometer), barometer,
//! GNSS, magnetometer, a downward range finder, ESC telemetry and a battery
//! monitor, with the noise, biases, drift, quantisation, rates and delay of
//! [`crate::config::SensorConfig`]. Every random number comes from the
//! world's one seeded generator, so one seed gives one flight, bit for bit.
//!
//! The ideal references (`attitude`, `position`, `velocity`) are the truth;
//! only the truth pass-through estimator reads them.

use crate::config::SensorConfig;
use crate::model::{rotation, Plant};
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use std::collections::VecDeque;

/// One ESC's telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscReading {
    /// PWM the motor holds
    pub pwm: f64,
    /// thrust delivered over thrust commanded (1 healthy; a failed motor or
    /// a broken prop reads lower), as PX4's failure detector infers it
    pub thrust_ratio: f64,
    /// current the ESC draws [A]: the rotor's power (the battery model's
    /// k_w T^1.5) over the pack voltage; a stopped motor draws none
    pub current_a: f64,
}

impl Default for EscReading {
    /// Idle and healthy (the world fills in the real telemetry).
    fn default() -> Self {
        EscReading {
            pwm: 0.0,
            thrust_ratio: 1.0,
            current_a: 0.0,
        }
    }
}

/// The battery monitor (a smart battery's fuel gauge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryReading {
    pub voltage: f64,
    pub current: f64,
    /// remaining fraction in [0, 1]
    pub remaining: f64,
    pub consumed_mah: f64,
    pub consumed_j: f64,
    pub time_remaining_s: Option<f64>,
    pub cells: u32,
}

impl Default for BatteryReading {
    /// A full pack not yet measured (the world fills in the real reading).
    fn default() -> Self {
        BatteryReading {
            voltage: 0.0,
            current: 0.0,
            remaining: 1.0,
            consumed_mah: 0.0,
            consumed_j: 0.0,
            time_remaining_s: None,
            cells: 0,
        }
    }
}

/// One GNSS fix (world frame from home).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GpsFix {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    /// horizontal and vertical accuracy the receiver reports [m]
    pub eph: f64,
    pub epv: f64,
    pub satellites: u8,
    /// 0 no fix, 3 3-D fix
    pub fix_type: u8,
}

/// Sensor faults (MAV_CMD_INJECT_FAILURE units and types).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SensorFault {
    #[default]
    None,
    /// no data
    Off,
    /// the last value, frozen
    Stuck,
    /// random values
    Garbage,
    /// a wrong value (an offset: 20 m for GPS and baro)
    Wrong,
    /// a fifth of the rate (GPS 10 -> 2 Hz, baro 50 -> 10 Hz)
    Slow,
    /// half a second later than it was measured
    Delayed,
    /// each sample lost with probability one half
    Intermittent,
}

impl SensorFault {
    /// Every fault type, in MAV_CMD_INJECT_FAILURE's order (FAILURE_TYPE 0-7).
    pub const ALL: [SensorFault; 8] = [
        SensorFault::None,
        SensorFault::Off,
        SensorFault::Stuck,
        SensorFault::Garbage,
        SensorFault::Wrong,
        SensorFault::Slow,
        SensorFault::Delayed,
        SensorFault::Intermittent,
    ];

    /// FAILURE_TYPE number.
    pub fn code(self) -> u8 {
        SensorFault::ALL
            .iter()
            .position(|f| *f == self)
            .unwrap_or(0) as u8
    }

    /// The fault of FAILURE_TYPE `code`.
    pub fn from_code(code: f32) -> Option<SensorFault> {
        if code.fract() != 0.0 || !(0.0..8.0).contains(&code) {
            return None;
        }
        Some(SensorFault::ALL[code as usize])
    }
}

/// Extra delay of a DELAYED sensor [s].
pub const FAULT_DELAY_S: f64 = 0.5;
/// Rate divisor of a SLOW sensor.
pub const FAULT_SLOW_DIVISOR: u64 = 5;

/// The sensors a fault can be injected into (MAV_CMD_INJECT_FAILURE units).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    Gyro,
    Accel,
    Mag,
    Baro,
    Gps,
}

impl Sensor {
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Gyro => "gyro",
            Sensor::Accel => "accelerometer",
            Sensor::Mag => "magnetometer",
            Sensor::Baro => "barometer",
            Sensor::Gps => "GPS",
        }
    }

    /// Whether this sensor simulates `fault` (OK always).
    pub fn supports(self, fault: SensorFault) -> bool {
        use SensorFault::*;
        match self {
            Sensor::Gps | Sensor::Baro => true,
            Sensor::Mag => matches!(fault, None | Off | Stuck | Garbage | Wrong),
            // PX4's SITL IMU (simulator_mavlink) takes OFF and STUCK; the
            // garbage here is this simulator's own
            Sensor::Gyro | Sensor::Accel => matches!(fault, None | Off | Stuck | Garbage),
        }
    }

    /// The supported fault types as "NAME code" list, for messages.
    pub fn supported_list(self) -> String {
        SensorFault::ALL
            .iter()
            .filter(|f| self.supports(**f))
            .map(|f| format!("{} {}", f.name().to_uppercase(), f.code()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl SensorFault {
    pub fn name(self) -> &'static str {
        match self {
            SensorFault::None => "ok",
            SensorFault::Off => "off",
            SensorFault::Stuck => "stuck",
            SensorFault::Garbage => "garbage",
            SensorFault::Wrong => "wrong",
            SensorFault::Slow => "slow",
            SensorFault::Delayed => "delayed",
            SensorFault::Intermittent => "intermittent",
        }
    }
}

/// Faults per sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorFaults {
    pub gps: SensorFault,
    pub baro: SensorFault,
    pub mag: SensorFault,
    pub accel: SensorFault,
    pub gyro: SensorFault,
}

/// All sensor readings of one tick (world frame x north, y west, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorData {
    /// physics tick the readings were taken at
    pub tick: u64,
    /// gyro: the rates of roll, pitch and yaw [rad/s] (this plant integrates
    /// its Euler angles, Eq. 17)
    pub gyro: [f64; 3],
    /// accelerometer: specific force, body frame [m/s^2]
    pub accel: [f64; 3],
    /// its body-z component
    pub specific_force_z: f64,
    /// ideal references (truth), for the truth estimator only
    pub attitude: [f64; 3],
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// a barometer sample taken this tick: altitude above home [m]
    pub baro: Option<f64>,
    /// a GNSS fix that arrived this tick (it describes the vehicle
    /// `gps_delay_s` ago)
    pub gps: Option<GpsFix>,
    /// the latest fix, for telemetry
    pub gps_last: GpsFix,
    /// the latest barometer altitude, for telemetry
    pub baro_hold: f64,
    /// magnetometer, body frame [gauss]
    pub mag: [f64; 3],
    /// downward range finder: height above the ground [m] (None: no
    /// ground in range, as in the paper's experiments)
    pub range_m: Option<f64>,
    /// accelerometer readings clipped so far, per axis (body x, y, z)
    pub accel_clipping: [u32; 3],
    /// no new sample from the gyro, the accelerometer (OFF or STUCK: PX4
    /// SITL's single IMU stops, or repeats a sample with a frozen
    /// timestamp that vehicle_imu drops; either way no data); `gyro` and
    /// `accel` then hold the last sample
    pub imu_lost: [bool; 2],
    pub esc: [EscReading; 4],
    pub battery: BatteryReading,
}

impl SensorData {
    /// The latest barometer altitude (this tick's sample or the position's
    /// height when the barometer has not sampled).
    pub fn baro_last(&self) -> f64 {
        self.baro.unwrap_or(self.baro_hold)
    }
}

/// The sensors' internal state: biases, drift, sample clocks, the GNSS delay line.
#[derive(Debug, Clone)]
pub struct SensorModel {
    cfg: SensorConfig,
    ideal: bool,
    accel_bias: [f64; 3],
    gyro_bias: [f64; 3],
    baro_drift: f64,
    baro_every: u64,
    gps_every: u64,
    gps_delay_ticks: u64,
    dt: f64,
    /// fixes waiting out the receiver's delay, with the tick they come out
    gps_line: VecDeque<(u64, GpsFix)>,
    gps_last: GpsFix,
    baro_last: f64,
    /// samples of a SLOW GPS and baro so far (every fifth passes)
    gps_slow_n: u64,
    baro_slow_n: u64,
    /// samples held back by a DELAYED GPS and baro, with their release tick
    gps_late: VecDeque<(u64, GpsFix)>,
    baro_late: VecDeque<(u64, f64)>,
    /// the earth's field, world frame [gauss]
    field: [f64; 3],
    pub faults: SensorFaults,
    clipping: [u32; 3],
    /// the last gyro and accelerometer samples (held while lost)
    imu_last: [[f64; 3]; 2],
}

fn normal(rng: &mut Pcg64Mcg) -> f64 {
    rng.sample(StandardNormal)
}

impl SensorFaults {
    pub fn set(&mut self, s: Sensor, f: SensorFault) {
        match s {
            Sensor::Gyro => self.gyro = f,
            Sensor::Accel => self.accel = f,
            Sensor::Mag => self.mag = f,
            Sensor::Baro => self.baro = f,
            Sensor::Gps => self.gps = f,
        }
    }
}

impl SensorModel {
    pub fn new(cfg: &SensorConfig, dt: f64, rng: &mut Pcg64Mcg) -> SensorModel {
        let ideal = cfg.is_noiseless();
        let mut bias = |s: f64| -> [f64; 3] {
            if s > 0.0 {
                [s * normal(rng), s * normal(rng), s * normal(rng)]
            } else {
                [0.0; 3]
            }
        };
        let accel_bias = bias(cfg.accel_bias_sigma);
        let gyro_bias = bias(cfg.gyro_bias_sigma);
        SensorModel {
            ideal,
            accel_bias,
            gyro_bias,
            baro_drift: 0.0,
            baro_every: ((1.0 / cfg.baro_rate_hz) / dt).round().max(1.0) as u64,
            gps_every: ((1.0 / cfg.gps_rate_hz) / dt).round().max(1.0) as u64,
            gps_delay_ticks: (cfg.gps_delay_s / dt).round() as u64,
            dt,
            gps_line: VecDeque::new(),
            gps_last: GpsFix::default(),
            baro_last: 0.0,
            gps_slow_n: 0,
            baro_slow_n: 0,
            gps_late: VecDeque::new(),
            baro_late: VecDeque::new(),
            field: cfg.earth_field(),
            faults: SensorFaults::default(),
            clipping: [0; 3],
            imu_last: [[0.0; 3]; 2],
            cfg: cfg.clone(),
        }
    }

    /// The barometer's drift so far (its reading minus the true height,
    /// noise aside) [m].
    pub fn baro_drift(&self) -> f64 {
        self.baro_drift
    }

    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// Forgets fixes still in the receiver (the vehicle was moved).
    pub fn clear_delay_line(&mut self) {
        self.gps_line.clear();
    }

    /// Noise figures changed live (SIM_* parameters): biases are kept.
    pub fn set_config(&mut self, cfg: &SensorConfig) {
        let faults = self.faults;
        let clipping = self.clipping;
        let (ab, gb, drift, last, line) = (
            self.accel_bias,
            self.gyro_bias,
            self.baro_drift,
            self.gps_last,
            std::mem::take(&mut self.gps_line),
        );
        let mut dummy = rand::SeedableRng::seed_from_u64(0);
        *self = SensorModel::new(cfg, self.dt, &mut dummy);
        self.faults = faults;
        self.accel_bias = ab;
        self.gyro_bias = gb;
        self.baro_drift = drift;
        self.gps_last = last;
        self.gps_line = line;
        self.clipping = clipping;
    }

    /// The readings at `tick` of the plant after its step of `dt`.
    pub fn sample(&mut self, p: &Plant, tick: u64, dt: f64, rng: &mut Pcg64Mcg) -> SensorData {
        let s = &p.state;
        let r = rotation(&s.att);
        // specific force: world acceleration plus gravity, in the body frame
        let f_w = [p.accel[0], p.accel[1], p.accel[2] + p.params.g];
        let mut accel = [0.0; 3];
        for i in 0..3 {
            accel[i] = r[0][i] * f_w[0] + r[1][i] * f_w[1] + r[2][i] * f_w[2];
        }
        // the resting vehicle: the ground carries the weight
        if p.on_ground {
            accel = [0.0, 0.0, p.params.g];
        }
        let mut gyro = s.rate;
        let mut mag = [0.0; 3];
        for i in 0..3 {
            mag[i] = r[0][i] * self.field[0] + r[1][i] * self.field[1] + r[2][i] * self.field[2];
        }
        let mut range = p.ground.then_some(s.pos[2].max(0.0));
        let mut baro = None;
        let mut gps = None;
        let c = &self.cfg;
        if self.ideal {
            // the paper's sensors: the body-z specific force exactly as the
            // plant computes it
            accel[2] = p.specific_force_z;
            if tick.is_multiple_of(self.baro_every) {
                baro = Some(s.pos[2]);
            }
            if tick.is_multiple_of(self.gps_every) {
                gps = Some(GpsFix {
                    pos: s.pos,
                    vel: s.vel,
                    eph: 0.01,
                    epv: 0.01,
                    satellites: c.gps_satellites,
                    fix_type: 3,
                });
            }
        } else {
            let sq = (1.0 / dt).sqrt();
            let sdt = dt.sqrt();
            for i in 0..3 {
                self.accel_bias[i] += c.accel_random_walk * sdt * normal(rng);
                self.gyro_bias[i] += c.gyro_random_walk * sdt * normal(rng);
                accel[i] += self.accel_bias[i] + c.accel_noise_density * sq * normal(rng);
                gyro[i] += self.gyro_bias[i] + c.gyro_noise_density * sq * normal(rng);
                mag[i] += c.mag_noise_gauss * normal(rng);
            }
            // the motors shake the frame: broadband (aliased) vibration
            if c.accel_vibration_m_s2 > 0.0 && !p.on_ground {
                for a in accel.iter_mut() {
                    *a += c.accel_vibration_m_s2 * normal(rng);
                }
            }
            if let Some(h) = range.as_mut() {
                *h = (*h + c.range_noise_m * normal(rng)).max(0.0);
            }
            if tick.is_multiple_of(self.baro_every) {
                let t = self.baro_every as f64 * dt;
                self.baro_drift += c.baro_drift_m_per_sqrt_s * t.sqrt() * normal(rng);
                let mut z = s.pos[2] + self.baro_drift + c.baro_noise_m * normal(rng);
                if c.baro_quantum_m > 0.0 {
                    z = (z / c.baro_quantum_m).round() * c.baro_quantum_m;
                }
                baro = Some(z);
            }
            if tick.is_multiple_of(self.gps_every) {
                let h = c.gps_noise_h_m;
                let v = c.gps_noise_vel_m_s;
                gps = Some(GpsFix {
                    pos: [
                        s.pos[0] + h * normal(rng),
                        s.pos[1] + h * normal(rng),
                        s.pos[2] + c.gps_noise_v_m * normal(rng),
                    ],
                    vel: [
                        s.vel[0] + v * normal(rng),
                        s.vel[1] + v * normal(rng),
                        s.vel[2] + v * normal(rng),
                    ],
                    eph: (1.5 * h).max(0.01),
                    epv: (1.5 * c.gps_noise_v_m).max(0.01),
                    satellites: c.gps_satellites,
                    fix_type: 3,
                });
            }
        }
        // the receiver's delay: a fix comes out gps_delay_s after it was taken
        if self.gps_delay_ticks > 0 {
            if let Some(f) = gps.take() {
                self.gps_line.push_back((tick + self.gps_delay_ticks, f));
            }
            if self.gps_line.front().is_some_and(|(t, _)| *t <= tick) {
                gps = self.gps_line.pop_front().map(|(_, f)| f);
            }
        }
        self.apply_faults(
            tick, &mut baro, &mut gps, &mut mag, &mut accel, &mut gyro, rng,
        );
        // the accelerometer's range: beyond it, readings clip
        let lim = self.cfg.accel_range_m_s2;
        for (a, n) in accel.iter_mut().zip(self.clipping.iter_mut()) {
            if a.abs() > lim {
                *a = a.clamp(-lim, lim);
                *n = n.saturating_add(1);
            }
        }
        // a lost IMU sensor holds its last sample
        let lost = |f: SensorFault| matches!(f, SensorFault::Off | SensorFault::Stuck);
        if lost(self.faults.gyro) {
            gyro = self.imu_last[0];
        }
        if lost(self.faults.accel) {
            accel = self.imu_last[1];
        }
        self.imu_last = [gyro, accel];
        if let Some(f) = gps {
            self.gps_last = f;
        }
        if let Some(z) = baro {
            self.baro_last = z;
        }
        SensorData {
            tick,
            gyro,
            accel,
            specific_force_z: accel[2],
            attitude: s.att,
            position: s.pos,
            velocity: s.vel,
            baro,
            gps,
            gps_last: self.gps_last,
            baro_hold: self.baro_last,
            mag,
            range_m: range,
            accel_clipping: self.clipping,
            imu_lost: [lost(self.faults.gyro), lost(self.faults.accel)],
            esc: [EscReading::default(); 4],
            battery: BatteryReading::default(),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn apply_faults(
        &mut self,
        tick: u64,
        baro: &mut Option<f64>,
        gps: &mut Option<GpsFix>,
        mag: &mut [f64; 3],
        accel: &mut [f64; 3],
        gyro: &mut [f64; 3],
        rng: &mut Pcg64Mcg,
    ) {
        let f = self.faults;
        match f.gps {
            SensorFault::None => {}
            SensorFault::Off => {
                if gps.is_some() {
                    *gps = Some(GpsFix {
                        fix_type: 0,
                        satellites: 0,
                        eph: 99.0,
                        epv: 99.0,
                        ..self.gps_last
                    });
                }
            }
            SensorFault::Stuck => {
                if gps.is_some() {
                    *gps = Some(self.gps_last);
                }
            }
            SensorFault::Garbage => {
                if let Some(g) = gps.as_mut() {
                    for i in 0..3 {
                        g.pos[i] += 500.0 * normal(rng);
                        g.vel[i] += 50.0 * normal(rng);
                    }
                }
            }
            SensorFault::Wrong => {
                if let Some(g) = gps.as_mut() {
                    g.pos[0] += 20.0;
                }
            }
            SensorFault::Slow => {
                if gps.is_some() {
                    self.gps_slow_n += 1;
                    if self.gps_slow_n % FAULT_SLOW_DIVISOR != 1 {
                        *gps = None;
                    }
                }
            }
            SensorFault::Delayed => {
                let late = (FAULT_DELAY_S / self.dt).round() as u64;
                if let Some(g) = gps.take() {
                    self.gps_late.push_back((tick + late, g));
                }
                if self.gps_late.front().is_some_and(|(t, _)| *t <= tick) {
                    *gps = self.gps_late.pop_front().map(|(_, g)| g);
                }
            }
            SensorFault::Intermittent => {
                if gps.is_some() && rng.random::<bool>() {
                    *gps = None;
                }
            }
        }
        if f.gps != SensorFault::Delayed {
            self.gps_late.clear();
        }
        if f.baro != SensorFault::Delayed {
            self.baro_late.clear();
        }
        match f.baro {
            SensorFault::None => {}
            SensorFault::Off => *baro = None,
            SensorFault::Stuck => {
                if baro.is_some() {
                    *baro = Some(self.baro_last);
                }
            }
            SensorFault::Garbage => {
                if let Some(z) = baro.as_mut() {
                    *z += 100.0 * normal(rng);
                }
            }
            SensorFault::Wrong => {
                if let Some(z) = baro.as_mut() {
                    *z += 20.0;
                }
            }
            SensorFault::Slow => {
                if baro.is_some() {
                    self.baro_slow_n += 1;
                    if self.baro_slow_n % FAULT_SLOW_DIVISOR != 1 {
                        *baro = None;
                    }
                }
            }
            SensorFault::Delayed => {
                let late = (FAULT_DELAY_S / self.dt).round() as u64;
                if let Some(z) = baro.take() {
                    self.baro_late.push_back((tick + late, z));
                }
                if self.baro_late.front().is_some_and(|(t, _)| *t <= tick) {
                    *baro = self.baro_late.pop_front().map(|(_, z)| z);
                }
            }
            SensorFault::Intermittent => {
                if baro.is_some() && rng.random::<bool>() {
                    *baro = None;
                }
            }
        }
        match f.mag {
            SensorFault::None => {}
            SensorFault::Off | SensorFault::Stuck => *mag = [0.0; 3],
            SensorFault::Garbage => *mag = [normal(rng), normal(rng), normal(rng)],
            SensorFault::Wrong => *mag = [-mag[0], -mag[1], mag[2]],
            // not simulated for the magnetometer (refused up front)
            SensorFault::Slow | SensorFault::Delayed | SensorFault::Intermittent => {}
        }
        if f.accel == SensorFault::Garbage {
            for a in accel.iter_mut() {
                *a += 20.0 * normal(rng);
            }
        }
        if f.gyro == SensorFault::Garbage {
            for g in gyro.iter_mut() {
                *g += 2.0 * normal(rng);
            }
        }
    }
}
