//! The mixer: collective PWM (the altitude loop, Eq. 16) plus the
//! attitude loop's per-motor thrust differences, to motor PWM, with PX4
//! v1.16's sequential desaturation (`lib/control_allocation/
//! ControlAllocationSequentialDesaturation.cpp`) chosen by `MC_AIRMODE`:
//!
//! - 0 (PX4's default): roll and pitch mixed with the collective; where a
//!   motor saturates the collective is only reduced, then roll and pitch
//!   give way; yaw is added last and gives way first (with 15 % headroom
//!   above the top), and the collective is reduced again if need be;
//! - 1 (roll and pitch airmode): the collective may also rise to keep roll
//!   and pitch (at low throttle), yaw as in 0;
//! - 2 (roll, pitch and yaw airmode): all three mixed, the collective moves
//!   either way, then yaw gives way.
//!
//! Motor commands are PWM in `bounds`, the altitude loop's input constraint.

/// PX4's airmode (MC_AIRMODE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Airmode {
    #[default]
    Disabled,
    RollPitch,
    RollPitchYaw,
}

impl Airmode {
    pub fn code(self) -> u8 {
        match self {
            Airmode::Disabled => 0,
            Airmode::RollPitch => 1,
            Airmode::RollPitchYaw => 2,
        }
    }

    pub fn from_code(c: i64) -> Option<Airmode> {
        Some(match c {
            0 => Airmode::Disabled,
            1 => Airmode::RollPitch,
            2 => Airmode::RollPitchYaw,
            _ => return None,
        })
    }
}

/// PX4's MINIMUM_YAW_MARGIN: yaw may use this share of the range above
/// the top before it gives way.
const YAW_MARGIN: f64 = 0.15;
/// PX4 does not desaturate with an actuator this weak in the direction
/// (of the largest entry).
const WEAK: f64 = 0.2;

/// The per-motor PWM differences of the attitude loop, per axis: roll,
/// pitch, yaw (each the mix of that axis's torque, over the motor gain).
pub type AxisMix = [[f64; 4]; 3];

/// The gain along `d` that takes `sp` back within [lo, hi] as far as it
/// can (PX4's `computeDesaturationGain`).
fn gain(d: [f64; 4], sp: [f64; 4], lo: f64, hi: f64) -> f64 {
    let big = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big == 0.0 {
        return 0.0;
    }
    let (mut k_min, mut k_max) = (0.0f64, 0.0f64);
    for i in 0..4 {
        if d[i].abs() < WEAK * big {
            continue;
        }
        for bound in [lo, hi] {
            let out = if bound == lo { sp[i] < lo } else { sp[i] > hi };
            if out {
                let k = (bound - sp[i]) / d[i];
                k_min = k_min.min(k);
                k_max = k_max.max(k);
            }
        }
    }
    k_min + k_max
}

/// PX4's `desaturateActuators`: moves `sp` along `d`, then half the rest;
/// with `reduce_only` a first move that would raise the collective (a
/// positive gain along the all-ones thrust direction) is not made.
fn desaturate(sp: &mut [f64; 4], d: [f64; 4], lo: f64, hi: f64, reduce_only: bool) {
    let g = gain(d, *sp, lo, hi);
    if reduce_only && g > 0.0 {
        return;
    }
    for i in 0..4 {
        sp[i] += g * d[i];
    }
    let g = 0.5 * gain(d, *sp, lo, hi);
    for i in 0..4 {
        sp[i] += g * d[i];
    }
}

/// Motor PWM for the collective `pwm` and the attitude loop's per-axis
/// differences `axes` [PWM], desaturated as `airmode` says and clamped to
/// `bounds`.
pub fn mix(pwm: f64, axes: AxisMix, bounds: (f64, f64), airmode: Airmode) -> [f64; 4] {
    mix_without(pwm, axes, bounds, airmode, 0)
}

