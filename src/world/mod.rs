//! The simulated world: the plant (Eq. 17-19) with its ground contact, the
//! injected faults, the battery, and the sensors the autopilot reads.
//!
//! Shaped like ArduPilot's `SIM_Aircraft`: [`World::step`] takes motor
//! commands only (`update(input)`), and [`World::sensors`] fills what the
//! autopilot may see (`fill_fdm`). The sensors are ideal here: every
//! reading is the true value, taken in one place so noise can be added
//! there. Truth is read only by [`World::truth`], for telemetry's ground
//! truth and for the experiments' metrics.

pub mod battery;
pub mod sensors;

use crate::config::Config;
use crate::model::{Plant, PlantParams, PlantState};
use battery::{Battery, BatteryParams};
pub use sensors::{BatteryReading, EscReading, SensorData};

/// The battery is stepped every this many physics ticks.
const BATTERY_EVERY: u64 = 10;

/// Plant, faults, battery and sensors.
#[derive(Debug, Clone)]
pub struct World {
    plant: Plant,
    battery: Battery,
    tick: u64,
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
}

impl World {
    /// The vehicle at rest on the ground at home, motors off.
    pub fn new(cfg: &Config) -> World {
        let mut plant = Plant::new(PlantParams::from_config(&cfg.plant));
        plant.ground = true;
        plant.on_ground = true;
        plant.specific_force_z = cfg.plant.gravity_m_s2;
        World {
            plant,
            battery: Battery::new(BatteryParams::default()),
            tick: 0,
        }
    }

    /// Removes the ground and places the vehicle in hover at `z`, as the
    /// paper's experiments start.
    pub fn set_hover(&mut self, z: f64) {
        self.plant.ground = false;
        self.plant.set_hover(z);
    }

    /// Time step [s].
    pub fn dt(&self) -> f64 {
        self.plant.params.dt
    }

    /// Holds `pwm` on the motors for one step and advances the physics
    /// (the battery at a tenth of the rate: the pack changes slowly).
    pub fn step(&mut self, pwm: [f64; 4]) {
        self.plant.set_pwm(pwm);
        self.plant.step();
        if self.tick % BATTERY_EVERY == 0 {
            let dt = self.plant.params.dt * BATTERY_EVERY as f64;
            self.battery.step(&self.plant.state.thrust, dt);
        }
        self.tick += 1;
    }

    /// Injects a fault: the effectiveness of `motors` (0-based) becomes `e`.
    pub fn set_effectiveness(&mut self, motors: &[usize], e: f64) {
        for &i in motors {
            if let Some(m) = self.plant.effectiveness.get_mut(i) {
                *m = e;
            }
        }
    }

    pub fn effectiveness(&self) -> [f64; 4] {
        self.plant.effectiveness
    }

    /// Sets the battery capacity [mAh] (BAT1_CAPACITY); the charge used so
    /// far is kept.
    pub fn set_battery_capacity(&mut self, mah: f64) {
        self.battery.params.capacity_mah = mah;
    }

    pub fn battery_capacity(&self) -> f64 {
        self.battery.params.capacity_mah
    }

    /// The sensors' readings now (ideal: equal to the truth).
    pub fn sensors(&self) -> SensorData {
        let p = &self.plant;
        let s = &p.state;
        let b = &self.battery;
        SensorData {
            tick: self.tick,
            gyro: s.rate,
            attitude: s.att,
            specific_force_z: p.specific_force_z,
            position: s.pos,
            velocity: s.vel,
            range_m: p.ground.then_some(s.pos[2].max(0.0)),
            esc: std::array::from_fn(|i| EscReading {
                pwm: p.pwm[i],
                thrust_ratio: p.effectiveness[i],
            }),
            battery: BatteryReading {
                voltage: b.voltage,
                current: b.current,
                remaining: b.remaining(),
                consumed_mah: b.consumed_mah,
                consumed_j: b.consumed_j,
                time_remaining_s: b.time_remaining_s(),
                cells: b.params.cells,
            },
        }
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
        }
    }

    /// The plant, read-only (parameters and state for the experiments).
    pub fn plant(&self) -> &Plant {
        &self.plant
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
        assert_eq!(s.range_m, Some(t.state.pos[2]));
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
}
