//! The campaign's spec: which conditions to sample, how many, how they split
//! into training and held-out sets, and which controllers fly them. A JSON
//! file over the built-in default ([`Spec::default`]); every field optional.

use crate::config::{truncate_echo, Config, ConfigError};
use crate::sim::experiment::{climb_end_s, LQR_SWEEP};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// A sampled factor: a fixed value or a range `[lo, hi]` sampled uniformly
/// (stratified by the Latin hypercube).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Factor {
    Fixed(f64),
    Range([f64; 2]),
}

impl Factor {
    fn bounds(self) -> (f64, f64) {
        match self {
            Factor::Fixed(x) => (x, x),
            Factor::Range([a, b]) => (a, b),
        }
    }
    /// The value at the unit coordinate `u` in [0, 1).
    pub fn at(self, u: f64) -> f64 {
        let (a, b) = self.bounds();
        a + u * (b - a)
    }
}

/// How the unit hypercube is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Latin hypercube: each factor's range cut into `conditions` strata,
    /// one sample in each, strata shuffled independently per factor
    Lhs,
    /// independent uniform draws
    Random,
}

/// The factors a condition varies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Factors {
    /// true vehicle mass [kg] (the controllers know only lqr.design_mass_kg);
    /// null: `mass_ratio` times the design mass
    pub mass_kg: Option<Factor>,
    /// true mass over lqr.design_mass_kg, when `mass_kg` is null
    pub mass_ratio: Factor,
    /// setpoint step from hover at 0 m [m]
    pub step_m: Factor,
    /// remaining effectiveness of the faulted motors (1: no fault)
    pub fault_effectiveness: Factor,
    /// probability that the fault hits one motor (chosen uniformly) rather
    /// than all four
    pub fault_one_motor: f64,
    /// fault time [s]: before the climb is over it is a fault during the climb
    pub fault_time_s: Factor,
    /// steady wind [m/s], from a uniformly drawn direction
    pub wind_m_s: Factor,
    /// discrete gust amplitude [m/s] (one every 5 s on average when > 0)
    pub gust_m_s: Factor,
    /// Dryden turbulence intensity [m/s]
    pub turbulence_m_s: Factor,
}

impl Default for Factors {
    fn default() -> Self {
        Factors {
            mass_kg: None,
            mass_ratio: Factor::Range([0.8, 1.2]),
            step_m: Factor::Range([0.5, 5.0]),
            fault_effectiveness: Factor::Range([0.5, 1.0]),
            fault_one_motor: 0.5,
            fault_time_s: Factor::Range([1.0, 15.0]),
            wind_m_s: Factor::Fixed(0.0),
            gust_m_s: Factor::Fixed(0.0),
            turbulence_m_s: Factor::Fixed(0.0),
        }
    }
}

/// How `lqr_best` is chosen among the sweep's scales: the lowest mean
/// `metric` over the training conditions whose mean peak PWM there is no
/// higher than `budget`'s (none: no budget).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Choice {
    pub metric: String,
    pub budget: Option<String>,
}

impl Default for Choice {
    fn default() -> Self {
        Choice {
            metric: "iae".into(),
            budget: Some("fuzzy_lqr".into()),
        }
    }
}

