//! The text tables of `obqac compare` (plain or Markdown): the paper's metrics per controller,
//! the limits table, the compute ratios to OBQAC and the `--start-distance` table.

use super::CompareArgs;
use super::bounds::CompareBound;
use super::summary::ControllerResult;
use crate::commands::sweep::{self, Outcome, SpeedRow, StartKind, SweepRow};
use obqac_core::analysis::summary::{Stat, Summary};
use obqac_core::sim::Experiment;

/// Table flavour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Style {
    Plain,
    Markdown,
}

/// The tables and the compute ratios as text.
pub(super) fn report(
    args: &CompareArgs,
    exp: &Experiment,
    results: &[ControllerResult],
    bound: Option<&CompareBound>,
    style: Style,
) -> String {
    let l = exp.run_setup().limits;
    let mut out = format!(
        "scenario {}, {} trials per controller, seed {}, Ts = {} s; mean ± std over trials unless noted\n\n",
        exp.scenario,
        args.trials,
        args.seed,
        exp.ts()
    );
    let mut head = vec![
        "controller",
        "Xi",
        "Pi",
        "psi",
        "RMS pos. err [m]",
        "max err after reach [m]",
        "final err [m]",
        "reached",
        "reach step, median [p5, p95]",
        "bounded",
        "tail err [m]",
        "violations / trial",
        "step p50 [us]",
        "step p99 [us]",
        "fallbacks",
    ];
    let mut rows: Vec<Vec<String>> = results.iter().map(main_row).collect();
    if let Some(b) = bound {
        head.push("Xi / bound, mean / median / max");
        for (row, r) in rows.iter_mut().zip(results) {
            row.push(r.xi_over_bound.as_ref().and_then(|x| x.summary).map_or("-".into(), ratio_cell));
        }
        rows.push(bound_row(&b.summary));
    }
    out += &render(&head, &rows, style);
    out += &format!(
        "\nbounded: trials whose planar error stays within {} m over the last 75 % of the run; tail err: \
         the median planar error over those steps\n",
        args.bounded_within
    );
    if let Some(b) = bound {
        out += &bound_note(b);
    }
    out += "\n";
    let head = [
        "controller",
        "velocity viol.",
        "rate viol.",
        "trials with viol.",
        "max |u| (w, vx, vy, vz)",
        "max |accel| (w, vx, vy, vz)",
    ];
    let rows: Vec<Vec<String>> = results.iter().map(limits_row).collect();
    out += &render(&head, &rows, style);
    out += &format!(
        "\nlimits: |u| <= ({}), |accel| <= ({}); violations counted per axis and step (tol 1e-9)\n",
        fmt4(&l.velocity_max, 3),
        fmt4(&l.accel_max, 3)
    );
    out += &ratios(results);
    out
}

/// The `--start-distance` tables (empty without the sweep).
pub(super) fn sweep_report(sweep: &[SweepRow], style: Style) -> String {
    let Some(first) = sweep.first() else { return String::new() };
    let (head, rows) = sweep::table(sweep);
    let columns = head[1..].to_vec();
    let mut out = format!(
        "\ntrials on the path at the end (planar error <= {} m over the last quarter of the run), by start distance:\n{}",
        sweep::ON_PATH_M,
        render(&strs(&head), &rows, style)
    );
    let outcomes: Vec<&Outcome> = sweep.iter().map(|r| &r.outcome).collect();
    let (head, rows) = sweep::bounded_table(columns, &outcomes);
    let kind = match first.start {
        StartKind::Ring => "ring starts: D m from P_0, random bearing and heading",
        StartKind::Gaussian => {
            "Gaussian starts: P_0 plus noise of sigma D on x and y, heading along the path"
        }
    };
    out += &format!(
        "\ntrials bounded (planar error <= {} m over the last 75 % of the run; median tail error), by start ({kind}):\n{}",
        first.bounded_within_m,
        render(&strs(&head), &rows, style)
    );
    out
}

