//! The paper's RL baseline (section IV-A; the authors' `call_RL1dim`): one 1-D DDPG actor used
//! twice, for the body x and y axes; yaw rate and vz are held at 0.
//!
//! Per axis the observation is `[e, v, e, integral of e]` (the error twice, as the authors feed
//! it), with `e` the body-frame component of `q - P_k` and `v` the previous command on that axis;
//! the action is an acceleration `a`, applied as `v + a Ts`. The command is then clamped onto the
//! admissible set (velocity box and rate box), so the agent never breaks a limit. The actor is
//! trained by `obqac train rl` (the `obqac` tool) and loaded from a policy file ([`policy`]).

pub mod policy;

use std::path::PathBuf;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{Controller, Limits, StepInput, StepOutput};
use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use crate::model::{Control, THETA};
use policy::{Actor, PolicyError, PolicyFile};

/// `[rl]` section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlConfig {
    /// Policy file (absent: the shipped policy compiled into the binaries).
    pub policy: Option<PathBuf>,
}

impl Validate for RlConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        match &self.policy {
            Some(p) if p.as_os_str().is_empty() => Err(RL_KEYS.broken("policy", "\"\"")),
            _ => Ok(()),
        }
    }
}

impl RlConfig {
    /// Loads the configured policy (or the shipped one).
    pub fn load(&self) -> Result<RlPolicy, PolicyError> {
        match &self.policy {
            Some(path) => RlPolicy::new(PolicyFile::load(path)?, &path.display().to_string()),
            None => RlPolicy::shipped(),
        }
    }
}

/// A loaded policy: the file's content and the actor built from it.
#[derive(Clone)]
pub struct RlPolicy {
    /// Where it came from (for messages and reports).
    pub source: String,
    /// The file as parsed.
    pub file: PolicyFile,
    actor: Arc<Actor>,
}

impl std::fmt::Debug for RlPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RlPolicy")
            .field("source", &self.source)
            .field("training", &self.file.training)
            .finish_non_exhaustive()
    }
}

impl PartialEq for RlPolicy {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file
    }
}

impl RlPolicy {
    /// Builds the actor of a parsed file; `source` names it.
    pub fn new(file: PolicyFile, source: &str) -> Result<Self, PolicyError> {
        let actor = Arc::from(Actor::new(&file.actor, &file.scaling));
        Ok(Self { source: source.into(), file, actor })
    }

    /// The policy shipped in the repository (compiled in).
    pub fn shipped() -> Result<Self, PolicyError> {
        Self::new(PolicyFile::parse(policy::SHIPPED_TEXT, policy::SHIPPED_NAME)?, policy::SHIPPED_NAME)
    }

    /// The actor.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }
}

/// The RL controller.
pub struct Rl {
    actor: Arc<Actor>,
    limits: Limits,
    ts: f64,
    /// The reference sample the error is taken to (the policy file's `error_to`).
    target: usize,
    /// Integrals of the body x and y errors, m s.
    integral: [f64; 2],
}

impl Rl {
    /// A controller running `policy` at period `ts` within `limits`.
    pub fn new(policy: &RlPolicy, limits: Limits, ts: f64) -> Self {
        let target = policy.file.scaling.error_to.index();
        Self { actor: policy.actor.clone(), limits, ts, target, integral: [0.0; 2] }
    }
}

impl Controller for Rl {
    fn name(&self) -> String {
        "rl".into()
    }

    fn preview(&self) -> usize {
        1
    }

    fn reset(&mut self) {
        self.integral = [0.0; 2];
    }

