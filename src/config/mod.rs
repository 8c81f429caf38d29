//! Configuration: raw serde structs (`deny_unknown_fields`) layered as
//! embedded default <- `--config FILE` <- `--set dotted.path=value`, then
//! [`Config::validate`] checks every number against its allowed range.
//!
//! Errors name the field, the value and the allowed range.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt::Display;

/// The embedded default configuration (`config/default.json`).
pub const DEFAULT_JSON: &str = include_str!("../../config/default.json");

/// A configuration error: which field, what value, what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("config field `{field}` = {value}: {allowed}")]
    Invalid {
        field: String,
        value: String,
        allowed: String,
    },
    #[error("config: {0}")]
    Parse(String),
}

/// Output set names of the fuzzy rule base, in index order.
pub const OUTPUT_SETS: [&str; 4] = ["Z", "S", "M", "B"];

/// Index of an output set name (Z, S, M, B), any case.
pub fn output_set_index(s: &str) -> Option<usize> {
    OUTPUT_SETS
        .iter()
        .position(|n| n.eq_ignore_ascii_case(s.trim()))
}

/// Longest value or message echoed in an error [chars]; a 50 MB array in a
/// config file must not come back as a 50 MB line.
const ECHO_MAX: usize = 120;

/// `s` cut to [`ECHO_MAX`] characters, saying how long it was.
pub fn truncate_echo(s: &str) -> String {
    let n = s.chars().count();
    if n <= ECHO_MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(ECHO_MAX).collect();
        format!("{head}... ({n} characters)")
    }
}

fn invalid(field: &str, value: impl Display, allowed: impl Display) -> ConfigError {
    ConfigError::Invalid {
        field: truncate_echo(field),
        value: truncate_echo(&value.to_string()),
        allowed: allowed.to_string(),
    }
}

fn parse_error(msg: String) -> ConfigError {
    ConfigError::Parse(truncate_echo(&msg))
}

/// Table I and PAPER.md's plant parameters.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// m [kg]
    pub mass_kg: f64,
    /// g [m/s^2]
    pub gravity_m_s2: f64,
    /// l [m]
    pub arm_length_m: f64,
    /// c: thrust-to-yaw-moment factor [m]
    pub yaw_moment_coeff_m: f64,
    /// Ix, Iy, Iz [kg m^2]
    pub inertia_kg_m2: [f64; 3],
    /// K1..K3 [N s/m]
    pub drag_translational_n_s_m: [f64; 3],
    /// K4..K6 [N m s/rad]
    pub drag_rotational_n_m_s_rad: [f64; 3],
    /// K_motor [N] (Eq. 19)
    pub motor_gain_n: f64,
    /// omega_motor [rad/s] (Eq. 19)
    pub motor_bandwidth_rad_s: f64,
    pub pwm_min: f64,
    pub pwm_max: f64,
    /// integration step [s]
    pub dt_s: f64,
    /// rotor radius for the ground effect (Cheeseman-Bennett, near the
    /// ground plane of `serve`) [m]; 0: no ground effect
    pub ground_effect_rotor_radius_m: f64,
}

/// LQR design (Eq. 1-3, Section IV) and the gain range of Eq. 16.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LqrConfig {
    /// Mass the controller is designed for [kg]; the plant's true mass may differ.
    pub design_mass_kg: f64,
    pub q_diag: [f64; 4],
    pub r: f64,
    /// Kmin = lqr(kmin_q_scale * Q, R)
    pub kmin_q_scale: f64,
    /// Kmax = lqr(kmax_q_scale * Q, R)
    pub kmax_q_scale: f64,
    /// |PWM_i - PWM_hover| <= input_limit_pwm
    pub input_limit_pwm: f64,
}

/// Mamdani system (Eq. 4-10, Table II).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FuzzyConfig {
    pub e_range: [f64; 2],
    pub e_dot_range: [f64; 2],
    pub e_centers: [f64; 5],
    pub e_half_widths: [f64; 5],
    pub e_dot_centers: [f64; 5],
    pub e_dot_half_widths: [f64; 5],
    pub output_centers: [f64; 4],
    pub output_half_widths: [f64; 4],
    /// rows: e_dot NL..PL, columns: e NL..PL; entries Z, S, M, B
    pub rules: [[String; 5]; 5],
    /// factors on (e, e_dot) before they meet the MFs (1, 1: the paper):
    /// 20 spreads errors of centimetres over the sets of [-4, 4] m
    pub input_scale: [f64; 2],
    /// what the fuzzy error e is measured from
    pub error_from: ErrorFrom,
    /// the input sets' shape (the output sets stay the triangles of Eq. 10)
    pub mf_shape: MfShape,
}

