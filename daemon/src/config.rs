//! The controller-side sections of the stack's configuration file: `[controller]`, `[limits]`,
//! `[obqac]` (and the baselines' sections, in their modules), with their validation.

use nalgebra::Matrix4;
use obqac_ipc::config::{ConfigError, ConfigFile, Validate, check_positive, check_range};
use serde::{Deserialize, Serialize};

use crate::control::obqac::SolverChoice;
use crate::control::{Limits, ObqacGains};
use crate::path::{HeadingMode, PathConfig};

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's controller.
    #[default]
    Obqac,
    /// Nonlinear MPC.
    Nmpc,
    /// Nonlinear MPC with integral action.
    Inmpc,
    /// LTV LQR.
    Lqr,
}

impl ControllerKind {
    /// Config and command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Obqac => "obqac",
            Self::Nmpc => "nmpc",
            Self::Inmpc => "inmpc",
            Self::Lqr => "lqr",
        }
    }
}

/// `[controller]`: which controller, at which period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Controller kind.
    pub kind: ControllerKind,
    /// Sampling period `Ts`, s.
    pub period_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self { kind: ControllerKind::Obqac, period_s: 0.05 }
    }
}

impl Validate for ControllerConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("controller.period_s", self.period_s, 0.001, 1.0)
    }
}

/// `[limits]`: the velocity box and the acceleration limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// `|omega_z|, |v_x|, |v_y|, |v_z|` maxima (rad/s, m/s).
    pub velocity_max: [f64; 4],
    /// Acceleration maxima (rad/s^2, m/s^2).
    pub accel_max: [f64; 4],
}

impl Default for LimitsConfig {
    fn default() -> Self {
        let l = Limits::default();
        Self { velocity_max: l.velocity_max, accel_max: l.accel_max }
    }
}

impl Validate for LimitsConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        const AXES: [&str; 4] = ["omega_z", "v_x", "v_y", "v_z"];
        for i in 0..4 {
            check_positive(&format!("limits.velocity_max[{i}] ({})", AXES[i]), self.velocity_max[i], 10.0)?;
            check_positive(&format!("limits.accel_max[{i}] ({})", AXES[i]), self.accel_max[i], 100.0)?;
        }
        Ok(())
    }
}

impl LimitsConfig {
    /// The limits as the controllers use them.
    pub fn limits(&self) -> Limits {
        Limits { velocity_max: self.velocity_max, accel_max: self.accel_max }
    }
}

/// `[obqac]`: gains of the OBQAC law. Defaults are the authors'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObqacConfig {
    /// Error gain `k`, in [0, 1): `delta_e = 1 - k` of the error is corrected per step.
    pub k: f64,
    /// First integrator gain.
    pub k1: f64,
    /// Second integrator gain.
    pub k2: f64,
    /// First integrator forgetting factor, in [0, 1].
    pub l1: f64,
    /// Second integrator forgetting factor, in [0, 1].
    pub l2: f64,
    /// Diagonal of the QP weight `W` (ignored when `w` is given).
    pub w_diag: [f64; 4],
    /// Full 4x4 QP weight, row-major; must be symmetric positive definite.
    pub w: Option<[[f64; 4]; 4]>,
    /// QP solver: "auto" (closed form for diagonal W), "clamp" or "clarabel".
    pub solver: SolverChoice,
}

impl Default for ObqacConfig {
    fn default() -> Self {
        let g = ObqacGains::default();
        Self {
            k: g.k,
            k1: g.k1,
            k2: g.k2,
            l1: g.l1,
            l2: g.l2,
            w_diag: [1.0; 4],
            w: None,
            solver: SolverChoice::Auto,
        }
    }
}

impl ObqacConfig {
    /// The weight matrix this section describes.
    pub fn weight(&self) -> Matrix4<f64> {
        match self.w {
            Some(rows) => Matrix4::from_fn(|i, j| rows[i][j]),
            None => Matrix4::from_diagonal(&self.w_diag.into()),
        }
    }

    /// The gains.
    pub fn gains(&self) -> ObqacGains {
        ObqacGains {
            k: self.k,
            k1: self.k1,
            k2: self.k2,
            l1: self.l1,
            l2: self.l2,
            w: self.weight(),
            solver: self.solver,
        }
    }
}

