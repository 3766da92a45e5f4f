//! The trained RL policy: its text file (weights, scaling, the training settings that produced
//! it, a format version) and its forward pass, evaluated from fixed-size arrays so that a step
//! allocates nothing.
//!
//! The actor is the authors' `4 -> 100 -> 100 -> 100 -> 1` (ReLU, ReLU, ReLU, tanh, scaling).
//! Layer `i` maps `x` to `w_i x + b_i` with `w_i` stored row-major (`out x in`), as the trainer's
//! network library stores it.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// Width of every hidden layer.
pub const HIDDEN: usize = 100;
/// Observation size: `[e, v, e, integral of e]`.
pub const OBS: usize = 4;
/// The file's `format` value.
pub const FORMAT: &str = "obqac-rl-policy";
/// The format version this build reads and writes.
pub const VERSION: u32 = 1;
/// A policy file larger than this is refused before it is read whole.
pub const MAX_POLICY_BYTES: u64 = 4 << 20;

/// The shipped policy (`core/policies/rl-ddpg.toml`), compiled in: the default of `[rl] policy`,
/// so every binary finds it from any working directory and under the installed service.
pub const SHIPPED_TEXT: &str = include_str!("../../../policies/rl-ddpg.toml");
/// How the shipped policy is named in messages.
pub const SHIPPED_NAME: &str = "<shipped policy core/policies/rl-ddpg.toml>";

/// A policy file that cannot be used; every message names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    /// The file cannot be read.
    #[error("RL policy {file}: cannot be read: {reason}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// Not TOML, truncated, or fields missing or unknown.
    #[error("RL policy {file}: {reason}")]
    Syntax {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// Parsed, but not a policy this build can run.
    #[error("RL policy {file}: {reason}")]
    Mismatch {
        /// The file.
        file: String,
        /// What does not match.
        reason: String,
    },
}

/// How the network's inputs and output relate to SI values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scaling {
    /// Network input `i` = observation `i` times this (`[e (m), v (m/s), e (m), integral (m s)]`).
    pub observation: [f64; OBS],
    /// The acceleration that the actor's tanh output 1 stands for, m/s^2.
    pub action_max_mps2: f64,
    /// Which reference sample the error `e` is taken to (absent in older files: `"current"`).
    #[serde(default, skip_serializing_if = "ErrorTo::is_current")]
    pub error_to: ErrorTo,
}

/// The reference sample of the observed error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorTo {
    /// `q_k - P_k`: our first training set-up.
    #[default]
    Current,
    /// `q_k - P_{k+1}`: where the reference will be when the command has acted (the authors').
    Next,
}

impl ErrorTo {
    /// True for the default (so files that do not use the option keep their text).
    pub fn is_current(&self) -> bool {
        *self == ErrorTo::Current
    }

    /// Index of the sample in a reference window starting at `P_k`.
    pub fn index(self) -> usize {
        match self {
            ErrorTo::Current => 0,
            ErrorTo::Next => 1,
        }
    }
}

/// The settings that produced the policy (recorded so a policy can be reproduced and judged).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSettings {
    /// Algorithm (`"ddpg"`).
    pub algorithm: String,
    /// Seed of every random number of the run.
    pub seed: u64,
    /// Episodes trained.
    pub episodes: u64,
    /// Steps per episode.
    pub episode_steps: u64,
    /// Sampling period, s.
    pub ts: f64,
    /// Velocity box of the 1-D training plant, m/s.
    pub velocity_max_mps: f64,
    /// Initial error drawn uniformly in `[-start_error_max_m, start_error_max_m]`, m (unless
    /// `start_sigma_m` is set).
    pub start_error_max_m: f64,
    /// When positive: initial error drawn from a normal law of this standard deviation instead,
    /// m (the authors' starts near the path; absent in older files: 0, off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub start_sigma_m: f64,
    /// When positive: per episode a curvature drawn in `[0, curvature_max_per_m]`, and the
    /// reference velocity on the axis turns as a non-turning body sees a curve of that curvature,
    /// `v_r cos(|v_r| kappa t + phi)`, 1/m (absent in older files: 0, straight references).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub curvature_max_per_m: f64,
    /// Reference speed drawn uniformly in `[-ref_speed_max_mps, ref_speed_max_mps]`, m/s.
    pub ref_speed_max_mps: f64,
    /// Reward: `exp(-kd distance)`.
    pub kd: f64,
    /// Reward: `exp(-kc |action|)`.
    pub kc: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Target network smoothing.
    pub tau: f64,
    /// Minibatch size.
    pub minibatch: u64,
    /// Replay buffer length.
    pub buffer: u64,
    /// Actor learning rate (Adam).
    pub actor_lr: f64,
    /// Critic learning rate (Adam).
    pub critic_lr: f64,
    /// Ornstein-Uhlenbeck noise: mean attraction.
    pub ou_theta: f64,
    /// Ornstein-Uhlenbeck noise: standard deviation.
    pub ou_sigma: f64,
    /// One minibatch update every this many environment steps.
    pub learn_every_steps: u64,
    /// Why training stopped (the stopping rule and what met it).
    pub stopped: String,
    /// Success rate of the last greedy evaluation (episodes ending within 0.05 m).
    pub final_success_rate: f64,
}

