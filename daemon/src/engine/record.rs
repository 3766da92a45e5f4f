//! The cycle record: what one cycle saw, decided and published, for the recorder, the report and
//! replay. The status is made from it ([`super::status::status`]).

use obqac_core::model::{Control, State};
use obqac_core::path::Anchor;
use obqac_ipc::{ControllerStatus, GnssFix};

use super::Engine;
use super::decide::Verdict;
use super::step::Step;
use crate::pose::Inputs;
use crate::telemetry::{CycleRecord, flags};

/// The timing and the reference of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Cycle {
    /// Grid instant, monotonic ns.
    pub t_grid_ns: u64,
    /// Wake-up, monotonic ns.
    pub t_wake_ns: u64,
    /// Wake-up minus grid instant, ns.
    pub lateness_ns: u64,
    /// Later than `controller.max_lateness_s`.
    pub late: bool,
    /// Reference index of the step.
    pub k: usize,
    /// `P_k`, anchored.
    pub p_k: State,
    /// `P_{k+1}`.
    pub p_next: State,
    /// Flags raised between cycles (begin, resume, reload).
    pub pending_flags: u32,
}

/// The record's flags.
pub(super) fn record_flags(pending: u32, late: bool, stopping: bool, step: &Step, hold: bool) -> u32 {
    let bit = |on: bool, flag: u32| if on { flag } else { 0 };
    pending
        | bit(late, flags::LATE)
        | bit(stopping, flags::STOPPING)
        | bit(step.stepped, flags::STEPPED)
        | bit(step.fallback, flags::FALLBACK)
        | bit(step.overrun, flags::OVERRUN)
        | bit(hold, flags::HOLD)
}

/// The hold causes shown: the state machine's, plus this cycle's deadline miss and shutdown.
pub(super) fn hold_causes(state_causes: u32, missed: bool, stopping: bool) -> u32 {
    let mut causes = state_causes;
    if missed {
        causes |= ControllerStatus::HOLD_DEADLINE;
    }
    if stopping {
        causes |= ControllerStatus::HOLD_SHUTDOWN;
    }
    causes
}

/// Latitude, longitude and ellipsoidal height of the newest fix, for the record (NaN: none).
fn gnss_llh(fix: Option<&GnssFix>) -> [f64; 3] {
    fix.map_or([f64::NAN; 3], |f| [f.lat_deg, f.lon_deg, f.alt_msl_m + f.geoid_sep_m])
}

/// The newest stamps of the inputs, for the record.
fn input_seqs(i: &Inputs) -> [u64; 3] {
    [i.gnss.map_or(0, |s| s.seq), i.imu.map_or(0, |s| s.seq), i.robot.map_or(0, |s| s.seq)]
}

impl Engine {
    /// The reference shown for `p_k`: none while a `start_pose` path waits for its anchor.
    fn shown_reference(&self, p_k: &State) -> [f64; 4] {
        if self.anchor.is_none() && self.prepared.cfg.setup.path.anchor == Anchor::StartPose {
            [f64::NAN; 4]
        } else {
            (*p_k).into()
        }
    }

