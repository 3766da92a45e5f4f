//! What one cycle publishes besides its record: the command and the status, both made from the
//! cycle's facts so they cannot disagree with the record.

use obqac_core::model::{Control, State, planar_distance, state_error};
use obqac_ipc::{ControllerState, ControllerStatus, VelocityCommand};

use crate::telemetry::CycleRecord;

/// The command of cycle `seq` computed at `t_done_ns`: `u`, or hold when there is none.
pub(super) fn command(
    seq: u64,
    t_done_ns: u64,
    valid_for_ns: u64,
    state: ControllerState,
    u: Option<Control>,
    body_height_m: f64,
) -> VelocityCommand {
    match u {
        None => VelocityCommand::hold(seq, t_done_ns, valid_for_ns, state),
        Some(u) => VelocityCommand {
            seq,
            t_computed_ns: t_done_ns,
            valid_until_ns: t_done_ns + valid_for_ns,
            u: u.into(),
            body_height_m,
            hold: 0,
            state: state as u8,
            _pad: [0; 6],
        },
    }
}

/// The status of the cycle `r` records; the errors are taken against `p_k`, the reference the
/// step used (also when the record shows none, before the start pose anchored the path).
pub(super) fn status(r: &CycleRecord, p_k: &State, lap: u32) -> ControllerStatus {
    let q = State::from(r.pose);
    ControllerStatus {
        t_ns: r.t_wake_ns,
        cycle: r.cycle,
        pose: r.pose,
        reference: r.reference,
        u: r.u,
        pos_err_m: planar_distance(p_k, &q),
        heading_err_rad: state_error(p_k, &q)[0],
        compute_ns: r.compute_ns,
        lateness_ns: r.lateness_ns,
        overruns: r.overruns,
        missed_cycles: r.missed_cycles,
        input_age_ns: r.input_age_ns,
        hold_causes: r.hold_causes,
        lap,
        ref_index: r.ref_index,
        state: r.state,
        _pad: [0; 7],
        power_w: r.power_w,
        remote_buttons: r.remote_buttons,
        remote_last_takeover: r.remote.last_takeover,
        warnings: r.warnings,
        remote_pauses: r.remote.pauses,
        remote_resumes: r.remote.resumes,
        remote_takeovers: r.remote.takeovers,
        remote_refused: r.remote.refused,
        remote_invalid: r.remote.invalid,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::RemoteRecord;

    #[test]
    fn a_command_carries_u_or_is_a_hold() {
        let c =
            command(7, 100, 50, ControllerState::Tracking, Some(Control::from([0.1, 0.2, 0.3, 0.0])), 0.29);
        assert_eq!((c.seq, c.t_computed_ns, c.valid_until_ns, c.hold), (7, 100, 150, 0));
        assert_eq!((c.u, c.body_height_m), ([0.1, 0.2, 0.3, 0.0], 0.29));
        let h = command(7, 100, 50, ControllerState::Hold, None, 0.29);
        assert_eq!((h.hold, h.u, h.valid_until_ns, h.state), (1, [0.0; 4], 150, ControllerState::Hold as u8));
        assert!(h.body_height_m.is_nan());
    }

    #[test]
    fn the_status_shows_the_record_and_the_errors_against_the_step_reference() {
        let r = CycleRecord {
            cycle: 3,
            t_wake_ns: 11,
            compute_ns: 5,
            lateness_ns: 2,
            state: ControllerState::Hold as u8,
            hold_causes: ControllerStatus::HOLD_DEADLINE,
            ref_index: 9,
            pose: [0.5, 3.0, 4.0, 0.3],
            reference: [f64::NAN; 4],
            u: [0.0; 4],
            overruns: 1,
            missed_cycles: 4,
            input_age_ns: [1, 2, 3],
            power_w: 42.0,
            remote_buttons: 6,
            remote: RemoteRecord {
                pauses: 1,
                resumes: 2,
                refused: 3,
                takeovers: 4,
                invalid: 5,
                last_takeover: 1,
            },
            ..CycleRecord::default()
        };
        let s = status(&r, &State::new(0.25, 0.0, 0.0, 0.3), 2);
        assert_eq!((s.t_ns, s.cycle, s.compute_ns, s.lateness_ns, s.lap, s.ref_index), (11, 3, 5, 2, 2, 9));
        assert_eq!((s.state, s.hold_causes, s.overruns, s.missed_cycles), (r.state, r.hold_causes, 1, 4));
        assert_eq!((s.pose, s.u, s.input_age_ns), (r.pose, r.u, r.input_age_ns));
        assert!(s.reference.iter().all(|v| v.is_nan()));
        assert_eq!((s.pos_err_m, s.heading_err_rad), (5.0, -0.25));
        assert_eq!((s.power_w, s.remote_buttons, s.remote_last_takeover), (42.0, 6, 1));
        assert_eq!(
            (s.remote_pauses, s.remote_resumes, s.remote_refused, s.remote_takeovers, s.remote_invalid),
            (1, 2, 3, 4, 5)
        );
    }
}
