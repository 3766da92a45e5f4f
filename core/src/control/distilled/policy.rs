//! The distilled law's policy file and its network: a small multilayer perceptron (ReLU hidden
//! layers, tanh output) fitted by `obqac train distil` to the whole-run optimum's commands.
//!
//! The file holds the feature layout (the preview offsets), the input normalisation, the
//! settings and figures of the training that produced it, and the weights. Layer `i` maps `x` to
//! `w_i x + b_i`, `w_i` row-major (`out x in`), as the trainer's network library stores it. The
//! network is evaluated from buffers sized at load, so a step allocates nothing.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::features;

/// The file's `format` value.
pub const FORMAT: &str = "obqac-distilled-policy";
/// The format version this build reads and writes.
pub const VERSION: u32 = 1;
/// Network outputs: the rate fractions of `(omega_z, v_x, v_y)`.
pub const OUTPUTS: usize = 3;
/// A policy file larger than this is refused before it is read whole.
pub const MAX_POLICY_BYTES: u64 = 8 << 20;
/// Hidden layers at most, and their width at most (bounds the step time).
pub const MAX_LAYERS: usize = 4;
/// Widest hidden layer accepted.
pub const MAX_WIDTH: usize = 256;
/// The furthest preview offset accepted, steps.
pub const MAX_PREVIEW: usize = 400;

/// The shipped policy (`core/policies/distilled.toml`), compiled in: the default of
/// `[distilled] policy`, found from any working directory and under the installed service.
pub const SHIPPED_TEXT: &str = include_str!("../../../policies/distilled.toml");
/// How the shipped policy is named in messages.
pub const SHIPPED_NAME: &str = "<shipped policy core/policies/distilled.toml>";

/// A policy file that cannot be used; every message names the file (and the key at fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistilledPolicyError {
    /// The file cannot be read.
    #[error("distilled policy {file}: cannot be read: {reason}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// Not TOML, truncated, or fields missing or unknown.
    #[error("distilled policy {file}: {reason}")]
    Syntax {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// Parsed, but not a policy this build can run.
    #[error("distilled policy {file}: {reason}")]
    Mismatch {
        /// The file.
        file: String,
        /// What does not match (names the key).
        reason: String,
    },
}

/// The features the network reads ([`features`] computes them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureLayout {
    /// Preview offsets `j` (steps, increasing): the pose of `P_{k+j}` in the body frame is fed.
    pub preview: Vec<usize>,
}

impl FeatureLayout {
    /// Number of network inputs.
    pub fn inputs(&self) -> usize {
        features::count(self.preview.len())
    }

    /// The furthest preview offset (the controller's preview).
    pub fn horizon(&self) -> usize {
        self.preview.last().copied().unwrap_or(0).max(1)
    }
}

/// Input normalisation: network input `i` = `(feature_i - mean_i) * scale_i`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalisation {
    /// Per-feature offset.
    pub mean: Vec<f32>,
    /// Per-feature factor.
    pub scale: Vec<f32>,
}

/// What produced the policy and how it did (recorded so it can be reproduced and judged).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistilTraining {
    /// Scenario the teacher's starts were drawn in.
    pub scenario: String,
    /// Other scenarios whose starts were added.
    #[serde(default)]
    pub also: Vec<String>,
    /// Seed of the training starts and of every random number of the fit.
    pub seed: u64,
    /// Starts solved for the first dataset (per scenario).
    pub starts: u64,
    /// Re-solving rounds from the student's states.
    pub rounds: u64,
    /// Steps of each teacher solve (a window of the run).
    pub window_steps: u64,
    /// Labelled states in the final dataset.
    pub dataset_states: u64,
    /// Fit epochs per round.
    pub epochs: u64,
    /// Wall time of the run that wrote the file, s (teacher solves read from its cache count 0).
    pub training_s: f64,
    /// Held-out seed of the learning curve's evaluation.
    pub eval_seed: u64,
    /// Mean `Xi / bound` over the held-out starts after the last round.
    pub eval_mean_ratio: f64,
    /// Worst `Xi / bound` over the held-out starts after the last round.
    pub eval_worst_ratio: f64,
}

/// One dense layer as it appears in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerWeights {
    /// `out x in`, row-major.
    pub w: Vec<f32>,
    /// `out`.
    pub b: Vec<f32>,
}

/// The whole policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistilledPolicyFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// What the network reads.
    pub features: FeatureLayout,
    /// Input normalisation.
    pub normalisation: Normalisation,
    /// What produced it.
    pub training: DistilTraining,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// `hidden.len() + 1` layers, input to output.
    pub layer: Vec<LayerWeights>,
}

