//! The vehicle (plant + controllers + flight logic) and the paper's
//! experiments with their metrics.

pub mod experiment;
pub mod mission;
pub mod vehicle;