/// The shape of the input membership functions. Each keeps the
/// triangle's three parameters (b-, b+, c) and its full width at half
/// membership, so the same 42 parameters, bounds and EKF learn it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum MfShape {
    /// the paper's triangles (Eq. 4-5)
    #[default]
    Triangle,
    /// exp(-d^2 / (2 s^2)), s = b / (2 sqrt(2 ln 2)) on each side of c
    Gaussian,
    /// generalised bell 1 / (1 + (d / a)^4), a = b / 2 on each side of c
    Bell,
}

/// The fuzzy input e = (this) - z.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ErrorFrom {
    /// the setpoint r (the paper): a step is a large error until the
    /// vehicle gets there
    #[default]
    Setpoint,
    /// the prefiltered reference z_ref the loop tracks: e is the tracking
    /// error, centimetres in a climb as in hover
    Reference,
}

/// EKF tuner (Eq. 11-15).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EkfConfig {
    /// initial std of a centre, as a fraction of its input range
    pub p0_center_frac: f64,
    /// initial std of a half-width, as a fraction of its input range
    pub p0_width_frac: f64,
    /// random-walk variance per update, as a fraction of range^2
    pub process_noise_frac: f64,
    /// R of the pseudo-measurement 0 = z_m - z [m^2]
    pub measurement_noise_m2: f64,
    /// omega_m of the critically damped reference model [rad/s]
    pub reference_bandwidth_rad_s: f64,
    /// run one EKF update every N control ticks
    pub update_every_ticks: u32,
    /// rho of the learning target's effort row [eps; sqrt(rho R / Q_11) u] = 0
    /// (0: the paper's target, tracking error only)
    pub effort_weight: f64,
    /// projection bounds on half-widths, as fractions of the initial spacing
    pub min_half_width_frac: f64,
    pub max_half_width_frac: f64,
    /// minimum distance between neighbouring centres, fraction of initial spacing
    pub min_center_gap_frac: f64,
    /// the divergence guard (`control::tuner`): every variance bounded by
    /// its initial value, and the covariance reset to it when the mean
    /// normalised innovation over a window of updates is above what a
    /// consistent filter gives at 99.9 %
    pub guard: bool,
    /// the guard's window [updates]
    pub guard_window_updates: u32,
}

/// The reading of Eq. 16, how the fuzzy output T in [0, 1] schedules K.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// K = K0 + T dK with dK = Kmax - Kmin (PAPER.md's reading): T = 0 is
    /// K0, T = 1 goes past Kmax
    #[default]
    Paper,
    /// y = 2 T - 1 in [-1, 1]; K = K0 + y+ (Kmax - K0) + y- (K0 - Kmin):
    /// T = 0 is Kmin, T = 1/2 is K0, T = 1 is Kmax, so the schedule can also
    /// lower the gain and never leaves [Kmin, Kmax]
    Symmetric,
}

/// Which altitude controller flies.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ControllerMode {
    Lqr,
    FuzzyLqr,
    /// PX4 v1.16's vertical cascade with its hover thrust estimator
    /// (`control::px4`), a baseline
    Px4,
    /// incremental nonlinear dynamic inversion (`control::indi`), a baseline
    Indi,
    /// ArduCopter 4.6's vertical position controller with its hover
    /// throttle learning (`control::ardupilot`), a baseline
    Ardupilot,
    /// an L1 adaptive augmentation of the fixed-gain LQR without its
    /// integrator (`control::l1`), a baseline
    L1,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    pub mode: ControllerMode,
    /// EKF learning on (fuzzy_lqr only)
    pub learning: bool,
    /// learned MF parameters (JSON written by `experiment`), loaded at start
    pub mf_file: Option<String>,
    /// rate- and acceleration-limited reference model in front of the loop
    pub prefilter: bool,
    /// actuator-effectiveness observer (accelerometer thrust / modelled thrust)
    pub effectiveness_observer: bool,
    /// stop integrating while the input limit is active in the same direction
    pub anti_windup: bool,
    /// adaptive LQR (`lqr` and `fuzzy_lqr`, with the effectiveness
    /// observer): the Riccati equations re-solved for the estimated input
    /// gain whenever the estimate moves 2 % from the one the gains were
    /// designed for, instead of dividing the command by it
    pub adaptive_lqr: bool,
    /// how the fuzzy output schedules the gain (Eq. 16)
    pub schedule: Schedule,
    /// `px4` and `indi`: every closed-loop pole of the baseline times this
    /// (PX4: MPC_Z_P and MPC_Z_VEL_P_ACC times s, MPC_Z_VEL_I_ACC times s^2;
    /// INDI: both outer gains times s; ArduCopter: PSC_POSZ_P and
    /// PSC_VELZ_P times s; `l1`: the cutoff of its filter C(s) times s);
    /// 1 is their projects' shipped gains
    pub baseline_gain_scale: f64,
    pub observer_bandwidth_rad_s: f64,
    pub max_climb_m_s: f64,
    pub max_descent_m_s: f64,
    pub max_accel_up_m_s2: f64,
    pub max_accel_down_m_s2: f64,
    /// attitude LQR weights on [angle, rate, torque, integral]
    pub attitude_q_diag: [f64; 4],
    pub attitude_r: f64,
    /// what the allocation does with a motor the failure detector finds
    /// failed: PX4's CA_FAILURE_MODE (`ignore` 0, its default; `remove` 1)
    #[serde(default)]
    pub motor_failure: MotorFailureMode,
}

