//! `obqac report RUN.mcap`: the paper's metrics of a recorded run, the loop's timing statistics,
//! and (with `--plot DIR`) the same figures as `obqac sim`.

use std::path::PathBuf;

use clap::Args;

use super::CliError;
use obqac_core::analysis::metrics::{self, Metrics, StepRecord, percentile_sorted};
use obqac_core::control::Limits;
use obqac_core::model::Control;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::recorder::{self, Recording};
use obqac_daemon::reload::cause_names;
use obqac_daemon::telemetry::{CycleRecord, flags};

/// Arguments of `obqac report`.
#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// A recording of obqac-controller.
    pub recording: PathBuf,
    /// Write the run's figures (xy, running metrics, profiles) into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Percentiles of one duration, ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Durations {
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Maximum.
    pub max: u64,
    /// Values.
    pub n: usize,
}

impl Durations {
    fn of(mut v: Vec<u64>) -> Self {
        v.sort_unstable();
        Self {
            p50: percentile_sorted(&v, 50.0),
            p99: percentile_sorted(&v, 99.0),
            max: v.last().copied().unwrap_or(0),
            n: v.len(),
        }
    }
}

/// The loop's statistics of a recording.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LoopStats {
    /// Cycles recorded.
    pub cycles: usize,
    /// Cycles missing from the sequence (dropped records or a cut).
    pub gaps: u64,
    /// Wake-up lateness.
    pub lateness_ns: Durations,
    /// Controller compute time (steps only).
    pub compute_ns: Durations,
    /// Wake-up to command published (inputs taken -> command out).
    pub wake_to_publish_ns: Durations,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Skipped grid slots.
    pub skipped_slots: u64,
    /// Cycles per state.
    pub states: Vec<(String, usize)>,
    /// Hold cycles per cause set.
    pub hold_causes: Vec<(String, usize)>,
    /// Configuration generations seen.
    pub generations: Vec<u64>,
}

/// Loop statistics of the cycles.
pub fn loop_stats(cycles: &[CycleRecord]) -> LoopStats {
    let mut states: Vec<(String, usize)> = Vec::new();
    let mut causes: Vec<(String, usize)> = Vec::new();
    let bump = |v: &mut Vec<(String, usize)>, k: String| match v.iter_mut().find(|(n, _)| *n == k) {
        Some((_, c)) => *c += 1,
        None => v.push((k, 1)),
    };
    let mut generations = Vec::new();
    for c in cycles {
        bump(&mut states, c.controller_state().name().to_string());
        if c.has(flags::HOLD) && c.hold_causes != 0 {
            bump(&mut causes, cause_names(c.hold_causes));
        }
        if !generations.contains(&c.generation) {
            generations.push(c.generation);
        }
    }
    let gaps = cycles.windows(2).map(|w| w[1].cycle.saturating_sub(w[0].cycle + 1)).sum();
    LoopStats {
        cycles: cycles.len(),
        gaps,
        lateness_ns: Durations::of(cycles.iter().map(|c| c.lateness_ns).collect()),
        compute_ns: Durations::of(
            cycles.iter().filter(|c| c.has(flags::STEPPED)).map(|c| c.compute_ns).collect(),
        ),
        wake_to_publish_ns: Durations::of(
            cycles.iter().filter(|c| c.t_pub_ns > 0).map(|c| c.t_pub_ns - c.t_wake_ns).collect(),
        ),
        deadline_misses: cycles.last().map_or(0, |c| c.overruns),
        skipped_slots: cycles.last().map_or(0, |c| c.missed_cycles),
        states,
        hold_causes: causes,
        generations,
    }
}

/// The tracking steps of a recording as the simulator logs them: the command of step k and the
/// pose measured at the next cycle, against `P_{k+1}`.
pub fn step_log(cycles: &[CycleRecord]) -> Vec<StepRecord> {
    let mut log = Vec::new();
    for w in cycles.windows(2) {
        let (c, next) = (&w[0], &w[1]);
        if !c.has(flags::STEPPED) || next.cycle != c.cycle + 1 || !next.pose.iter().all(|v| v.is_finite()) {
            continue;
        }
        log.push(StepRecord {
            k: c.ref_index as usize,
            q: next.pose,
            p: c.reference_next,
            u: c.u,
            slack: c.slack.map(|v| if v.is_finite() { v } else { 0.0 }),
            compute_ns: c.compute_ns,
            fallback: c.has(flags::FALLBACK),
        });
    }
    log
}

