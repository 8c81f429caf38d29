//! Missions (moved to [`crate::autopilot::mission`]; re-exported here).

pub use crate::autopilot::mission::*;
