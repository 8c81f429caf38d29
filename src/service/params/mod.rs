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

pub mod px4;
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
    /// PX4's parameters this vehicle does not emulate (those of
    /// [`px4::table`] without a definition in [`PARAMS`]) and their values,
    /// listed after PARAMS
    stored: Vec<(&'static px4::Px4Param, f64)>,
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
            failure_enabled: cfg.service.failure_injection,
            system_id,
            stored: stored_params().map(|p| (p, p.default)).collect(),
            cfg: cfg.clone(),
        }
    }

    /// Every parameter's count (PARAMS and PX4's stored ones).
    pub fn count(&self) -> usize {
        PARAMS.len() + self.stored.len()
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
        let count = self.count() as u16;
        match PARAMS.get(index) {
            Some(d) => ParamValue {
                name: d.name,
                index: index as u16,
                count,
                kind: d.kind,
                value: (d.get)(self, v),
            },
            None => {
                let (p, x) = self.stored[index - PARAMS.len()];
                ParamValue {
                    name: p.name,
                    index: index as u16,
                    count,
                    kind: p.kind,
                    value: x,
                }
            }
        }
    }

    fn position(&self, name: &str) -> Option<usize> {
        PARAMS.iter().position(|d| d.name == name).or_else(|| {
            self.stored
                .iter()
                .position(|(p, _)| p.name == name)
                .map(|i| PARAMS.len() + i)
        })
    }

    /// Every parameter's current value.
    pub fn list(&self, v: &Vehicle) -> Vec<ParamValue> {
        (0..self.count()).map(|i| self.value(v, i)).collect()
    }

    /// Whether `list` is [`ParamState::list`] now, without building it.
    pub fn lists_as(&self, v: &Vehicle, list: &[ParamValue]) -> bool {
        list.len() == self.count()
            && PARAMS
                .iter()
                .zip(list)
                .all(|(d, x)| (d.get)(self, v) == x.value)
            && self
                .stored
                .iter()
                .zip(&list[PARAMS.len()..])
                .all(|((_, val), x)| *val == x.value)
    }

    /// By index.
    pub fn get_index(&self, v: &Vehicle, index: usize) -> Option<ParamValue> {
        (index < self.count()).then(|| self.value(v, index))
    }

    /// By name.
    pub fn get(&self, v: &Vehicle, name: &str) -> Option<ParamValue> {
        self.position(name).map(|i| self.value(v, i))
    }

    /// Sets a parameter; on success returns the new value (the echo).
    pub fn set(
        &mut self,
        v: &mut Vehicle,
        name: &str,
        value: f64,
    ) -> Result<ParamValue, ParamError> {
        let idx = self.position(name).ok_or(ParamError::Unknown)?;
        let current = self.value(v, idx);
        let Some(&d) = PARAMS.get(idx) else {
            return self.set_stored(v, idx - PARAMS.len(), value, current);
        };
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

impl ParamState {
    /// Writes one of PX4's parameters this vehicle does not emulate: PX4's
    /// type and range are checked, the value kept, and one STATUSTEXT says
    /// it has no effect.
    fn set_stored(
        &mut self,
        v: &mut Vehicle,
        i: usize,
        value: f64,
        current: ParamValue,
    ) -> Result<ParamValue, ParamError> {
        let (p, _) = self.stored[i];
        let refuse = |why: String| Err(ParamError::Refused(current.clone(), why));
        if !value.is_finite() {
            return refuse(format!("{}: value is not finite", p.name));
        }
        if p.kind == ParamKind::Int && value.fract() != 0.0 {
            return refuse(format!("{}: {value} is not an integer", p.name));
        }
        let f32_eq = |a: f64, b: f64| a as f32 == b as f32;
        let value = if value < p.min && f32_eq(value, p.min) {
            p.min
        } else if value > p.max && f32_eq(value, p.max) {
            p.max
        } else {
            value
        };
        if value < p.min || value > p.max {
            return refuse(format!(
                "{}: {value} outside [{}, {}]",
                p.name, p.min, p.max
            ));
        }
        self.stored[i].1 = value;
        v.events.push(crate::sim::vehicle::Event {
            severity: crate::sim::vehicle::Severity::Notice,
            text: format!("{}: not emulated, no effect", p.name),
            reached: None,
        });
        Ok(self.value(v, PARAMS.len() + i))
    }
}

/// The type of the parameter `name` (emulated or PX4's kept), if it exists.
pub fn kind_of(name: &str) -> Option<ParamKind> {
    PARAMS
        .iter()
        .find(|d| d.name == name)
        .map(|d| d.kind)
        .or_else(|| px4::table().iter().find(|p| p.name == name).map(|p| p.kind))
}

/// How many parameters a vehicle lists ([`PARAMS`] and PX4's kept ones).
pub fn count() -> usize {
    PARAMS.len() + stored_params().count()
}

/// PX4's parameters without a definition in [`PARAMS`], in table order.
fn stored_params() -> impl Iterator<Item = &'static px4::Px4Param> {
    px4::table()
        .iter()
        .filter(|p| PARAMS.iter().all(|d| d.name != p.name))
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
    /// its function is emulated (false: one of PX4's parameters that is
    /// kept but changes nothing)
    pub emulated: bool,
    /// PX4's source folder that defines it ("" for this project's own)
    pub module: &'static str,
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
        .map(|d| (d, px4::table().iter().find(|x| x.name == d.name)))
        .map(|(d, x)| ParamMeta {
            name: d.name,
            kind: d.kind,
            min: x.map_or(d.min, |x| x.min),
            max: x.map_or(d.max, |x| x.max),
            unit: d.unit,
            doc: d.doc,
            default: (d.get)(&p, &v),
            emulated: true,
            module: x.map_or("", |x| x.module),
        })
        .chain(stored_params().map(|s| ParamMeta {
            name: s.name,
            kind: s.kind,
            min: s.min,
            max: s.max,
            unit: s.unit,
            doc: s.doc,
            default: s.default,
            emulated: false,
            module: s.module,
        }))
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
            if !m.emulated {
                o["longDesc"] = NOT_EMULATED.into();
            }
            if m.kind == ParamKind::Float {
                o["decimalPlaces"] = 3.into();
            }
            o
        })
        .collect();
    serde_json::json!({ "version": 1, "parameters": params })
}

