//! Vehicle parameters (protocol-free): one table of definitions, each
//! with its name, type, range, and how it reads from and writes to the
//! live [`Vehicle`] (PX4 names where PX4 has the parameter).

use crate::config::Config;
use crate::control::lqr::design_gains;
use crate::sim::vehicle::Vehicle;

/// Integer or float parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Int,
    Float,
}

/// One parameter's current value and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamValue {
    pub name: &'static str,
    pub index: u16,
    pub count: u16,
    pub kind: ParamKind,
    pub value: f64,
}

/// Reads a parameter's value.
pub type Getter = fn(&ParamState, &Vehicle) -> f64;
/// Writes a value already checked against the range; `Err` refuses it.
pub type Setter = fn(&mut ParamState, &mut Vehicle, f64) -> Result<(), String>;

/// Definition of a parameter: declared once in [`PARAMS`], from which the
/// MAVLink parameter protocol, `check-config --params`, the book's
/// parameter chapter and the PX4-style metadata JSON all come.
#[derive(Clone, Copy)]
pub struct ParamDef {
    pub name: &'static str,
    pub kind: ParamKind,
    pub min: f64,
    pub max: f64,
    /// unit as PX4's metadata spells it ("" for none)
    pub unit: &'static str,
    pub doc: &'static str,
    pub get: Getter,
    pub set: Setter,
}

fn unset(_: &mut ParamState, _: &mut Vehicle, _: f64) -> Result<(), String> {
    Err("read-only".into())
}

fn unread(_: &ParamState, _: &Vehicle) -> f64 {
    0.0
}

impl ParamDef {
    /// An integer parameter in `range` (its getter and setter follow).
    pub const fn int(
        name: &'static str,
        range: [f64; 2],
        unit: &'static str,
        doc: &'static str,
    ) -> ParamDef {
        ParamDef::new(name, ParamKind::Int, range, unit, doc)
    }

    /// A float parameter in `range`.
    pub const fn float(
        name: &'static str,
        range: [f64; 2],
        unit: &'static str,
        doc: &'static str,
    ) -> ParamDef {
        ParamDef::new(name, ParamKind::Float, range, unit, doc)
    }

    const fn new(
        name: &'static str,
        kind: ParamKind,
        range: [f64; 2],
        unit: &'static str,
        doc: &'static str,
    ) -> ParamDef {
        ParamDef {
            name,
            kind,
            min: range[0],
            max: range[1],
            unit,
            doc,
            get: unread,
            set: unset,
        }
    }

    /// How the value is read from the live vehicle.
    pub const fn get(mut self, get: Getter) -> ParamDef {
        self.get = get;
        self
    }

    /// How a value (already checked against the range) is written.
    pub const fn set(mut self, set: Setter) -> ParamDef {
        self.set = set;
        self
    }
}

impl std::fmt::Debug for ParamDef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamDef")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("min", &self.min)
            .field("max", &self.max)
            .finish()
    }
}

mod table;
pub use table::PARAMS;

/// Service-side settings that parameters change besides the vehicle.
#[derive(Debug, Clone)]
pub struct ParamState {
    pub q_scale: f64,
    pub r_scale: f64,
    pub fault_fraction: f64,
    /// SYS_FAILURE_EN
    pub failure_enabled: bool,
    pub system_id: u8,
    cfg: Config,
}

/// Why a set was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamError {
    Unknown,
    /// value refused; carries the current value to echo
    Refused(ParamValue, String),
}

impl ParamState {
    pub fn new(cfg: &Config, system_id: u8) -> Self {
        ParamState {
            q_scale: 1.0,
            r_scale: 1.0,
            fault_fraction: cfg.service.fault_fraction,
            failure_enabled: true,
            system_id,
            cfg: cfg.clone(),
        }
    }

    /// Redesigns the altitude gains with Q and R scaled (FLQR_Q_SCALE,
    /// FLQR_R_SCALE) by the Riccati solver.
    fn redesign(&mut self, v: &mut Vehicle, qs: f64, rs: f64) -> Result<(), String> {
        let l = &self.cfg.lqr;
        let q = l.q_diag.map(|x| x * qs);
        let g = design_gains(
            l.design_mass_kg,
            self.cfg.plant.motor_bandwidth_rad_s,
            q,
            l.r * rs,
            l.kmin_q_scale,
            l.kmax_q_scale,
        )
        .map_err(|e| format!("LQR design failed: {e}"))?;
        v.autopilot.alt.set_gains(g);
        self.q_scale = qs;
        self.r_scale = rs;
        Ok(())
    }

