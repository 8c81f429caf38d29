//! Land and crash detection from the estimate (PX4's `land_detector` and
//! the flip and impact checks of its failure detector).

use super::estimator::Estimate;

/// Tilt beyond which the vehicle counts as flipped [rad] (PX4's land
/// detector and failure detector use 60 deg).
pub const CRASH_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// cos([`CRASH_TILT_RAD`]), as `f64::cos` gives it (unit-tested).
const COS_CRASH_TILT: f64 = 0.4999999999999999;
/// How long a flip must last to count as a crash [s].
pub const CRASH_TILT_S: f64 = 0.3;
/// Touching the ground faster than this is an impact, not a landing [m/s].
pub const CRASH_IMPACT_M_S: f64 = 2.0;
/// Height above ground that counts as touching it [m].
pub const CONTACT_M: f64 = 0.01;
/// Below this height, slowly sinking while landing counts as touching [m].
pub const NEAR_GROUND_M: f64 = 0.03;
/// Height that counts as having left the ground [m].
pub const LIFTOFF_M: f64 = 0.05;
/// How long the height must stay above [`LIFTOFF_M`] to count as having
/// left the ground [s]: a noisy range finder (centimetres) crosses it for a
/// sample or two on the ground, a real liftoff stays above.
pub const LIFTOFF_S: f64 = 0.05;

/// What the detector saw this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// touching the ground
    pub contact: bool,
    /// close to the ground and barely moving vertically
    pub settled: bool,
    /// clearly above the ground (or no ground in range)
    pub clear: bool,
    /// vertical speed of a touchdown that began this tick [m/s] (0: none)
    pub impact_speed: f64,
    /// a flip lasting [`CRASH_TILT_S`]: the tilt [rad]
    pub flipped: Option<f64>,
}

impl Detection {
    /// The crash this detection shows, if any, as its announcement.
    pub fn crash(&self) -> Option<String> {
        if let Some(t) = self.flipped {
            Some(format!("Crash: flipped ({:.0} deg tilt)", t.to_degrees()))
        } else if self.impact_speed > CRASH_IMPACT_M_S {
            Some(format!(
                "Crash: ground impact at {:.1} m/s",
                self.impact_speed
            ))
        } else {
            None
        }
    }
}

/// Tracks ground contact, touchdown speed and flips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetector {
    contact: bool,
    prev_vz: f64,
    flipped_s: f64,
    /// time the height has stayed above LIFTOFF_M [s]
    above_s: f64,
}

fn touching(e: &Estimate) -> bool {
    e.height_agl.is_some_and(|h| h <= CONTACT_M)
}

impl LandDetector {
    pub fn new(e: &Estimate) -> Self {
        LandDetector {
            contact: touching(e),
            prev_vz: e.vel[2],
            flipped_s: 0.0,
            // a detector started in the air (an airborne start) has left
            // the ground already
            above_s: if e.height_agl.is_none_or(|h| h > LIFTOFF_M) {
                LIFTOFF_S
            } else {
                0.0
            },
        }
    }