impl DistilledPolicyFile {
    /// Parses and checks a policy file's text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, DistilledPolicyError> {
        let syntax = |reason: String| DistilledPolicyError::Syntax { file: file.into(), reason };
        let head: toml::Table =
            text.parse().map_err(|e: toml::de::Error| syntax(crate::config::shorten(&e.to_string())))?;
        let mismatch = |reason: String| DistilledPolicyError::Mismatch { file: file.into(), reason };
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
        let p: DistilledPolicyFile = toml::Value::Table(head)
            .try_into()
            .map_err(|e: toml::de::Error| syntax(crate::config::shorten(&e.to_string())))?;
        p.check().map_err(mismatch)?;
        Ok(p)
    }

    /// Reads and parses the file at `path` (at most [`MAX_POLICY_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, DistilledPolicyError> {
        use std::io::Read;
        let file = path.display().to_string();
        let read =
            |e: std::io::Error| DistilledPolicyError::Read { file: file.clone(), reason: e.to_string() };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(read)?
            .take(MAX_POLICY_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(read)?;
        if text.len() as u64 > MAX_POLICY_BYTES {
            return Err(DistilledPolicyError::Read {
                file,
                reason: format!("larger than {MAX_POLICY_BYTES} bytes: not a policy file"),
            });
        }
        Self::parse(&text, &file)
    }

    /// `(out, in)` of every layer.
    pub fn shapes(&self) -> Vec<(usize, usize)> {
        let mut dims = vec![self.features.inputs()];
        dims.extend(&self.hidden);
        dims.push(OUTPUTS);
        dims.windows(2).map(|d| (d[1], d[0])).collect()
    }

    /// Shapes, finiteness and ranges; the message names the key.
    fn check(&self) -> Result<(), String> {
        let pv = &self.features.preview;
        if pv.is_empty() || pv.windows(2).any(|w| w[0] >= w[1]) || pv.last().is_some_and(|&j| j > MAX_PREVIEW)
        {
            return Err(format!(
                "features.preview = {pv:?}: must be a non-empty increasing list of offsets in [0, {MAX_PREVIEW}]"
            ));
        }
        if self.hidden.is_empty()
            || self.hidden.len() > MAX_LAYERS
            || self.hidden.iter().any(|&h| h == 0 || h > MAX_WIDTH)
        {
            return Err(format!(
                "hidden = {:?}: must be 1 to {MAX_LAYERS} widths in [1, {MAX_WIDTH}]",
                self.hidden
            ));
        }
        let n = self.features.inputs();
        for (name, v) in [
            ("normalisation.mean", &self.normalisation.mean),
            ("normalisation.scale", &self.normalisation.scale),
        ] {
            if v.len() != n {
                return Err(format!("{name} has {} numbers, expected {n} (one per feature)", v.len()));
            }
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && x.abs() <= 1e6)) {
                return Err(format!("{name}[{i}] = {}: must be finite, at most 1e6 in size", v[i]));
            }
        }
        let shapes = self.shapes();
        if self.layer.len() != shapes.len() {
            return Err(format!(
                "{} [[layer]] tables, expected {} (hidden layers + 1)",
                self.layer.len(),
                shapes.len()
            ));
        }
        for (i, (l, &(o, inp))) in self.layer.iter().zip(&shapes).enumerate() {
            if l.w.len() != o * inp {
                return Err(format!("layer[{i}].w has {} numbers, expected {o} x {inp}", l.w.len()));
            }
            if l.b.len() != o {
                return Err(format!("layer[{i}].b has {} numbers, expected {o}", l.b.len()));
            }
            for (name, v) in [("w", &l.w), ("b", &l.b)] {
                if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!("layer[{i}].{name}[{j}] is not finite"));
                }
            }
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
            hidden: &'a [usize],
            features: &'a FeatureLayout,
            training: &'a DistilTraining,
        }
        let head = Head {
            format: &self.format,
            version: self.version,
            hidden: &self.hidden,
            features: &self.features,
            training: &self.training,
        };
        let mut out = String::from(
            "# obqac distilled policy: the whole-run optimum fitted by `obqac train distil` (see docs/distilled.md).\n",
        );
        out += &toml::to_string(&head).expect("plain values serialise");
        out += "\n[normalisation]\n";
        write_floats(&mut out, "mean", &self.normalisation.mean);
        write_floats(&mut out, "scale", &self.normalisation.scale);
        for l in &self.layer {
            out += "\n[[layer]]\n";
            write_floats(&mut out, "w", &l.w);
            write_floats(&mut out, "b", &l.b);
        }
        out
    }
}

/// `name = [x, ...]`, ten to a line, each in its shortest round-trip form.
fn write_floats(out: &mut String, name: &str, v: &[f32]) {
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
    out.push_str("]\n");
}

/// The network ready to evaluate: weights transposed (`in x out`) so each output group is a sum
/// of scaled contiguous weight rows the compiler vectorises, and the layer buffers allocated at
/// load.
#[derive(Clone, PartialEq)]
pub struct Network {
    /// Per layer: transposed weights, bias, `(out, in)`.
    layers: Vec<(Vec<f32>, Vec<f32>, usize, usize)>,
    mean: Vec<f32>,
    scale: Vec<f32>,
}