/// The campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spec {
    /// seed of the sampling, the split, the sensor seeds and the bootstrap
    pub seed: u64,
    pub conditions: u32,
    /// fraction of the conditions held out (never used to choose a gain)
    pub held_out_fraction: f64,
    pub sampling: Sampling,
    /// length of every run [s]
    pub duration_s: f64,
    /// the controllers flown on every condition, besides the sweep
    pub controllers: Vec<String>,
    /// Q scales of the fixed-gain sweep (`lqr_q<s>` rows; `lqr_best` is one)
    pub sweep: Vec<f64>,
    /// gain scales of PX4's cascade (`px4_x<s>` rows, closed-loop poles
    /// times s; `px4_best` is one, chosen by `choose` as `lqr_best` is),
    /// flown when `px4` is among the controllers
    pub px4_sweep: Vec<f64>,
    /// the same for INDI (`indi_x<s>` rows, `indi_best`)
    pub indi_sweep: Vec<f64>,
    /// the same for ArduCopter's controller (`ardupilot_x<s>`, `ardupilot_best`)
    pub ardupilot_sweep: Vec<f64>,
    /// cutoff scales of the L1 augmentation's filter (`l1_x<s>`, `l1_best`)
    pub l1_sweep: Vec<f64>,
    pub choose: Choice,
    /// bootstrap resamples of each paired difference
    pub bootstrap: u32,
    /// `fuzzy_lqr_scaled`'s and `fuzzy_lqr_effort`'s fuzzy.input_scale
    pub scaled_inputs: [f64; 2],
    /// `fuzzy_lqr_effort`'s ekf.effort_weight
    pub effort_weight: f64,
    pub factors: Factors,
}

/// Every controller a campaign can fly (besides the sweep).
pub const CONTROLLERS: [&str; 20] = [
    "lqr",
    "lqr_aug",
    "fuzzy_lqr",
    "fuzzy_lqr_t1",
    "fuzzy_lqr_frozen",
    "fuzzy_lqr_paper",
    "fuzzy_lqr_sym",
    "fuzzy_lqr_scaled",
    "fuzzy_lqr_effort",
    "fuzzy_lqr_guard",
    "fuzzy_lqr_gauss",
    "fuzzy_lqr_bell",
    "lqr_adaptive",
    "fuzzy_lqr_adaptive",
    "fuzzy_lqr_ref",
    "fuzzy_lqr_ref_frozen",
    "px4",
    "indi",
    "ardupilot",
    "l1",
];

impl Default for Spec {
    fn default() -> Self {
        Spec {
            seed: 1,
            conditions: 2500,
            held_out_fraction: 0.8,
            sampling: Sampling::Lhs,
            duration_s: 20.0,
            controllers: CONTROLLERS.iter().map(|s| s.to_string()).collect(),
            sweep: LQR_SWEEP.to_vec(),
            px4_sweep: crate::sim::experiment::PX4_SWEEP.to_vec(),
            indi_sweep: crate::sim::experiment::INDI_SWEEP.to_vec(),
            ardupilot_sweep: crate::sim::experiment::ARDUPILOT_SWEEP.to_vec(),
            l1_sweep: crate::sim::experiment::L1_SWEEP.to_vec(),
            choose: Choice::default(),
            bootstrap: 1000,
            scaled_inputs: [20.0, 20.0],
            effort_weight: 1e-6,
            factors: Factors::default(),
        }
    }
}

fn bad(field: &str, value: impl std::fmt::Display, allowed: impl std::fmt::Display) -> ConfigError {
    ConfigError::Invalid {
        field: format!("spec.{field}"),
        value: truncate_echo(&value.to_string()),
        allowed: allowed.to_string(),
    }
}

/// The metrics `choose.metric` may name.
pub const CHOICE_METRICS: [&str; 4] =
    ["iae", "max_error_pct", "recovery_time_s", "settling_time_s"];

