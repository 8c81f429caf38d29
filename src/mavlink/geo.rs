//! Geodesy and frames: latitude/longitude around home to the world frame
//! (x north, y west, z up) and back; NED headings to the plant's yaw; body
//! (forward, right) to world. The one place that flips NED/FRD signs.
#![allow(deprecated)]

/// Geodetic conversion around home.
#[derive(Debug, Clone, Copy)]
pub struct Home {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Home {
    /// World (x north, y west, z up) -> (lat, lon, alt AMSL).
    pub fn to_global(&self, pos: [f64; 3]) -> (f64, f64, f64) {
        let north = pos[0];
        let east = -pos[1];
        let lat = self.lat_deg + (north / EARTH_R).to_degrees();
        let lon = self.lon_deg + (east / (EARTH_R * self.lat_deg.to_radians().cos())).to_degrees();
        (lat, lon, self.alt_m + pos[2])
    }
    /// (lat, lon) -> world (x north, y west) from home [m].
    pub fn to_world(&self, lat: f64, lon: f64) -> [f64; 2] {
        let (n, e) = self.to_local(lat, lon);
        [n, -e]
    }
    /// (lat, lon) -> (north, east) from home [m].
    pub fn to_local(&self, lat: f64, lon: f64) -> (f64, f64) {
        let n = (lat - self.lat_deg).to_radians() * EARTH_R;
        let e = (lon - self.lon_deg).to_radians() * EARTH_R * self.lat_deg.to_radians().cos();
        (n, e)
    }
}

pub(crate) const EARTH_R: f64 = 6_371_000.0;

/// A latitude/longitude [deg] as a world position, if it is valid and
/// within [`crate::mavlink::items::MAX_DISTANCE_M`] of home.
pub(crate) fn world_target(home: &Home, lat: f64, lon: f64) -> Result<[f64; 2], String> {
    if !lat.is_finite() || !lon.is_finite() || lat.abs() > 90.0 || lon.abs() > 180.0 {
        return Err(format!("invalid latitude/longitude {lat}, {lon}"));
    }
    let p = home.to_world(lat, lon);
    let d = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let max = crate::mavlink::items::MAX_DISTANCE_M;
    if !d.is_finite() || d > max {
        return Err(format!(
            "target {:.1} km from home (limit {} km)",
            d / 1000.0,
            max / 1000.0
        ));
    }
    Ok(p)
}

/// A MAVLink heading [deg, NED: 0 north, clockwise] as the plant's yaw [rad].
pub fn plant_yaw(deg: f64) -> f64 {
    crate::model::wrap_pi(-deg.to_radians())
}

/// Body (forward, right) in the frame turned by the plant yaw `psi` ->
/// world (x north, y west).
pub(crate) fn body_to_world(f: f64, r: f64, psi: f64) -> [f64; 2] {
    // NED heading is -psi
    let (s, c) = (-psi).sin_cos();
    let n = c * f - s * r;
    let e = s * f + c * r;
    [n, -e]
}
