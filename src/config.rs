//! Configuration: raw serde structs (`deny_unknown_fields`) layered as
//! embedded default <- `--config FILE` <- `--set dotted.path=value`, then
//! [`Config::validate`] checks every number against its allowed range.
//!
//! Errors name the field, the value and the allowed range.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt::Display;

/// The embedded default configuration (`config/default.json`).
pub const DEFAULT_JSON: &str = include_str!("../config/default.json");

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
    /// how the fuzzy output schedules the gain (Eq. 16)
    pub schedule: Schedule,
    pub observer_bandwidth_rad_s: f64,
    pub max_climb_m_s: f64,
    pub max_descent_m_s: f64,
    pub max_accel_up_m_s2: f64,
    pub max_accel_down_m_s2: f64,
    /// attitude LQR weights on [angle, rate, torque, integral]
    pub attitude_q_diag: [f64; 4],
    pub attitude_r: f64,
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
    pub home_lat_deg: f64,
    pub home_lon_deg: f64,
    pub home_alt_m: f64,
    pub takeoff_alt_m: f64,
    pub max_alt_m: f64,
    /// default lost fraction for MAV_CMD_INJECT_FAILURE SLOW (paper: 20 %)
    pub fault_fraction: f64,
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

/// Builds a configuration from the embedded default, an optional file and
/// `dotted.path=value` overrides, then validates it.
pub fn load(file: Option<&str>, sets: &[String]) -> Result<Config, ConfigError> {
    load_with(Defaults::default(), file, sets)
}

/// The presets a command starts from, unless the user names others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Defaults {
    pub airframe: Airframe,
    pub sensors: SensorProfile,
}

impl Default for Defaults {
    /// The paper's vehicle with ideal sensors (`experiment`, `design`, ...).
    fn default() -> Self {
        Defaults {
            airframe: Airframe::Paper,
            sensors: SensorProfile::Ideal,
        }
    }
}

impl Defaults {
    /// `serve`: the x500 with typical sensors.
    pub fn serve() -> Self {
        Defaults {
            airframe: Airframe::X500,
            sensors: SensorProfile::Typical,
        }
    }
}

/// As [`load`], from the presets of `defaults`.
pub fn load_with(
    defaults: Defaults,
    file: Option<&str>,
    sets: &[String],
) -> Result<Config, ConfigError> {
    match file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| parse_error(format!("cannot read {path}: {e}")))?;
            load_str_with(defaults, Some((path, &text)), sets)
        }
        None => load_str_with(defaults, None, sets),
    }
}

/// As [`load`], with `airframe` as the airframe unless the file or a
/// `--set airframe=...` names one (`serve` passes [`Airframe::X500`]).
pub fn load_for(
    airframe: Airframe,
    file: Option<&str>,
    sets: &[String],
) -> Result<Config, ConfigError> {
    load_with(
        Defaults {
            airframe,
            ..Defaults::default()
        },
        file,
        sets,
    )
}

/// As [`load`], with the file's (name, text) already read.
pub fn load_str(file: Option<(&str, &str)>, sets: &[String]) -> Result<Config, ConfigError> {
    load_str_with(Defaults::default(), file, sets)
}

/// The airframe presets: values merged over the embedded default (the
/// paper's Table I) before the user's file and overrides.
pub const X500_JSON: &str = include_str!("../config/airframes/x500.json");
pub const TYPICAL_SENSORS_JSON: &str = include_str!("../config/sensors/typical.json");
pub const POOR_SENSORS_JSON: &str = include_str!("../config/sensors/poor.json");

/// As [`load_str_with`] with only the airframe chosen.
pub fn load_str_for(
    airframe: Airframe,
    file: Option<(&str, &str)>,
    sets: &[String],
) -> Result<Config, ConfigError> {
    load_str_with(
        Defaults {
            airframe,
            ..Defaults::default()
        },
        file,
        sets,
    )
}

/// Whether the file or an override names `path` (dotted).
fn names(over: &Option<Value>, sets: &[String], path: &str) -> bool {
    let mut v = over.as_ref();
    for key in path.split('.') {
        v = v.and_then(|x| x.get(key));
    }
    v.is_some()
        || sets
            .iter()
            .any(|s| s.split_once('=').is_some_and(|(k, _)| k.trim() == path))
}