    fn value(&self, v: &Vehicle, index: usize) -> ParamValue {
        let d = &PARAMS[index];
        ParamValue {
            name: d.name,
            index: index as u16,
            count: PARAMS.len() as u16,
            kind: d.kind,
            value: (d.get)(self, v),
        }
    }

    /// Every parameter's current value.
    pub fn list(&self, v: &Vehicle) -> Vec<ParamValue> {
        (0..PARAMS.len()).map(|i| self.value(v, i)).collect()
    }

    /// By index.
    pub fn get_index(&self, v: &Vehicle, index: usize) -> Option<ParamValue> {
        (index < PARAMS.len()).then(|| self.value(v, index))
    }

    /// By name.
    pub fn get(&self, v: &Vehicle, name: &str) -> Option<ParamValue> {
        PARAMS
            .iter()
            .position(|d| d.name == name)
            .map(|i| self.value(v, i))
    }

    /// Sets a parameter; on success returns the new value (the echo).
    pub fn set(
        &mut self,
        v: &mut Vehicle,
        name: &str,
        value: f64,
    ) -> Result<ParamValue, ParamError> {
        let idx = PARAMS
            .iter()
            .position(|d| d.name == name)
            .ok_or(ParamError::Unknown)?;
        let d = PARAMS[idx];
        let current = self.value(v, idx);
        let refuse = |why: String| Err(ParamError::Refused(current.clone(), why));
        if !value.is_finite() {
            return refuse(format!("{name}: value is not finite"));
        }
        if d.kind == ParamKind::Int && value.fract() != 0.0 {
            return refuse(format!("{name}: {value} is not an integer"));
        }
        let max = if d.name == "MIS_TAKEOFF_ALT" {
            v.autopilot.max_alt()
        } else {
            d.max
        };
        // MAVLink carries values as float32: a range end is reachable as
        // the float32 nearest to it (0.01 arrives as 0.009999999776)
        let f32_eq = |a: f64, b: f64| a as f32 == b as f32;
        let value = if value < d.min && f32_eq(value, d.min) {
            d.min
        } else if value > max && f32_eq(value, max) {
            max
        } else {
            value
        };
        if value < d.min || value > max {
            return refuse(format!("{name}: {value} outside [{}, {max}]", d.min));
        }
        if let Err(why) = (d.set)(self, v, value) {
            return refuse(format!("{name}: {why}"));
        }
        Ok(self.value(v, idx))
    }
}

/// One parameter as its metadata describes it: what QGroundControl's PX4
/// plugin, `check-config --params` and the book show.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamMeta {
    pub name: &'static str,
    pub kind: ParamKind,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub doc: &'static str,
    /// the value a vehicle of this configuration starts with
    pub default: f64,
}

impl serde::Serialize for ParamKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(match self {
            ParamKind::Int => "Int32",
            ParamKind::Float => "Float",
        })
    }
}

/// Every parameter's metadata, with the defaults a vehicle of `cfg` starts with.
pub fn metadata(cfg: &Config) -> Result<Vec<ParamMeta>, crate::control::lqr::LqrError> {
    let v = Vehicle::new(cfg, crate::sim::vehicle::options_from_config(cfg))?;
    let p = ParamState::new(cfg, cfg.service.system_id);
    Ok(PARAMS
        .iter()
        .map(|d| ParamMeta {
            name: d.name,
            kind: d.kind,
            min: d.min,
            max: d.max,
            unit: d.unit,
            doc: d.doc,
            default: (d.get)(&p, &v),
        })
        .collect())
}

/// The group a parameter belongs to: its name up to the first underscore.
pub fn group(name: &str) -> &str {
    name.split('_').next().unwrap_or(name)
}

/// The metadata as PX4's `parameters.json` (the component-information
/// format QGroundControl reads for PX4 parameter metadata).
pub fn px4_json(meta: &[ParamMeta]) -> serde_json::Value {
    let params: Vec<serde_json::Value> = meta
        .iter()
        .map(|m| {
            let mut o = serde_json::json!({
                "name": m.name,
                "type": m.kind,
                "default": m.default,
                "min": m.min,
                "max": m.max,
                "shortDesc": m.doc,
                "group": group(m.name),
            });
            if !m.unit.is_empty() {
                o["units"] = m.unit.into();
            }
            if m.kind == ParamKind::Float {
                o["decimalPlaces"] = 3.into();
            }
            o
        })
        .collect();
    serde_json::json!({ "version": 1, "parameters": params })
}