/// The `--speeds` table (empty without the sweep).
pub(super) fn speed_report(sweep: &[SpeedRow], style: Style) -> String {
    let Some(first) = sweep.first() else { return String::new() };
    let columns = sweep.iter().map(|r| format!("{} m/s", r.speed_mps)).collect();
    let outcomes: Vec<&Outcome> = sweep.iter().map(|r| &r.outcome).collect();
    let (head, rows) = sweep::bounded_table(columns, &outcomes);
    format!(
        "\ntrials bounded (planar error <= {} m over the last 75 % of the run; median tail error), by reference speed:\n{}",
        first.bounded_within_m,
        render(&strs(&head), &rows, style)
    )
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn main_row(r: &ControllerResult) -> Vec<String> {
    let s = &r.summary;
    let mut row = tracking_cells(&r.label, s);
    row.insert(3, s.psi.map_or("-".into(), |st| format!("{:.2e}", st.mean)));
    row.extend([micros(r.step_time_ns.p50), micros(r.step_time_ns.p99), r.fallbacks.to_string()]);
    row
}

/// The cells of the main table a run's metrics give (no compute figures): label, Xi, Pi, the
/// errors, reached, reach step, violations.
fn tracking_cells(label: &str, s: &Summary) -> Vec<String> {
    let pm =
        |st: &Option<Stat>, p: usize| st.map_or("-".into(), |st| format!("{:.p$} ± {:.p$}", st.mean, st.std));
    let reach =
        s.reach_step.map_or("-".into(), |st| format!("{:.0} [{:.0}, {:.0}]", st.median, st.p5, st.p95));
    vec![
        label.to_string(),
        pm(&s.xi, 5),
        pm(&s.pi, 5),
        pm(&s.rms_pos_err_m, 3),
        pm(&s.max_pos_err_after_reach_m, 3),
        pm(&s.final_pos_err_m, 3),
        format!("{}/{}", s.reached, s.trials),
        reach,
        format!("{}/{}", s.bounded, s.trials),
        pm(&s.tail_pos_err_m, 3),
        s.constraint_violations.map_or("-".into(), |st| format!("{:.1}", st.mean)),
    ]
}

/// The bound's row: computed offline, so no compute figures.
fn bound_row(s: &Summary) -> Vec<String> {
    let mut row = tracking_cells("bound", s);
    row.insert(3, "-".into());
    row.extend(["-", "-", "-", "1"].map(String::from));
    row
}

fn ratio_cell(st: Stat) -> String {
    format!("{:.3} / {:.3} / {:.3}", st.mean, st.median, st.max)
}

/// How the bounds' SQP ended and what they cost.
fn bound_note(b: &CompareBound) -> String {
    let mut statuses: Vec<(&str, usize)> = Vec::new();
    for t in &b.trials {
        let name = t.status.name();
        match statuses.iter_mut().find(|(n, _)| *n == name) {
            Some((_, c)) => *c += 1,
            None => statuses.push((name, 1)),
        }
    }
    let list: Vec<String> = statuses.iter().map(|(n, c)| format!("{c} {n}")).collect();
    let solve = Stat::of(b.trials.iter().map(|t| t.solve_s));
    format!(
        "\nbound: the whole-run optimum of each start (eq. 1, the limits, u_-1 = 0; ideal plant), \
         warm-started from the best controller without violations; SQP {}; solve time per start \
         median {:.1} s, max {:.1} s; {:.1} s wall in all\n",
        list.join(", "),
        solve.map_or(f64::NAN, |s| s.median),
        solve.map_or(f64::NAN, |s| s.max),
        b.wall_s
    )
}

fn limits_row(r: &ControllerResult) -> Vec<String> {
    vec![
        r.label.clone(),
        r.violations.velocity.to_string(),
        r.violations.rate.to_string(),
        format!("{}/{}", r.trials_with_violations, r.summary.trials),
        fmt4(&r.max_abs_u, 3),
        fmt4(&r.max_abs_accel, 3),
    ]
}

/// Compute-time ratios of every controller to OBQAC (median step time and mean, i.e. psi).
fn ratios(results: &[ControllerResult]) -> String {
    let Some(base) = results.iter().find(|r| r.label == "obqac") else { return String::new() };
    let base_mean = base.summary.psi.map_or(f64::NAN, |s| s.mean);
    let mut out = String::from("\ncompute time relative to obqac (median step time; mean step time):\n");
    for r in results.iter().filter(|r| r.label != "obqac") {
        let p50 = r.step_time_ns.p50 as f64 / (base.step_time_ns.p50.max(1)) as f64;
        let mean = r.summary.psi.map_or(f64::NAN, |s| s.mean) / base_mean;
        out += &format!("  {:<10} {:>9.0}x ; {:>9.0}x\n", r.label, p50, mean);
    }
    out
}

/// Nanoseconds as microseconds, with three decimals below 10 us.
fn micros(ns: u64) -> String {
    let us = ns as f64 / 1e3;
    if us < 10.0 { format!("{us:.3}") } else { format!("{us:.1}") }
}

fn fmt4(v: &[f64; 4], p: usize) -> String {
    format!("{:.p$}, {:.p$}, {:.p$}, {:.p$}", v[0], v[1], v[2], v[3])
}

/// A table as aligned text or as Markdown.
fn render(head: &[&str], rows: &[Vec<String>], style: Style) -> String {
    match style {
        Style::Markdown => {
            // A `|` inside a cell (as in "max |u|") would split it.
            let row = |cells: Vec<&str>| {
                let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
                format!("| {} |\n", cells.join(" | "))
            };
            let mut out = row(head.to_vec()) + &format!("|{}\n", "---|".repeat(head.len()));
            for r in rows {
                out += &row(r.iter().map(String::as_str).collect());
            }
            out
        }
        Style::Plain => {
            let widths: Vec<usize> = (0..head.len())
                .map(|c| rows.iter().map(|r| r[c].chars().count()).chain([head[c].len()]).max().unwrap_or(0))
                .collect();
            let line = |cells: Vec<&str>| {
                let cols: Vec<String> = cells.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect();
                cols.join("  ").trim_end().to_string() + "\n"
            };
            let mut out = line(head.to_vec());
            for r in rows {
                out += &line(r.iter().map(String::as_str).collect());
            }
            out
        }
    }
}
