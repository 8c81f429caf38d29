//! State estimation: sensors in, the state the controllers use out.
//!
//! PX4 runs EKF2 between sensors and controllers; here the estimator is a
//! trait so a filter can replace [`TruthPassThrough`], which hands the ideal
//! sensors' readings on unchanged (the controllers then see exactly the
//! truth, and the paper's experiments are unchanged).

use crate::world::SensorData;

/// The estimated vehicle state (world frame x north, y west, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    /// roll, pitch, yaw [rad]
    pub att: [f64; 3],
    /// body rates [rad/s]
    pub rate: [f64; 3],
    /// specific force along body z [m/s^2]
    pub specific_force_z: f64,
    /// height above the ground (None: unknown, no ground in range)
    pub height_agl: Option<f64>,
    /// variances of position and velocity [m^2], [m^2/s^2] (0: exact)
    pub pos_var: [f64; 3],
    pub vel_var: [f64; 3],
    /// the horizontal position is tracked (GNSS healthy)
    pub position_valid: bool,
    /// the height is tracked (barometer or GNSS healthy)
    pub height_valid: bool,
    /// the attitude filter has learnt its gyro biases at rest (arming
    /// waits for it, as PX4 waits for EKF2's alignment)
    pub attitude_aligned: bool,
    /// the accelerometer is healthy (a failed one is not integrated; the
    /// thrust model takes its place)
    pub accel_valid: bool,
}

impl Default for Estimate {
    fn default() -> Self {
        Estimate {
            pos: [0.0; 3],
            vel: [0.0; 3],
            att: [0.0; 3],
            rate: [0.0; 3],
            specific_force_z: 0.0,
            height_agl: None,
            pos_var: [0.0; 3],
            vel_var: [0.0; 3],
            position_valid: true,
            height_valid: true,
            attitude_aligned: true,
            accel_valid: true,
        }
    }
}

/// The height reference (PX4's EKF2_HGT_REF: 0 baro, 1 GNSS, 2 range
/// finder, 3 vision): the source the height follows; the others are fused
/// with an offset (bias) learnt against it. When the reference has no data
/// the next source of EKF2's fallback order takes its place
/// (`ekf2/EKF/height_control.cpp`, `checkHeightSensorRefFallback`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeightRef {
    Baro,
    #[default]
    Gnss,
    Range,
    Vision,
}

impl HeightRef {
    /// EKF2_HGT_REF's number.
    pub fn code(self) -> u8 {
        match self {
            HeightRef::Baro => 0,
            HeightRef::Gnss => 1,
            HeightRef::Range => 2,
            HeightRef::Vision => 3,
        }
    }

    /// The reference of EKF2_HGT_REF `code` (None: out of 0-3).
    pub fn from_code(code: i64) -> Option<HeightRef> {
        Some(match code {
            0 => HeightRef::Baro,
            1 => HeightRef::Gnss,
            2 => HeightRef::Range,
            3 => HeightRef::Vision,
            _ => return None,
        })
    }

    /// EKF2's fallback order with this reference chosen, itself first.
    pub fn fallback(self) -> [HeightRef; 4] {
        use HeightRef::*;
        match self {
            Baro => [Baro, Gnss, Vision, Range],
            Gnss => [Gnss, Baro, Vision, Range],
            Range => [Range, Vision, Baro, Gnss],
            Vision => [Vision, Range, Baro, Gnss],
        }
    }
}

/// A state estimator.
pub trait Estimator: std::fmt::Debug + Send + Sync {
    /// Folds in one tick's sensor readings taken `dt` seconds after the last.
    fn update(&mut self, s: &SensorData, dt: f64) -> Estimate;
    /// Forgets the state and aligns again from the next readings (the
    /// vehicle was placed somewhere else, as an airborne start does).
    fn realign(&mut self) {}
    /// The IMU delivers again after `gap_s` seconds without a sample: the
    /// attitude may be far off, and the horizontal state with it.
    fn imu_resumed(&mut self, _gap_s: f64) {}
    /// A boxed copy (vehicles are cloned by the experiments).
    fn box_clone(&self) -> Box<dyn Estimator>;
    /// Short name for logs and telemetry.
    fn name(&self) -> &'static str;
    /// Mean normalised innovation squared of the accepted GNSS-position
    /// and barometer measurements (about 1 for a consistent filter; None:
    /// no measurements are fused).
    fn consistency(&self) -> Option<[f64; 2]> {
        None
    }
    /// Chooses the height reference (EKF2_HGT_REF); an estimator that
    /// fuses no height sources ignores it.
    fn set_height_ref(&mut self, _r: HeightRef) {}
    /// The height source the estimate follows now, after any fallback
    /// (None: no height sources are fused).
    fn active_height_ref(&self) -> Option<HeightRef> {
        None
    }
}

impl Clone for Box<dyn Estimator> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

/// Passes ideal sensor readings through as the estimate.
#[derive(Debug, Clone, Copy, Default)]
pub struct TruthPassThrough;

impl Estimator for TruthPassThrough {
    fn update(&mut self, s: &SensorData, _dt: f64) -> Estimate {
        Estimate {
            pos: s.position,
            vel: s.velocity,
            att: s.attitude,
            rate: s.gyro,
            specific_force_z: s.specific_force_z,
            height_agl: s.range_m,
            pos_var: [0.0; 3],
            vel_var: [0.0; 3],
            position_valid: true,
            height_valid: true,
            attitude_aligned: true,
            accel_valid: true,
        }
    }
    fn box_clone(&self) -> Box<dyn Estimator> {
        Box::new(*self)
    }
    fn name(&self) -> &'static str {
        "truth"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::world::World;

    #[test]
    fn pass_through_copies_every_reading() {
        let w = World::new(&Config::default());
        let s = w.sensors();
        let e = TruthPassThrough.update(&s, 0.001);
        assert_eq!(e.pos, s.position);
        assert_eq!(e.vel, s.velocity);
        assert_eq!(e.att, s.attitude);
        assert_eq!(e.rate, s.gyro);
        assert_eq!(e.specific_force_z, s.specific_force_z);
        assert_eq!(e.height_agl, Some(0.0));
    }
}
