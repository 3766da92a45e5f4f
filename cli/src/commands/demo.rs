//! `obqac demo`: the whole stack as separate processes on this machine (fake Go1, simulated sensors
//! on pseudo-terminals, GPS and IMU drivers, the bridge over loopback UDP, the controller), tracking
//! one scenario, with a live progress line, the paper's metrics, figures and the MCAP recording.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use obqac_ipc::{ControllerState, CtlCommand, CtlOutcome};

use super::output::run_table;
use super::{CliError, load_config};
use crate::stack::{Interrupt, Observer, RobotConfig, RobotKind, Stack, StackSpec, find_binary};
use obqac_core::analysis::metrics;
use obqac_core::setup::ControllerKind;
use obqac_core::sim::run::{RunResult, Start, trial_rng};
use obqac_core::sim::{Experiment, Scenario};

/// Arguments of `obqac demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Scenario to track.
    #[arg(long, value_parser = crate::args::scenario(), default_value = "field-lemniscate")]
    pub scenario: Scenario,
    /// Controller (default: [controller] kind).
    #[arg(long, value_parser = crate::args::controller_kind())]
    pub controller: Option<ControllerKind>,
    /// Longest tracking time, s (default: until the end of the path).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output folder for the config, logs, recording, figures and metrics.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// TOML file laid over the scenario and the stack's defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the random start.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Do not run `cargo build` for the other binaries first.
    #[arg(long)]
    pub no_build: bool,
    /// Also start the live Foxglove view (`obqac-live`, `[live] bind_addr`) and print its URL.
    #[arg(long)]
    pub live: bool,
    /// The robot: go1 (UDP) or go2 (DDS) (default: [robot] kind).
    #[arg(long, value_parser = ["go1", "go2"])]
    pub robot: Option<String>,
    /// Track this geographic route (GeoJSON, GPX, KML or QGC WPL) instead of the scenario's path:
    /// the datum is the route's first point and the fake robot starts near it.
    #[arg(long)]
    pub route: Option<PathBuf>,
}

/// How long `obqac demo --live` waits for the live view to serve.
const LIVE_START_TIMEOUT: Duration = Duration::from_secs(20);

/// Realistic sensor imperfections of the demo: RTK-grade position noise, a good INS heading.
const DEMO_NOISE: &str = "[fake_sensors]\ngps_noise_m = [0.01, 0.01, 0.02]\nheading_noise_rad = 0.005\n\
[fake_go1]\nvelocity_tau_s = 0.1\n[fake_go2]\nvelocity_tau_s = 0.1\n[controller]\npriority = 0\n";

/// Runs `obqac demo`.
pub fn run(args: &DemoArgs) -> Result<(), CliError> {
    // First: a stop request from here on ends the demo through the stack's orderly shutdown.
    let stop = Interrupt::install().map_err(|e| CliError::Runtime(e.into()))?;
    let mut user = obqac_ipc::ConfigFile::parse(DEMO_NOISE, "demo defaults").map_err(CliError::usage)?;
    user.overlay(&load_config(args.config.as_ref())?);
    if let Some(kind) = args.controller {
        user.set("controller", "kind", kind.name());
    }
    if let Some(robot) = &args.robot {
        user.set("robot", "kind", robot.as_str());
    }
    let robot = user.section::<RobotConfig>("robot").map_err(CliError::usage)?.kind;
    if !args.no_build {
        build_binaries(robot, args.live)?;
    }
    stopped(&stop)?;
    let exp = match &args.route {
        None => Experiment::new(Some(args.scenario), &user).map_err(CliError::usage)?,
        Some(route) => {
            let mut file = args.scenario.config().map_err(CliError::usage)?;
            file.overlay(&user);
            on_route(&mut file, route)?;
            let mut exp = Experiment::new(None, &file).map_err(CliError::usage)?;
            exp.scenario = format!("{} on {}", args.scenario.name(), route.display());
            exp
        }
    };
    let q0 = Start::Random.pose(&exp.reference, &exp.sim, &mut trial_rng(args.seed, 0));
    let run_dir = std::path::absolute(&args.out).map_err(|e| CliError::Runtime(e.into()))?;
    std::fs::create_dir_all(&run_dir).map_err(|e| CliError::Runtime(e.into()))?;
    let prefix = format!("obqac_demo_{}", std::process::id());
    let spec =
        StackSpec::new(run_dir.clone(), &prefix, &exp.file, q0).map_err(|e| CliError::Runtime(e.into()))?;
    eprintln!(
        "obqac demo: {} with {} from {:.2?}, files in {}",
        exp.scenario,
        exp.spec(None, None).map_err(CliError::usage)?.label(),
        q0.as_slice(),
        run_dir.display()
    );
    let mut stack = Stack::launch(spec).map_err(|e| CliError::Runtime(e.into()))?;
    if args.live {
        let url = start_live(&mut stack, &stop)?;
        eprintln!(
            "obqac demo: live view at {url} (Foxglove: Open connection, Foxglove WebSocket; layout systemd/foxglove-layout.json)"
        );
    }
    let outcome = track(&mut stack, &exp, args.duration, &stop);
    let bad = stack.shutdown(Duration::from_secs(3));
    if let Err(CliError::Interrupted(sig)) = outcome {
        eprintln!("\nobqac demo: stopped every process of the stack; files in {}", run_dir.display());
        return Err(CliError::Interrupted(sig));
    }
    let result = outcome?;
    if !bad.is_empty() {
        let list: Vec<String> = bad.iter().map(|(n, s)| format!("{n} ({s})")).collect();
        return Err(CliError::Runtime(anyhow::anyhow!(
            "processes did not exit cleanly: {}",
            list.join(", ")
        )));
    }
    report(&run_dir, &exp, &result)
}