impl Spec {
    /// Reads a spec file (JSON) over the default.
    pub fn from_json(name: &str, text: &str) -> Result<Spec, ConfigError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let s: Spec = serde_path_to_error::deserialize(de).map_err(|e| {
            ConfigError::Parse(truncate_echo(&format!(
                "{name}: spec.{}: {}",
                e.path(),
                e.inner()
            )))
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every field; the error names the field, the value and the
    /// allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=1_000_000).contains(&self.conditions) {
            return Err(bad(
                "conditions",
                self.conditions,
                "an integer in [1, 1000000]",
            ));
        }
        if !(self.held_out_fraction > 0.0 && self.held_out_fraction < 1.0) {
            return Err(bad(
                "held_out_fraction",
                self.held_out_fraction,
                "a number in (0, 1)",
            ));
        }
        let (n_train, n_held) = self.split_sizes();
        if n_train == 0 || n_held == 0 {
            return Err(bad(
                "conditions",
                self.conditions,
                format!(
                    "enough for both sets at held_out_fraction {}: {n_train} training and {n_held} held-out conditions",
                    self.held_out_fraction
                ),
            ));
        }
        if !(self.duration_s >= 1.0 && self.duration_s <= 600.0) {
            return Err(bad("duration_s", self.duration_s, "a number in [1, 600] s"));
        }
        if !(10..=100_000).contains(&self.bootstrap) {
            return Err(bad(
                "bootstrap",
                self.bootstrap,
                "an integer in [10, 100000]",
            ));
        }
        for (i, s) in self.scaled_inputs.iter().enumerate() {
            if !(*s > 0.0 && *s <= 1e4) {
                return Err(bad(
                    &format!("scaled_inputs[{i}]"),
                    s,
                    "a factor in (0, 10000]",
                ));
            }
        }
        if !(self.effort_weight >= 0.0 && self.effort_weight <= 1e6) {
            return Err(bad(
                "effort_weight",
                self.effort_weight,
                "a weight in [0, 1000000]",
            ));
        }
        if self.controllers.is_empty() && self.sweep.is_empty() {
            return Err(bad(
                "controllers",
                "[]",
                "at least one controller or sweep scale",
            ));
        }
        for (i, c) in self.controllers.iter().enumerate() {
            if !CONTROLLERS.contains(&c.as_str()) {
                return Err(bad(
                    &format!("controllers[{i}]"),
                    format!("{c:?}"),
                    format!("one of {CONTROLLERS:?}"),
                ));
            }
            if self.controllers[..i].contains(c) {
                return Err(bad(
                    &format!("controllers[{i}]"),
                    format!("{c:?}"),
                    "each controller once",
                ));
            }
        }
        for (i, s) in self.sweep.iter().enumerate() {
            if !(*s >= 0.01 && *s <= 1000.0) {
                return Err(bad(&format!("sweep[{i}]"), s, "a Q scale in [0.01, 1000]"));
            }
            if self.sweep[..i].contains(s) {
                return Err(bad(&format!("sweep[{i}]"), s, "each scale once"));
            }
        }
        for (field, v) in [
            ("px4_sweep", &self.px4_sweep),
            ("indi_sweep", &self.indi_sweep),
            ("ardupilot_sweep", &self.ardupilot_sweep),
            ("l1_sweep", &self.l1_sweep),
        ] {
            for (i, s) in v.iter().enumerate() {
                if !(*s >= 0.1 && *s <= 50.0) {
                    return Err(bad(
                        &format!("{field}[{i}]"),
                        s,
                        "a gain scale in [0.1, 50]",
                    ));
                }
                if v[..i].contains(s) {
                    return Err(bad(&format!("{field}[{i}]"), s, "each scale once"));
                }
            }
        }
        if !CHOICE_METRICS.contains(&self.choose.metric.as_str()) {
            return Err(bad(
                "choose.metric",
                format!("{:?}", self.choose.metric),
                format!("one of {CHOICE_METRICS:?}"),
            ));
        }
        if let Some(b) = &self.choose.budget {
            if !self.controllers.contains(b) {
                return Err(bad(
                    "choose.budget",
                    format!("{b:?}"),
                    "null or one of spec.controllers",
                ));
            }
        }
        let f = &self.factors;
        let d = self.duration_s;
        let checks: [(&str, Factor, f64, f64, &str); 8] = [
            (
                "mass_kg",
                f.mass_kg.unwrap_or(Factor::Fixed(1.0)),
                0.05,
                100.0,
                "[0.05, 100] kg",
            ),
            ("mass_ratio", f.mass_ratio, 0.1, 10.0, "[0.1, 10]"),
            ("step_m", f.step_m, 0.05, 100.0, "[0.05, 100] m"),
            (
                "fault_effectiveness",
                f.fault_effectiveness,
                0.0,
                1.0,
                "[0, 1]",
            ),
            (
                "fault_time_s",
                f.fault_time_s,
                0.0,
                d,
                "[0, spec.duration_s]",
            ),
            ("wind_m_s", f.wind_m_s, 0.0, 30.0, "[0, 30] m/s"),
            ("gust_m_s", f.gust_m_s, 0.0, 20.0, "[0, 20] m/s"),
            ("turbulence_m_s", f.turbulence_m_s, 0.0, 10.0, "[0, 10] m/s"),
        ];
        for (name, fac, lo, hi, allowed) in checks {
            let field = format!("factors.{name}");
            let show = serde_json::to_string(&fac).unwrap_or_default();
            let (a, b) = fac.bounds();
            if !(a >= lo && a <= hi && b >= lo && b <= hi) {
                return Err(bad(
                    &field,
                    show,
                    format!("a number or [lo, hi] within {allowed}"),
                ));
            }
            if a > b {
                return Err(bad(&field, show, "lo <= hi"));
            }
        }
        if f.fault_time_s.bounds().1 >= d {
            return Err(bad(
                "factors.fault_time_s",
                serde_json::to_string(&f.fault_time_s).unwrap_or_default(),
                format!("below spec.duration_s = {d}"),
            ));
        }
        if !(f.fault_one_motor >= 0.0 && f.fault_one_motor <= 1.0) {
            return Err(bad(
                "factors.fault_one_motor",
                f.fault_one_motor,
                "a probability in [0, 1]",
            ));
        }
        Ok(())
    }

