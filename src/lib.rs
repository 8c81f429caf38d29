//! fuzzy-lqr-sitl: a software-in-the-loop quadrotor whose altitude is held
//! by the learning fuzzy-LQR of Liu, Yuan, Zhang and Luo ("A Learning-Based
//! Fuzzy LQR Control Scheme for Height Control of an Unmanned Quadrotor
//! Helicopter").
//!
//! # Layout
//!
//! - [`config`]: raw serde structs -> validated [`config::Config`], airframe presets.
//! - [`model`]: the plant (Eq. 17-19), RK4, faults, ground contact.
//! - [`world`]: plant, faults, battery and sensors: motor PWM in, sensor readings out.
//! - [`autopilot`]: estimator, commander, navigator, failsafes, land and crash
//!   detector, geofence, mixer; sensor readings and typed commands in, PWM out.
//! - [`control`]: LQR, fuzzy system, EKF, tuner, altitude, attitude and position loops.
//! - [`sim`]: [`sim::vehicle::Vehicle`] (world + autopilot; commands in, snapshots of
//!   truth and estimate out) and the paper's experiments.
//! - [`report`]: CSV, JSON and SVG plots from recorded traces.
//! - [`campaign`]: paired Monte-Carlo campaigns over sampled conditions,
//!   sharded and merged byte for byte.
//! - [`service`]: the simulation thread paced against the wall clock, and the
//!   parameter table; no MAVLink.
//! - [`mavlink`]: the only module that speaks MAVLink, one submodule per concern.
//! - [`tlog`]: flight logs (.tlog) of every frame, with rotation.
//! - [`dashboard`]: the live web view (HTTP, server-sent events) of the
//!   simulation's snapshots; its controls take the service's request path.
//! - [`explore`]: the random flight explorer: client inputs through the
//!   links' pure translations, every promise of [`sim::invariants`] checked
//!   at every tick, failing sequences shrunk to replayable JSON.
//! - [`app`]: wires the links to the simulation.
//!
//! Dependency rule (checked by `tests/house.rs` on the `use crate::` lines),
//! lowest first: `config` <- `model` <- `control` <- `world`, `autopilot`
//! <- `sim` <- `report`, `campaign`, `service` <- `mavlink`, `tlog`,
//! `dashboard`, `explore` <- `app` (and the binary's `cli`). The core
//! (everything left of `service`) never reads a clock.

// Index loops read like the equations they implement, and `!(x > 0.0)`
// deliberately treats NaN as failing the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod app;
pub mod autopilot;
pub mod campaign;
pub mod config;
pub mod control;
pub mod dashboard;
pub mod explore;
pub mod mavlink;
pub mod model;
pub mod report;
pub mod service;
pub mod sim;
pub mod state;
pub mod tlog;
pub mod ulog;
pub mod world;