/// Metrics of the recorded run, with the limits and period of its first configuration.
pub fn run_metrics(rec: &Recording) -> Result<(Metrics, Vec<StepRecord>, Prepared), CliError> {
    let (generation, text) =
        rec.configs.first().ok_or_else(|| CliError::Usage("the recording has no configuration".into()))?;
    let _ = generation;
    let file = obqac_ipc::ConfigFile::parse(text, "recorded config").map_err(CliError::usage)?;
    let p = Prepared::from_file(&file, None).map_err(CliError::usage)?;
    let log = step_log(&rec.cycles);
    let limits: Limits = p.cfg.setup.limits.limits();
    let m = metrics::compute(&log, &limits, p.cfg.controller().period_s, Control::zeros());
    Ok((m, log, p))
}

fn ms(ns: u64) -> String {
    format!("{:.3} ms", ns as f64 * 1e-6)
}

/// Runs `obqac report`.
pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let rec = recorder::read(&args.recording).map_err(CliError::usage)?;
    let stats = loop_stats(&rec.cycles);
    let (m, log, p) = run_metrics(&rec)?;
    if args.json {
        let doc = serde_json::json!({ "metrics": m, "loop": stats, "truncated": rec.truncated });
        crate::outln!("{}", serde_json::to_string_pretty(&doc).expect("plain values"));
    } else {
        let d =
            |x: &Durations| format!("p50 {}, p99 {}, max {} (n = {})", ms(x.p50), ms(x.p99), ms(x.max), x.n);
        crate::outln!("recording              {}", args.recording.display());
        crate::outln!("controller             {}", p.controller.name());
        crate::outln!("cycles                 {} ({} missing)", stats.cycles, stats.gaps);
        crate::outln!("wake-up lateness       {}", d(&stats.lateness_ns));
        crate::outln!("compute                {}", d(&stats.compute_ns));
        crate::outln!("wake -> published      {}", d(&stats.wake_to_publish_ns));
        crate::outln!(
            "deadline misses        {} ({} skipped slots)",
            stats.deadline_misses,
            stats.skipped_slots
        );
        let states: Vec<String> = stats.states.iter().map(|(s, n)| format!("{s} {n}")).collect();
        crate::outln!("cycles per state       {}", states.join(", "));
        for (c, n) in &stats.hold_causes {
            crate::outln!("hold cycles            {n} x {c}");
        }
        crate::outln!("generations            {:?}", stats.generations);
        crate::outln!("tracking steps K       {}", m.k);
        if m.k > 0 {
            crate::outln!("Pi  (eq. 22)           {:.6}", m.pi);
            crate::outln!("Xi  (eq. 22)           {:.6}", m.xi);
            crate::outln!("psi (eq. 22)           {:.3e}", m.psi);
            crate::outln!("RMS position error     {:.4} m", m.rms_pos_err_m);
            crate::outln!("RMS heading error      {:.4} rad", m.rms_heading_err_rad);
            crate::outln!("final position error   {:.4} m", m.final_pos_err_m);
            crate::outln!(
                "reach step             {}",
                m.reach_step.map_or("never".into(), |s| s.to_string())
            );
            crate::outln!("constraint violations  {}", m.constraint_violations);
        }
        if rec.truncated {
            crate::outln!("note                   the file was cut short; reported up to the cut");
        }
    }
    if let Some(dir) = &args.plot {
        if log.is_empty() {
            return Err(CliError::Usage("the recording has no tracking steps to plot".into()));
        }
        let anchor =
            rec.cycles.iter().find(|c| c.has(flags::BEGIN)).map(|c| c.anchor).filter(|a| a[0].is_finite());
        let reference = match anchor {
            Some(a) => p.reference.anchored_at(&a.into()),
            None => p.reference.clone(),
        };
        let run = obqac_core::sim::RunResult {
            controller: p.controller.name(),
            start: log[0].q.into(),
            log,
            metrics: m,
        };
        let files = crate::plots::plot_run(
            dir,
            &run,
            &reference,
            &p.cfg.setup.limits.limits(),
            p.cfg.controller().period_s,
        )
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("{e}")))?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
