//! The workspace's one angle wrap: every heading difference, every published yaw and every
//! simulated body heading goes through [`wrap`], so two processes never disagree on an angle.

/// Wraps an angle to (-pi, pi]. Angles already in that interval come back bit-identical; a
/// non-finite angle comes back NaN (never a finite value that looks valid).
pub fn wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn maps_into_the_half_open_interval() {
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), PI);
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        assert!((wrap(-2.0 * PI - 0.1) + 0.1).abs() < 1e-12);
        assert_eq!(wrap(0.3), 0.3);
        assert_eq!(wrap(-0.3), -0.3);
        assert!(wrap(f64::INFINITY).is_nan() && wrap(f64::NAN).is_nan());
    }

    proptest! {
        #[test]
        fn lands_in_range_and_differs_by_whole_turns(a in -1e6f64..1e6) {
            let w = wrap(a);
            prop_assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-6, "{a} -> {w}");
        }
    }
}