/// CA_FAILURE_MODE: how the allocation handles a detected motor failure.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum MotorFailureMode {
    /// 0: the allocation goes on with every motor (PX4's default)
    #[default]
    Ignore,
    /// 1: the first failed motor, if it is the only one, leaves the
    /// allocation; on a quad its opposite leaves too and yaw is given up
    Remove,
}

impl MotorFailureMode {
    /// The CA_FAILURE_MODE value.
    pub fn code(self) -> u8 {
        match self {
            MotorFailureMode::Ignore => 0,
            MotorFailureMode::Remove => 1,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    pub time_s: f64,
    /// remaining effectiveness of the faulted motors, in [0, 1]
    pub effectiveness: f64,
    /// motors 1..4
    pub motors: Vec<u8>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// step size of the step test and hover altitude of the fault test [m]
    pub step_m: f64,
    pub duration_s: f64,
    /// learning episodes run back to back to show the EKF lowering its cost
    pub episodes: u32,
    /// seeds per controller when the sensors or the air are random (seed,
    /// seed + 1, ...): the table gives mean and spread; one run otherwise
    pub seeds: u32,
    pub fault: FaultConfig,
}

/// Airframe presets (config/airframes/).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Airframe {
    /// the paper's Table I quadrotor (thrust-to-weight about 35): the
    /// default of `experiment` and every other command but `serve`
    Paper,
    /// a PX4 x500-class quadrotor: 2 kg, thrust-to-weight 2, hover at half
    /// throttle; the default of `serve`
    X500,
}

/// The HEARTBEAT's autopilot identity.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Autopilot {
    /// MAV_AUTOPILOT_PX4: pymavlink and MAVProxy use PX4's mode names and
    /// decode bytewise integer parameters; MAVSDK works either way
    Px4,
    /// MAV_AUTOPILOT_GENERIC: pymavlink and MAVProxy fall back to
    /// ArduCopter's mode numbers and show integers as floats
    Generic,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServiceConfig {
    pub speed: f64,
    /// HEARTBEAT autopilot identity: `px4` (default) or `generic`
    pub autopilot: Autopilot,
    pub system_id: u8,
    pub component_id: u8,
    pub instance: u8,
    pub gcs_bind: String,
    pub gcs_target: String,
    pub api_bind: String,
    pub api_target: String,
    /// PX4 SITL's onboard payload link (14280 + instance, sending to 14030 + instance)
    pub payload_bind: String,
    pub payload_target: String,
    pub home_lat_deg: f64,
    pub home_lon_deg: f64,
    pub home_alt_m: f64,
    pub takeoff_alt_m: f64,
    pub max_alt_m: f64,
    /// default lost fraction for MAV_CMD_INJECT_FAILURE SLOW (paper: 20 %)
    pub fault_fraction: f64,
    /// SYS_FAILURE_EN at start: failure injection (MAV_CMD_INJECT_FAILURE)
    /// allowed; PX4's default is off
    pub failure_injection: bool,
    pub land_speed_m_s: f64,
    pub disarm_delay_s: f64,
    /// System ids whose commands, setpoints, mode changes, parameter writes
    /// and mission writes are obeyed (ArduPilot's `MAV_GCS_SYSID` with
    /// enforcement); empty: every sender, as PX4 does
    pub command_sysids: Vec<u8>,
    pub signing: SigningConfig,
    /// vehicles flown by one process (PX4's multi-instance scheme: vehicle
    /// i is instance + i); `serve --vehicles N`
    pub vehicles: u32,
    /// the vehicle's storage (`serve --state DIR`): its FTP tree (`rootfs/`,
    /// PX4's SD card with the flight logs); null: a temporary folder,
    /// removed when the service stops, so every run starts clean
    pub state_dir: Option<String>,
    /// keep the learned membership functions in the state folder too (a
    /// restart goes on learning from them); off: each run starts from the
    /// configured ones
    pub persist_learning: bool,
}

/// When a flight log file begins and ends.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TlogSplit {
    /// one file per flight, arming to disarming (PX4's SDLOG_MODE 0)
    Flight,
    /// one file per run of the service, every frame from start to stop
    Run,
}

