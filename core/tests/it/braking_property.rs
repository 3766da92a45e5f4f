//! Property test of the braking-aware OBQAC law (`[obqac] law = "braking"`): from random starts,
//! under random limits, periods and reference speeds, every command it gives stays inside the
//! velocity box and the rate box (the QP clamps; the law must never feed it anything that breaks
//! that, NaN included), and its name and preview are what the comparison and the daemon rely on.

use crate::box_check;

use obqac_core::control::obqac_braking::BrakingParams;
use obqac_core::control::{ControllerSpec, Limits, ObqacLaw};
use obqac_core::setup::ControllerKind;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn the_braking_law_never_violates_a_constraint(
        vmax in prop::array::uniform4(0.3..3.0f64),
        amax in prop::array::uniform4(0.05..3.0f64),
        ts in 0.01..0.1f64,
        speed_frac in 0.1..0.9f64,
        dist in 0.0..6.0f64,
        bearing in -3.2..3.2f64,
        heading in -3.2..3.2f64,
        v0 in prop::array::uniform4(-1.0..1.0f64),
        params in (0.1..5.0f64, 0.1..5.0f64, 0.05..1.0f64, 0usize..120, 0.1..1.0f64, 0.01..10.0f64),
    ) {
        let speed = speed_frac * vmax[1].min(vmax[2]);
        let exp = box_check::experiment(speed, vmax, amax, ts, "", "[obqac]\nlaw = \"braking\"\n");
        let Ok(ControllerSpec::Obqac(mut gains)) = ControllerSpec::from_config(ControllerKind::Obqac, &exp.file, None) else {
            panic!("obqac spec");
        };
        prop_assert_eq!(gains.law, ObqacLaw::Braking);
        gains.braking = BrakingParams {
            gain_pos: params.0,
            gain_heading: params.1,
            accel_fraction: params.2,
            intercept_steps: params.3,
            intercept_speed_fraction: params.4,
            near_m: params.5,
        };
        let limits = Limits { velocity_max: vmax, accel_max: amax };
        let mut ctrl = ControllerSpec::Obqac(gains).build(limits, ts).unwrap();
        prop_assert_eq!(ctrl.name(), "obqac-braking");
        prop_assert_eq!(ctrl.preview(), params.3.max(1));
        box_check::boxed_run(ctrl.as_mut(), &exp, limits, ts, (dist, bearing, heading), v0, 1500)?;
    }
}
