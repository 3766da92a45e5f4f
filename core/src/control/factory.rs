//! Builds any controller of this crate from the configuration, so the simulator, the comparison
//! and the daemon run exactly the same code for a given `[controller] kind`.

use crate::config::{ConfigError, ConfigFile};

use super::distilled::policy::DistilledPolicyError;
use super::distilled::{Distilled, DistilledConfig, DistilledPolicy};
use super::lqr::{Lqr, LqrConfig};
use super::mpc::{InmpcConfig, Mpc, MpcParams, NmpcConfig};
use super::rl::policy::PolicyError;
use super::rl::{Rl, RlConfig, RlPolicy};
use super::{Controller, Limits, Obqac, ObqacGains};
use crate::setup::{ControllerKind, ObqacConfig};

/// A validated description of a controller, cheap to clone and to build from (once per trial).
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerSpec {
    /// OBQAC with its gains.
    Obqac(ObqacGains),
    /// NMPC, with the OBQAC gains of its fallback.
    Nmpc(MpcParams, ObqacGains),
    /// NMPC with integral action, with the OBQAC gains of its fallback.
    Inmpc(MpcParams, ObqacGains),
    /// LTV LQR.
    Lqr(LqrConfig),
    /// The RL agent with its loaded policy.
    Rl(RlPolicy),
    /// The distilled law with its loaded policy.
    Distilled(DistilledPolicy),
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
    /// The RL policy file cannot be used.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The distilled policy file cannot be used.
    #[error(transparent)]
    DistilledPolicy(#[from] DistilledPolicyError),
    /// The kind is not available.
    #[error("controller kind `{0}` is not implemented yet")]
    NotImplemented(&'static str),
}

impl ControllerSpec {
    /// Reads the section of `kind` from `file`; `horizon` overrides a predictive controller's
    /// horizon (and the LQR's preview). The predictive controllers also read `[obqac]`, their
    /// fallback.
    pub fn from_config(
        kind: ControllerKind,
        file: &ConfigFile,
        horizon: Option<usize>,
    ) -> Result<Self, BuildError> {
        let obqac = || file.section::<ObqacConfig>("obqac").map(|c| c.gains());
        match kind {
            ControllerKind::Obqac => Ok(Self::Obqac(obqac()?)),
            ControllerKind::Nmpc => {
                let p = with_horizon(file.section::<NmpcConfig>("nmpc")?.params(), horizon)?;
                Ok(Self::Nmpc(p, obqac()?))
            }
            ControllerKind::Inmpc => {
                let p = with_horizon(file.section::<InmpcConfig>("inmpc")?.params(), horizon)?;
                Ok(Self::Inmpc(p, obqac()?))
            }
            ControllerKind::Lqr => {
                let mut c: LqrConfig = file.section("lqr")?;
                if let Some(n) = horizon {
                    c.horizon = n;
                    crate::config::Validate::validate(&c)?;
                }
                Ok(Self::Lqr(c))
            }
            ControllerKind::Rl => Ok(Self::Rl(file.section::<RlConfig>("rl")?.load()?)),
            ControllerKind::Distilled => {
                Ok(Self::Distilled(file.section::<DistilledConfig>("distilled")?.load()?))
            }
        }
    }

    /// A fresh controller at period `ts` within `limits`.
    pub fn build(&self, limits: Limits, ts: f64) -> Result<Box<dyn Controller>, BuildError> {
        let solver = |e: &dyn std::fmt::Display| BuildError::Solver(e.to_string());
        match self {
            Self::Obqac(g) => Ok(Box::new(Obqac::new(g.clone(), limits, ts).map_err(|e| solver(&e))?)),
            Self::Nmpc(p, g) | Self::Inmpc(p, g) => {
                Ok(Box::new(Mpc::new(p.clone(), g.clone(), limits, ts).map_err(|e| solver(&e))?))
            }
            Self::Lqr(c) => Ok(Box::new(Lqr::new(c.clone(), limits, ts)?)),
            Self::Rl(p) => Ok(Box::new(Rl::new(p, limits, ts))),
            Self::Distilled(p) => Ok(Box::new(Distilled::new(p, limits, ts))),
        }
    }

    /// Name used in reports (`obqac`, `obqac-braking`, `nmpc-20`, `inmpc-20`, `lqr`, `lqr-sat`, `rl`,
    /// `distilled`).
    pub fn label(&self) -> String {
        match self {
            Self::Obqac(g) if g.law == super::ObqacLaw::Braking => "obqac-braking".into(),
            Self::Obqac(_) => "obqac".into(),
            Self::Nmpc(p, _) => format!("nmpc-{}", p.horizon),
            Self::Inmpc(p, _) => format!("inmpc-{}", p.horizon),
            Self::Lqr(c) if c.saturate => "lqr-sat".into(),
            Self::Lqr(_) => "lqr".into(),
            Self::Rl(_) => "rl".into(),
            Self::Distilled(_) => "distilled".into(),
        }
    }
}

/// Applies a `--horizon` override and re-checks the parameters.
fn with_horizon(mut p: MpcParams, horizon: Option<usize>) -> Result<MpcParams, ConfigError> {
    if let Some(n) = horizon {
        p.horizon = n;
        p.validate()?;
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> ConfigFile {
        ConfigFile::parse(text, "t.toml").unwrap()
    }

    #[test]
    fn every_kind_builds_with_defaults() {
        let f = file("");
        for kind in ControllerKind::ALL {
            let spec = ControllerSpec::from_config(kind, &f, Some(3)).unwrap();
            let c = spec.build(Limits::default(), 0.05).unwrap();
            assert_eq!(c.name(), spec.label());
        }
        let spec = ControllerSpec::from_config(ControllerKind::Nmpc, &f, None).unwrap();
        assert_eq!(spec.label(), "nmpc-20");
    }

    #[test]
    fn authors_default_weights() {
        let f = file("");
        let Ok(ControllerSpec::Nmpc(p, _)) = ControllerSpec::from_config(ControllerKind::Nmpc, &f, None)
        else {
            panic!("nmpc spec")
        };
        assert_eq!((p.q, p.qf, p.r), ([5.0, 10.0, 10.0, 0.001], [5.0, 10.0, 10.0, 0.001], [0.1; 4]));
        let Ok(ControllerSpec::Inmpc(p, _)) = ControllerSpec::from_config(ControllerKind::Inmpc, &f, None)
        else {
            panic!("inmpc spec")
        };
        assert_eq!((p.q, p.r), ([1.0, 2.0, 2.0, 0.001], [1.0; 4]));
    }

    #[test]
    fn errors_name_the_key_and_range() {
        let err =
            |text: &str, kind| ControllerSpec::from_config(kind, &file(text), None).unwrap_err().to_string();
        let e = err("[nmpc]\nhorizon = 0\n", ControllerKind::Nmpc);
        assert_eq!(e, "nmpc.horizon = 0: must be an integer in [1, 200]");
        let e = err("[nmpc]\nr = [0.1, 0.0, 0.1, 0.1]\n", ControllerKind::Nmpc);
        assert!(
            e.starts_with("nmpc.r[1] = 0: must be a finite number in (0, 1000000]")
                && e.contains("positive definite"),
            "{e}"
        );
        let e = err("[inmpc]\nq = [1.0, -2.0, 2.0, 0.0]\n", ControllerKind::Inmpc);
        assert!(e.starts_with("inmpc.q[1] = -2") && e.contains("semi-definite"), "{e}");
        let e = err("[nmpc]\nscheme = \"newton\"\n", ControllerKind::Nmpc);
        assert!(e.contains("unknown variant `newton`"), "{e}");
        let e = err("[nmpc]\ntime_budget_s = 0.0\n", ControllerKind::Nmpc);
        assert!(e.starts_with("nmpc.time_budget_s = 0"), "{e}");
        let e = err("[lqr]\nhorizon = 0\n", ControllerKind::Lqr);
        assert!(e.starts_with("lqr.horizon = 0"), "{e}");
        let e = err("[lqr]\nsaturat = true\n", ControllerKind::Lqr);
        assert!(e.contains("unknown field `saturat`"), "{e}");
        let e =
            ControllerSpec::from_config(ControllerKind::Nmpc, &file(""), Some(0)).unwrap_err().to_string();
        assert!(e.starts_with("nmpc.horizon = 0"), "{e}");
    }

    #[test]
    fn sections_are_read() {
        let f = file("[nmpc]\nhorizon = 7\nscheme = \"sqp\"\n[lqr]\nsaturate = true\nhorizon = 5\n");
        let spec = ControllerSpec::from_config(ControllerKind::Nmpc, &f, None).unwrap();
        assert_eq!(spec.label(), "nmpc-7");
        let spec = ControllerSpec::from_config(ControllerKind::Lqr, &f, None).unwrap();
        assert_eq!(spec.label(), "lqr-sat");
        assert_eq!(spec.build(Limits::default(), 0.05).unwrap().preview(), 5);
    }
}