    /// (training, held-out) counts.
    pub fn split_sizes(&self) -> (u32, u32) {
        let held = (self.conditions as f64 * self.held_out_fraction).round() as u32;
        (
            self.conditions - held.min(self.conditions),
            held.min(self.conditions),
        )
    }

    /// Every controller row of a condition, in run order: the named
    /// controllers, then the sweep.
    pub fn row_controllers(&self) -> Vec<RowController> {
        let mut v: Vec<RowController> = self
            .controllers
            .iter()
            .map(|c| RowController::Named(c.clone()))
            .collect();
        v.extend(self.sweep.iter().map(|s| RowController::Sweep(*s)));
        for (base, sweep) in self.baseline_sweeps() {
            v.extend(sweep.iter().map(|s| RowController::Scaled(base, *s)));
        }
        v
    }

    /// The baseline gain sweeps flown: each baseline among the controllers
    /// with its scales.
    pub fn baseline_sweeps(&self) -> Vec<(&'static str, &[f64])> {
        [
            ("px4", &self.px4_sweep),
            ("indi", &self.indi_sweep),
            ("ardupilot", &self.ardupilot_sweep),
            ("l1", &self.l1_sweep),
        ]
        .into_iter()
        .filter(|(b, _)| self.controllers.iter().any(|c| c == b))
        .map(|(b, v)| (b, v.as_slice()))
        .collect()
    }

    /// Every condition, sampled from the seed alone, for a vehicle designed
    /// for `design_mass_kg` (the base of `mass_ratio`).
    pub fn conditions(&self, design_mass_kg: f64) -> Vec<Condition> {
        const DIMS: usize = 10;
        let n = self.conditions as usize;
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed ^ 0x5ca1_ab1e_0000_0001);
        let mut u = vec![[0.0f64; DIMS]; n];
        match self.sampling {
            Sampling::Lhs => {
                for d in 0..DIMS {
                    let mut perm: Vec<usize> = (0..n).collect();
                    perm.shuffle(&mut rng);
                    for (i, p) in perm.iter().enumerate() {
                        let j: f64 = rng.random();
                        u[i][d] = (*p as f64 + j) / n as f64;
                    }
                }
            }
            Sampling::Random => {
                for row in u.iter_mut() {
                    for x in row.iter_mut() {
                        *x = rng.random();
                    }
                }
            }
        }
        // the held-out set: a seeded choice of round(n * fraction) conditions
        let (_, n_held) = self.split_sizes();
        let mut idx: Vec<usize> = (0..n).collect();
        idx.shuffle(&mut rng);
        let mut held = vec![false; n];
        for &i in &idx[..n_held as usize] {
            held[i] = true;
        }
        let f = &self.factors;
        (0..n)
            .map(|i| {
                let x = u[i];
                let one = x[3] < f.fault_one_motor;
                let motor = ((x[4] * 4.0) as u8).min(3) + 1;
                let eff = f.fault_effectiveness.at(x[2]);
                Condition {
                    index: i as u32,
                    split: if held[i] {
                        Split::HeldOut
                    } else {
                        Split::Training
                    },
                    seed: splitmix(self.seed.wrapping_mul(0x9e37_79b9).wrapping_add(i as u64)),
                    mass_kg: match f.mass_kg {
                        Some(m) => m.at(x[0]),
                        None => design_mass_kg * f.mass_ratio.at(x[0]),
                    },
                    step_m: f.step_m.at(x[1]),
                    fault_effectiveness: eff,
                    fault_motors: if one { Motors::One(motor) } else { Motors::All },
                    fault_time_s: f.fault_time_s.at(x[5]),
                    wind_m_s: f.wind_m_s.at(x[6]),
                    wind_direction_deg: 360.0 * x[7],
                    gust_m_s: f.gust_m_s.at(x[8]),
                    turbulence_m_s: f.turbulence_m_s.at(x[9]),
                }
            })
            .collect()
    }
}