    /// The record of cycle `c` after its step and verdict (call after [`super::decide::decide`]);
    /// `u_prev` is the command the step was given.
    pub(super) fn record(&self, c: &Cycle, step: &Step, v: &Verdict, u_prev: Control) -> CycleRecord {
        let robot = self.inputs.robot.filter(|_| self.robot_fresh);
        CycleRecord {
            cycle: self.cycle,
            t_grid_ns: c.t_grid_ns,
            t_wake_ns: c.t_wake_ns,
            t_pub_ns: 0,
            lateness_ns: c.lateness_ns,
            compute_ns: step.compute_ns,
            state: self.sm.state() as u8,
            hold_causes: hold_causes(self.sm.causes(), v.missed, self.stopping),
            flags: record_flags(c.pending_flags, c.late, self.stopping, step, v.u.is_none()),
            generation: self.prepared.generation,
            ref_index: c.k as u64,
            pose: self.pose.q,
            anchor: self.anchor_pose,
            reference: self.shown_reference(&c.p_k),
            reference_next: c.p_next.into(),
            u_prev: u_prev.into(),
            u_ctrl: step.u_ctrl,
            u: v.command().into(),
            slack: step.slack,
            input_age_ns: self.pose.ages_ns,
            input_seq: input_seqs(&self.inputs),
            overruns: self.overruns,
            missed_cycles: self.missed_cycles,
            gnss_llh: gnss_llh(self.inputs.gnss.as_ref()),
            gnss_sigma_enu: self.inputs.gnss.map_or([f64::NAN; 3], |f| f.sigma_enu),
            power_w: robot.map_or(f64::NAN, |r| r.battery_power_w()),
            remote_buttons: robot.map_or(0, |r| r.remote_buttons),
            remote: self.remote_counts.record(),
            warnings: self.warnings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prepared::Prepared;
    use obqac_ipc::{ConfigFile, ControllerState, RobotState};

    fn engine(text: &str) -> Engine {
        Engine::new(Box::new(Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap()))
    }

    #[test]
    fn flags_and_causes_say_what_the_cycle_did() {
        let stepped = Step { stepped: true, fallback: true, overrun: true, ..Step::NONE };
        assert_eq!(
            record_flags(flags::BEGIN, true, true, &stepped, true),
            flags::BEGIN
                | flags::LATE
                | flags::STOPPING
                | flags::STEPPED
                | flags::FALLBACK
                | flags::OVERRUN
                | flags::HOLD
        );
        assert_eq!(
            record_flags(0, false, false, &Step { fallback: false, ..stepped }, false) & flags::FALLBACK,
            0
        );
        assert_eq!(record_flags(0, false, false, &Step::NONE, false), 0);
        let (c, d, s) =
            (ControllerStatus::HOLD_IMU, ControllerStatus::HOLD_DEADLINE, ControllerStatus::HOLD_SHUTDOWN);
        assert_eq!(hold_causes(c, false, false), c);
        assert_eq!(hold_causes(c, true, true), c | d | s);
    }

    #[test]
    fn the_record_holds_the_cycle_the_step_and_the_verdict() {
        let mut e = engine("[path]\nanchor = \"start_pose\"\n");
        e.inputs.robot = Some(RobotState { seq: 5, remote_buttons: 3, ..RobotState::default() });
        let p = e.prepared.reference.at(0);
        let c = Cycle {
            t_grid_ns: 100,
            t_wake_ns: 130,
            lateness_ns: 30,
            late: false,
            k: 0,
            p_k: p,
            p_next: p,
            pending_flags: flags::RESUME,
        };
        let step = Step {
            stepped: true,
            compute_ns: 9,
            u_ctrl: [0.5; 4],
            u: Some(Control::from([0.5; 4])),
            ..Step::NONE
        };
        let v = Verdict { missed: false, u: step.u };
        let r = e.record(&c, &step, &v, Control::from([0.25; 4]));
        assert_eq!((r.cycle, r.t_grid_ns, r.t_wake_ns, r.lateness_ns, r.compute_ns), (0, 100, 130, 30, 9));
        assert_eq!((r.u_prev, r.u_ctrl, r.u), ([0.25; 4], [0.5; 4], [0.5; 4]));
        assert_eq!(
            (r.flags, r.state, r.generation),
            (flags::RESUME | flags::STEPPED, ControllerState::Idle as u8, 1)
        );
        assert!(r.reference.iter().all(|v| v.is_nan()), "no anchor yet: no reference shown");
        assert_eq!(r.reference_next, <[f64; 4]>::from(p));
        assert_eq!(r.input_seq, [0, 0, 5]);
        assert!(r.gnss_llh.iter().all(|v| v.is_nan()) && r.power_w.is_nan());
        assert_eq!(r.remote_buttons, 0, "a stale robot state shows no buttons");
        let hold = e.record(&c, &step, &Verdict { missed: true, u: None }, Control::zeros());
        assert_eq!(hold.u, [0.0; 4]);
        assert_ne!(hold.flags & flags::HOLD, 0);
        assert_ne!(hold.hold_causes & ControllerStatus::HOLD_DEADLINE, 0);
    }
}
