//! PX4's own parameters (v1.16.0; the table `tests/data/px4_params.csv`,
//! extracted from PX4's parameter definitions, `px4_params.source.txt`
//! says how): every one this vehicle does not emulate still exists with
//! PX4's name, type, default, range and unit, so a PX4 script that sets it
//! goes on. Its value is kept (and persisted) but changes nothing; a write
//! says so in one STATUSTEXT, and its metadata marks it.

use super::ParamKind;
use std::sync::OnceLock;

/// One row of PX4's parameter table.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Param {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    /// PX4's source folder (under src/) that defines it
    pub module: &'static str,
    pub doc: &'static str,
}

const CSV: &str = include_str!("../../../tests/data/px4_params.csv");

/// Values PX4 v1.16.0's SITL sets over the module defaults for this
/// vehicle (`tests/data/px4_sitl_defaults.csv`, each with its script): the multicopter defaults (ROMFS init.d/rc.mc_defaults), the
/// SIH quadrotor airframe (init.d-posix/airframes/10040_sihsim_quadx:
/// rotors, motors on outputs 1-4) and the simulated sensors' ids of
/// init.d-posix/rcS (which ground stations read as "calibrated"). rcS's
/// test conveniences (SYS_FAILURE_EN 1, SDLOG_MODE 1, COM_LOW_BAT_ACT 3)
/// are not taken: a script sets those as it would on a real vehicle.
const SITL_DEFAULTS: &str = include_str!("../../../tests/data/px4_sitl_defaults.csv");

/// The SITL value of `name`, if PX4's SITL sets one.
fn sitl_default(name: &str) -> Option<f64> {
    SITL_DEFAULTS.lines().skip(1).find_map(|l| {
        let mut f = l.split(',');
        (f.next() == Some(name)).then(|| f.next().and_then(|v| v.parse().ok()))?
    })
}

fn parse_number(field: &str, kind: ParamKind, missing: f64) -> f64 {
    match field.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => x,
        _ => match kind {
            ParamKind::Int => missing.clamp(i32::MIN as f64, i32::MAX as f64),
            ParamKind::Float => missing,
        },
    }
}

fn parse(csv: &'static str) -> Vec<Px4Param> {
    let mut out = Vec::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&'static str> = line.splitn(8, ',').collect();
        if f.len() < 8 || f[0].is_empty() || f[0].len() > 16 {
            continue;
        }
        let kind = if f[1] == "FLOAT" {
            ParamKind::Float
        } else {
            ParamKind::Int
        };
        let name = f[0];
        let default = sitl_default(name).unwrap_or_else(|| parse_number(f[2], kind, 0.0));
        // without a range in PX4's metadata any value of the type goes
        let min = parse_number(f[3], kind, -(f32::MAX as f64));
        let max = parse_number(f[4], kind, f32::MAX as f64);
        out.push(Px4Param {
            name,
            kind,
            default,
            min: min.min(default),
            max: max.max(default),
            unit: f[5],
            module: f[6],
            doc: f[7],
        });
    }
    out
}

/// The whole table, parsed once.
pub fn table() -> &'static [Px4Param] {
    static T: OnceLock<Vec<Px4Param>> = OnceLock::new();
    T.get_or_init(|| parse(CSV))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_parses_whole_with_the_sitl_defaults() {
        let t = table();
        assert_eq!(t.len(), CSV.lines().count() - 1, "a row failed to parse");
        let get = |n: &str| t.iter().find(|p| p.name == n).unwrap();
        let rtl = get("RTL_TYPE");
        assert_eq!(
            (rtl.kind, rtl.default, rtl.min, rtl.max),
            (ParamKind::Int, 0.0, 0.0, 4.0)
        );
        let xy = get("MPC_XY_CRUISE");
        assert_eq!(
            (xy.kind, xy.default, xy.unit),
            (ParamKind::Float, 5.0, "m/s")
        );
        assert_eq!(get("PWM_MAIN_FUNC3").default, 103.0);
        for p in t {
            assert!(p.min <= p.default && p.default <= p.max, "{}", p.name);
        }
    }
}
