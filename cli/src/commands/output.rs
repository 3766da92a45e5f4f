//! Text, JSON and CSV renderings of simulation results, shared by `sim`, `compare` and `report`.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use obqac_core::analysis::metrics::{Metrics, StepRecord};
use obqac_core::analysis::summary::{Stat, Summary};
use obqac_core::sim::RunResult;

/// One run as the JSON schema of `obqac sim --json` has it.
#[derive(Debug, Serialize)]
pub struct RunJson<'a> {
    /// Controller name.
    pub controller: &'a str,
    /// Scenario name.
    pub scenario: &'a str,
    /// Trial index.
    pub trial: usize,
    /// Initial pose `(theta, x, y, z)`.
    pub start: [f64; 4],
    /// Every metric.
    #[serde(flatten)]
    pub metrics: &'a Metrics,
}

impl<'a> RunJson<'a> {
    /// The JSON view of a run.
    pub fn new(run: &'a RunResult, scenario: &'a str, trial: usize) -> Self {
        Self { controller: &run.controller, scenario, trial, start: run.start.into(), metrics: &run.metrics }
    }
}

/// The JSON document of `--trials` runs.
#[derive(Debug, Serialize)]
pub struct TrialsJson<'a> {
    /// Every trial.
    pub trials: Vec<RunJson<'a>>,
    /// Statistics over the trials.
    pub summary: Summary,
}

/// A human-readable table of one run's metrics.
pub fn run_table(run: &RunResult, scenario: &str) -> String {
    let m = &run.metrics;
    let reach = m.reach_step.map_or("never".to_string(), |s| s.to_string());
    let rows: Vec<(&str, String)> = vec![
        ("controller", run.controller.clone()),
        ("scenario", scenario.to_string()),
        (
            "start (theta, x, y, z)",
            format!("{:.3}, {:.3}, {:.3}, {:.3}", run.start[0], run.start[1], run.start[2], run.start[3]),
        ),
        ("steps K", m.k.to_string()),
        ("Pi  (eq. 22)", format!("{:.6}", m.pi)),
        ("Xi  (eq. 22)", format!("{:.6}", m.xi)),
        ("psi (eq. 22)", format!("{:.3e}", m.psi)),
        ("RMS position error [m]", format!("{:.4}", m.rms_pos_err_m)),
        ("RMS heading error [rad]", format!("{:.4}", m.rms_heading_err_rad)),
        ("max position error after reach [m]", format!("{:.4}", m.max_pos_err_after_reach_m)),
        ("final position error [m]", format!("{:.4}", m.final_pos_err_m)),
        ("reach step (0.05 m, 0.05 rad)", reach),
        ("tail position error (median, last 75 %) [m]", format!("{:.4}", m.tail_pos_err_m)),
        (
            "bounded (error over the last 75 %)",
            format!(
                "{} (max {:.4} m, bound {} m)",
                if m.bounded { "yes" } else { "no" },
                m.tail_max_pos_err_m,
                m.bounded_within_m
            ),
        ),
        (
            "step time p50 / p99 / max [ns]",
            format!("{} / {} / {}", m.step_time_ns.p50, m.step_time_ns.p99, m.step_time_ns.max),
        ),
        ("max |u| (w, vx, vy, vz)", fmt4(&m.max_abs_u)),
        ("max |accel| (w, vx, vy, vz)", fmt4(&m.max_abs_accel)),
        (
            "constraint violations (velocity + rate)",
            format!("{} ({} + {})", m.constraint_violations, m.violations.velocity, m.violations.rate),
        ),
        ("fallbacks", m.fallbacks.to_string()),
    ];
    table(&rows)
}

/// A human-readable table of trial statistics.
pub fn summary_table(s: &Summary, controller: &str, scenario: &str) -> String {
    let mut out = format!(
        "controller {controller}, scenario {scenario}: {} trials, {} reached the path, {} bounded within {} m\n",
        s.trials, s.reached, s.bounded, s.bounded_within_m
    );
    out += &format!(
        "{:<34} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
        "figure", "mean", "median", "p95", "min", "max"
    );
    let mut row = |name: &str, st: &Option<Stat>, prec: usize| {
        if let Some(st) = st {
            out += &format!(
                "{name:<34} {:>12.p$} {:>12.p$} {:>12.p$} {:>12.p$} {:>12.p$}\n",
                st.mean,
                st.median,
                st.p95,
                st.min,
                st.max,
                p = prec
            );
        } else {
            out += &format!("{name:<34} {:>12}\n", "-");
        }
    };
    row("Pi (eq. 22)", &s.pi, 6);
    row("Xi (eq. 22)", &s.xi, 6);
    row("psi (eq. 22)", &s.psi, 7);
    row("RMS position error [m]", &s.rms_pos_err_m, 4);
    row("max pos. error after reach [m]", &s.max_pos_err_after_reach_m, 4);
    row("final position error [m]", &s.final_pos_err_m, 4);
    row("reach step", &s.reach_step, 1);
    row("tail pos. error (last 75 %) [m]", &s.tail_pos_err_m, 4);
    row("step time p50 [ns]", &s.step_time_p50_ns, 0);
    row("step time p99 [ns]", &s.step_time_p99_ns, 0);
    row("constraint violations", &s.constraint_violations, 1);
    row("fallbacks", &s.fallbacks, 1);
    out
}

fn fmt4(v: &[f64; 4]) -> String {
    format!("{:.4}, {:.4}, {:.4}, {:.4}", v[0], v[1], v[2], v[3])
}

fn table(rows: &[(&str, String)]) -> String {
    let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    rows.iter().map(|(k, v)| format!("{k:<w$}  {v}\n")).collect()
}

/// Writes `text` to standard output; a closed pipe (`obqac sim | head`) is not an error.
pub fn emit(text: &str) -> std::io::Result<()> {
    obqac_ipc::exit::write_stdout(format_args!("{text}"))
}

/// Writes the per-step log as CSV.
pub fn write_csv(path: &Path, log: &[StepRecord]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "k,theta,x,y,z,p_theta,p_x,p_y,p_z,omega_z,v_x,v_y,v_z,slack_omega,slack_vx,slack_vy,slack_vz,pos_err_m,heading_err_rad,compute_ns,fallback"
    )?;
    for r in log {
        let join = |a: &[f64; 4]| a.iter().map(|v| format!("{v:.9}")).collect::<Vec<_>>().join(",");
        writeln!(
            f,
            "{},{},{},{},{},{:.9},{:.9},{},{}",
            r.k,
            join(&r.q),
            join(&r.p),
            join(&r.u),
            join(&r.slack),
            r.pos_err(),
            r.heading_err(),
            r.compute_ns,
            r.fallback as u8
        )?;
    }
    f.flush()
}