/// As [`load_with`], with the file's (name, text) already read. Layers,
/// each over the one before: the embedded default, the airframe's preset,
/// the sensor profile's preset, the file, the overrides; so a user's own
/// value always wins. A preset named in the file or an override replaces
/// the command's default.
pub fn load_str_with(
    defaults: Defaults,
    file: Option<(&str, &str)>,
    sets: &[String],
) -> Result<Config, ConfigError> {
    let base: Value = serde_json::from_str(DEFAULT_JSON)
        .map_err(|e| parse_error(format!("embedded default: {e}")))?;
    let over = match file {
        Some((name, text)) => Some(
            serde_json::from_str::<Value>(text).map_err(|e| parse_error(format!("{name}: {e}")))?,
        ),
        None => None,
    };
    // first pass: which presets the user asked for, if any
    let mut probe = base.clone();
    if let Some(o) = &over {
        merge(&mut probe, o.clone(), "")?;
    }
    for s in sets {
        apply_set(&mut probe, s)?;
    }
    let asked = |path: &str| -> Value {
        let mut v = Some(&probe);
        for key in path.split('.') {
            v = v.and_then(|x| x.get(key));
        }
        v.cloned().unwrap_or(Value::Null)
    };
    let airframe = if names(&over, sets, "airframe") {
        let a = asked("airframe");
        serde_json::from_value::<Airframe>(a.clone())
            .map_err(|_| invalid("airframe", a, "one of \"paper\", \"x500\""))?
    } else {
        defaults.airframe
    };
    let profile = if names(&over, sets, "sensors.profile") {
        let a = asked("sensors.profile");
        serde_json::from_value::<SensorProfile>(a.clone()).map_err(|_| {
            invalid(
                "sensors.profile",
                a,
                "one of \"ideal\", \"typical\", \"poor\"",
            )
        })?
    } else {
        defaults.sensors
    };
    let mut root = base;
    if airframe == Airframe::X500 {
        let preset: Value = serde_json::from_str(X500_JSON)
            .map_err(|e| parse_error(format!("x500 preset: {e}")))?;
        merge(&mut root, preset, "")?;
    }
    let sensors = match profile {
        SensorProfile::Ideal => None,
        SensorProfile::Typical => Some(TYPICAL_SENSORS_JSON),
        SensorProfile::Poor => Some(POOR_SENSORS_JSON),
    };
    if let Some(json) = sensors {
        let preset: Value =
            serde_json::from_str(json).map_err(|e| parse_error(format!("sensor preset: {e}")))?;
        merge(&mut root, preset, "")?;
    }
    if let Some(o) = over {
        merge(&mut root, o, "")?;
    }
    for s in sets {
        apply_set(&mut root, s)?;
    }
    let airframe = serde_json::to_value(airframe).map_err(|e| parse_error(e.to_string()))?;
    let profile = serde_json::to_value(profile).map_err(|e| parse_error(e.to_string()))?;
    match root.as_object_mut() {
        Some(m) => {
            m.insert("airframe".into(), airframe);
            if let Some(s) = m.get_mut("sensors").and_then(|s| s.as_object_mut()) {
                s.insert("profile".into(), profile);
            }
        }
        // a file whose top level is not an object (found by fuzzing: this
        // used to index a number and panic)
        None => {
            return Err(parse_error(
                "the configuration must be a JSON object".into(),
            ))
        }
    }
    from_value(root)
}

/// Deserialises and validates a JSON tree.
pub fn from_value(root: Value) -> Result<Config, ConfigError> {
    let cfg: Config = serde_path_to_error::deserialize(root).map_err(|e| {
        let path = e.path().to_string();
        parse_error(format!("field `{path}`: {}", e.into_inner()))
    })?;
    cfg.validate()?;
    Ok(cfg)
}

impl Default for Config {
    fn default() -> Self {
        // The embedded default is tested to parse and validate.
        load(None, &[]).expect("embedded default config is valid")
    }
}

/// Deep-merges `over` into `base`; objects merge key by key, anything else replaces.
fn merge(base: &mut Value, over: Value, path: &str) -> Result<(), ConfigError> {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v, &p)?,
                    None => {
                        return Err(invalid(&p, v, "unknown field"));
                    }
                }
            }
            Ok(())
        }
        (b, o) => {
            *b = o;
            Ok(())
        }
    }
}

/// Applies one `a.b.c=value` override; the value is JSON, or a bare string.
pub fn apply_set(root: &mut Value, set: &str) -> Result<(), ConfigError> {
    let (path, raw) = set
        .split_once('=')
        .ok_or_else(|| parse_error(format!("--set `{set}`: expected dotted.path=value")))?;
    let path = path.trim();
    let value: Value =
        serde_json::from_str(raw.trim()).unwrap_or_else(|_| Value::String(raw.trim().to_string()));
    let mut node = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let here = parts[..=i].join(".");
        node = match node {
            Value::Object(map) => map
                .get_mut(*part)
                .ok_or_else(|| invalid(&here, &value, "unknown field"))?,
            Value::Array(arr) => {
                // digits only: `usize::from_str` would also take "+1"
                let idx: usize = Some(*part)
                    .filter(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()))
                    .and_then(|p| p.parse().ok())
                    .ok_or_else(|| invalid(&here, &value, "an array index (digits only)"))?;
                let len = arr.len();
                arr.get_mut(idx)
                    .ok_or_else(|| invalid(&here, &value, format!("index below {len}")))?
            }
            _ => return Err(invalid(&here, &value, "not an object")),
        };
    }
    *node = value;
    Ok(())
}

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

        let c = &self.controller;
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
