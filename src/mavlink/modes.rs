//! PX4 custom modes (main mode bits 16-23, sub mode 24-31) to flight modes and back.
#![allow(deprecated)]

use crate::sim::vehicle::FlightMode;

/// PX4 custom mode of a flight mode: main mode in bits 16-23, sub mode 24-31.
pub fn custom_mode(m: FlightMode) -> u32 {
    let (main, sub) = match m {
        FlightMode::Hold => (4u32, 3u32),
        FlightMode::Takeoff => (4, 2),
        FlightMode::Land => (4, 6),
        FlightMode::Offboard => (6, 0),
        FlightMode::Altctl => (2, 0),
        FlightMode::Posctl => (3, 0),
        FlightMode::Orbit => (3, 1),
        FlightMode::Mission => (4, 4),
        FlightMode::Rtl => (4, 5),
        FlightMode::FollowTarget => (4, 8),
    };
    (main << 16) | (sub << 24)
}

/// Flight mode for a PX4 (main, sub) pair; None if not supported.
pub fn mode_from_px4(main: u32, sub: u32) -> Option<FlightMode> {
    match (main, sub) {
        (2, _) => Some(FlightMode::Altctl),
        (3, 1) => Some(FlightMode::Orbit),
        (3, _) => Some(FlightMode::Posctl),
        (4, 3) => Some(FlightMode::Hold),
        (4, 4) => Some(FlightMode::Mission),
        (4, 2) => Some(FlightMode::Takeoff),
        (4, 5) => Some(FlightMode::Rtl),
        (4, 6) => Some(FlightMode::Land),
        (4, 8) => Some(FlightMode::FollowTarget),
        (6, _) => Some(FlightMode::Offboard),
        _ => None,
    }
}
