//! Loading: the embedded default, the airframe and sensor presets, a file
//! and `--set` overrides merged in order, then validated.

use super::*;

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
pub const X500_JSON: &str = include_str!("../../config/airframes/x500.json");
pub const TYPICAL_SENSORS_JSON: &str = include_str!("../../config/sensors/typical.json");
pub const POOR_SENSORS_JSON: &str = include_str!("../../config/sensors/poor.json");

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