/// [`mix`] with the motors of `removed` (bit i: motor i + 1) out of the
/// allocation (CA_FAILURE_MODE 1): they stop (PWM 0, as PX4 stops a
/// removed motor), and the collective of the four is shared by the rest.
/// The rows of `axes` must leave the removed motors alone.
pub fn mix_without(
    pwm: f64,
    axes: AxisMix,
    bounds: (f64, f64),
    airmode: Airmode,
    removed: u8,
) -> [f64; 4] {
    let (lo, hi) = bounds;
    let [roll, pitch, yaw] = axes;
    let left = 4 - (removed & 0xf).count_ones();
    let thrust: [f64; 4] = std::array::from_fn(|i| {
        if removed & (1 << i) != 0 || left == 0 {
            0.0
        } else {
            4.0 / f64::from(left)
        }
    });
    let mut sp: [f64; 4] = std::array::from_fn(|i| pwm * thrust[i] + roll[i] + pitch[i]);
    let add_yaw = |sp: &mut [f64; 4]| {
        for i in 0..4 {
            sp[i] += yaw[i];
        }
        desaturate(sp, yaw, lo, hi + (hi - lo) * YAW_MARGIN, false);
        desaturate(sp, thrust, lo, hi, true);
    };
    match airmode {
        Airmode::Disabled => {
            desaturate(&mut sp, thrust, lo, hi, true);
            desaturate(&mut sp, roll, lo, hi, false);
            desaturate(&mut sp, pitch, lo, hi, false);
            add_yaw(&mut sp);
        }
        Airmode::RollPitch => {
            desaturate(&mut sp, thrust, lo, hi, false);
            add_yaw(&mut sp);
        }
        Airmode::RollPitchYaw => {
            for i in 0..4 {
                sp[i] += yaw[i];
            }
            desaturate(&mut sp, thrust, lo, hi, false);
            desaturate(&mut sp, yaw, lo, hi, false);
        }
    }
    std::array::from_fn(|i| {
        if thrust[i] == 0.0 {
            0.0
        } else if sp[i].is_finite() {
            sp[i].clamp(lo, hi)
        } else {
            lo
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The X mix's axis patterns (roll -+ on motors 1/3, pitch on 2/4,
    /// yaw alternating), scaled.
    fn axes(r: f64, p: f64, y: f64) -> AxisMix {
        [[-r, 0.0, r, 0.0], [0.0, -p, 0.0, p], [y, -y, y, -y]]
    }

    #[test]
    fn within_the_bounds_every_mode_mixes_plainly() {
        for m in [Airmode::Disabled, Airmode::RollPitch, Airmode::RollPitchYaw] {
            let p = mix(0.5, axes(0.1, 0.05, 0.02), (0.0, 1.0), m);
            let want = [0.42, 0.43, 0.62, 0.53];
            for i in 0..4 {
                assert!((p[i] - want[i]).abs() < 1e-12, "{m:?}: {p:?}");
            }
        }
    }

    /// Motors 1 and 3 out of the allocation: they stop, 2 and 4 share the
    /// four's collective (twice each) with the pitch difference, and at the
    /// top the collective gives way before pitch does.
    #[test]
    fn removed_motors_stop_and_the_rest_carry_the_collective() {
        let pair = |pwm: f64, pitch: f64, removed: u8| {
            let axes = axes(0.0, pitch, 0.0);
            mix_without(pwm, axes, (0.1, 1.0), Airmode::Disabled, removed)
        };
        let p = pair(0.2, 0.05, 0b0101);
        assert_eq!((p[0], p[2]), (0.0, 0.0), "{p:?}");
        assert!(
            (p[1] - 0.35).abs() < 1e-12 && (p[3] - 0.45).abs() < 1e-12,
            "{p:?}"
        );
        let p = pair(0.5, 0.05, 0b0101);
        assert!((p[3] - p[1] - 0.1).abs() < 1e-9 && p[3] <= 1.0, "{p:?}");
        assert_eq!(pair(0.5, 0.0, 0xf), [0.0; 4]);
    }

    /// At full collective a roll demand saturates a motor: PX4's mixer
    /// lowers the collective so the roll difference is kept (clamping
    /// would halve it); at zero collective only airmode may raise it.
    #[test]
    fn saturation_keeps_roll_by_moving_the_collective() {
        let p = mix(0.95, axes(0.1, 0.0, 0.0), (0.0, 1.0), Airmode::Disabled);
        assert!((p[2] - p[0] - 0.2).abs() < 1e-9, "{p:?}");
        assert!(p.iter().all(|x| *x <= 1.0));
        // clamping each motor alone keeps only 0.15 of it: 1.0 - 0.85
        let clamped = [
            (0.95f64 - 0.1).clamp(0.0, 1.0),
            (0.95f64 + 0.1).clamp(0.0, 1.0),
        ];
        assert!((clamped[1] - clamped[0] - 0.15).abs() < 1e-9);
        // at the bottom: without airmode the collective is not raised, so
        // roll gives way; with it the collective rises and roll is kept
        let off = mix(0.02, axes(0.1, 0.0, 0.0), (0.0, 1.0), Airmode::Disabled);
        let rp = mix(0.02, axes(0.1, 0.0, 0.0), (0.0, 1.0), Airmode::RollPitch);
        assert!(off[2] - off[0] < 0.2 - 1e-6, "{off:?}");
        assert!((rp[2] - rp[0] - 0.2).abs() < 1e-9 && rp[0] >= 0.0, "{rp:?}");
    }

    /// Yaw gives way before roll and pitch unless airmode includes it.
    #[test]
    fn yaw_gives_way_first() {
        let p = mix(0.9, axes(0.05, 0.0, 0.2), (0.0, 1.0), Airmode::Disabled);
        // roll kept whole
        assert!(((p[2] - p[0]) - 0.1).abs() < 1e-9, "{p:?}");
        // yaw reduced: motors 1, 3 against 2, 4 by less than 0.4
        let yaw = 0.5 * ((p[0] + p[2]) - (p[1] + p[3]));
        assert!(yaw < 0.4 && yaw > 0.0, "{p:?}");
        assert!(p.iter().all(|x| (0.0..=1.0).contains(x)));
    }
}
