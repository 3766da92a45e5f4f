//! `obqac report RUN.mcap [MORE.mcap ...]`: the paper's metrics of a recorded run, the loop's
//! timing statistics, the robot's electrical power and energy (the paper's field figure, Fig. 8),
//! and (with `--plot DIR`) the same figures as `obqac sim`. Several recordings are printed side
//! by side, so two controllers' field runs compare as in the paper.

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
    /// Recordings of obqac-controller (several: side by side).
    #[arg(required = true, num_args = 1..)]
    pub recordings: Vec<PathBuf>,
    /// Write the run's figures (xy, running metrics, profiles) into this folder (one recording).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// A run counts as bounded when its planar error stays within M metres over the last 75 % of
    /// the tracking steps (beside the reach criterion, which needs convergence).
    #[arg(long, value_name = "M", default_value_t = metrics::BOUNDED_WITHIN_M,
          value_parser = crate::args::bounded_within)]
    pub bounded_within: f64,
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

/// Positions closer than this to the last counted one do not add to the distance travelled, m:
/// the sum of every cycle's small step would add the pose noise (1 cm per 2 cm step at 20 Hz).
pub const DISTANCE_STEP_M: f64 = 0.1;

/// The robot's electrical power over the tracking cycles of a recording (the paper's Fig. 8).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PowerStats {
    /// Tracking cycles with a known power.
    pub cycles: usize,
    /// Mean power, W.
    pub mean_w: f64,
    /// Peak power, W.
    pub peak_w: f64,
    /// Energy, J (power times the time to the next cycle, at most two periods).
    pub energy_j: f64,
    /// Distance travelled while tracking, m (in steps of at least [`DISTANCE_STEP_M`]).
    pub distance_m: f64,
    /// Energy per metre travelled, J/m (NaN when the robot did not move).
    pub energy_per_m: f64,
}

/// Power, energy and distance of the tracking cycles; `None` when no tracking cycle has a power
/// (recordings made before the power was recorded, or without robot states).
pub fn power_stats(cycles: &[CycleRecord], period_s: f64) -> Option<PowerStats> {
    let tracking = |c: &CycleRecord| c.controller_state() == obqac_ipc::ControllerState::Tracking;
    let mut st = PowerStats { peak_w: f64::NEG_INFINITY, ..PowerStats::default() };
    let mut sum = 0.0;
    let mut last_xy: Option<[f64; 2]> = None;
    for (i, c) in cycles.iter().enumerate() {
        if !tracking(c) {
            last_xy = None;
            continue;
        }
        if c.power_w.is_finite() {
            let dt = cycles
                .get(i + 1)
                .map_or(period_s, |n| n.t_wake_ns.saturating_sub(c.t_wake_ns) as f64 * 1e-9)
                .min(2.0 * period_s);
            st.cycles += 1;
            sum += c.power_w;
            st.peak_w = st.peak_w.max(c.power_w);
            st.energy_j += c.power_w * dt;
        }
        let xy = [c.pose[1], c.pose[2]];
        if xy.iter().all(|v| v.is_finite()) {
            match last_xy {
                Some(l) if (xy[0] - l[0]).hypot(xy[1] - l[1]) >= DISTANCE_STEP_M => {
                    st.distance_m += (xy[0] - l[0]).hypot(xy[1] - l[1]);
                    last_xy = Some(xy);
                }
                Some(_) => {}
                None => last_xy = Some(xy),
            }
        }
    }
    if st.cycles == 0 {
        return None;
    }
    st.mean_w = sum / st.cycles as f64;
    st.energy_per_m = if st.distance_m > 0.0 { st.energy_j / st.distance_m } else { f64::NAN };
    Some(st)
}

/// One recording's report.
struct Report {
    path: PathBuf,
    rec: Recording,
    stats: LoopStats,
    metrics: Metrics,
    log: Vec<StepRecord>,
    prepared: Prepared,
    power: Option<PowerStats>,
}

