//! One simulated experiment assembled from a scenario, the user's configuration file and
//! command-line overrides, validated together.

use crate::config::{ConfigError, ConfigFile};

use super::run::RunSetup;
use super::{Scenario, SimConfig};
use crate::control::{BuildError, ControllerSpec};
use crate::path::Reference;
use crate::setup::{ControlSetup, ControllerKind};

/// Look-ahead samples kept past the end of every reference (enough for any horizon we allow).
pub const MAX_PREVIEW: usize = 200;

/// A validated experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Scenario name, or "custom".
    pub scenario: String,
    /// The merged configuration.
    pub file: ConfigFile,
    /// Controller-side sections.
    pub control: ControlSetup,
    /// `[sim]`.
    pub sim: SimConfig,
    /// The reference trajectory.
    pub reference: Reference,
}

/// The most step records a simulation keeps in memory at once (about 1.5 GB).
pub const MAX_STEP_RECORDS: usize = 10_000_000;

impl Experiment {
    /// Lays `user` over the scenario's values (when given) and validates everything.
    pub fn new(scenario: Option<Scenario>, user: &ConfigFile) -> Result<Self, BuildError> {
        let mut file = match scenario {
            Some(s) => s.config()?,
            None => ConfigFile::default(),
        };
        file.overlay(user);
        let control = ControlSetup::from_file(&file)?;
        let sim: SimConfig = file.section("sim")?;
        let reference =
            control.path.reference(control.controller.period_s, MAX_PREVIEW).map_err(|e| match e {
                crate::path::PathError::Config(c) => BuildError::Config(c),
                other => BuildError::Solver(other.to_string()),
            })?;
        let scenario = scenario.map_or("custom".to_string(), |s| s.name().to_string());
        Ok(Self { scenario, file, control, sim, reference })
    }

    /// Sampling period.
    pub fn ts(&self) -> f64 {
        self.control.controller.period_s
    }

    /// The controller of `kind` (default: `[controller] kind`) as configured.
    pub fn spec(
        &self,
        kind: Option<ControllerKind>,
        horizon: Option<usize>,
    ) -> Result<ControllerSpec, BuildError> {
        ControllerSpec::from_config(kind.unwrap_or(self.control.controller.kind), &self.file, horizon)
    }

    /// Steps of one run at most: the reference plus, on a stopping path, the settling time.
    pub fn max_steps(&self) -> usize {
        let settle = match self.reference.end {
            crate::path::End::Stop => (self.sim.settle_s / self.ts()).ceil() as usize,
            crate::path::End::Loop(_) => 0,
        };
        self.reference.last_index + settle
    }

    /// Refuses `trials` runs of one controller whose step logs together would exceed
    /// [`MAX_STEP_RECORDS`]: every run keeps its log until the figures are computed.
    pub fn check_size(&self, trials: u64) -> Result<(), ConfigError> {
        let records = trials as f64 * self.max_steps() as f64;
        if records <= MAX_STEP_RECORDS as f64 {
            return Ok(());
        }
        Err(ConfigError::invalid(
            "--trials",
            trials,
            format!(
                "{trials} trials of up to {} steps (the path, controller.period_s and sim.settle_s) would keep \
                 {records:.0} step records of {} B (limit {MAX_STEP_RECORDS}); \
                 use fewer trials or a shorter run",
                self.max_steps(),
                std::mem::size_of::<crate::analysis::metrics::StepRecord>()
            ),
        ))
    }

    /// The run set-up shared by all trials.
    pub fn run_setup(&self) -> RunSetup<'_> {
        RunSetup {
            reference: &self.reference,
            limits: self.control.limits.limits(),
            ts: self.ts(),
            plant: self.sim.plant(),
            settle_steps: (self.sim.settle_s / self.ts()).ceil() as usize,
            clock: &super::run::NO_CLOCK,
        }
    }
}
