//! The distilled law (`controller.kind = "distilled"`): a small network fitted to the commands
//! of the whole-run optimum (`obqac bound`) by `obqac train distil`, run as a single-step law.
//!
//! The network reads body-frame features of the pose, the reference ahead and the applied
//! command ([`features`]) and gives, per axis `omega_z, v_x, v_y`, a fraction of the step's rate
//! box: the wish is `u_{k-1} + g y A Ts` with `y` in `[-1, 1]` and `g` = [`OUTPUT_GAIN`] (so the
//! fit reaches the box's edges). The wish is then clamped onto the admissible set (velocity box
//! intersected with the rate box): for box limits the clamp is the exact projection, so no
//! network output can break a limit. `v_z` is not learned (the paths keep z constant): it is the
//! discrete braking curve towards `z` of `P_{k+1}` plus the reference's feed-forward.
//! A step is one network pass over buffers allocated at construction: no allocation, no lock.

pub mod features;
pub mod policy;

use std::path::PathBuf;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::obqac_braking::discrete_braking_speed;
use super::{Controller, Limits, StepInput, StepOutput};
use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use crate::model::Control;
use policy::{DistilledPolicyError, DistilledPolicyFile, Network, Scratch};

/// The network's output 1 stands for this many times the step's rate box (the clamp then cuts
/// at the box), so a fit that never quite reaches 1 still commands the box's edge.
pub const OUTPUT_GAIN: f64 = 1.1;

/// Features at most (bounds the controller's buffer).
const MAX_FEATURES: usize = features::count(64);

/// `[distilled]` section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistilledConfig {
    /// Policy file (absent: the shipped policy compiled into the binaries).
    pub policy: Option<PathBuf>,
}

impl Validate for DistilledConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        match &self.policy {
            Some(p) if p.as_os_str().is_empty() => Err(DISTILLED_KEYS.broken("policy", "\"\"")),
            _ => Ok(()),
        }
    }
}

impl DistilledConfig {
    /// Loads the configured policy (or the shipped one).
    pub fn load(&self) -> Result<DistilledPolicy, DistilledPolicyError> {
        match &self.policy {
            Some(path) => DistilledPolicy::new(DistilledPolicyFile::load(path)?, &path.display().to_string()),
            None => DistilledPolicy::shipped(),
        }
    }
}

/// A loaded policy: the file's content and the network built from it.
#[derive(Clone)]
pub struct DistilledPolicy {
    /// Where it came from (for messages and reports).
    pub source: String,
    /// The file as parsed.
    pub file: DistilledPolicyFile,
    net: Arc<Network>,
}

impl std::fmt::Debug for DistilledPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DistilledPolicy")
            .field("source", &self.source)
            .field("training", &self.file.training)
            .finish_non_exhaustive()
    }
}

impl PartialEq for DistilledPolicy {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file
    }
}

impl DistilledPolicy {
    /// Builds the network of a parsed file; `source` names it.
    pub fn new(file: DistilledPolicyFile, source: &str) -> Result<Self, DistilledPolicyError> {
        if file.features.inputs() > MAX_FEATURES {
            return Err(DistilledPolicyError::Mismatch {
                file: source.into(),
                reason: format!(
                    "features.preview has {} offsets: this build feeds at most {} features",
                    file.features.preview.len(),
                    MAX_FEATURES
                ),
            });
        }
        let net = Arc::new(Network::new(&file));
        Ok(Self { source: source.into(), file, net })
    }

    /// The policy shipped in the repository (compiled in).
    pub fn shipped() -> Result<Self, DistilledPolicyError> {
        Self::new(
            DistilledPolicyFile::parse(policy::SHIPPED_TEXT, policy::SHIPPED_NAME)?,
            policy::SHIPPED_NAME,
        )
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }
}

/// The distilled controller.
pub struct Distilled {
    net: Arc<Network>,
    preview: Vec<usize>,
    limits: Limits,
    ts: f64,
    features: [f64; MAX_FEATURES],
    scratch: Scratch,
}

impl Distilled {
    /// A controller running `policy` at period `ts` within `limits`.
    pub fn new(policy: &DistilledPolicy, limits: Limits, ts: f64) -> Self {
        Self {
            net: policy.net.clone(),
            preview: policy.file.features.preview.clone(),
            limits,
            ts,
            features: [0.0; MAX_FEATURES],
            scratch: policy.net.scratch(),
        }
    }

