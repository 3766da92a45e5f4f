//! The controller lists of `obqac compare --controllers` and `obqac bound --warm-start`: one
//! grammar (`obqac`, `obqac-braking`, `nmpc[-N]`, `inmpc[-N]`, `lqr[-N]`, `lqr-sat[-N]`, `rl`) and
//! one way to turn an entry into a checked controller spec, so both commands accept the same names.

use std::str::FromStr;

use anyhow::{Context, bail};

use obqac_core::control::ControllerSpec;
use obqac_core::setup::ControllerKind;
use obqac_core::sim::Experiment;
use obqac_core::sim::run::RunSetup;

/// One entry of `--controllers`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerToken {
    /// As written (the row label).
    pub label: String,
    /// Controller kind.
    pub kind: ControllerKind,
    /// Horizon override.
    pub horizon: Option<usize>,
    /// LQR output clamped onto the limits.
    pub saturate: bool,
    /// OBQAC with the braking-aware law (`obqac-braking`), whatever `[obqac] law` says.
    pub braking: bool,
}

impl ControllerToken {
    /// The controller this entry names, from the experiment's configuration, with the entry's
    /// overrides applied; built once to check it (errors name the entry).
    pub fn spec(&self, exp: &Experiment, setup: &RunSetup<'_>) -> anyhow::Result<ControllerSpec> {
        let mut spec = exp
            .spec(Some(self.kind), self.horizon)
            .with_context(|| format!("controller `{}`", self.label))?;
        if let ControllerSpec::Lqr(c) = &mut spec {
            c.saturate |= self.saturate;
        }
        if let (ControllerSpec::Obqac(g), true) = (&mut spec, self.braking) {
            g.law = obqac_core::control::ObqacLaw::Braking;
        }
        spec.build(setup.limits, setup.ts).with_context(|| format!("controller `{}`", self.label))?;
        Ok(spec)
    }
}

impl FromStr for ControllerToken {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let label = s.trim().to_ascii_lowercase();
        let (base, horizon) = match label.rsplit_once('-') {
            Some((b, n)) if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() => {
                let n: usize = n.parse().map_err(|_| format!("`{s}`: horizon `{n}` is too large"))?;
                (b, Some(n))
            }
            _ => (label.as_str(), None),
        };
        let braking = base == "obqac-braking" && horizon.is_none();
        let (kind, saturate) = match base {
            "obqac" | "obqac-braking" if horizon.is_none() => (ControllerKind::Obqac, false),
            "nmpc" => (ControllerKind::Nmpc, false),
            "inmpc" => (ControllerKind::Inmpc, false),
            "lqr" => (ControllerKind::Lqr, false),
            "lqr-sat" => (ControllerKind::Lqr, true),
            "rl" if horizon.is_none() => (ControllerKind::Rl, false),
            "distilled" if horizon.is_none() => (ControllerKind::Distilled, false),
            _ => {
                return Err(format!(
                    "unknown controller `{s}` (expected obqac, obqac-braking, nmpc[-N], inmpc[-N], lqr[-N], lqr-sat[-N], rl or distilled)"
                ));
            }
        };
        Ok(Self { label: label.clone(), kind, horizon, saturate, braking })
    }
}

/// Every entry's label and spec, each built once so that set-up problems show before any run;
/// `flag` names the option in the error for an empty list.
pub fn specs(
    exp: &Experiment,
    tokens: &[ControllerToken],
    flag: &str,
) -> anyhow::Result<Vec<(String, ControllerSpec)>> {
    if tokens.is_empty() {
        bail!("{flag} is empty");
    }
    let setup = exp.run_setup();
    tokens.iter().map(|t| Ok((t.label.clone(), t.spec(exp, &setup)?))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_parse_kind_horizon_and_saturation() {
        let t: ControllerToken = "nmpc-20".parse().unwrap();
        assert_eq!((t.kind, t.horizon, t.saturate), (ControllerKind::Nmpc, Some(20), false));
        let t: ControllerToken = "LQR-sat".parse().unwrap();
        assert_eq!(
            (t.kind, t.horizon, t.saturate, t.label.as_str()),
            (ControllerKind::Lqr, None, true, "lqr-sat")
        );
        let t: ControllerToken = "lqr-sat-5".parse().unwrap();
        assert_eq!((t.horizon, t.saturate), (Some(5), true));
        let t: ControllerToken = "inmpc".parse().unwrap();
        assert_eq!((t.kind, t.horizon), (ControllerKind::Inmpc, None));
        assert!("obqac-3".parse::<ControllerToken>().is_err());
        assert!("mpc-3".parse::<ControllerToken>().unwrap_err().contains("unknown controller `mpc-3`"));
    }
}
