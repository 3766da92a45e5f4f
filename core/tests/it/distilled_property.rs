//! Property test of the distilled law (`controller.kind = "distilled"`): from random starts,
//! under random limits, periods and reference speeds, and with the network's outputs blown up by
//! a random factor (so it asks for far more than the box allows), every command stays inside the
//! velocity box and the rate box: the clamp is the exact projection, whatever the network says.

use crate::box_check;

use obqac_core::control::distilled::DistilledPolicy;
use obqac_core::control::{ControllerSpec, Limits};
use obqac_core::setup::ControllerKind;
use proptest::prelude::*;

/// The shipped policy with its last layer scaled by `gain` (large: outputs pinned at +-1).
fn scaled(gain: f32) -> DistilledPolicy {
    let mut file = DistilledPolicy::shipped().unwrap().file;
    let last = file.layer.last_mut().unwrap();
    last.w.iter_mut().chain(last.b.iter_mut()).for_each(|v| *v *= gain);
    DistilledPolicy::new(file, "scaled").unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn the_distilled_law_never_violates_a_constraint(
        vmax in prop::array::uniform4(0.3..3.0f64),
        amax in prop::array::uniform4(0.05..3.0f64),
        ts in 0.01..0.1f64,
        speed_frac in 0.1..0.9f64,
        dist in 0.0..6.0f64,
        bearing in -3.2..3.2f64,
        heading in -3.2..3.2f64,
        v0 in prop::array::uniform4(-1.0..1.0f64),
        gain in prop_oneof![Just(1.0f32), 0.1..100.0f32, Just(-50.0f32)],
    ) {
        let speed = speed_frac * vmax[1].min(vmax[2]);
        let exp = box_check::experiment(speed, vmax, amax, ts, "kind = \"distilled\"\n", "");
        let spec = ControllerSpec::from_config(ControllerKind::Distilled, &exp.file, None).unwrap();
        prop_assert_eq!(spec.label(), "distilled");
        let limits = Limits { velocity_max: vmax, accel_max: amax };
        let mut ctrl = ControllerSpec::Distilled(scaled(gain)).build(limits, ts).unwrap();
        prop_assert_eq!(ctrl.name(), "distilled");
        box_check::boxed_run(ctrl.as_mut(), &exp, limits, ts, (dist, bearing, heading), v0, 1200)?;
    }
}
