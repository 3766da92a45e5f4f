//! Builds any controller of this crate from the configuration, so the simulator, the comparison
//! and the daemon run exactly the same code for a given `[controller] kind`.

use obqac_ipc::config::{ConfigError, ConfigFile};

use super::{Controller, Limits, Obqac, ObqacGains};
use crate::config::{ControllerKind, ObqacConfig};

/// A validated description of a controller, cheap to clone and to build from (once per trial).
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerSpec {
    /// OBQAC with its gains.
    Obqac(ObqacGains),
}

/// A controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The controller's solver could not be set up.
    #[error("{0}")]
    Solver(String),
    /// The kind is not available.
    #[error("controller kind `{0}` is not implemented yet")]
    NotImplemented(&'static str),
}

impl ControllerSpec {
    /// Reads the section of `kind` from `file`; `horizon` overrides a predictive controller's horizon.
    pub fn from_config(
        kind: ControllerKind,
        file: &ConfigFile,
        horizon: Option<usize>,
    ) -> Result<Self, BuildError> {
        let _ = horizon;
        match kind {
            ControllerKind::Obqac => Ok(Self::Obqac(file.section::<ObqacConfig>("obqac")?.gains())),
            other => Err(BuildError::NotImplemented(other.name())),
        }
    }

    /// A fresh controller at period `ts` within `limits`.
    pub fn build(&self, limits: Limits, ts: f64) -> Result<Box<dyn Controller>, BuildError> {
        match self {
            Self::Obqac(g) => Ok(Box::new(
                Obqac::new(g.clone(), limits, ts).map_err(|e| BuildError::Solver(e.to_string()))?,
            )),
        }
    }

    /// Name used in reports.
    pub fn label(&self) -> String {
        match self {
            Self::Obqac(_) => "obqac".into(),
        }
    }
}