/// A 64-bit mix (SplitMix64's finaliser): well-spread seeds from indices.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Training or held-out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Training,
    HeldOut,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Training => "training",
            Split::HeldOut => "held_out",
        }
    }
}

/// Which motors a fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motors {
    All,
    One(u8),
}

impl Motors {
    pub fn list(self) -> Vec<u8> {
        match self {
            Motors::All => vec![1, 2, 3, 4],
            Motors::One(m) => vec![m],
        }
    }
    pub fn name(self) -> String {
        match self {
            Motors::All => "all".into(),
            Motors::One(m) => m.to_string(),
        }
    }
}

/// A row's controller: a named one or a sweep scale.
#[derive(Debug, Clone, PartialEq)]
pub enum RowController {
    Named(String),
    Sweep(f64),
    /// a baseline (`px4`, `indi`) at a gain scale
    Scaled(&'static str, f64),
}

impl RowController {
    pub fn name(&self) -> String {
        match self {
            RowController::Named(n) => n.clone(),
            RowController::Sweep(s) => sweep_name(*s),
            RowController::Scaled(b, s) => scaled_name(b, *s),
        }
    }
}

/// The row name of a baseline at gain scale `s`: `px4_x1.5`, `indi_x3`.
pub fn scaled_name(base: &str, s: f64) -> String {
    format!("{base}_x{s}")
}

/// The row name of sweep scale `s`: `lqr_q5`, `lqr_q0.5`.
pub fn sweep_name(s: f64) -> String {
    format!("lqr_q{s}")
}

/// One sampled condition: the same for every controller (paired).
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    pub index: u32,
    pub split: Split,
    /// seed of sensors and air
    pub seed: u64,
    pub mass_kg: f64,
    pub step_m: f64,
    pub fault_effectiveness: f64,
    pub fault_motors: Motors,
    pub fault_time_s: f64,
    pub wind_m_s: f64,
    pub wind_direction_deg: f64,
    pub gust_m_s: f64,
    pub turbulence_m_s: f64,
}

impl Condition {
    /// `base` with this condition's plant, scenario, air and seed.
    pub fn config(&self, base: &Config, duration_s: f64) -> Config {
        let mut c = base.clone();
        c.plant.mass_kg = self.mass_kg;
        c.scenario.step_m = self.step_m;
        c.scenario.duration_s = duration_s;
        c.scenario.seeds = 1;
        c.scenario.episodes = 1;
        c.scenario.fault.time_s = self.fault_time_s;
        c.scenario.fault.effectiveness = self.fault_effectiveness;
        c.scenario.fault.motors = self.fault_motors.list();
        c.wind.speed_m_s = self.wind_m_s;
        c.wind.direction_deg = self.wind_direction_deg;
        c.wind.gust_m_s = self.gust_m_s;
        c.wind.gust_period_s = if self.gust_m_s > 0.0 { 5.0 } else { 0.0 };
        c.wind.turbulence_m_s = self.turbulence_m_s;
        c.sensors.seed = self.seed;
        c
    }

