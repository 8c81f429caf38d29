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
    /// projection bounds on half-widths, as fractions of the initial spacing
    pub min_half_width_frac: f64,
    pub max_half_width_frac: f64,
    /// minimum distance between neighbouring centres, fraction of initial spacing
    pub min_center_gap_frac: f64,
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
}

/// Builds a configuration from the embedded default, an optional file and
/// `dotted.path=value` overrides, then validates it.
pub fn load(file: Option<&str>, sets: &[String]) -> Result<Config, ConfigError> {
    load_for(Airframe::Paper, file, sets)
}

/// As [`load`], with `airframe` as the airframe unless the file or a
/// `--set airframe=...` names one (`serve` passes [`Airframe::X500`]).
pub fn load_for(
    airframe: Airframe,
    file: Option<&str>,
    sets: &[String],
) -> Result<Config, ConfigError> {
    match file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| parse_error(format!("cannot read {path}: {e}")))?;
            load_str_for(airframe, Some((path, &text)), sets)
        }
        None => load_str_for(airframe, None, sets),
    }
}

/// As [`load`], with the file's (name, text) already read.
pub fn load_str(file: Option<(&str, &str)>, sets: &[String]) -> Result<Config, ConfigError> {
    load_str_for(Airframe::Paper, file, sets)
}

/// The airframe presets: values merged over the embedded default (the
/// paper's Table I) before the user's file and overrides.
pub const X500_JSON: &str = include_str!("../config/airframes/x500.json");

/// As [`load_for`], with the file's (name, text) already read. Layers, each
/// over the one before: the embedded default, the airframe's preset, the
/// file, the overrides; so a user's own value always wins.
pub fn load_str_for(
    airframe: Airframe,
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
    // first pass: which airframe the user asked for, if any
    let mut probe = base.clone();
    if let Some(o) = &over {
        merge(&mut probe, o.clone(), "")?;
    }
    for s in sets {
        apply_set(&mut probe, s)?;
    }
    let asked = probe.get("airframe").cloned().unwrap_or(Value::Null);
    let named = over.as_ref().is_some_and(|o| o.get("airframe").is_some())
        || sets.iter().any(|s| {
            s.split_once('=')
                .is_some_and(|(k, _)| k.trim() == "airframe")
        });
    let chosen = if named {
        serde_json::from_value::<Airframe>(asked.clone())
            .map_err(|_| invalid("airframe", asked, "one of \"paper\", \"x500\""))?
    } else {
        airframe
    };
    let mut root = base;
    if chosen == Airframe::X500 {
        let preset: Value = serde_json::from_str(X500_JSON)
            .map_err(|e| parse_error(format!("x500 preset: {e}")))?;
        merge(&mut root, preset, "")?;
    }
    if let Some(o) = over {
        merge(&mut root, o, "")?;
    }
    for s in sets {
        apply_set(&mut root, s)?;
    }
    let chosen = serde_json::to_value(chosen).map_err(|e| parse_error(e.to_string()))?;
    match root.as_object_mut() {
        Some(m) => {
            m.insert("airframe".into(), chosen);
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
                if crate::control::fuzzy::output_set_index(s).is_none() {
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
                if a.port() != 0 && a.port() as u32 + v.instance as u32 > 65_535 {
                    return Err(invalid(
                        name,
                        addr,
                        format!(
                            "a port that stays <= 65535 when shifted by service.instance = {}",
                            v.instance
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
