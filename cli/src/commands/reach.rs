//! `obqac reach`: the convergence-time analysis of eqs. 13-19 for a scenario's limits.

use std::path::PathBuf;

use clap::Args;

use super::{CliError, load_config};
use obqac_core::analysis::reach::{ReachInputs, Units, reach};
use obqac_core::sim::{Experiment, Scenario};

/// Arguments of `obqac reach`.
#[derive(Args, Debug, Clone)]
pub struct ReachArgs {
    /// Scenario whose limits, period and speed are used (default paper-sim).
    #[arg(long, value_parser = crate::args::scenario(), default_value = "paper-sim")]
    pub scenario: Scenario,
    /// TOML file laid over the scenario.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Initial distance d_s0, m (default: sim.start_distance_m).
    #[arg(long)]
    pub distance: Option<f64>,
    /// Reproduce the paper's numbers (accelerations multiplied by Ts once more, counts rounded up).
    #[arg(long)]
    pub paper_units: bool,
}

/// Runs `obqac reach`.
pub fn run(args: &ReachArgs) -> Result<(), CliError> {
    let user = load_config(args.config.as_ref())?;
    let exp = Experiment::new(Some(args.scenario), &user).map_err(CliError::usage)?;
    let d_s0 = args.distance.unwrap_or(exp.sim.start_distance_m);
    if !(d_s0.is_finite() && d_s0 >= 0.0) {
        return Err(CliError::Usage(format!("--distance {d_s0}: must be a finite number >= 0")));
    }
    let inputs = ReachInputs::from_limits(&exp.control.limits, exp.ts(), exp.control.path.speed_mps, d_s0);
    let units = if args.paper_units { Units::Paper } else { Units::Consistent };
    super::output::emit(&reach(&inputs, units).to_string()).map_err(|e| CliError::Runtime(e.into()))
}
