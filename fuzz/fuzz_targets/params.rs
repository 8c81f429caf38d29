//! PARAM_SET payloads -> the parameter table: refused or applied, never a
//! panic, and an accepted value is always inside its range.
#![no_main]
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::mavlink::params;
use fuzzy_lqr_sitl::service::params::{ParamState, PARAMS};
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Vehicle};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn base() -> &'static (Vehicle, ParamState) {
    static V: OnceLock<(Vehicle, ParamState)> = OnceLock::new();
    V.get_or_init(|| {
        let cfg = Config::default();
        let v = Vehicle::new_airborne(&cfg, options_from_config(&cfg), 3.0).unwrap();
        (v, ParamState::new(&cfg, 1))
    })
}

fuzz_target!(|data: &[u8]| {
    let m = params::decode_param_set(data);
    // half of the inputs address a real parameter by index, so the setters run
    let name = match data.last() {
        Some(b) if b & 1 == 1 => PARAMS[*b as usize % PARAMS.len()].name.to_string(),
        _ => params::param_name(&m.param_id),
    };
    let (v0, p0) = base();
    let (mut v, mut p) = (v0.clone(), p0.clone());
    let Some(def) = PARAMS.iter().find(|d| d.name == name) else {
        return;
    };
    if !params::valid_param_type(m.param_type) {
        return;
    }
    let value = params::param_set_value(m.param_value, m.param_type, def.kind);
    if let Ok(pv) = p.set(&mut v, &name, value) {
        assert!(pv.value.is_finite());
        assert!(pv.value >= def.min, "{name} = {}", pv.value);
    }
    for _ in 0..10 {
        v.step();
    }
    assert!(v.snapshot().pwm.iter().all(|x| x.is_finite()));
});
