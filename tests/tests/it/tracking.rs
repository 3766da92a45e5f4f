//! The whole chain tracks like the pure simulator: the same scenario, start, noise and actuator lag
//! through real processes, pseudo-terminals, UDP and shared memory must give the same deviation, RMS
//! error and reach step as `obqac sim` (a frame, sign or unit mistake anywhere would not).

use crate::common;

use std::time::Duration;

use obqac_core::analysis::metrics::{self, Metrics, StepRecord};
use obqac_core::control::Controller;
use obqac_core::model::Control;
use obqac_core::sim::Scenario;
use obqac_core::sim::run::{run_once, trial_rng};
use obqac_ipc::ControllerState;

/// The steps of a lap the comparison covers: half of it. Half a circle already turns the robot
/// through every heading (each frame or sign mistake shows); half the lemniscate (from its east
/// end through the crossing to its west end) turns left and then right. The second half would
/// only double the time.
fn steps_compared(h: &common::Hil) -> usize {
    h.exp.reference.last_index / 2
}

/// The pure simulation of the same run over its first `k` steps, and its smallest margin to the
/// reach thresholds after the reach step (relative: 0.2 means every error stayed below 80 % of
/// its threshold).
fn pure_sim(h: &common::Hil, k: usize) -> (Metrics, f64) {
    let setup = h.exp.run_setup();
    let spec = h.exp.spec(None, None).unwrap();
    let mut ctrl: Box<dyn Controller> = spec.build(setup.limits, setup.ts).unwrap();
    let run = run_once(ctrl.as_mut(), &setup, h.start, &mut trial_rng(7, 1));
    let log = &run.log[..k.min(run.log.len())];
    let sim = metrics::compute(log, &h.exp.control.limits.limits(), h.exp.ts(), Control::zeros());
    let after = sim.reach_step.map_or(log.len(), |s| s + 5);
    let worst = log[after.min(log.len())..]
        .iter()
        .map(|r| (r.pos_err() / metrics::REACH_POS_M).max(r.heading_err().abs() / metrics::REACH_HEADING_RAD))
        .fold(0.0, f64::max);
    (sim, 1.0 - worst)
}

/// Tracks `scenario` through the stack (with `extra` TOML laid over the HIL set-up) for the steps
/// [`steps_compared`] names and compares them with the pure simulation of the same start; returns
/// their log.
pub(crate) fn track_and_compare(name: &str, scenario: Scenario, extra: &str) -> Vec<StepRecord> {
    // Beside one other stack: with the generous freshness and lateness limits below a second stack
    // causes no hold, and without holds the figures are those of the same commands.
    let _slot = common::shared();
    // Generous freshness and lateness limits: this test checks frames, signs and units along the
    // chain; the fault tests check the watchdogs. One hold on a loaded machine (the robot brakes and
    // must re-accelerate within the rate limits) would spoil the figures.
    let relaxed = "[controller]\nmax_lateness_s = 0.05\nbudget_s = 0.05\nimu_max_age_s = 0.6\ngnss_max_age_s = 1.0\nrobot_max_age_s = 1.0\n[bridge]\nlink_loss_timeout_s = 1.0\n";
    let mut h = common::launch(name, scenario, &[relaxed, extra], 3);
    h.start_tracking();
    let k = steps_compared(&h);
    let secs = k as f64 * h.exp.ts() + 30.0;
    h.wait_for(Duration::from_secs_f64(secs), "the steps compared", |o| {
        o.records.len() >= k
            || o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) != ControllerState::Tracking)
    });
    assert_eq!(h.state(), Some(ControllerState::Tracking), "left tracking before the steps compared");
    let log = &h.obs.records[..k];
    let hil = metrics::compute(log, &h.exp.control.limits.limits(), h.exp.ts(), Control::zeros());
    let (sim, margin) = pure_sim(&h, k);
    eprintln!(
        "{name}: HIL Xi {:.5} RMS {:.4} reach {:?}; sim Xi {:.5} RMS {:.4} reach {:?}",
        hil.xi, hil.rms_pos_err_m, hil.reach_step, sim.xi, sim.rms_pos_err_m, sim.reach_step
    );
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(rel(hil.xi, sim.xi) < 0.25, "Xi {} vs sim {}", hil.xi, sim.xi);
    assert!(
        rel(hil.rms_pos_err_m, sim.rms_pos_err_m) < 0.25,
        "RMS {} vs sim {}",
        hil.rms_pos_err_m,
        sim.rms_pos_err_m
    );
    match (hil.reach_step, sim.reach_step) {
        // The reach step is the last crossing of a threshold. It is a stable figure only when the
        // errors after it stay clear of the thresholds; on the lemniscate with a 0.1 s lag the
        // heading error at the lobes comes within a few mrad of 0.05 rad, and one noisy sample
        // moves the reach step by hundreds of steps. Compare it where it is well conditioned,
        // print it always.
        (Some(hr), Some(sr)) => {
            eprintln!("{name}: reach-threshold margin after reach in the simulator {:.0} %", margin * 100.0);
            if margin > 0.2 {
                assert!(rel(hr as f64, sr as f64) < 0.10, "reach step {hr} vs sim {sr}");
            }
        }
        (None, Some(_)) => panic!("HIL never reached the path"),
        // A controller that never reaches the path in the simulator (the RL agent) must not in
        // the stack either; its errors were compared above.
        (Some(_), None) => panic!("HIL reached the path, the simulator did not"),
        (None, None) => {}
    }
    let log = log.to_vec();
    finish(h, &log);
    log
}