/// True for an option left at 0 (so files that do not use it keep their text).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The actor's weights as they appear in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorWeights {
    /// Hidden layer widths.
    pub hidden: [usize; 3],
    /// `100 x 4`, row-major.
    pub w1: Vec<f32>,
    /// 100.
    pub b1: Vec<f32>,
    /// `100 x 100`.
    pub w2: Vec<f32>,
    /// 100.
    pub b2: Vec<f32>,
    /// `100 x 100`.
    pub w3: Vec<f32>,
    /// 100.
    pub b3: Vec<f32>,
    /// `1 x 100`.
    pub w4: Vec<f32>,
    /// 1.
    pub b4: Vec<f32>,
}

/// The whole policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Input and output scaling.
    pub scaling: Scaling,
    /// What produced it.
    pub training: TrainingSettings,
    /// The weights.
    pub actor: ActorWeights,
}

impl PolicyFile {
    /// Parses and checks a policy file's text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, PolicyError> {
        let syntax = |reason: String| PolicyError::Syntax { file: file.into(), reason };
        let head: toml::Table =
            text.parse().map_err(|e: toml::de::Error| syntax(crate::config::shorten(&e.to_string())))?;
        let mismatch = |reason: String| PolicyError::Mismatch { file: file.into(), reason };
        match head.get("format").and_then(|v| v.as_str()) {
            Some(FORMAT) => {}
            other => return Err(mismatch(format!("format = {other:?}, expected \"{FORMAT}\""))),
        }
        match head.get("version").and_then(|v| v.as_integer()) {
            Some(v) if v == i64::from(VERSION) => {}
            other => {
                return Err(mismatch(format!("version = {other:?}: this build reads version {VERSION}")));
            }
        }
        let p: PolicyFile = toml::Value::Table(head)
            .try_into()
            .map_err(|e: toml::de::Error| syntax(crate::config::shorten(&e.to_string())))?;
        p.check().map_err(mismatch)?;
        Ok(p)
    }

    /// Reads and parses the file at `path` (at most [`MAX_POLICY_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        use std::io::Read;
        let file = path.display().to_string();
        let read = |e: std::io::Error| PolicyError::Read { file: file.clone(), reason: e.to_string() };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(read)?
            .take(MAX_POLICY_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(read)?;
        if text.len() as u64 > MAX_POLICY_BYTES {
            return Err(PolicyError::Read {
                file,
                reason: format!("larger than {MAX_POLICY_BYTES} bytes: not a policy file"),
            });
        }
        Self::parse(&text, &file)
    }

    /// Shapes, finiteness and ranges.
    fn check(&self) -> Result<(), String> {
        let a = &self.actor;
        if a.hidden != [HIDDEN; 3] {
            return Err(format!(
                "actor.hidden = {:?}: this build evaluates {OBS}-{HIDDEN}-{HIDDEN}-{HIDDEN}-1 actors only",
                a.hidden
            ));
        }
        let shapes: [(&str, &Vec<f32>, usize); 8] = [
            ("w1", &a.w1, HIDDEN * OBS),
            ("b1", &a.b1, HIDDEN),
            ("w2", &a.w2, HIDDEN * HIDDEN),
            ("b2", &a.b2, HIDDEN),
            ("w3", &a.w3, HIDDEN * HIDDEN),
            ("b3", &a.b3, HIDDEN),
            ("w4", &a.w4, HIDDEN),
            ("b4", &a.b4, 1),
        ];
        for (name, v, n) in shapes {
            if v.len() != n {
                return Err(format!("actor.{name} has {} numbers, expected {n}", v.len()));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(format!("actor.{name}[{i}] is not finite"));
            }
        }
        let s = &self.scaling;
        if let Some(i) = s.observation.iter().position(|x| !(x.is_finite() && *x > 0.0 && *x <= 1e6)) {
            return Err(format!("scaling.observation[{i}] = {}: must be in (0, 1e6]", s.observation[i]));
        }
        if !(s.action_max_mps2.is_finite() && s.action_max_mps2 > 0.0 && s.action_max_mps2 <= 100.0) {
            return Err(format!("scaling.action_max_mps2 = {}: must be in (0, 100]", s.action_max_mps2));
        }
        Ok(())
    }

    /// The file's text: the settings as TOML, then the weights (each `f32` in its shortest
    /// round-trip form, so parsing the text gives the same weights).
    pub fn to_text(&self) -> String {
        #[derive(Serialize)]
        struct Head<'a> {
            format: &'a str,
            version: u32,
            scaling: &'a Scaling,
            training: &'a TrainingSettings,
        }
        let head = Head {
            format: &self.format,
            version: self.version,
            scaling: &self.scaling,
            training: &self.training,
        };
        let mut out = String::from(
            "# obqac RL policy: the DDPG actor trained by `obqac train rl` (see README, \"The RL baseline\").\n",
        );
        out += &toml::to_string(&head).expect("plain values serialise");
        let a = &self.actor;
        let _ = write!(out, "\n[actor]\nhidden = [{}, {}, {}]\n", a.hidden[0], a.hidden[1], a.hidden[2]);
        for (name, v) in [
            ("w1", &a.w1),
            ("b1", &a.b1),
            ("w2", &a.w2),
            ("b2", &a.b2),
            ("w3", &a.w3),
            ("b3", &a.b3),
            ("w4", &a.w4),
            ("b4", &a.b4),
        ] {
            let _ = write!(out, "{name} = [");
            for (i, x) in v.iter().enumerate() {
                let sep = if i == 0 {
                    ""
                } else if i % 10 == 0 {
                    ",\n  "
                } else {
                    ", "
                };
                let _ = write!(out, "{sep}{x:?}");
            }
            out += "]\n";
        }
        out
    }
}