impl Report {
    fn read(path: &std::path::Path, bounded_within_m: f64) -> Result<Self, CliError> {
        let rec = recorder::read(path).map_err(CliError::usage)?;
        let stats = loop_stats(&rec.cycles);
        let (mut metrics, log, prepared) = run_metrics(&rec)?;
        metrics.judge_bounded(bounded_within_m);
        let power = power_stats(&rec.cycles, prepared.cfg.controller().period_s);
        Ok(Self { path: path.to_path_buf(), rec, stats, metrics, log, prepared, power })
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "recording": self.path.display().to_string(),
            "controller": self.prepared.controller.name(),
            "metrics": self.metrics, "loop": self.stats, "power": power_json(self.power.as_ref()),
            "truncated": self.rec.truncated,
        })
    }
}

/// The power figures as JSON (`null` when not recorded; NaN as `null`).
fn power_json(p: Option<&PowerStats>) -> serde_json::Value {
    let f = |v: f64| v.is_finite().then_some(v);
    p.map_or(serde_json::Value::Null, |p| {
        serde_json::json!({
            "cycles": p.cycles, "mean_w": f(p.mean_w), "peak_w": f(p.peak_w), "energy_j": f(p.energy_j),
            "distance_m": f(p.distance_m), "energy_per_m_j": f(p.energy_per_m),
        })
    })
}

/// The power lines of one report.
fn power_lines(p: Option<&PowerStats>) -> Vec<String> {
    let Some(p) = p else {
        return vec!["power                  not recorded (no tracking cycle with a robot power)".into()];
    };
    let per_m = if p.energy_per_m.is_finite() {
        format!("{:.1} J/m", p.energy_per_m)
    } else {
        "n/a (did not move)".into()
    };
    vec![
        format!("power (tracking)       mean {:.1} W, peak {:.1} W (n = {})", p.mean_w, p.peak_w, p.cycles),
        format!("energy (tracking)      {:.1} J over {:.2} m: {per_m}", p.energy_j, p.distance_m),
    ]
}

/// Several recordings side by side: one column each.
fn side_by_side(reports: &[Report]) {
    let num = |v: f64, d: usize| if v.is_finite() { format!("{v:.d$}") } else { "-".into() };
    let power = |r: &Report, f: fn(&PowerStats) -> f64, d: usize| {
        r.power.as_ref().map_or("-".into(), |p| num(f(p), d))
    };
    let rows: Vec<(&str, Vec<String>)> = vec![
        (
            "recording",
            reports
                .iter()
                .map(|r| r.path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned()))
                .collect(),
        ),
        ("controller", reports.iter().map(|r| r.prepared.controller.name().to_string()).collect()),
        ("tracking steps K", reports.iter().map(|r| r.metrics.k.to_string()).collect()),
        ("Xi (eq. 22)", reports.iter().map(|r| num(r.metrics.xi, 6)).collect()),
        ("RMS position error [m]", reports.iter().map(|r| num(r.metrics.rms_pos_err_m, 4)).collect()),
        ("tail pos. error [m]", reports.iter().map(|r| num(r.metrics.tail_pos_err_m, 4)).collect()),
        ("bounded", reports.iter().map(|r| bounded_cell(&r.metrics)).collect()),
        ("mean power [W]", reports.iter().map(|r| power(r, |p| p.mean_w, 1)).collect()),
        ("peak power [W]", reports.iter().map(|r| power(r, |p| p.peak_w, 1)).collect()),
        ("energy [J]", reports.iter().map(|r| power(r, |p| p.energy_j, 1)).collect()),
        ("distance [m]", reports.iter().map(|r| power(r, |p| p.distance_m, 2)).collect()),
        ("energy per metre [J/m]", reports.iter().map(|r| power(r, |p| p.energy_per_m, 1)).collect()),
        ("deadline misses", reports.iter().map(|r| r.stats.deadline_misses.to_string()).collect()),
    ];
    let width = rows.iter().flat_map(|(_, v)| v.iter().map(|s| s.len())).max().unwrap_or(0).max(12);
    for (name, values) in rows {
        let cells: Vec<String> = values.iter().map(|v| format!("{v:>width$}")).collect();
        crate::outln!("{name:<24} {}", cells.join("  "));
    }
}

