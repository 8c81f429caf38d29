//! fuzzy-lqr-sitl: a software-in-the-loop quadrotor whose altitude is held
//! by the learning fuzzy-LQR of Liu, Yuan, Zhang and Luo ("A Learning-Based
//! Fuzzy LQR Control Scheme for Height Control of an Unmanned Quadrotor
//! Helicopter").
//!
//! # Layout
//!
//! - [`config`]: raw serde structs -> validated [`config::Config`].
//! - [`model`]: the plant (Eq. 17-19), RK4, faults, ground contact.
//! - [`control`]: LQR, fuzzy system, EKF, tuner, altitude and attitude loops.
//! - [`sim`]: [`sim::vehicle::Vehicle`] (plant + controllers + flight logic,
//!   protocol-free commands and snapshots) and the paper's experiments.
//! - [`report`]: CSV, JSON and SVG plots from recorded traces.
//! - [`service`]: the tokio service pacing the vehicle against the wall clock.
//! - [`mavlink`]: the only module that speaks MAVLink.
//!
//! Dependency rule: `config`, `model`, `control` <- `sim` <- `service`,
//! `report`; `mavlink` sees only `sim`'s types. The core never reads a clock
//! or a file.

// Index loops read like the equations they implement, and `!(x > 0.0)`
// deliberately treats NaN as failing the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod app;
pub mod autopilot;
pub mod config;
pub mod control;
pub mod mavlink;
pub mod model;
pub mod report;
pub mod service;
pub mod sim;
pub mod world;