/// What the metadata says of a PX4 parameter that is kept but not emulated.
pub const NOT_EMULATED: &str =
    "Not emulated by fuzzy-lqr-sitl: PX4's parameter is kept (and persisted) but changes nothing.";

/// The metadata as Markdown (the book's parameter chapter): the
/// emulated parameters, then PX4's kept without effect.
pub fn markdown(meta: &[ParamMeta]) -> String {
    let num = |x: f64| {
        if x.abs() >= f32::MAX as f64 {
            "any".to_string()
        } else if x == x.trunc() && x.abs() < 1e15 {
            format!("{}", x as i64)
        } else {
            format!("{}", (x * 1e6).round() / 1e6)
        }
    };
    let range = |m: &ParamMeta| {
        let any_float = m.min <= -(f32::MAX as f64) && m.max >= f32::MAX as f64;
        let any_int =
            m.kind == ParamKind::Int && m.min <= i32::MIN as f64 && m.max >= i32::MAX as f64;
        if any_float || any_int {
            "any".to_string()
        } else {
            format!("{} .. {}", num(m.min), num(m.max))
        }
    };
    let kind = |m: &ParamMeta| match m.kind {
        ParamKind::Int => "int",
        ParamKind::Float => "float",
    };
    let mut out = String::from(
        "| name | type | default | range | unit | description |\n|---|---|---|---|---|---|\n",
    );
    for m in meta.iter().filter(|m| m.emulated) {
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} |\n",
            m.name,
            kind(m),
            num(m.default),
            range(m),
            m.unit,
            m.doc.replace('|', "\\|")
        ));
    }
    let kept: Vec<&ParamMeta> = meta.iter().filter(|m| !m.emulated).collect();
    out.push_str(&format!(
        "\n### PX4's parameters kept without effect ({})\n\n{NOT_EMULATED} A write \
         is checked against PX4's type and range and answered with one STATUSTEXT \
         saying so.\n\n| name | type | default | range | unit | PX4 module | description |\n\
         |---|---|---|---|---|---|---|\n",
        kept.len()
    ));
    for m in kept {
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            m.name,
            kind(m),
            num(m.default),
            range(m),
            m.unit,
            m.module,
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
        assert_eq!(p.list(&v).len(), p.count());
        assert!(p.count() > 1000, "PX4's parameters are listed too");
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

    /// The emulated parameters PX4 also has, with PX4's type, default and
    /// range (v1.16.0's table, with the quadrotor SITL's defaults), except
    /// where this vehicle's configuration decides the value; each such
    /// difference is listed with its reason.
    #[test]
    fn emulated_px4_parameters_match_px4s_table() {
        // (name, why the default differs from PX4's)
        const OWN_DEFAULT: &[(&str, &str)] = &[
            (
                "BAT1_CAPACITY",
                "the simulated battery's capacity (PX4: -1, unknown)",
            ),
            ("MAV_SYS_ID", "service.system_id"),
            ("MIS_TAKEOFF_ALT", "service.takeoff_alt_m"),
            ("MPC_LAND_SPEED", "service.land_speed_m_s"),
            ("COM_DISARM_LAND", "service.disarm_delay_s"),
            ("MPC_Z_VEL_MAX_UP", "the paper's reference model limits"),
            ("MPC_Z_VEL_MAX_DN", "the paper's reference model limits"),
            (
                "MPC_TILTMAX_AIR",
                "the airframe's tilt limit (navigation.max_tilt_deg)",
            ),
            (
                "COM_LOW_BAT_ACT",
                "PX4 SITL's rcS default 3 (the module's is 0, warn only)",
            ),
        ];
        // (name, why writes accept less than PX4's metadata range)
        const NARROWER: &[(&str, &str)] = &[
            (
                "MPC_LAND_SPEED",
                "PX4 gives no upper bound; the landing loop takes up to 5 m/s",
            ),
            (
                "MPC_TILTMAX_AIR",
                "the attitude loop is linearised about hover: at most 60 deg",
            ),
            (
                "MIS_TAKEOFF_ALT",
                "a takeoff below 0.5 m or above service.max_alt_m is refused",
            ),
            (
                "COM_DISARM_LAND",
                "0-60 s; PX4's negative (never disarm) is not emulated",
            ),
            ("MPC_XY_VEL_MAX", "a speed limit of 0 would never arrive"),
            ("RTL_RETURN_ALT", "capped at 10 km"),
            ("RTL_DESCEND_ALT", "capped at 10 km"),
            ("RTL_LAND_DELAY", "capped at a day"),
            ("RTL_MIN_DIST", "capped at 10 km"),
            (
                "COM_OF_LOSS_T",
                "at least 0.1 s (one setpoint period at 10 Hz)",
            ),
            ("COM_OBL_RC_ACT", "7 (disarm in the air) is not emulated"),
            (
                "BAT1_CAPACITY",
                "PX4's -1 (unknown capacity) is not emulated",
            ),
            ("NAV_DLL_ACT", "4-6 (terminate, lockdown) are not emulated"),
            (
                "COM_RC_LOSS_T",
                "at least 0.1 s: with 0 no stick input would ever count",
            ),
        ];
        let cfg = crate::config::load_with(crate::config::Defaults::serve(), None, &[]).unwrap();
        let meta = metadata(&cfg).unwrap();
        let mut bad = Vec::new();
        for m in meta.iter().filter(|m| m.emulated) {
            let Some(p) = px4::table().iter().find(|p| p.name == m.name) else {
                assert!(
                    m.name.starts_with("FLQR_") || m.name.starts_with("SIM_"),
                    "{} is neither PX4's nor this project's (FLQR_, SIM_)",
                    m.name
                );
                continue;
            };
            if p.kind != m.kind {
                bad.push(format!("{}: type {:?}, PX4 {:?}", m.name, m.kind, p.kind));
            }
            let own = OWN_DEFAULT.iter().any(|(n, _)| *n == m.name);
            if !own && (m.default as f32) != (p.default as f32) {
                bad.push(format!(
                    "{}: default {}, PX4 {}",
                    m.name, m.default, p.default
                ));
            }
            // the metadata shows PX4's range; writes take at least it
            if (m.min, m.max) != (p.min, p.max) {
                bad.push(format!(
                    "{}: metadata range [{}, {}], PX4 [{}, {}]",
                    m.name, m.min, m.max, p.min, p.max
                ));
            }
            let d = PARAMS.iter().find(|d| d.name == m.name).unwrap();
            let narrower = NARROWER.iter().any(|(n, _)| *n == m.name);
            if !narrower && ((d.min as f32) > (p.min as f32) || (d.max as f32) < (p.max as f32)) {
                bad.push(format!(
                    "{}: accepts [{}, {}], narrower than PX4's [{}, {}]",
                    m.name, d.min, d.max, p.min, p.max
                ));
            }
            if !p.unit.is_empty() && !m.unit.is_empty() && p.unit != m.unit {
                bad.push(format!("{}: unit {}, PX4 {}", m.name, m.unit, p.unit));
            }
        }
        assert!(
            bad.is_empty(),
            "{} differences:\n{}",
            bad.len(),
            bad.join("\n")
        );
        // and every PX4 name exists exactly once
        for p in px4::table() {
            assert_eq!(
                meta.iter().filter(|m| m.name == p.name).count(),
                1,
                "{}",
                p.name
            );
        }
    }

    #[test]
    fn a_px4_parameter_that_is_not_emulated_is_kept_and_says_so() {
        let cfg = Config::default();
        let mut v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
        let mut p = ParamState::new(&cfg, 1);
        let dll = p
            .get(&v, "COM_DLL_EXCEPT")
            .expect("PX4's COM_DLL_EXCEPT exists");
        assert_eq!((dll.kind, dll.value), (ParamKind::Int, 0.0));
        v.events.clear();
        let set = p.set(&mut v, "COM_DLL_EXCEPT", 4.0).unwrap();
        assert_eq!(set.value, 4.0);
        assert_eq!(p.get(&v, "COM_DLL_EXCEPT").unwrap().value, 4.0);
        let said: Vec<_> = v
            .events
            .iter()
            .filter(|e| e.text.contains("COM_DLL_EXCEPT"))
            .collect();
        assert_eq!(said.len(), 1, "{:?}", v.events);
        assert!(said[0].text.contains("no effect"));
        // PX4's type and range hold
        assert!(matches!(
            p.set(&mut v, "COM_DLL_EXCEPT", 0.5),
            Err(ParamError::Refused(..))
        ));
        assert!(matches!(
            p.set(&mut v, "COM_DLL_EXCEPT", 8.0),
            Err(ParamError::Refused(..))
        ));
        assert!(matches!(
            p.set(&mut v, "MC_AIRMODE", f64::NAN),
            Err(ParamError::Refused(..))
        ));
        let xy = p.set(&mut v, "MPC_XY_P", 1.5).unwrap();
        assert_eq!((xy.kind, xy.value), (ParamKind::Float, 1.5));
        // the publisher's in-place comparison sees every kind of change
        let now = p.list(&v);
        assert!(p.lists_as(&v, &now));
        p.set(&mut v, "MPC_XY_P", 1.0).unwrap();
        assert!(!p.lists_as(&v, &now), "a kept parameter's write unseen");
        let now = p.list(&v);
        p.set(&mut v, "SIM_MOT2_EFF", 0.5).unwrap();
        assert!(
            !p.lists_as(&v, &now),
            "an emulated parameter's write unseen"
        );
        assert!(!p.lists_as(&v, &now[1..]));
        // indices run over both kinds without a gap
        let list = p.list(&v);
        assert_eq!(list.len(), p.count());
        for (i, x) in list.iter().enumerate() {
            assert_eq!(x.index as usize, i);
            assert_eq!(p.get_index(&v, i).unwrap().name, x.name);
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
