//! The simulated world: the plant (Eq. 17-19) with its ground contact, the
//! air (wind, turbulence, gusts), the injected faults, the battery, and the
//! sensors the autopilot reads.
//!
//! Shaped like ArduPilot's `SIM_Aircraft`: [`World::step`] takes motor
//! commands only (`update(input)`), and [`World::sensors`] gives what the
//! autopilot may see (`fill_fdm`), with noise added in one place
//! ([`sensors::SensorModel`]). Every random number comes from one
//! generator seeded by `sensors.seed`. Truth is read only by
//! [`World::truth`], for telemetry's ground truth and the experiments' metrics.

pub mod battery;
pub mod environment;
pub mod sensors;

use crate::config::{Config, SensorConfig};
use crate::model::{Plant, PlantParams, PlantState};
use battery::{Battery, BatteryParams};
use environment::Environment;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use sensors::SensorModel;
pub use sensors::{
    BatteryReading, EscReading, GpsFix, Sensor, SensorData, SensorFault, SensorFaults,
};

/// The battery is stepped every this many physics ticks.
const BATTERY_EVERY: u64 = 10;

/// Plant, air, faults, battery and sensors.
#[derive(Debug, Clone)]
pub struct World {
    plant: Plant,
    battery: Battery,
    tick: u64,
    rng: Pcg64Mcg,
    env: Environment,
    sensors: SensorModel,
    /// the readings of the last step
    last: SensorData,
}

/// What really happened this tick (ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    pub state: PlantState,
    /// world-frame acceleration over the last step [m/s^2]
    pub accel: [f64; 3],
    /// PWM the motors held over the last step
    pub pwm: [f64; 4],
    /// per-motor effectiveness (the injected fault), 1 healthy
    pub effectiveness: [f64; 4],
    /// resting on the ground
    pub on_ground: bool,
    /// speed of the last ground contact if it happened this step [m/s]
    pub impact_speed: f64,
    /// the air's velocity [m/s]
    pub wind: [f64; 3],
}

impl World {
    /// The vehicle at rest on the ground at home, motors off.
    pub fn new(cfg: &Config) -> World {
        let mut plant = Plant::new(PlantParams::from_config(&cfg.plant));
        plant.ground = true;
        plant.on_ground = true;
        plant.specific_force_z = cfg.plant.gravity_m_s2;
        let mut rng = Pcg64Mcg::seed_from_u64(cfg.sensors.seed);
        let sensors = SensorModel::new(&cfg.sensors, cfg.plant.dt_s, &mut rng);
        let mut w = World {
            plant,
            battery: Battery::new(BatteryParams::default()),
            tick: 0,
            rng,
            env: Environment::new(&cfg.wind),
            sensors,
            last: placeholder(),
        };
        w.sample();
        w
    }

    /// Removes the ground and places the vehicle in hover at `z`, as the
    /// paper's experiments start.
    pub fn set_hover(&mut self, z: f64) {
        self.plant.ground = false;
        self.plant.set_hover(z);
        self.sensors.clear_delay_line();
        self.sample();
    }

    /// Time step [s].
    pub fn dt(&self) -> f64 {
        self.plant.params.dt
    }

    /// Holds `pwm` on the motors for one step and advances the air, the
    /// physics (the battery at a tenth of the rate: the pack changes
    /// slowly) and the sensors.
    pub fn step(&mut self, pwm: [f64; 4]) {
        let dt = self.plant.params.dt;
        if !self.env.is_calm() {
            let s = &self.plant.state;
            let w = self.plant.wind;
            let air = ((s.vel[0] - w[0]).powi(2) + (s.vel[1] - w[1]).powi(2)).sqrt();
            self.plant.wind = self.env.step(s.pos[2], air, dt, &mut self.rng);
            if self.plant.on_ground {
                // resting: the wind does not push it along the ground
                self.plant.wind = [0.0; 3];
            }
        }
        self.plant.set_pwm(pwm);
        self.plant.step();
        if self.tick.is_multiple_of(BATTERY_EVERY) {
            let dt = dt * BATTERY_EVERY as f64;
            self.battery.step(&self.plant.state.thrust, dt);
        }
        self.tick += 1;
        self.sample();
    }