/// Floats per vector chunk: one AVX register, two NEON or SSE registers.
const LANES: usize = 8;
/// Chunks per padded hidden layer: `HIDDEN` rounded up to whole chunks (104 outputs, the last
/// four always zero).
const CHUNKS: usize = HIDDEN.div_ceil(LANES);
/// The chunks of a layer are computed in two groups (7 + 6): a group's accumulators for both
/// inputs (2 x 7 registers of 8 floats) stay in vector registers while the layer's inputs
/// stream past, and 14 independent sums keep the adders busy instead of waiting on one sum.
const GROUP_A: usize = 7;
const GROUP_B: usize = CHUNKS - GROUP_A;

/// A hidden layer's outputs (or a padded bias), in chunks.
type Chunked = [[f32; LANES]; CHUNKS];
/// A hidden layer's weights, transposed (`in x out`): row `i` holds input `i`'s weight into
/// every output, padded with zeros.
type Transposed<const IN: usize> = [Chunked; IN];
/// Inputs of the second and third layers: the previous layer's padded outputs.
const PADDED: usize = CHUNKS * LANES;

/// The actor ready to evaluate: fixed-size arrays, hidden layers stored transposed and padded
/// ([`Transposed`]) so each group of outputs is a register-resident sum of scaled weight rows
/// that the compiler vectorises.
#[derive(Clone, PartialEq)]
pub struct Actor {
    w1t: Transposed<OBS>,
    b1: Chunked,
    w2t: Transposed<PADDED>,
    b2: Chunked,
    w3t: Transposed<PADDED>,
    b3: Chunked,
    w4: [f32; HIDDEN],
    b4: f32,
    scale: [f32; OBS],
    action_max: f64,
}

