//! What the property tests of the laws share: an experiment built through the real configuration
//! path, and a closed-loop run that checks every command against the velocity and rate boxes.

use obqac_core::config::ConfigFile;
use obqac_core::control::{Controller, Limits, StepInput};
use obqac_core::model::{self, Control, State};
use obqac_core::sim::Experiment;
use obqac_core::time::FrozenClock;
use proptest::prelude::*;

/// A lemniscate experiment with the given speed and limits; `controller` holds extra lines of its
/// `[controller]` section, `extra` whole sections.
pub fn experiment(
    speed: f64,
    vmax: [f64; 4],
    amax: [f64; 4],
    ts: f64,
    controller: &str,
    extra: &str,
) -> Experiment {
    let text = format!(
        "[controller]\n{controller}period_s = {ts}\n[path]\nkind = \"lemniscate\"\nspeed_mps = {speed}\nend = \"loop\"\nlaps = 1\n\
         [limits]\nvelocity_max = {vmax:?}\naccel_max = {amax:?}\n{extra}"
    );
    Experiment::new(None, &ConfigFile::parse(&text, "prop.toml").unwrap()).unwrap()
}

/// Runs `ctrl` in closed loop on the kinematic model for up to `max_steps` of `exp`'s reference,
/// from `dist` m away on `bearing` with a `heading` offset and moving at `v0` (fractions of the
/// velocity box): every command must be finite and inside both boxes.
pub fn boxed_run(
    ctrl: &mut dyn Controller,
    exp: &Experiment,
    limits: Limits,
    ts: f64,
    (dist, bearing, heading): (f64, f64, f64),
    v0: [f64; 4],
    max_steps: usize,
) -> Result<(), TestCaseError> {
    let vmax = limits.velocity_max;
    let p0 = exp.reference.at(0);
    let mut q =
        State::new(p0[0] + heading, p0[1] + dist * bearing.cos(), p0[2] + dist * bearing.sin(), p0[3]);
    // Start moving (inside the box): the law must brake within the rate limits too.
    let mut u_prev = Control::from_fn(|i, _| v0[i] * vmax[i]);
    for k in 0..exp.reference.last_index.min(max_steps) {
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
    Ok(())
}