impl Validate for ObqacConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("obqac.k", self.k, 0.0, 0.999_999)?;
        check_range("obqac.k1", self.k1, 0.0, 100.0)?;
        check_range("obqac.k2", self.k2, 0.0, 100.0)?;
        check_range("obqac.l1", self.l1, 0.0, 1.0)?;
        check_range("obqac.l2", self.l2, 0.0, 1.0)?;
        for (i, w) in self.w_diag.iter().enumerate() {
            check_positive(&format!("obqac.w_diag[{i}]"), *w, 1e6)?;
        }
        let w = self.weight();
        if let Err(e) = crate::control::qp::check_spd(&w) {
            let shown = format!("{:?}", self.w.unwrap_or_default());
            return Err(ConfigError::invalid(
                "obqac.w",
                shown,
                format!("must be symmetric positive definite: {e}"),
            ));
        }
        if self.solver == SolverChoice::Clamp && !crate::control::qp::is_diagonal(&w) {
            return Err(ConfigError::invalid(
                "obqac.solver",
                "\"clamp\"",
                "the closed form needs a diagonal W; use \"auto\" or \"clarabel\"",
            ));
        }
        Ok(())
    }
}

/// Cross-section check: the reference must be slower than the robot may go, or the robot can
/// never catch up (the paper's assumption `|V| < |𝒱|`).
pub fn check_speed_feasible(path: &PathConfig, limits: &LimitsConfig) -> Result<(), ConfigError> {
    let vmax = match path.heading {
        HeadingMode::Tangent => limits.velocity_max[1],
        _ => limits.velocity_max[1].min(limits.velocity_max[2]),
    };
    if path.speed_mps < vmax {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            "path.speed_mps",
            path.speed_mps,
            format!(
                "must be below the velocity limit {vmax} m/s (limits.velocity_max) so the robot can catch up"
            ),
        ))
    }
}

/// The controller-side sections of one configuration, validated together.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSetup {
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[path]`.
    pub path: PathConfig,
    /// `[limits]`.
    pub limits: LimitsConfig,
    /// `[obqac]`.
    pub obqac: ObqacConfig,
}

impl ControlSetup {
    /// Reads and validates the sections from a configuration file.
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let setup = Self {
            controller: file.section("controller")?,
            path: file.section("path")?,
            limits: file.section("limits")?,
            obqac: file.section("obqac")?,
        };
        check_speed_feasible(&setup.path, &setup.limits)?;
        Ok(setup)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ControlSetup, ConfigError> {
        ControlSetup::from_file(&ConfigFile::parse(text, "t.toml").unwrap())
    }

    #[test]
    fn defaults_are_the_authors() {
        let s = parse("").unwrap();
        assert_eq!(s.obqac.k, 0.9802);
        assert_eq!(s.obqac.weight(), Matrix4::identity());
        assert_eq!(s.controller.period_s, 0.05);
    }

    #[test]
    fn errors_name_the_key_and_range() {
        let e = parse("[controller]\nperiod_s = 0.0\n").unwrap_err().to_string();
        assert_eq!(e, "controller.period_s = 0: must be a finite number in [0.001, 1]");
        let e = parse("[limits]\nvelocity_max = [1.0, -0.5, 0.5, 0.5]\n").unwrap_err().to_string();
        assert!(e.starts_with("limits.velocity_max[1] (v_x) = -0.5"), "{e}");
        let e = parse("[path]\nspeed_mps = 0.6\n").unwrap_err().to_string();
        assert!(e.starts_with("path.speed_mps = 0.6: must be below"), "{e}");
        let e = parse("[obqac]\nk = nan\n").unwrap_err().to_string();
        assert!(e.starts_with("obqac.k = NaN"), "{e}");
    }

    #[test]
    fn non_spd_weight_is_rejected() {
        let e = parse("[obqac]\nw = [[1,2,0,0],[2,1,0,0],[0,0,1,0],[0,0,0,1]]\n").unwrap_err().to_string();
        assert!(e.starts_with("obqac.w = ") && e.contains("positive definite"), "{e}");
        let e = parse("[obqac]\nw = [[1,0.5,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n").unwrap_err().to_string();
        assert!(e.contains("not symmetric"), "{e}");
        let e = parse("[obqac]\nsolver = \"clamp\"\nw = [[2,0.5,0,0],[0.5,1,0,0],[0,0,1,0],[0,0,0,1]]\n")
            .unwrap_err();
        assert!(e.to_string().starts_with("obqac.solver"), "{e}");
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let e = parse("[obqac]\nkk = 1.0\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `kk`"), "{e}");
    }
}
