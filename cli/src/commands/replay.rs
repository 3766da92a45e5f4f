//! `obqac replay RUN.mcap [--controller X]`: re-runs a controller on the inputs recorded by
//! `obqac-controller` (pose, anchored reference, previous command of every step). With the recorded
//! controller and configuration it reproduces the recorded commands bit for bit.

use std::path::PathBuf;

use clap::Args;

use super::CliError;
use obqac_core::control::StepInput;
use obqac_core::model::{Control, State};
use obqac_core::setup::ControllerKind;
use obqac_daemon::engine::{AnchorTransform, anchored_window};
use obqac_daemon::prepared::Prepared;
use obqac_daemon::recorder::{self, Recording};
use obqac_daemon::telemetry::flags;

/// Arguments of `obqac replay`.
#[derive(Args, Debug, Clone)]
pub struct ReplayArgs {
    /// A recording of obqac-controller.
    pub recording: PathBuf,
    /// Run this controller instead of the recorded one (its section comes from the recorded config).
    #[arg(long, value_parser = crate::args::controller_kind())]
    pub controller: Option<ControllerKind>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The outcome of a replay.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ReplayResult {
    /// Controller steps replayed.
    pub steps: usize,
    /// Steps whose command equals the recorded one bit for bit.
    pub identical: usize,
    /// Largest |replayed - recorded| per axis.
    pub max_abs_diff: [f64; 4],
    /// First step (cycle) that differs.
    pub first_difference_cycle: Option<u64>,
    /// Steps skipped before the first reset in the file (a rotated file that starts mid-run).
    pub skipped_before_reset: usize,
    /// Controller replayed.
    pub controller: String,
}

/// Replays `rec` with its recorded configurations (optionally another controller kind).
pub fn replay(rec: &Recording, kind: Option<ControllerKind>) -> Result<ReplayResult, CliError> {
    let mut out = ReplayResult::default();
    let mut current: Option<(u64, Prepared)> = None;
    let mut synced = false;
    let mut window: Vec<State> = Vec::new();
    for c in &rec.cycles {
        if current.as_ref().is_none_or(|(g, _)| *g != c.generation) {
            let text = rec.config(c.generation).ok_or_else(|| {
                CliError::Usage(format!("the recording has no configuration of generation {}", c.generation))
            })?;
            let file = obqac_ipc::ConfigFile::parse(text, "recorded config").map_err(CliError::usage)?;
            let p = Prepared::from_file(&file, kind).map_err(CliError::usage)?;
            out.controller = p.controller.name();
            // A reload in the daemon installs a fresh controller: the first generation of the file
            // is only in sync once a reset is seen.
            if current.is_some() {
                synced = true;
            }
            current = Some((c.generation, p));
        }
        let (_, p) = current.as_mut().expect("set above");
        if c.has(flags::BEGIN) || c.has(flags::RESUME) {
            p.controller.reset();
            synced = true;
        }
        if !c.has(flags::STEPPED) {
            continue;
        }
        if !synced {
            out.skipped_before_reset += 1;
            continue;
        }
        let anchor = c.anchor[0].is_finite().then(|| AnchorTransform::new(&p.reference, &c.anchor));
        anchored_window(
            &p.reference,
            anchor.as_ref(),
            c.ref_index as usize,
            p.controller.preview(),
            &mut window,
        );
        let step = p.controller.step(&StepInput {
            q: State::from(c.pose),
            reference: &window,
            u_prev: Control::from(c.u_prev),
            clock: &obqac_ipc::MonoClock,
            deadline: None,
        });
        out.steps += 1;
        let same = (0..4).all(|i| step.u[i].to_bits() == c.u_ctrl[i].to_bits());
        if same {
            out.identical += 1;
        } else if out.first_difference_cycle.is_none() {
            out.first_difference_cycle = Some(c.cycle);
        }
        for i in 0..4 {
            let d = (step.u[i] - c.u_ctrl[i]).abs();
            if d.is_finite() {
                out.max_abs_diff[i] = out.max_abs_diff[i].max(d);
            }
        }
    }
    Ok(out)
}

/// Runs `obqac replay`.
pub fn run(args: &ReplayArgs) -> Result<(), CliError> {
    let rec = recorder::read(&args.recording).map_err(CliError::usage)?;
    let r = replay(&rec, args.controller)?;
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&r).expect("plain values"));
    } else {
        crate::outln!("controller        {}", r.controller);
        crate::outln!("steps replayed    {}", r.steps);
        crate::outln!("bit-identical     {}", r.identical);
        crate::outln!(
            "max |du|          {:.3e}, {:.3e}, {:.3e}, {:.3e}",
            r.max_abs_diff[0],
            r.max_abs_diff[1],
            r.max_abs_diff[2],
            r.max_abs_diff[3]
        );
        if r.skipped_before_reset > 0 {
            crate::outln!(
                "skipped           {} steps before the first reset in this file",
                r.skipped_before_reset
            );
        }
        if rec.truncated {
            crate::outln!("note              the file was cut short; replayed up to the cut");
        }
    }
    if args.controller.is_none() && r.identical != r.steps {
        return Err(CliError::Runtime(anyhow::anyhow!(
            "the recorded controller did not reproduce the recording (first difference at cycle {:?})",
            r.first_difference_cycle
        )));
    }
    Ok(())
}