/// The buffers of one evaluation (one per controller, allocated once).
#[derive(Debug, Clone)]
pub struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl Network {
    /// Copies checked weights into place (once, at load).
    pub fn new(p: &DistilledPolicyFile) -> Self {
        let layers = p
            .layer
            .iter()
            .zip(p.shapes())
            .map(|(l, (o, i))| {
                let mut wt = vec![0.0; o * i];
                for r in 0..o {
                    for c in 0..i {
                        wt[c * o + r] = l.w[r * i + c];
                    }
                }
                (wt, l.b.clone(), o, i)
            })
            .collect();
        Self { layers, mean: p.normalisation.mean.clone(), scale: p.normalisation.scale.clone() }
    }

    /// Buffers for [`Network::eval`].
    pub fn scratch(&self) -> Scratch {
        let widest = self.layers.iter().map(|l| l.2.max(l.3)).max().unwrap_or(0);
        Scratch { a: vec![0.0; widest], b: vec![0.0; widest] }
    }

    /// Network outputs in `[-1, 1]` for raw features `f` (at least as many as the inputs).
    pub fn eval(&self, f: &[f64], s: &mut Scratch) -> [f64; OUTPUTS] {
        let n = self.mean.len();
        for (i, x) in s.a[..n].iter_mut().enumerate() {
            *x = (f[i] as f32 - self.mean[i]) * self.scale[i];
        }
        let last = self.layers.len() - 1;
        for (k, (wt, b, o, i)) in self.layers.iter().enumerate() {
            let (x, y) = (&s.a[..*i], &mut s.b[..*o]);
            y.copy_from_slice(b);
            for (row, &xi) in wt.chunks_exact(*o).zip(x) {
                if xi == 0.0 {
                    continue;
                }
                for (yj, wj) in y.iter_mut().zip(row) {
                    *yj += xi * wj;
                }
            }
            if k < last {
                for v in y.iter_mut() {
                    *v = v.max(0.0);
                }
            }
            std::mem::swap(&mut s.a, &mut s.b);
        }
        std::array::from_fn(|j| f64::from(s.a[j].tanh()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> DistilledPolicyFile {
        DistilledPolicyFile::parse(SHIPPED_TEXT, SHIPPED_NAME).unwrap()
    }

    #[test]
    fn the_text_round_trips() {
        let p = shipped();
        let again = DistilledPolicyFile::parse(&p.to_text(), "again").unwrap();
        assert_eq!(again, p);
        assert_eq!(again.to_text(), p.to_text());
    }

    #[test]
    fn bad_files_are_named_with_the_key_at_fault() {
        let text = shipped().to_text();
        let err = |t: &str| DistilledPolicyFile::parse(t, "p.toml").unwrap_err().to_string();
        let e = err(&text[..text.len() - 200]);
        assert!(e.starts_with("distilled policy p.toml: "), "{e}");
        let e = err(&text.replacen("format = \"obqac-distilled-policy\"", "format = \"obqac-rl-policy\"", 1));
        assert!(e.contains("format = Some(\"obqac-rl-policy\")"), "{e}");
        let e = err(&text.replacen("preview = [", "preview = [500, ", 1));
        assert!(e.contains("features.preview"), "{e}");
        let e = err(&text.replacen("b = [", "b = [1.0, ", 1));
        assert!(e.contains("layer[0].b has"), "{e}");
        let e = err(&text.replacen("mean = [", "mean = [1.0, ", 1));
        assert!(e.contains("normalisation.mean has"), "{e}");
        let e = err(&text.replacen("seed = ", "seedx = ", 1));
        assert!(e.contains("seedx"), "{e}");
        let e = DistilledPolicyFile::load(Path::new("/nonexistent/p.toml")).unwrap_err().to_string();
        assert!(e.starts_with("distilled policy /nonexistent/p.toml: cannot be read"), "{e}");
    }

    /// The network in the trainer's layout (`out x in`), one product and one sum at a time.
    fn plain(p: &DistilledPolicyFile, f: &[f64]) -> [f64; OUTPUTS] {
        let n = p.normalisation.mean.len();
        let mut x: Vec<f32> =
            (0..n).map(|i| (f[i] as f32 - p.normalisation.mean[i]) * p.normalisation.scale[i]).collect();
        for (k, (l, (o, i))) in p.layer.iter().zip(p.shapes()).enumerate() {
            x = (0..o)
                .map(|r| {
                    let mut acc = l.b[r];
                    for c in (0..i).filter(|&c| x[c] != 0.0) {
                        acc += x[c] * l.w[r * i + c];
                    }
                    if k + 1 < p.layer.len() { acc.max(0.0) } else { acc }
                })
                .collect();
        }
        std::array::from_fn(|j| f64::from(x[j].tanh()))
    }

    #[test]
    fn the_transposed_pass_equals_the_plain_one_bit_for_bit() {
        let p = shipped();
        let net = Network::new(&p);
        let mut s = net.scratch();
        let n = p.features.inputs();
        let mut seed = 0x9e37_79b9_u32;
        for _ in 0..200 {
            let f: Vec<f64> = (0..n)
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 17;
                    seed ^= seed << 5;
                    f64::from(seed) / f64::from(u32::MAX) * 4.0 - 2.0
                })
                .collect();
            let (a, b) = (net.eval(&f, &mut s), plain(&p, &f));
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{f:?}");
        }
    }
}
