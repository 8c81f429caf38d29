//! The mixer: collective PWM (the altitude loop, Eq. 16) plus the
//! attitude loop's per-motor thrust differences, to motor PWM.

/// PWM for each motor: the collective `pwm` plus `df[i]` [N] over the
/// motor gain `k` [N per unit PWM], each clamped to `bounds`.
#[inline]
pub fn to_pwm(pwm: f64, df: [f64; 4], k: f64, bounds: (f64, f64)) -> [f64; 4] {
    let (lo, hi) = bounds;
    let mut p = [0.0; 4];
    for i in 0..4 {
        p[i] = (pwm + df[i] / k).clamp(lo, hi);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_add_to_the_collective_within_bounds() {
        let p = to_pwm(0.5, [1.0, -1.0, 0.0, 0.0], 10.0, (0.0, 1.0));
        assert_eq!(p, [0.6, 0.4, 0.5, 0.5]);
        let p = to_pwm(0.95, [2.0, -20.0, 0.0, 0.0], 10.0, (0.0, 1.0));
        assert_eq!(p, [1.0, 0.0, 0.95, 0.95]);
    }
}