/// The metadata as a Markdown table (the book's parameter chapter).
pub fn markdown(meta: &[ParamMeta]) -> String {
    let num = |x: f64| {
        if x == x.trunc() && x.abs() < 1e15 {
            format!("{}", x as i64)
        } else {
            format!("{}", (x * 1e6).round() / 1e6)
        }
    };
    let mut out = String::from(
        "| name | type | default | range | unit | description |\n|---|---|---|---|---|---|\n",
    );
    for m in meta {
        let kind = match m.kind {
            ParamKind::Int => "int",
            ParamKind::Float => "float",
        };
        out.push_str(&format!(
            "| `{}` | {kind} | {} | {} .. {} | {} | {} |\n",
            m.name,
            num(m.default),
            num(m.min),
            num(m.max),
            m.unit,
            m.doc.replace('|', "\\|")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ControllerMode;
    use crate::sim::vehicle::options_from_config;

    #[test]
    fn set_echoes_and_refuses() {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut p = ParamState::new(&cfg, 1);
        assert_eq!(p.list(&v).len(), PARAMS.len());
        let ok = p.set(&mut v, "MIS_TAKEOFF_ALT", 7.0).unwrap();
        assert_eq!(ok.value, 7.0);
        assert_eq!(v.autopilot.takeoff_alt(), 7.0);
        match p.set(&mut v, "MIS_TAKEOFF_ALT", -3.0) {
            Err(ParamError::Refused(cur, _)) => assert_eq!(cur.value, 7.0),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            p.set(&mut v, "FLQR_MODE", f64::NAN),
            Err(ParamError::Refused(..))
        ));
        assert!(matches!(
            p.set(&mut v, "NOPE", 1.0),
            Err(ParamError::Unknown)
        ));
        let k_before = v.autopilot.alt.gains.k0;
        p.set(&mut v, "FLQR_Q_SCALE", 4.0).unwrap();
        assert!(v.autopilot.alt.gains.k0[0] > k_before[0]);
        p.set(&mut v, "SIM_MOT3_EFF", 0.5).unwrap();
        assert_eq!(v.world.effectiveness()[2], 0.5);
        p.set(&mut v, "FLQR_MODE", 0.0).unwrap();
        assert_eq!(v.autopilot.alt.opts.mode, ControllerMode::Lqr);
    }

    #[test]
    fn every_parameter_reads_back_what_was_set() {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut p = ParamState::new(&cfg, 1);
        for d in PARAMS {
            if matches!(d.name, "FLQR_RESET" | "MAV_SYS_ID") {
                continue;
            }
            // a value inside the range that is not the current one
            let cur = (d.get)(&p, &v);
            let mut want = if d.kind == ParamKind::Int {
                d.max
            } else {
                0.5 * (d.min + d.max)
            };
            if want == cur {
                want = d.min;
            }
            // enumerations whose numbers alias: pick the canonical ones
            let want = match d.name {
                "COM_LOW_BAT_ACT" => 2.0,
                "COM_OBL_RC_ACT" => 4.0,
                "MPC_YAW_MODE" => 4.0,
                "MPC_XY_CRUISE" => 4.0,
                "MIS_TAKEOFF_ALT" => 12.0,
                _ => want,
            };
            let got = p.set(&mut v, d.name, want);
            let got = got.unwrap_or_else(|e| panic!("{}: {e:?}", d.name));
            assert!(
                (got.value - want).abs() < 1e-9,
                "{}: set {want}, read {}",
                d.name,
                got.value
            );
        }
    }

    #[test]
    fn names_are_unique_and_ranges_ordered() {
        for (i, d) in PARAMS.iter().enumerate() {
            assert!(d.min <= d.max, "{}", d.name);
            assert!(
                d.name.len() <= 16,
                "{} is longer than MAVLink allows",
                d.name
            );
            assert!(
                PARAMS[..i].iter().all(|e| e.name != d.name),
                "{} twice",
                d.name
            );
        }
    }
}
