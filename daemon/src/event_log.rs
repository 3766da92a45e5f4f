//! The loop's events in words: the text and level of each log line, the same text the recording
//! keeps. Formatting only: where a line goes (log, recording, systemd) is the supervisor's.

use obqac_ipc::{ControllerState, ControllerStatus, CtlOutcome};
use tracing::Level;

use crate::telemetry::{Event, RemoteAction};

/// One event as the log and the recording word it.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The loop's cycle.
    pub cycle: u64,
    /// The kind, as recorded (`state`, `ctl`, `deadline`, ...).
    pub kind: &'static str,
    /// The text.
    pub text: String,
    /// The level it is logged at.
    pub level: Level,
}

/// Names of the set hold-cause bits, joined by `+`.
pub fn cause_names(causes: u32) -> String {
    let names = ControllerStatus::hold_cause_names(causes);
    if names.is_empty() { "none".into() } else { names.join("+") }
}

/// The words of event `e`.
pub fn entry(e: &Event) -> Entry {
    let (cycle, kind, text, level) = match *e {
        Event::State { cycle, from, to, causes } => {
            let text =
                format!("state {} -> {} (hold causes: {})", from.name(), to.name(), cause_names(causes));
            let warn = to == ControllerState::Fault || to == ControllerState::Hold;
            (cycle, "state", text, if warn { Level::WARN } else { Level::INFO })
        }
        Event::Ctl { cycle, command, outcome } => {
            let name = command.map_or("unknown", |c| c.name());
            (cycle, "ctl", format!("operator {name}: {}", outcome.describe()), Level::INFO)
        }
        Event::Deadline { cycle, compute_ns, lateness_ns } => {
            let text = format!(
                "deadline miss: compute {:.3} ms, lateness {:.3} ms; published hold",
                compute_ns as f64 * 1e-6,
                lateness_ns as f64 * 1e-6
            );
            (cycle, "deadline", text, Level::WARN)
        }
        Event::Missed { cycle, slots } => {
            (cycle, "missed", format!("skipped {slots} grid slot(s) to keep the phase"), Level::WARN)
        }
        Event::Reloaded { cycle, generation, held } => {
            let text = if held {
                format!(
                    "generation {generation} in use; the path changed, so tracking went to hold (resume to go on)"
                )
            } else {
                format!("generation {generation} in use")
            };
            (cycle, "reload", text, Level::INFO)
        }
        Event::Stall { cycle, stalled_ns } => {
            let text = format!(
                "the loop stalled for {:.3} s (more than controller.max_stall_s): hold until an operator resume",
                stalled_ns as f64 * 1e-9
            );
            (cycle, "stall", text, Level::WARN)
        }
        Event::Remote { cycle, action, outcome } => {
            let resume = action == RemoteAction::Resume;
            let text = if resume {
                format!("remote: {}: {}", action.describe(), outcome.describe())
            } else {
                format!("remote: {}", action.describe())
            };
            let accepted = resume && outcome == CtlOutcome::Accepted;
            (cycle, "remote", text, if accepted { Level::INFO } else { Level::WARN })
        }
        Event::Safety { cycle, event } => {
            use crate::safety::SafetyEvent as S;
            let (text, level) = match event {
                S::GnssJump { jump_m, quality_before, quality_after } => (
                    format!(
                        "GNSS jump of {jump_m:.3} m from the predicted position (more than gps.max_jump_m); fix quality {quality_before} before, {quality_after} after: hold (gnss_jump) until the fixes settle"
                    ),
                    Level::WARN,
                ),
                S::GnssSettled => (
                    "GNSS fixes consistent for gps.jump_settle_s: the gnss_jump hold clears".to_string(),
                    Level::INFO,
                ),
                S::BatteryWarn { soc } => {
                    (format!("battery at {soc}%, below controller.warn_battery_soc"), Level::WARN)
                }
                S::BatteryUnknown { soc } => (
                    format!(
                        "the battery check is off: the robot reports no state of charge ({soc}) or there is no robot state"
                    ),
                    Level::WARN,
                ),
            };
            (cycle, "safety", text, level)
        }
        Event::PublishFailed { cycle } => {
            (cycle, "publish", "publishing the command failed".to_string(), Level::ERROR)
        }
    };
    Entry { cycle, kind, text, level }
}

/// Logs `e` as `cycle N: text` at its level.
pub fn log(e: &Entry) {
    let (cycle, text) = (e.cycle, &e.text);
    match e.level {
        Level::ERROR => tracing::error!("cycle {cycle}: {text}"),
        Level::WARN => tracing::warn!("cycle {cycle}: {text}"),
        _ => tracing::info!("cycle {cycle}: {text}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::CtlCommand;

    #[test]
    fn cause_names_are_joined() {
        assert_eq!(cause_names(0), "none");
        assert_eq!(
            cause_names(ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_DEADLINE),
            "pose_stale+deadline"
        );
    }

    #[test]
    fn each_event_has_its_kind_text_and_level() {
        let state = |to| Event::State { cycle: 4, from: ControllerState::Tracking, to, causes: 0 };
        let e = entry(&state(ControllerState::Hold));
        assert_eq!((e.cycle, e.kind, e.level), (4, "state", Level::WARN));
        assert_eq!(e.text, "state tracking -> hold (hold causes: none)");
        assert_eq!(entry(&state(ControllerState::Finished)).level, Level::INFO);
        let ctl = entry(&Event::Ctl { cycle: 1, command: None, outcome: CtlOutcome::UnknownCommand });
        assert_eq!((ctl.kind, ctl.level), ("ctl", Level::INFO));
        assert!(ctl.text.starts_with("operator unknown: "), "{}", ctl.text);
        let start =
            entry(&Event::Ctl { cycle: 1, command: Some(CtlCommand::Start), outcome: CtlOutcome::Accepted });
        assert_eq!(start.text, "operator start: accepted");
        let d = entry(&Event::Deadline { cycle: 2, compute_ns: 1_500_000, lateness_ns: 11_000_000 });
        assert_eq!(d.text, "deadline miss: compute 1.500 ms, lateness 11.000 ms; published hold");
        assert_eq!((d.kind, d.level), ("deadline", Level::WARN));
        assert_eq!(
            entry(&Event::Missed { cycle: 0, slots: 2 }).text,
            "skipped 2 grid slot(s) to keep the phase"
        );
        let r = entry(&Event::Reloaded { cycle: 0, generation: 3, held: false });
        assert_eq!((r.kind, r.text.as_str(), r.level), ("reload", "generation 3 in use", Level::INFO));
        assert!(
            entry(&Event::Reloaded { cycle: 0, generation: 3, held: true }).text.contains("went to hold")
        );
        let s = entry(&Event::Stall { cycle: 0, stalled_ns: 2_500_000_000 });
        assert!(s.text.starts_with("the loop stalled for 2.500 s") && s.level == Level::WARN);
        let remote = |action, outcome| entry(&Event::Remote { cycle: 0, action, outcome });
        let resumed = remote(RemoteAction::Resume, CtlOutcome::Accepted);
        assert_eq!((resumed.kind, resumed.level), ("remote", Level::INFO));
        assert!(resumed.text.ends_with(": accepted"), "{}", resumed.text);
        assert_eq!(remote(RemoteAction::Resume, CtlOutcome::WrongState).level, Level::WARN);
        assert_eq!(remote(RemoteAction::Pause, CtlOutcome::Accepted).level, Level::WARN);
        let p = entry(&Event::PublishFailed { cycle: 9 });
        assert_eq!(
            (p.kind, p.text.as_str(), p.level),
            ("publish", "publishing the command failed", Level::ERROR)
        );
    }
}
