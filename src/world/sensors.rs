//! What the autopilot can measure. Every field is a sensor a real
//! quadrotor carries: IMU (gyro, accelerometer), an attitude reference,
//! GNSS position and velocity, a downward range finder, ESC telemetry and a
//! battery monitor. Ideal in this version (see [`super::World::sensors`]).

/// One ESC's telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscReading {
    /// PWM the motor holds
    pub pwm: f64,
    /// thrust delivered over thrust commanded (1 healthy; a failed motor or
    /// a broken prop reads lower), as PX4's failure detector infers it
    pub thrust_ratio: f64,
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

/// All sensor readings of one tick (world frame x north, y west, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorData {
    /// physics tick the readings were taken at
    pub tick: u64,
    /// body rates [rad/s]
    pub gyro: [f64; 3],
    /// roll, pitch, yaw from the attitude reference [rad]
    pub attitude: [f64; 3],
    /// accelerometer: specific force along body z [m/s^2]
    pub specific_force_z: f64,
    /// GNSS position relative to home [m]
    pub position: [f64; 3],
    /// GNSS velocity [m/s]
    pub velocity: [f64; 3],
    /// downward range finder: height above the ground [m] (None: no
    /// ground in range, as in the paper's experiments)
    pub range_m: Option<f64>,
    pub esc: [EscReading; 4],
    pub battery: BatteryReading,
}