/// When a ULog flight log is written (PX4's SDLOG_MODE).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum UlogMode {
    /// from arming to disarming, one file per flight (SDLOG_MODE 0, PX4's default)
    Armed,
    /// the whole run of the service (SDLOG_MODE 2, boot to shutdown)
    Run,
    /// no ULog (SDLOG_MODE -1)
    Off,
}

/// ULog flight logs, in the vehicle's storage under `/fs/microsd/log`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UlogConfig {
    pub mode: UlogMode,
    /// a file this large continues in the next [MB]
    pub max_file_mb: f64,
    /// logs kept; the oldest are deleted
    pub max_files: u32,
}

/// Flight logs (.tlog of every MAVLink frame sent and received).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TlogConfig {
    /// folder of the logs (null: no logs; `serve --tlog DIR` sets it)
    pub dir: Option<String>,
    pub split: TlogSplit,
    /// a file this large continues in the next [MB]
    pub max_file_mb: f64,
    /// logs kept; the oldest are deleted
    pub max_files: u32,
}

/// MAVLink 2 signing per link: off (null) by default.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SigningConfig {
    /// 32-byte secret key as 64 hex characters for the ground-station link
    pub gcs_key_hex: Option<String>,
    /// the same for the API link
    pub api_key_hex: Option<String>,
    /// accept unsigned frames on a signed link
    pub allow_unsigned: bool,
}

/// Checks the signing settings: each key must apply to an enabled link, and
/// `allow_unsigned` needs a key to relax. A security setting that cannot
/// take effect is an error, never a silent default.
fn check_signing(v: &ServiceConfig) -> Result<(), ConfigError> {
    let s = &v.signing;
    for (name, key, bind_name, bind) in [
        (
            "service.signing.gcs_key_hex",
            &s.gcs_key_hex,
            "service.gcs_bind",
            &v.gcs_bind,
        ),
        (
            "service.signing.api_key_hex",
            &s.api_key_hex,
            "service.api_bind",
            &v.api_bind,
        ),
    ] {
        if let Some(k) = key {
            if parse_key(k).is_none() {
                return Err(invalid(
                    name,
                    "(hidden)",
                    "64 hexadecimal characters (a 32-byte key) or null",
                ));
            }
            if bind.is_empty() {
                return Err(invalid(
                    name,
                    "(set, hidden)",
                    format!("a key for a link that is enabled, but {bind_name} is \"\" (disabled)"),
                ));
            }
        }
    }
    if s.allow_unsigned && s.gcs_key_hex.is_none() && s.api_key_hex.is_none() {
        return Err(invalid(
            "service.signing.allow_unsigned",
            true,
            "false unless a signing key is set (it relaxes a signed link; with no key every link is unsigned already)",
        ));
    }
    Ok(())
}

/// Parses a 64-hex-character key.
pub fn parse_key(hex: &str) -> Option<[u8; 32]> {
    let h = hex.trim();
    if h.len() != 64 || !h.is_ascii() {
        return None;
    }
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&h[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(k)
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// which airframe preset sits under the user's values
    pub airframe: Airframe,
    pub plant: PlantConfig,
    pub lqr: LqrConfig,
    pub fuzzy: FuzzyConfig,
    pub ekf: EkfConfig,
    pub controller: ControllerConfig,
    pub scenario: ScenarioConfig,
    pub service: ServiceConfig,
    pub sensors: SensorConfig,
    pub wind: WindConfig,
    pub tlog: TlogConfig,
    pub ulog: UlogConfig,
    pub dashboard: DashboardConfig,
}

/// The live web view of `serve` (see [`crate::dashboard`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DashboardConfig {
    /// HTTP address (IP:port; the port is shifted by `service.instance`);
    /// "" turns the dashboard off (`serve --dashboard off`)
    pub bind: String,
    /// state messages per second to each page [Hz]
    pub rate_hz: f64,
    /// pages streaming at once; one more is answered 503
    pub max_clients: u32,
}

/// Sensor noise profiles (config/sensors/): a preset layered under the
/// user's values, as the airframe is.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SensorProfile {
    /// perfect sensors, what the paper assumed (`experiment`'s default)
    Ideal,
    /// figures of PX4's Gazebo IMU and ArduPilot's SITL defaults (`serve`'s default)
    Typical,
    /// a cheap flight controller on a vibrating frame
    Poor,
}