impl Actor {
    /// Copies checked weights into place (once, at load).
    pub fn new(a: &ActorWeights, scaling: &Scaling) -> Box<Self> {
        let zero = [[0.0; LANES]; CHUNKS];
        let mut m = Box::new(Self {
            w1t: [zero; OBS],
            b1: zero,
            w2t: [zero; PADDED],
            b2: zero,
            w3t: [zero; PADDED],
            b3: zero,
            w4: [0.0; HIDDEN],
            b4: a.b4[0],
            scale: scaling.observation.map(|s| s as f32),
            action_max: scaling.action_max_mps2,
        });
        for o in 0..HIDDEN {
            let (c, l) = (o / LANES, o % LANES);
            for i in 0..OBS {
                m.w1t[i][c][l] = a.w1[o * OBS + i];
            }
            for i in 0..HIDDEN {
                m.w2t[i][c][l] = a.w2[o * HIDDEN + i];
                m.w3t[i][c][l] = a.w3[o * HIDDEN + i];
            }
            m.b1[c][l] = a.b1[o];
            m.b2[c][l] = a.b2[o];
            m.b3[c][l] = a.b3[o];
        }
        m.w4.copy_from_slice(&a.w4);
        m
    }

    /// The accelerations (m/s^2) for two observations at once (the body x and y axes share one
    /// agent, so each weight is loaded once for both).
    pub fn act2(&self, obs: [[f64; OBS]; 2]) -> [f64; 2] {
        // The widest vector unit this CPU has (AVX2 where present, detected once; the plain build
        // targets baseline x86-64), without `unsafe` here: pulp compiles `Forward::with_simd`,
        // inlined whole, once per instruction set. The arithmetic is the same everywhere (products
        // and sums rounded separately, in the same order), so every CPU gives the same actions
        // and training is reproducible across machines.
        pulp::Arch::new().dispatch(Forward { actor: self, obs })
    }

    /// The acceleration for one observation.
    pub fn act(&self, obs: [f64; OBS]) -> f64 {
        self.act2([obs, obs])[0]
    }
}

/// One forward pass of both observations, as a [`pulp::WithSimd`] operation: everything below
/// `with_simd` is `#[inline(always)]`, so it is compiled inside pulp's target-feature function.
/// (A closure is not: it stays a call compiled for the baseline instruction set.)
struct Forward<'a> {
    actor: &'a Actor,
    obs: [[f64; OBS]; 2],
}

impl pulp::WithSimd for Forward<'_> {
    type Output = [f64; 2];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> [f64; 2] {
        let m = self.actor;
        let x: [[f32; OBS]; 2] = self.obs.map(|o| core::array::from_fn(|i| o[i] as f32 * m.scale[i]));
        let h1 = layer(&m.w1t, &m.b1, [&x[0], &x[1]]);
        let h2 = layer(&m.w2t, &m.b2, [h1[0].as_flattened(), h1[1].as_flattened()]);
        let h3 = layer(&m.w3t, &m.b3, [h2[0].as_flattened(), h2[1].as_flattened()]);
        h3.map(|h| {
            // the trainer's order: one running sum from -0.0, as `Iterator::sum` does
            let mut z = -0.0f32;
            for (a, b) in h.as_flattened().iter().zip(&m.w4) {
                z += a * b;
            }
            f64::from((m.b4 + z).tanh()) * m.action_max
        })
    }
}

/// `relu(W x + b)` for two inputs, with `W` given transposed; zero inputs (half of a ReLU
/// layer's, and the padding) are skipped.
#[inline(always)]
fn layer<const IN: usize>(wt: &Transposed<IN>, b: &Chunked, x: [&[f32]; 2]) -> [Chunked; 2] {
    let mut y = [*b; 2];
    group::<IN, 0, GROUP_A>(wt, x, &mut y);
    group::<IN, GROUP_A, GROUP_B>(wt, x, &mut y);
    for v in y.as_flattened_mut().as_flattened_mut() {
        *v = v.max(0.0);
    }
    y
}

