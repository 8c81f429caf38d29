//! Shared by the fuzz targets: a vehicle hovering at 3 m (built once and
//! cloned per input) and the default home.
use fuzzy_lqr_sitl::config::Config;
use fuzzy_lqr_sitl::mavlink::geo::Home;
use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Vehicle};
use std::sync::OnceLock;

/// The embedded default configuration's home.
pub const HOME: Home = Home {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_m: 488.0,
};

/// A vehicle armed and hovering at 3 m on the default configuration.
pub fn flying_vehicle() -> &'static Vehicle {
    static V: OnceLock<Vehicle> = OnceLock::new();
    V.get_or_init(|| {
        let cfg = Config::default();
        Vehicle::new_airborne(&cfg, options_from_config(&cfg), 3.0)
            .expect("the default configuration designs")
    })
}