    fn step(&mut self, input: &StepInput<'_>) -> StepOutput {
        let (q, r) = (&input.q, &input.reference[self.target.min(input.reference.len() - 1)]);
        let adm = self.limits.admissible(&input.u_prev, self.ts);
        let (dx, dy) = (q[1] - r[1], q[2] - r[2]);
        let (s, c) = q[THETA].sin_cos();
        // Body forward and left components of the position error.
        let e = [dx * c + dy * s, -dx * s + dy * c];
        if !(e.iter().all(|v| v.is_finite()) && input.u_prev.iter().all(|v| v.is_finite())) {
            // Brake within the rate limits; never propagate NaN.
            self.reset();
            let u = adm.clamp(&Control::zeros());
            return StepOutput { u, slack: -u, iterations: 0, fallback: true };
        }
        for (i, e) in e.iter().enumerate() {
            self.integral[i] += e * self.ts;
        }
        let v = [input.u_prev[1], input.u_prev[2]];
        let obs = |i: usize| [e[i], v[i], e[i], self.integral[i]];
        let a = self.actor.act2([obs(0), obs(1)]);
        let wish = Control::new(0.0, v[0] + a[0] * self.ts, v[1] + a[1] * self.ts, 0.0);
        let u = adm.clamp(&wish);
        StepOutput { u, slack: wish - u, iterations: 0, fallback: false }
    }
}

/// The declared keys of `[rl]`.
pub const RL_KEYS: Keys = Keys {
    section: "rl",
    keys: &[key(
        "policy",
        None,
        Allowed::Rule("a non-empty path to an `obqac train rl` policy file"),
        Apply::Reload,
        "RL policy file (controller.kind = \"rl\"); absent: the shipped policy core/policies/rl-ddpg.toml, compiled into the binaries; a relative path is taken from the working directory",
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
    fn commands_stay_admissible_and_never_turn() {
        let limits = Limits::default();
        let mut rl = Rl::new(&RlPolicy::shipped().unwrap(), limits, 0.05);
        let reference = [State::new(0.3, 1.0, -2.0, 0.29); 2];
        let mut q = State::new(1.0, 0.0, 0.0, 0.29);
        let mut u = Control::new(0.2, 0.0, 0.0, 0.0);
        for _ in 0..200 {
            let out = rl.step(&input(q, &reference, u));
            assert!(limits.admissible(&u, 0.05).contains(&out.u, 1e-12), "{:?}", out.u);
            assert!(out.u[0].abs() <= u[0].abs() && out.u[3] == 0.0);
            q = crate::model::step(&q, &out.u, 0.05);
            u = out.u;
        }
    }

    #[test]
    fn the_policy_file_chooses_the_reference_sample_of_the_error() {
        let current = RlPolicy::shipped().unwrap();
        let mut file = current.file.clone();
        file.scaling.error_to = policy::ErrorTo::Next;
        let next = RlPolicy::new(file, "next").unwrap();
        let q = State::new(0.0, 0.0, 0.0, 0.29);
        let (p0, p1) = (State::new(0.0, 0.3, 0.1, 0.29), State::new(0.0, 0.32, 0.12, 0.29));
        let u = Control::zeros();
        let step = |p: &RlPolicy, reference: &[State]| {
            Rl::new(p, Limits::default(), 0.05).step(&input(q, reference, u)).u
        };
        assert_eq!(step(&next, &[p0, p1]), step(&current, &[p1, p1]));
        assert_ne!(step(&next, &[p0, p1]), step(&current, &[p0, p1]));
        let text = next.file.to_text();
        assert!(text.contains("error_to = \"next\""), "recorded in the file");
        assert!(!current.file.to_text().contains("error_to"), "older files keep their text");
    }

    #[test]
    fn a_non_finite_pose_brakes() {
        let mut rl = Rl::new(&RlPolicy::shipped().unwrap(), Limits::default(), 0.05);
        let reference = [State::zeros(); 2];
        let u = Control::new(0.0, 0.4, -0.4, 0.0);
        let out = rl.step(&input(State::new(0.0, f64::NAN, 0.0, 0.0), &reference, u));
        assert!(out.fallback && out.u.iter().all(|v| v.is_finite()));
        assert!(
            (out.u[1] - (0.4 - 0.25 * 0.05)).abs() < 1e-12 && (out.u[2] + 0.4 - 0.25 * 0.05).abs() < 1e-12
        );
    }

    #[test]
    fn the_config_names_the_policy_file() {
        let cfg = RlConfig { policy: Some("/nonexistent/policy.toml".into()) };
        let e = cfg.load().unwrap_err().to_string();
        assert!(e.starts_with("RL policy /nonexistent/policy.toml: cannot be read"), "{e}");
        assert!(
            RlConfig { policy: Some("".into()) }.validate().unwrap_err().to_string().contains("rl.policy")
        );
    }
}