    /// One tick of `dt` [s]; `flying`: armed and in the air (flips count
    /// only then).
    pub fn update(&mut self, e: &Estimate, flying: bool, dt: f64) -> Detection {
        let contact = touching(e);
        let impact_speed = if contact && !self.contact {
            (-self.prev_vz).max(0.0)
        } else {
            0.0
        };
        self.contact = contact;
        self.prev_vz = e.vel[2];
        // flips count only in flight; cos(tilt) = cos(roll) cos(pitch)
        let cos_tilt = if flying {
            crate::model::cos(e.att[0]) * crate::model::cos(e.att[1])
        } else {
            1.0
        };
        self.flipped_s = if flying && cos_tilt < COS_CRASH_TILT {
            self.flipped_s + dt
        } else {
            0.0
        };
        // the last tick's share is compared with a margin for float sums
        let flipped =
            (self.flipped_s >= CRASH_TILT_S - 0.5 * dt).then(|| cos_tilt.clamp(-1.0, 1.0).acos());
        if flipped.is_some() {
            self.flipped_s = 0.0;
        }
        let above = e.height_agl.is_none_or(|h| h > LIFTOFF_M);
        self.above_s = if above { self.above_s + dt } else { 0.0 };
        Detection {
            contact,
            settled: e
                .height_agl
                .is_some_and(|h| h < NEAR_GROUND_M && e.vel[2].abs() < 0.2),
            clear: e.height_agl.is_none() || (above && self.above_s >= LIFTOFF_S - 0.5 * dt),
            impact_speed,
            flipped,
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_crash_tilt_cosine_is_the_library_s() {
        assert_eq!(super::COS_CRASH_TILT, super::CRASH_TILT_RAD.cos());
    }

    use super::*;

    fn at(z: f64, vz: f64, roll: f64) -> Estimate {
        Estimate {
            pos: [0.0, 0.0, z],
            vel: [0.0, 0.0, vz],
            att: [roll, 0.0, 0.0],
            height_agl: Some(z.max(0.0)),
            ..Default::default()
        }
    }

    #[test]
    fn a_noisy_range_reading_on_the_ground_is_not_a_liftoff() {
        let mut d = LandDetector::new(&at(0.0, 0.0, 0.0));
        // one sample in twenty reads 6 cm: never clear
        for i in 0..2000 {
            let z = if i % 20 == 0 { 0.06 } else { 0.0 };
            assert!(!d.update(&at(z, 0.0, 0.0), false, 0.001).clear, "tick {i}");
        }
        // a real liftoff stays above and is clear after LIFTOFF_S
        let mut clear_at = None;
        for i in 0..200 {
            if d.update(&at(0.1, 0.5, 0.0), false, 0.001).clear {
                clear_at.get_or_insert(i);
            }
        }
        assert_eq!(clear_at, Some(49));
    }

    #[test]
    fn a_soft_touchdown_is_contact_without_a_crash() {
        let mut d = LandDetector::new(&at(1.0, -0.5, 0.0));
        let r = d.update(&at(0.2, -0.5, 0.0), true, 0.001);
        assert!(!r.contact && !r.settled && r.clear);
        let r = d.update(&at(0.0, 0.0, 0.0), true, 0.001);
        assert!(r.contact);
        assert!((r.impact_speed - 0.5).abs() < 1e-12);
        assert_eq!(r.crash(), None);
        // still resting: no new touchdown
        assert_eq!(d.update(&at(0.0, 0.0, 0.0), true, 0.001).impact_speed, 0.0);
    }

    #[test]
    fn a_fast_touchdown_is_an_impact() {
        let mut d = LandDetector::new(&at(0.5, -6.0, 0.0));
        let r = d.update(&at(0.0, 0.0, 0.0), true, 0.001);
        assert!(r.crash().unwrap().contains("impact at 6.0"));
    }

    #[test]
    fn a_flip_counts_only_after_it_lasts() {
        let dt = 0.001;
        let mut d = LandDetector::new(&at(5.0, 0.0, 0.0));
        let n = (CRASH_TILT_S / dt).round() as usize;
        for _ in 0..n - 1 {
            assert_eq!(d.update(&at(5.0, 0.0, 1.2), true, dt).flipped, None);
        }
        let r = d.update(&at(5.0, 0.0, 1.2), true, dt);
        assert!(r.crash().unwrap().contains("flipped (69 deg"));
        // a brief tilt that recovers is not a flip
        let mut d = LandDetector::new(&at(5.0, 0.0, 0.0));
        for i in 0..2 * n {
            let roll = if i % (n / 2) < n / 4 { 1.2 } else { 0.0 };
            assert_eq!(d.update(&at(5.0, 0.0, roll), true, dt).flipped, None);
        }
        // tilted while not flying (carried, on the bench): no crash
        let mut d = LandDetector::new(&at(5.0, 0.0, 0.0));
        for _ in 0..2 * n {
            assert_eq!(d.update(&at(5.0, 0.0, 1.2), false, dt).flipped, None);
        }
    }

    #[test]
    fn without_ground_in_range_it_is_always_clear() {
        let mut e = at(0.0, 0.0, 0.0);
        e.height_agl = None;
        let mut d = LandDetector::new(&e);
        let r = d.update(&e, true, 0.001);
        assert!(r.clear && !r.contact && !r.settled);
    }
}
