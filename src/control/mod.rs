//! Controllers: LQR (Eq. 1-3), Mamdani fuzzy system (Eq. 4-10), EKF
//! (Eq. 11-14), the MF tuner (Eq. 15), the fuzzy-LQR altitude loop (Eq. 16)
//! the attitude loop that keeps the vehicle level, and horizontal flight
//! (trajectory generator and position cascade); PX4's vertical cascade,
//! ArduCopter's, INDI and an L1 adaptive
//! augmentation as baselines.

pub mod altitude;
pub mod ardupilot;
pub mod attitude;
pub mod ekf;
pub mod fuzzy;
pub mod indi;
pub mod l1;
pub mod lqr;
pub mod position;
pub mod px4;
pub mod tuner;