/// Points the configuration at the geographic route `route` with its first point as the datum:
/// the shape's placement keys go (they do not apply to a geographic route), and an open route
/// stops at its end instead of looping.
fn on_route(file: &mut obqac_ipc::ConfigFile, route: &Path) -> Result<(), CliError> {
    let abs = std::path::absolute(route).map_err(|e| CliError::Runtime(e.into()))?;
    let points = obqac_core::geo::load_route(&abs).map_err(CliError::usage)?.points;
    for key in ["centre", "scale", "rotation_rad", "csv_file"] {
        file.remove("path", key);
    }
    if file.get("path", "heading").and_then(|v| v.as_str()) == Some("file") {
        file.remove("path", "heading");
    }
    file.set("path", "kind", "geo");
    file.set("path", "geo_file", abs.display().to_string());
    file.set("gps", "datum", "route_start");
    let datum = obqac_core::geo::site::datum(file).map_err(CliError::usage)?;
    // The datum is the first point: the route is closed when its last point is within 1 cm of it.
    let [e, n] = datum.to_east_north(points[points.len() - 1]);
    if e.hypot(n) >= 0.01 {
        file.set("path", "end", "stop");
    }
    Ok(())
}

/// Starts `obqac-live` beside the stack and returns the URL it serves, read from its first line.
fn start_live(stack: &mut Stack, stop: &Interrupt) -> Result<String, CliError> {
    let rt = |e: anyhow::Error| CliError::Runtime(e);
    stack.start(LIVE).map_err(|e| rt(e.into()))?;
    let t0 = Instant::now();
    loop {
        stopped(stop)?;
        stack.check_alive().map_err(|e| rt(e.into()))?;
        let log = stack.proc(LIVE).map(|p| p.log_tail(64 * 1024)).unwrap_or_default();
        if let Some(url) = log.lines().find_map(|l| l.strip_prefix("obqac-live: serving ")) {
            return Ok(url.trim().to_string());
        }
        if t0.elapsed() > LIVE_START_TIMEOUT {
            return Err(rt(anyhow::anyhow!("{LIVE} did not start serving within {LIVE_START_TIMEOUT:?}")));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Fails with [`CliError::Interrupted`] once a stop signal came.
fn stopped(stop: &Interrupt) -> Result<(), CliError> {
    stop.signal().map_or(Ok(()), |sig| Err(CliError::Interrupted(sig)))
}

/// The live view's binary.
const LIVE: &str = "obqac-live";

/// The packages whose binaries the demo starts (the robot's processes, and [`LIVE`] with
/// `--live`), built together with this tool's package: the dependencies then get the features this
/// tool's own build gave them, so none is compiled a second time.
const STACK_PACKAGES: [&str; 4] = ["obqac", "obqac-daemon", "obqac-unitree", "obqac-sensors"];

/// The package of the Go2's bridge and fake robot (built only for a Go2 demo: the Go1's stack links
/// no DDS implementation).
const GO2_PACKAGE: &str = "obqac-go2";

/// Builds the binaries the demo starts, and only those, with this build's profile (from a source
/// tree; an installed tool finds them next to itself).
fn build_binaries(robot: RobotKind, live: bool) -> Result<(), CliError> {
    let needed = robot.processes().iter().chain(live.then_some(&LIVE));
    if std::env::var_os("CARGO").is_none() && needed.clone().all(|p| find_binary(p).is_some()) {
        return Ok(());
    }
    let release =
        std::env::current_exe().ok().is_some_and(|p| p.components().any(|c| c.as_os_str() == "release"));
    let mut cmd = crate::stack::cargo_command();
    cmd.arg("build").current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let go2 = (robot == RobotKind::Go2).then_some(&GO2_PACKAGE);
    for p in STACK_PACKAGES.iter().chain(go2).chain(live.then_some(&"obqac-live")) {
        cmd.args(["-p", p]);
    }
    cmd.arg("--bins");
    if release {
        cmd.arg("--release");
    }
    eprintln!("obqac demo: building the stack's binaries");
    let status = cmd.status().map_err(|e| CliError::Runtime(anyhow::anyhow!("running cargo build: {e}")))?;
    if !status.success() {
        return Err(CliError::Runtime(anyhow::anyhow!("cargo build failed ({status})")));
    }
    Ok(())
}

/// Waits for healthy inputs, starts tracking and follows the run to its end.
fn track(
    stack: &mut Stack,
    exp: &Experiment,
    duration: Option<f64>,
    stop: &Interrupt,
) -> Result<RunResult, CliError> {
    let rt = |e: anyhow::Error| CliError::Runtime(e);
    let mut obs = Observer::new(&stack.spec.prefix).map_err(rt)?;
    // Start as soon as the daemon accepts (inputs healthy long enough).
    let t0 = Instant::now();
    loop {
        stopped(stop)?;
        stack.check_alive().map_err(|e| CliError::Runtime(e.into()))?;
        obs.poll().map_err(rt)?;
        if obs.last_status().is_some() {
            match obs.ctl(CtlCommand::Start) {
                Ok(r) if r.outcome == CtlOutcome::Accepted as u8 => break,
                _ => {}
            }
        }
        if t0.elapsed() > Duration::from_secs(30) {
            return Err(CliError::Runtime(anyhow::anyhow!(
                "the stack did not become ready within 30 s (see the logs in {})",
                stack.spec.run_dir.display()
            )));
        }
        obs.poll_for(Duration::from_millis(100)).map_err(rt)?;
    }
    let limit = duration.map(Duration::from_secs_f64);
    let t_start = Instant::now();
    let mut last_print = Instant::now();
    let mut resumes = 0u32;
    let mut last_resume = Instant::now();
    loop {
        if let Err(e) = stopped(stop) {
            let _ = obs.ctl(CtlCommand::Stop);
            return Err(e);
        }
        stack.check_alive().map_err(|e| CliError::Runtime(e.into()))?;
        obs.poll_for(Duration::from_millis(20)).map_err(rt)?;
        let Some(s) = obs.last_status().copied() else { continue };
        if last_print.elapsed() > Duration::from_millis(250) {
            progress(&s, exp, obs.records.len());
            last_print = Instant::now();
        }
        let state = ControllerState::from_u8(s.state);
        // The demo is its own operator: after a transient hold (a stale input on a loaded machine)
        // it resumes once the daemon reports healthy inputs again.
        if state == ControllerState::Hold && last_resume.elapsed() > Duration::from_millis(200) {
            last_resume = Instant::now();
            if obs.ctl(CtlCommand::Resume).is_ok_and(|r| r.outcome == CtlOutcome::Accepted as u8) {
                resumes += 1;
            }
        }
        let done = state == ControllerState::Finished
            || obs.records.len() >= exp.reference.last_index
            || limit.is_some_and(|l| t_start.elapsed() >= l);
        if done || state == ControllerState::Fault {
            break;
        }
    }
    eprintln!();
    if resumes > 0 {
        eprintln!("obqac demo: resumed {resumes} time(s) after a transient hold (see obqac-controller.log)");
    }
    let _ = obs.ctl(CtlCommand::Stop);
    let log = std::mem::take(&mut obs.records);
    let m =
        metrics::compute(&log, &exp.control.limits.limits(), exp.ts(), obqac_core::model::Control::zeros());
    let start = log.first().map_or(obqac_core::model::State::zeros(), |r| r.q.into());
    Ok(RunResult {
        controller: exp.spec(None, None).map_err(CliError::usage)?.label(),
        start,
        log,
        metrics: m,
    })
}

fn progress(s: &obqac_ipc::ControllerStatus, exp: &Experiment, steps: usize) {
    let laps = match exp.reference.end {
        obqac_core::path::End::Loop(n) => n,
        obqac_core::path::End::Stop => 1,
    };
    eprint!(
        "\r{:<9} lap {}/{}  step {:>5}/{}  error {:.3} m {:+.3} rad  compute {:>6} ns  late {:>6} us  overruns {}   ",
        ControllerState::from_u8(s.state).name(),
        (s.lap + 1).min(laps),
        laps,
        steps,
        exp.reference.last_index,
        s.pos_err_m,
        s.heading_err_rad,
        s.compute_ns,
        s.lateness_ns / 1000,
        s.overruns
    );
    let _ = std::io::stderr().flush();
}

fn report(run_dir: &Path, exp: &Experiment, result: &RunResult) -> Result<(), CliError> {
    let table = run_table(result, &exp.scenario);
    crate::out!("{table}");
    let rt = |e: std::io::Error| CliError::Runtime(e.into());
    std::fs::write(run_dir.join("metrics.txt"), &table).map_err(rt)?;
    let json = serde_json::to_string_pretty(&super::output::RunJson::new(result, &exp.scenario, 0))
        .map_err(|e| CliError::Runtime(e.into()))?;
    std::fs::write(run_dir.join("metrics.json"), json).map_err(rt)?;
    if !result.log.is_empty() {
        let setup = exp.run_setup();
        crate::plots::plot_run(run_dir, result, &exp.reference, &setup.limits, setup.ts)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("figures: {e}")))?;
    }
    crate::outln!("figures, logs, metrics and the MCAP recording are in {}", run_dir.display());
    Ok(())
}