/// Which state estimator the autopilot runs.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// hands the (ideal) readings on: the controllers see the truth
    Truth,
    /// the inertial filter (`autopilot::ins`): IMU prediction, GPS, baro, mag fusion
    Ekf,
}

/// Sensor figures (all 0 in `ideal`). Densities are per root hertz; the
/// IMU samples every physics tick.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    pub profile: SensorProfile,
    /// seed of the one random generator every noise, gust and bias comes from
    pub seed: u64,
    pub estimator: EstimatorKind,
    /// [m/s^2/sqrt(Hz)]
    pub accel_noise_density: f64,
    /// bias random walk [m/s^3/sqrt(Hz)]
    pub accel_random_walk: f64,
    /// turn-on bias, standard deviation per axis [m/s^2]
    pub accel_bias_sigma: f64,
    /// [rad/s/sqrt(Hz)]
    pub gyro_noise_density: f64,
    /// [rad/s^2/sqrt(Hz)]
    pub gyro_random_walk: f64,
    /// [rad/s]
    pub gyro_bias_sigma: f64,
    pub baro_rate_hz: f64,
    /// white noise of the altitude [m]
    pub baro_noise_m: f64,
    /// random-walk drift [m/sqrt(s)]
    pub baro_drift_m_per_sqrt_s: f64,
    /// altitude resolution [m]
    pub baro_quantum_m: f64,
    pub gps_rate_hz: f64,
    pub gps_noise_h_m: f64,
    pub gps_noise_v_m: f64,
    pub gps_noise_vel_m_s: f64,
    /// the fix describes the vehicle this long ago [s]
    pub gps_delay_s: f64,
    pub gps_satellites: u8,
    pub mag_noise_gauss: f64,
    pub mag_field_gauss: f64,
    pub mag_declination_deg: f64,
    pub mag_inclination_deg: f64,
    pub range_noise_m: f64,
    /// broadband vibration on the accelerometer while the motors turn, RMS
    /// per axis [m/s^2] (0: none)
    pub accel_vibration_m_s2: f64,
    /// accelerometer range: readings beyond it clip [m/s^2] (16 g)
    pub accel_range_m_s2: f64,
}

impl SensorConfig {
    /// The earth's magnetic field at home in the world frame (x north, y
    /// west, z up) [gauss]: north, turned east by the declination, dipping
    /// down by the inclination.
    pub fn earth_field(&self) -> [f64; 3] {
        let (dec, inc) = (
            self.mag_declination_deg.to_radians(),
            self.mag_inclination_deg.to_radians(),
        );
        let b = self.mag_field_gauss;
        let (n, e, d) = (
            b * inc.cos() * dec.cos(),
            b * inc.cos() * dec.sin(),
            b * inc.sin(),
        );
        [n, -e, -d]
    }

    /// No noise, bias, drift, quantisation, delay or vibration anywhere
    /// (the paper's sensors).
    pub fn is_noiseless(&self) -> bool {
        [
            self.accel_noise_density,
            self.accel_random_walk,
            self.accel_bias_sigma,
            self.gyro_noise_density,
            self.gyro_random_walk,
            self.gyro_bias_sigma,
            self.baro_noise_m,
            self.baro_drift_m_per_sqrt_s,
            self.baro_quantum_m,
            self.gps_noise_h_m,
            self.gps_noise_v_m,
            self.gps_noise_vel_m_s,
            self.gps_delay_s,
            self.mag_noise_gauss,
            self.range_noise_m,
            self.accel_vibration_m_s2,
        ]
        .iter()
        .all(|v| *v == 0.0)
    }
}

impl Config {
    /// Whether a run depends on the seed (noisy sensors, turbulence, gusts).
    pub fn is_random(&self) -> bool {
        !self.sensors.is_noiseless() || self.wind.turbulence_m_s > 0.0 || self.wind.gust_m_s > 0.0
    }
}

/// The air the vehicle flies in (acts through the translational drag).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WindConfig {
    /// steady wind [m/s], blowing from `direction_deg` (0 north, 90 east)
    pub speed_m_s: f64,
    pub direction_deg: f64,
    /// turbulence intensity (Dryden, MIL-F-8785C low altitude), sigma [m/s]
    pub turbulence_m_s: f64,
    /// discrete gusts (1 - cos shape) of this amplitude [m/s] ...
    pub gust_m_s: f64,
    /// ... one every this many seconds on average (0: none)
    pub gust_period_s: f64,
}

mod load;
mod validate;
pub use load::*;
