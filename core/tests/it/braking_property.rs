//! Property test of the braking-aware OBQAC law (`[obqac] law = "braking"`): from random starts,
//! under random limits, periods and reference speeds, every command it gives stays inside the
//! velocity box and the rate box (the QP clamps; the law must never feed it anything that breaks
//! that, NaN included), and its name and preview are what the comparison and the daemon rely on.

use obqac_core::config::ConfigFile;
use obqac_core::control::obqac_braking::BrakingParams;
use obqac_core::control::{ControllerSpec, Limits, ObqacLaw, StepInput};
use obqac_core::model::{self, Control, State};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::Experiment;
use obqac_core::time::FrozenClock;
use proptest::prelude::*;

/// A lemniscate experiment with the given speed and limits, through the real configuration path.
fn experiment(speed: f64, vmax: [f64; 4], amax: [f64; 4], ts: f64) -> Experiment {
    let text = format!(
        "[controller]\nperiod_s = {ts}\n[path]\nkind = \"lemniscate\"\nspeed_mps = {speed}\nend = \"loop\"\nlaps = 1\n\
         [limits]\nvelocity_max = {vmax:?}\naccel_max = {amax:?}\n[obqac]\nlaw = \"braking\"\n"
    );
    Experiment::new(None, &ConfigFile::parse(&text, "prop.toml").unwrap()).unwrap()
}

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
        let exp = experiment(speed, vmax, amax, ts);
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
        let p0 = exp.reference.at(0);
        let mut q = State::new(p0[0] + heading, p0[1] + dist * bearing.cos(), p0[2] + dist * bearing.sin(), p0[3]);
        // Start moving (inside the box): the law must brake within the rate limits too.
        let mut u_prev = Control::from_fn(|i, _| v0[i] * vmax[i]);
        let steps = exp.reference.last_index.min(1500);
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