/// The checks every run ends with: the commands inside both boxes, a clean shutdown.
fn finish(mut h: common::Hil, log: &[StepRecord]) {
    // The controller's commands respect both boxes; a deadline hold (zero velocity at once, by
    // design) is the only allowed jump, so steps next to a hold are left out of this check.
    let limits = h.exp.control.limits.limits();
    let jumps = log
        .windows(2)
        .filter(|w| !w[0].fallback && !w[1].fallback)
        .map(|w| limits.violations(&w[1].u.into(), &w[0].u.into(), h.exp.ts(), metrics::VIOLATION_TOL))
        .filter(|v| v.velocity + v.rate > 0)
        .count();
    assert_eq!(jumps, 0, "commands outside the velocity or rate box");
    eprintln!("{} hold cycles during tracking", log.iter().filter(|r| r.fallback).count());
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "unclean exits: {bad:?}");
}

#[test]
fn field_circle_tracks_like_the_simulator() {
    track_and_compare("circle", Scenario::FieldCircle, "");
}

/// The RL agent through the whole stack (`controller.kind = "rl"`, the shipped policy compiled
/// into the daemon): it moves the robot as it does in `obqac sim` (same Xi and RMS error within
/// 25 %), never commands a yaw rate (the authors' structure), and never reaches the path.
#[test]
fn the_rl_agent_tracks_the_field_circle_like_the_simulator() {
    let log = track_and_compare("rl", Scenario::FieldCircle, "[controller]\nkind = \"rl\"\n");
    assert!(log.iter().all(|r| r.u[0] == 0.0 && r.u[3] == 0.0), "the agent commanded a yaw rate or vz");
    assert!(log.iter().any(|r| r.u[1].hypot(r.u[2]) > 0.1), "the agent never moved the robot");
}

#[test]
fn field_lemniscate_tracks_like_the_simulator() {
    track_and_compare("lemniscate", Scenario::FieldLemniscate, "");
}

/// The braking-aware law (`[obqac] law = "braking"`) through the whole stack: it tracks as it does
/// in `obqac sim` (Xi and RMS error within 25 %, the reach step where it is well conditioned).
#[test]
fn the_braking_law_tracks_the_field_circle_like_the_simulator() {
    let log = track_and_compare("braking", Scenario::FieldCircle, "[obqac]\nlaw = \"braking\"\n");
    assert!(log.iter().any(|r| r.u[1].hypot(r.u[2]) > 0.1), "the robot never moved");
}