    /// `climb` when the fault comes before the climb is over, `hover` after,
    /// `none` without a fault.
    pub fn fault_phase(&self, cfg: &Config) -> &'static str {
        if self.fault_effectiveness >= 1.0 {
            "none"
        } else if self.fault_time_s < climb_end_s(cfg) {
            "climb"
        } else {
            "hover"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lhs_puts_one_sample_in_every_stratum() {
        let s = Spec {
            conditions: 50,
            held_out_fraction: 0.5,
            ..Spec::default()
        };
        let cs = s.conditions(1.4);
        let (lo, hi) = s.factors.mass_ratio.bounds();
        let (lo, hi) = (1.4 * lo, 1.4 * hi);
        let mut seen = vec![0; 50];
        for c in &cs {
            let k = (((c.mass_kg - lo) / (hi - lo)) * 50.0) as usize;
            seen[k.min(49)] += 1;
        }
        assert!(seen.iter().all(|n| *n == 1), "{seen:?}");
        assert_eq!(cs.iter().filter(|c| c.split == Split::HeldOut).count(), 25);
        // the same seed gives the same conditions, another seed others
        assert_eq!(cs, s.conditions(1.4));
        let t = Spec {
            seed: 2,
            ..s.clone()
        };
        assert_ne!(cs, t.conditions(1.4));
        // an absolute mass range replaces the ratio
        let u = Spec {
            factors: Factors {
                mass_kg: Some(Factor::Range([3.0, 4.0])),
                ..s.factors.clone()
            },
            ..s.clone()
        };
        assert!(u
            .conditions(1.4)
            .iter()
            .all(|c| (3.0..4.0).contains(&c.mass_kg)));
    }

    #[test]
    fn spec_errors_name_field_value_and_range() {
        let cases = [
            (
                r#"{"conditions": 0}"#,
                "spec.conditions",
                "0",
                "[1, 1000000]",
            ),
            (
                r#"{"held_out_fraction": 1.5}"#,
                "spec.held_out_fraction",
                "1.5",
                "(0, 1)",
            ),
            (
                r#"{"factors": {"mass_kg": [1.0, 200.0]}}"#,
                "spec.factors.mass_kg",
                "[1.0,200.0]",
                "[0.05, 100] kg",
            ),
            (
                r#"{"factors": {"fault_effectiveness": [-0.1, 1.0]}}"#,
                "spec.factors.fault_effectiveness",
                "[-0.1,1.0]",
                "[0, 1]",
            ),
            (
                r#"{"factors": {"fault_time_s": [1, 25]}}"#,
                "spec.factors.fault_time_s",
                "[1.0,25.0]",
                "spec.duration_s",
            ),
            (
                r#"{"controllers": ["pid"]}"#,
                "spec.controllers[0]",
                "\"pid\"",
                "one of",
            ),
            (r#"{"sweep": [1, 0]}"#, "spec.sweep[1]", "0", "[0.01, 1000]"),
            (
                r#"{"choose": {"metric": "speed"}}"#,
                "spec.choose.metric",
                "\"speed\"",
                "one of",
            ),
            (r#"{"bootstrap": 5}"#, "spec.bootstrap", "5", "[10, 100000]"),
            (r#"{"conditions": 1}"#, "spec.conditions", "1", "both sets"),
        ];
        for (text, field, value, allowed) in cases {
            let e = Spec::from_json("t.json", text).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")), "{text}: {e}");
            assert!(e.contains(&format!("= {value}:")), "{text}: {e}");
            assert!(e.contains(allowed), "{text}: {e}");
        }
        // unknown fields and wrong types name their path
        let e = Spec::from_json("t.json", r#"{"factors": {"masss": 1}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("masss"), "{e}");
        let e = Spec::from_json("t.json", r#"{"seed": "x"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("spec.seed"), "{e}");
    }
}