/// Chunks `FIRST..FIRST + G` of a layer's outputs: `y += sum_i x_i W^T_i`, in input order.
#[inline(always)]
fn group<const IN: usize, const FIRST: usize, const G: usize>(
    wt: &Transposed<IN>,
    x: [&[f32]; 2],
    y: &mut [Chunked; 2],
) {
    let mut acc: [[[f32; LANES]; G]; 2] = [0, 1].map(|k| core::array::from_fn(|g| y[k][FIRST + g]));
    for (row, (&a0, &a1)) in wt.iter().zip(x[0].iter().zip(x[1])) {
        if a0 == 0.0 && a1 == 0.0 {
            continue;
        }
        for g in 0..G {
            let w = &row[FIRST + g];
            for l in 0..LANES {
                acc[0][g][l] += a0 * w[l];
                acc[1][g][l] += a1 * w[l];
            }
        }
    }
    for (out, acc) in y.iter_mut().zip(acc) {
        out[FIRST..FIRST + G].copy_from_slice(&acc);
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> PolicyFile {
        PolicyFile::parse(SHIPPED_TEXT, SHIPPED_NAME).unwrap()
    }

    #[test]
    fn the_text_round_trips() {
        let p = shipped();
        let again = PolicyFile::parse(&p.to_text(), "again").unwrap();
        assert_eq!(again, p);
        assert_eq!(again.to_text(), p.to_text());
    }

    #[test]
    fn bad_files_are_named_with_the_problem() {
        let text = shipped().to_text();
        let err = |t: &str| PolicyFile::parse(t, "p.toml").unwrap_err().to_string();
        let e = err(&text[..text.len() - 200]);
        assert!(e.starts_with("RL policy p.toml: "), "{e}");
        let e = err(&text.replacen("format = \"obqac-rl-policy\"", "format = \"other\"", 1));
        assert!(e.contains("format = Some(\"other\")"), "{e}");
        let e = err(&text.replacen("hidden = [100, 100, 100]", "hidden = [64, 64, 64]", 1));
        assert!(e.contains("4-100-100-100-1 actors only"), "{e}");
        let e = err(&text.replacen("b4 = [", "b4 = [1.0, ", 1));
        assert!(e.contains("actor.b4 has 2 numbers, expected 1"), "{e}");
        let e = err(&text.replacen("action_max_mps2 = ", "action_max_mps2 = -", 1));
        assert!(e.contains("scaling.action_max_mps2"), "{e}");
        let e = err(&text.replacen("seed = ", "seedx = ", 1));
        assert!(e.contains("seedx"), "{e}");
        let e = PolicyFile::load(Path::new("/nonexistent/p.toml")).unwrap_err().to_string();
        assert!(e.starts_with("RL policy /nonexistent/p.toml: cannot be read"), "{e}");
    }

    /// The actor in the trainer's layout (`out x in`, row-major), one product and one sum at a
    /// time in input order: the arithmetic the shipped policy was trained with.
    fn plain(a: &ActorWeights, scaling: &Scaling, obs: [f64; OBS]) -> f64 {
        fn dense(w: &[f32], b: &[f32], x: &[f32], relu: bool) -> Vec<f32> {
            let n = x.len();
            b.iter()
                .enumerate()
                .map(|(o, &b)| {
                    let mut acc = b;
                    for (i, &xi) in x.iter().enumerate().filter(|&(_, &xi)| xi != 0.0) {
                        acc += xi * w[o * n + i];
                    }
                    if relu { acc.max(0.0) } else { acc }
                })
                .collect()
        }
        let x: Vec<f32> = (0..OBS).map(|i| obs[i] as f32 * scaling.observation[i] as f32).collect();
        let h = dense(&a.w1, &a.b1, &x, true);
        let h = dense(&a.w2, &a.b2, &h, true);
        let h = dense(&a.w3, &a.b3, &h, true);
        let z = a.b4[0] + h.iter().zip(&a.w4).map(|(a, b)| a * b).sum::<f32>();
        f64::from(z.tanh()) * scaling.action_max_mps2
    }

    #[test]
    fn the_vectorised_pass_equals_the_plain_one_bit_for_bit() {
        let p = shipped();
        let a = Actor::new(&p.actor, &p.scaling);
        let mut seed = 0x9e37_79b9_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            f64::from(seed) / f64::from(u32::MAX) * 4.0 - 2.0
        };
        for _ in 0..500 {
            let (e, v, i) = (next(), next() * 0.2, next() * 0.5);
            let o = [e, v, e, i];
            assert_eq!(a.act(o).to_bits(), plain(&p.actor, &p.scaling, o).to_bits(), "{o:?}");
        }
    }

    #[test]
    fn both_lanes_equal_single_evaluations() {
        let p = shipped();
        let a = Actor::new(&p.actor, &p.scaling);
        let (o1, o2) = ([0.4, 0.1, 0.4, 0.02], [-1.0, -0.3, -1.0, -0.2]);
        let both = a.act2([o1, o2]);
        assert_eq!(both, [a.act(o1), a.act(o2)]);
        assert!(both.iter().all(|v| v.abs() <= p.scaling.action_max_mps2));
    }
}