    /// The command the network wishes for (before the clamp), or `None` on non-finite input.
    pub fn wish(&mut self, input: &StepInput<'_>) -> Option<Control> {
        let (q, u) = (&input.q, &input.u_prev);
        let ok = features::compute(
            q,
            input.reference,
            u,
            &self.limits,
            self.ts,
            &self.preview,
            &mut self.features,
        );
        if !ok {
            return None;
        }
        let y = self.net.eval(&self.features, &mut self.scratch);
        let du = |i: usize| self.limits.accel_max[i] * self.ts;
        let r = |j: usize| input.reference[j.min(input.reference.len() - 1)];
        let vz = discrete_braking_speed(r(1)[3] - q[3], self.limits.accel_max[3], self.ts)
            + (r(1)[3] - r(0)[3]) / self.ts;
        let wish = Control::new(
            u[0] + OUTPUT_GAIN * y[0] * du(0),
            u[1] + OUTPUT_GAIN * y[1] * du(1),
            u[2] + OUTPUT_GAIN * y[2] * du(2),
            vz,
        );
        wish.iter().all(|v| v.is_finite()).then_some(wish)
    }
}

impl Controller for Distilled {
    fn name(&self) -> String {
        "distilled".into()
    }

    fn preview(&self) -> usize {
        self.preview.last().copied().unwrap_or(1).max(1)
    }

    fn reset(&mut self) {}

    fn step(&mut self, input: &StepInput<'_>) -> StepOutput {
        let adm = self.limits.admissible(&input.u_prev, self.ts);
        match self.wish(input) {
            Some(wish) => {
                let u = adm.clamp(&wish);
                StepOutput { u, slack: wish - u, iterations: 0, fallback: false }
            }
            None => {
                // Brake within the rate limits; never propagate NaN.
                let u = adm.clamp(&Control::zeros());
                StepOutput { u, slack: -u, iterations: 0, fallback: true }
            }
        }
    }
}

/// The declared keys of `[distilled]`.
pub const DISTILLED_KEYS: Keys = Keys {
    section: "distilled",
    keys: &[key(
        "policy",
        None,
        Allowed::Rule("a non-empty path to an `obqac train distil` policy file"),
        Apply::Reload,
        "Distilled-law policy file (controller.kind = \"distilled\"); absent: the shipped policy core/policies/distilled.toml, compiled into the binaries; a relative path is taken from the working directory",
    )],
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::State;
    use crate::time::FrozenClock;

    fn input<'a>(q: State, reference: &'a [State], u_prev: Control) -> StepInput<'a> {
        StepInput { q, reference, u_prev, clock: &FrozenClock, deadline: None }
    }

    #[test]
    fn commands_stay_admissible() {
        let limits = Limits::default();
        let mut c = Distilled::new(&DistilledPolicy::shipped().unwrap(), limits, 0.05);
        let reference = vec![State::new(0.3, 1.0, -2.0, 0.29); c.preview() + 1];
        let mut q = State::new(1.0, 0.0, 0.0, 0.29);
        let mut u = Control::new(0.2, 0.0, 0.0, 0.0);
        for _ in 0..400 {
            let out = c.step(&input(q, &reference, u));
            assert!(limits.admissible(&u, 0.05).contains(&out.u, 1e-12), "{:?}", out.u);
            q = crate::model::step(&q, &out.u, 0.05);
            u = out.u;
        }
        assert!(
            crate::model::planar_distance(&q, &reference[0]) < 0.3,
            "it goes to a standing target: {q:?}"
        );
    }

    #[test]
    fn a_non_finite_pose_brakes() {
        let mut c = Distilled::new(&DistilledPolicy::shipped().unwrap(), Limits::default(), 0.05);
        let reference = [State::zeros(); 2];
        let u = Control::new(0.0, 0.4, -0.4, 0.0);
        let out = c.step(&input(State::new(0.0, f64::NAN, 0.0, 0.0), &reference, u));
        assert!(out.fallback && out.u.iter().all(|v| v.is_finite()));
        assert!(
            (out.u[1] - (0.4 - 0.25 * 0.05)).abs() < 1e-12 && (out.u[2] + 0.4 - 0.25 * 0.05).abs() < 1e-12
        );
    }

    #[test]
    fn the_config_names_the_policy_file() {
        let cfg = DistilledConfig { policy: Some("/nonexistent/policy.toml".into()) };
        let e = cfg.load().unwrap_err().to_string();
        assert!(e.starts_with("distilled policy /nonexistent/policy.toml: cannot be read"), "{e}");
        let e = DistilledConfig { policy: Some("".into()) }.validate().unwrap_err().to_string();
        assert!(e.contains("distilled.policy"), "{e}");
    }
}