    fn sample(&mut self) {
        let dt = self.plant.params.dt;
        let mut s = self
            .sensors
            .sample(&self.plant, self.tick, dt, &mut self.rng);
        self.fill_esc_battery(&mut s);
        self.last = s;
    }

    fn fill_esc_battery(&self, s: &mut SensorData) {
        let p = &self.plant;
        let b = &self.battery;
        let volts = b.voltage.max(1.0);
        s.esc = std::array::from_fn(|i| {
            let t = p.state.thrust[i].max(0.0);
            EscReading {
                pwm: p.pwm[i],
                thrust_ratio: p.effectiveness[i],
                current_a: b.params.k_w * t * t.sqrt() / volts,
            }
        });
        s.battery = BatteryReading {
            voltage: b.voltage,
            current: b.current,
            remaining: b.remaining(),
            consumed_mah: b.consumed_mah,
            consumed_j: b.consumed_j,
            time_remaining_s: b.time_remaining_s(),
            cells: b.params.cells,
        };
    }

    /// Injects a fault: the effectiveness of `motors` (0-based) becomes `e`.
    pub fn set_effectiveness(&mut self, motors: &[usize], e: f64) {
        for &i in motors {
            if let Some(m) = self.plant.effectiveness.get_mut(i) {
                *m = e;
            }
        }
        let mut s = self.last;
        self.fill_esc_battery(&mut s);
        self.last = s;
    }

    pub fn effectiveness(&self) -> [f64; 4] {
        self.plant.effectiveness
    }

    /// Sensor faults in force.
    pub fn sensor_faults(&self) -> SensorFaults {
        self.sensors.faults
    }

    pub fn set_sensor_faults(&mut self, f: SensorFaults) {
        self.sensors.faults = f;
    }

    /// The barometer's drift so far [m] (what a barometer-referenced height
    /// follows).
    pub fn baro_drift(&self) -> f64 {
        self.sensors.baro_drift()
    }

    pub fn sensor_config(&self) -> &SensorConfig {
        self.sensors.config()
    }

    /// Changes the noise figures live (biases and drift are kept).
    pub fn set_sensor_config(&mut self, c: &SensorConfig) {
        self.sensors.set_config(c);
    }

    pub fn environment(&mut self) -> &mut Environment {
        &mut self.env
    }

    pub fn wind_config(&self) -> &crate::config::WindConfig {
        self.env.config()
    }

    /// Sets the battery capacity [mAh] (BAT1_CAPACITY); the charge used so
    /// far is kept.
    pub fn set_battery_capacity(&mut self, mah: f64) {
        self.battery.params.capacity_mah = mah;
    }

    pub fn battery_capacity(&self) -> f64 {
        self.battery.params.capacity_mah
    }

    /// The sensors' readings of the last step.
    pub fn sensors(&self) -> SensorData {
        self.last
    }

    /// The latest readings, borrowed (no copy).
    pub fn sensors_ref(&self) -> &SensorData {
        &self.last
    }

    /// Ground truth.
    pub fn truth(&self) -> Truth {
        let p = &self.plant;
        Truth {
            state: p.state,
            accel: p.accel,
            pwm: p.pwm,
            effectiveness: p.effectiveness,
            on_ground: p.on_ground,
            impact_speed: p.impact_speed,
            wind: p.wind,
        }
    }

