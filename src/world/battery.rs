//! A LiPo pack (not in the paper): open-circuit voltage falling with the
//! state of charge, an internal resistance that sags the terminal voltage
//! under load, and a discharge driven by the motors' electrical power.
//!
//! Rotor power from momentum theory, P_i = F_i^1.5 / (FM sqrt(2 rho A)),
//! folded into one coefficient `k_w` [W/N^1.5] per motor, plus a constant
//! avionics load. The warning levels are the autopilot's
//! ([`crate::autopilot::BatteryThresholds`]).

/// Pack and load parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryParams {
    /// series cells
    pub cells: u32,
    /// capacity [mAh]
    pub capacity_mah: f64,
    /// pack internal resistance [ohm]
    pub resistance_ohm: f64,
    /// rotor power coefficient [W / N^1.5] per motor
    pub k_w: f64,
    /// avionics load [W]
    pub avionics_w: f64,
}

impl Default for BatteryParams {
    fn default() -> Self {
        BatteryParams {
            cells: 4,
            capacity_mah: 5000.0,
            resistance_ohm: 0.03,
            // about 150 W to hover the paper's 1.4 kg quad (3.4 N a motor)
            k_w: 5.9,
            avionics_w: 5.0,
        }
    }
}

/// The pack's state.
#[derive(Debug, Clone)]
pub struct Battery {
    pub params: BatteryParams,
    /// charge used [mAh]
    pub consumed_mah: f64,
    /// energy used [J]
    pub consumed_j: f64,
    /// terminal voltage [V]
    pub voltage: f64,
    /// current [A]
    pub current: f64,
}

/// Open-circuit cell voltage [V] at state of charge `soc` in [0, 1]: 4.2 V
/// full, about 3.8 V at half charge, a knee below 10 % down to 3.0 V.
pub fn cell_ocv(soc: f64) -> f64 {
    let s = soc.clamp(0.0, 1.0);
    3.0 + 0.85 * s + 0.35 * (1.0 - (-20.0 * s).exp())
}

impl Battery {
    pub fn new(params: BatteryParams) -> Battery {
        let mut b = Battery {
            params,
            consumed_mah: 0.0,
            consumed_j: 0.0,
            voltage: 0.0,
            current: 0.0,
        };
        b.voltage = b.ocv();
        b
    }

    /// Remaining charge as a fraction of capacity, in [0, 1].
    pub fn remaining(&self) -> f64 {
        (1.0 - self.consumed_mah / self.params.capacity_mah).clamp(0.0, 1.0)
    }

    fn ocv(&self) -> f64 {
        self.params.cells as f64 * cell_ocv(self.remaining())
    }

    /// Seconds left at the present current (None while idle).
    pub fn time_remaining_s(&self) -> Option<f64> {
        (self.current > 0.1)
            .then(|| self.remaining() * self.params.capacity_mah * 3.6 / self.current)
    }

    /// Discharges for `dt` [s] with rotor thrusts `thrust` [N] (motors off: 0).
    pub fn step(&mut self, thrust: &[f64; 4], dt: f64) {
        let p = &self.params;
        let rotors: f64 = thrust
            .iter()
            .map(|f| {
                let f = f.max(0.0);
                p.k_w * f * f.sqrt()
            })
            .sum();
        let power = rotors + p.avionics_w;
        let ocv = self.ocv();
        // P = V I with V = OCV - R I: the smaller root of R I^2 - OCV I + P = 0
        let disc = ocv * ocv - 4.0 * p.resistance_ohm * power;
        let i = if disc > 0.0 && p.resistance_ohm > 0.0 {
            (ocv - disc.sqrt()) / (2.0 * p.resistance_ohm)
        } else {
            // beyond what the pack can deliver: the most it can
            ocv / (2.0 * p.resistance_ohm.max(1e-6))
        };
        self.current = i;
        self.voltage = ocv - p.resistance_ohm * i;
        self.consumed_mah += i * dt / 3.6;
        self.consumed_j += self.voltage * i * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::{BatteryLevel, BatteryThresholds};

    #[test]
    fn hover_draw_and_flight_time_are_plausible() {
        let mut b = Battery::new(BatteryParams::default());
        assert!((b.voltage - 16.8).abs() < 0.05, "full pack {}", b.voltage);
        let hover = [1.4 * 9.81 / 4.0; 4];
        b.step(&hover, 0.001);
        assert!(
            (130.0..170.0).contains(&(b.voltage * b.current)),
            "power {}",
            b.voltage * b.current
        );
        // sag under load
        assert!(b.voltage < 16.8 - 0.2);
        let t = b.time_remaining_s().unwrap();
        assert!((1500.0..2500.0).contains(&t), "hover time {t} s");
    }

    #[test]
    fn discharge_lowers_voltage_and_crosses_the_levels_in_order() {
        let mut b = Battery::new(BatteryParams {
            capacity_mah: 100.0,
            ..Default::default()
        });
        let hover = [3.4; 4];
        let thr = BatteryThresholds::default();
        let mut levels = vec![thr.level(b.remaining())];
        let mut last_v = b.voltage + 1.0;
        for _ in 0..40_000 {
            b.step(&hover, 0.01);
            assert!(b.voltage <= last_v + 1e-9, "voltage rose");
            last_v = b.voltage;
            let level = thr.level(b.remaining());
            if *levels.last().unwrap() != level {
                levels.push(level);
            }
        }
        assert_eq!(
            levels,
            vec![
                BatteryLevel::Ok,
                BatteryLevel::Low,
                BatteryLevel::Critical,
                BatteryLevel::Emergency
            ]
        );
        assert_eq!(b.remaining(), 0.0);
    }

    #[test]
    fn idle_draws_only_the_avionics() {
        let mut b = Battery::new(BatteryParams::default());
        b.step(&[0.0; 4], 1.0);
        assert!((b.voltage * b.current - 5.0).abs() < 0.01);
    }
}
