//! The vehicle (plant + controllers + flight logic) and the paper's
//! experiments with their metrics, and the vehicle's promises as
//! predicates ([`invariants`]).

pub mod experiment;
pub mod invariants;
pub mod vehicle;