/// The bounded-error verdict of a run, with its bound ("yes (0.5 m)").
fn bounded_cell(m: &Metrics) -> String {
    format!("{} ({} m)", if m.bounded { "yes" } else { "no" }, m.bounded_within_m)
}

/// Runs `obqac report`.
pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let reports = args
        .recordings
        .iter()
        .map(|p| Report::read(p, args.bounded_within))
        .collect::<Result<Vec<_>, _>>()?;
    if reports.len() > 1 {
        if args.plot.is_some() {
            return Err(CliError::Usage("--plot takes one recording".into()));
        }
        if args.json {
            let doc =
                serde_json::json!({ "recordings": reports.iter().map(Report::json).collect::<Vec<_>>() });
            crate::outln!("{}", serde_json::to_string_pretty(&doc).expect("plain values"));
        } else {
            side_by_side(&reports);
        }
        return Ok(());
    }
    let Report { path, rec, stats, metrics: m, log, prepared: p, power } =
        reports.into_iter().next().expect("clap requires one recording");
    if args.json {
        let doc = serde_json::json!({
            "metrics": m, "loop": stats, "truncated": rec.truncated, "power": power_json(power.as_ref()),
        });
        crate::outln!("{}", serde_json::to_string_pretty(&doc).expect("plain values"));
    } else {
        let d =
            |x: &Durations| format!("p50 {}, p99 {}, max {} (n = {})", ms(x.p50), ms(x.p99), ms(x.max), x.n);
        crate::outln!("recording              {}", path.display());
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
            crate::outln!("tail position error    {:.4} m (median over the last 75 %)", m.tail_pos_err_m);
            crate::outln!("bounded                {}", bounded_cell(&m));
            crate::outln!("constraint violations  {}", m.constraint_violations);
        }
        for line in power_lines(power.as_ref()) {
            crate::outln!("{line}");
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tracking(cycle: u64, x: f64, power_w: f64) -> CycleRecord {
        CycleRecord {
            cycle,
            t_wake_ns: cycle * 50_000_000,
            state: obqac_ipc::ControllerState::Tracking as u8,
            pose: [0.0, x, 0.0, 0.28],
            power_w,
            ..CycleRecord::default()
        }
    }

    #[test]
    fn power_energy_and_distance_of_the_tracking_cycles() {
        // 100 cycles at 20 Hz moving 0.02 m each (2 m), 40 W then 60 W; an idle cycle at 500 W
        let mut c: Vec<CycleRecord> =
            (0..100).map(|k| tracking(k, 0.02 * k as f64, if k < 50 { 40.0 } else { 60.0 })).collect();
        c.push(CycleRecord {
            cycle: 100,
            t_wake_ns: 5_000_000_000,
            power_w: 500.0,
            ..CycleRecord::default()
        });
        let p = power_stats(&c, 0.05).unwrap();
        assert_eq!(p.cycles, 100);
        assert!((p.mean_w - 50.0).abs() < 1e-9 && p.peak_w == 60.0, "{p:?}");
        assert!((p.energy_j - 50.0 * 100.0 * 0.05).abs() < 1e-6, "{p:?}");
        // steps of at least 0.1 m: up to the last counted point of the 1.98 m
        assert!((1.85..=1.98).contains(&p.distance_m), "{p:?}");
        assert!((p.energy_per_m - p.energy_j / p.distance_m).abs() < 1e-12);
    }

    #[test]
    fn no_power_is_not_a_zero_power() {
        let c: Vec<CycleRecord> = (0..10).map(|k| tracking(k, 0.0, f64::NAN)).collect();
        assert_eq!(power_stats(&c, 0.05), None);
        let c: Vec<CycleRecord> = (0..10).map(|k| tracking(k, 0.0, 30.0)).collect();
        assert!(power_stats(&c, 0.05).unwrap().energy_per_m.is_nan(), "the robot did not move");
    }
}
