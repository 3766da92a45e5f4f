//! Property test of the distilled law (`controller.kind = "distilled"`): from random starts,
//! under random limits, periods and reference speeds, and with the network's outputs blown up by
//! a random factor (so it asks for far more than the box allows), every command stays inside the
//! velocity box and the rate box: the clamp is the exact projection, whatever the network says.

use obqac_core::config::ConfigFile;
use obqac_core::control::distilled::DistilledPolicy;
use obqac_core::control::{ControllerSpec, Limits, StepInput};
use obqac_core::model::{self, Control, State};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::Experiment;
use obqac_core::time::FrozenClock;
use proptest::prelude::*;

/// A lemniscate experiment with the given speed and limits, through the real configuration path.
fn experiment(speed: f64, vmax: [f64; 4], amax: [f64; 4], ts: f64) -> Experiment {
    let text = format!(
        "[controller]\nkind = \"distilled\"\nperiod_s = {ts}\n[path]\nkind = \"lemniscate\"\nspeed_mps = {speed}\nend = \"loop\"\nlaps = 1\n\
         [limits]\nvelocity_max = {vmax:?}\naccel_max = {amax:?}\n"
    );
    Experiment::new(None, &ConfigFile::parse(&text, "prop.toml").unwrap()).unwrap()
}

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
        let exp = experiment(speed, vmax, amax, ts);
        let spec = ControllerSpec::from_config(ControllerKind::Distilled, &exp.file, None).unwrap();
        prop_assert_eq!(spec.label(), "distilled");
        let limits = Limits { velocity_max: vmax, accel_max: amax };
        let mut ctrl = ControllerSpec::Distilled(scaled(gain)).build(limits, ts).unwrap();
        prop_assert_eq!(ctrl.name(), "distilled");
        let p0 = exp.reference.at(0);
        let mut q = State::new(p0[0] + heading, p0[1] + dist * bearing.cos(), p0[2] + dist * bearing.sin(), p0[3]);
        // Start moving (inside the box): the law must brake within the rate limits too.
        let mut u_prev = Control::from_fn(|i, _| v0[i] * vmax[i]);
        let steps = exp.reference.last_index.min(1200);
        for k in 0..steps {
            let input = StepInput {
                q,
                reference: exp.reference.window(k, ctrl.preview()),
                u_prev,
                clock: &FrozenClock,
                deadline: None,
            };
            let out = ctrl.step(&input);
            prop_assert!(out.u.iter().all(|v| v.is_finite()), "step {}: {:?}", k, out.u);
            let v = limits.violations(&out.u, &u_prev, ts, 1e-9);
            prop_assert_eq!(v.velocity + v.rate, 0, "step {}: u {:?} after {:?}", k, out.u, u_prev);
            q = model::step(&q, &out.u, ts);
            u_prev = out.u;
        }
    }
}