    /// The plant, read-only (parameters and state for the experiments).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

fn placeholder() -> SensorData {
    SensorData {
        tick: 0,
        gyro: [0.0; 3],
        accel: [0.0; 3],
        specific_force_z: 0.0,
        attitude: [0.0; 3],
        position: [0.0; 3],
        velocity: [0.0; 3],
        baro: None,
        gps: None,
        gps_last: GpsFix::default(),
        baro_hold: 0.0,
        mag: [0.0; 3],
        range_m: None,
        accel_clipping: [0; 3],
        imu_lost: [false; 2],
        esc: [EscReading::default(); 4],
        battery: BatteryReading::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_sensors_read_the_truth() {
        let cfg = Config::default();
        let mut w = World::new(&cfg);
        let hover = w.plant().params.pwm_hover();
        for _ in 0..200 {
            w.step([hover * 1.2; 4]);
        }
        let s = w.sensors();
        let t = w.truth();
        assert_eq!(s.position, t.state.pos);
        assert_eq!(s.velocity, t.state.vel);
        assert_eq!(s.attitude, t.state.att);
        assert_eq!(s.gyro, t.state.rate);
        assert_eq!(s.range_m, Some(t.state.pos[2]));
        assert_eq!(s.specific_force_z, w.plant().specific_force_z);
        assert!(t.state.pos[2] > 0.0, "lifted off: {:?}", t.state.pos);
        assert!(s.battery.consumed_mah > 0.0);
    }

    #[test]
    fn a_fault_shows_on_the_esc_and_not_elsewhere() {
        let cfg = Config::default();
        let mut w = World::new(&cfg);
        w.set_effectiveness(&[2], 0.25);
        let s = w.sensors();
        assert_eq!(s.esc[2].thrust_ratio, 0.25);
        assert_eq!(s.esc[0].thrust_ratio, 1.0);
        assert_eq!(w.effectiveness(), [1.0, 1.0, 0.25, 1.0]);
    }

    #[test]
    fn without_ground_there_is_no_range_reading() {
        let cfg = Config::default();
        let mut w = World::new(&cfg);
        w.set_hover(3.0);
        assert_eq!(w.sensors().range_m, None);
        assert_eq!(w.sensors().position[2], 3.0);
    }

    fn typical(seed: u64) -> World {
        let cfg = crate::config::load(
            None,
            &[
                "sensors.profile=\"typical\"".into(),
                format!("sensors.seed={seed}"),
            ],
        )
        .unwrap();
        let mut w = World::new(&cfg);
        w.set_hover(10.0);
        w
    }

    #[test]
    fn typical_sensors_have_the_configured_spread_and_rates() {
        let mut w = typical(3);
        let hover = w.plant().params.pwm_hover();
        let cfg = w.sensor_config().clone();
        let (mut baro, mut gps) = (Vec::new(), Vec::new());
        let mut az = Vec::new();
        for _ in 0..20_000 {
            w.step([hover; 4]);
            let s = w.sensors();
            let z = w.truth().state.pos[2];
            if let Some(b) = s.baro {
                baro.push(b - z);
            }
            if let Some(g) = s.gps {
                gps.push(g.pos[0] - w.truth().state.pos[0]);
            }
            az.push(s.accel[2]);
        }
        let sd = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
        };
        // 20 s: 1000 baro samples at 50 Hz, about 200 fixes at 10 Hz
        assert_eq!(baro.len(), 1000);
        assert!((195..=200).contains(&gps.len()), "{} fixes", gps.len());
        assert!(
            (sd(&baro) - cfg.baro_noise_m).abs() < 0.05,
            "baro sd {}",
            sd(&baro)
        );
        assert!(
            (sd(&gps) - cfg.gps_noise_h_m).abs() < 0.08,
            "gps sd {}",
            sd(&gps)
        );
        let want = cfg.accel_noise_density * 1000f64.sqrt();
        assert!(
            (sd(&az) - want).abs() < 0.3 * want,
            "accel sd {} want {want}",
            sd(&az)
        );
    }

    #[test]
    fn one_seed_gives_one_flight_and_another_seed_another() {
        let run = |seed| {
            let mut w = typical(seed);
            let hover = w.plant().params.pwm_hover();
            let mut out = Vec::new();
            for _ in 0..2000 {
                w.step([hover; 4]);
                let s = w.sensors();
                out.push((s.accel, s.gyro, s.baro, s.gps.map(|g| g.pos)));
            }
            out
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn the_gps_fix_arrives_after_its_delay() {
        let mut w = typical(1);
        let hover = w.plant().params.pwm_hover();
        let first = (0..1000u64)
            .find(|_| {
                w.step([hover; 4]);
                w.sensors().gps.is_some()
            })
            .unwrap();
        // taken at tick 0 (10 Hz), out 110 ms (110 ticks) later, after
        // step number 110
        assert_eq!(first + 1, 110, "first fix at tick {}", first + 1);
    }
}
