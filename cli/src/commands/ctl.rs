//! `obqac ctl`: operator commands to the `obqac-controller` of a configuration (found through its
//! `[ipc] prefix`), over the iceoryx2 request-response service `controller/ctl`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};
use obqac_ipc::{
    ControllerState, ControllerStatus, CtlClient, CtlCommand, CtlOutcome, CtlReply, IpcConfig, NEVER,
    RecorderState, create_node,
};

use super::{CliError, load_config};
use obqac_daemon::prepared::Prepared;
use obqac_daemon::reload::cause_names;
use obqac_ipc::rt_thread::CpuLatencyState;

/// The operator's verbs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Verb {
    /// Start tracking (from idle).
    Start,
    /// Stop: hold and go to idle (clears a fault).
    Stop,
    /// Hold until `resume`.
    Pause,
    /// Resume tracking after a hold.
    Resume,
    /// Print the daemon's state, pose, reference, errors, loop statistics and input ages.
    Status,
    /// Re-read and validate the configuration file (like SIGHUP) and report the outcome.
    Reload,
}

impl Verb {
    fn command(self) -> CtlCommand {
        match self {
            Self::Start => CtlCommand::Start,
            Self::Stop => CtlCommand::Stop,
            Self::Pause => CtlCommand::Pause,
            Self::Resume => CtlCommand::Resume,
            Self::Status => CtlCommand::Status,
            Self::Reload => CtlCommand::Reload,
        }
    }
}

/// Arguments of `obqac ctl`.
#[derive(Args, Debug, Clone)]
pub struct CtlArgs {
    /// The stack's configuration file (its `[ipc] prefix` names the daemon).
    #[arg(long, default_value = obqac_ipc::config::DEFAULT_CONFIG_PATH)]
    pub config: PathBuf,
    /// What to do.
    #[arg(value_enum)]
    pub verb: Verb,
    /// How long to wait for the daemon's answer, ms.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Print the reply as JSON.
    #[arg(long)]
    pub json: bool,
}

fn ms(ns: u64) -> String {
    if ns == NEVER { "never".into() } else { format!("{:.1} ms", ns as f64 * 1e-6) }
}

fn v4(v: &[f64; 4]) -> String {
    format!("theta {:.4}, x {:.4}, y {:.4}, z {:.4}", v[0], v[1], v[2], v[3])
}

/// Names of the status warning bits, joined by `+` (`none` when clear).
pub fn warning_names(w: u8) -> String {
    let names = obqac_daemon::view::warning_names(w);
    if names.is_empty() { "none".into() } else { names.join("+") }
}

/// The human-readable status of a reply.
pub fn status_text(r: &CtlReply) -> String {
    let s = &r.status;
    let u = s.u;
    [
        format!("state          {}", ControllerState::from_u8(s.state).name()),
        format!("hold causes    {}", cause_names(s.hold_causes)),
        format!("warnings       {}", warning_names(s.warnings)),
        format!("pose           {}", v4(&s.pose)),
        format!("reference      {} (k = {}, lap {})", v4(&s.reference), s.ref_index, s.lap),
        format!("errors         position {:.4} m, heading {:.4} rad", s.pos_err_m, s.heading_err_rad),
        format!("command        omega_z {:.4}, v_x {:.4}, v_y {:.4}, v_z {:.4}", u[0], u[1], u[2], u[3]),
        format!(
            "input ages     gnss {}, imu {}, robot {}; healthy for {}",
            ms(s.input_age_ns[0]),
            ms(s.input_age_ns[1]),
            ms(s.input_age_ns[2]),
            ms(r.healthy_for_ns)
        ),
        format!(
            "loop           cycle {}, lateness p99 {} (max {}), compute p99 {} (max {})",
            s.cycle,
            ms(r.lateness_p99_ns),
            ms(r.lateness_max_ns),
            ms(r.compute_p99_ns),
            ms(r.compute_max_ns)
        ),
        format!(
            "deadlines      {} misses, {} skipped slots, {} telemetry drops",
            s.overruns, s.missed_cycles, r.telemetry_drops
        ),
        format!(
            "config         generation {}, {} reloads processed, {} rejected; pid {}",
            r.config_generation, r.reloads_processed, r.reload_failures, r.pid
        ),
        format!("config file    {} (digest {:016x})", r.origin(), r.config_digest),
        format!("recorder       {}", recorder_text(r)),
        format!("cpu latency    {}", cpu_latency_text(r)),
        format!("power          {}", power_text(s.power_w)),
        format!("remote         {}", remote_text(s)),
        format!("safety trips   {}", safety_trips_text(r)),
    ]
    .join("\n")
}

/// The safety-net causes with their trip counts since the controller started.
fn safety_trips(r: &CtlReply) -> impl Iterator<Item = (&'static str, u32)> + '_ {
    ControllerStatus::HOLD_CAUSE_NAMES[12..].iter().zip(r.safety_trips).map(|((_, name), n)| (*name, n))
}

/// "geofence 0, off_path 1, ...".
fn safety_trips_text(r: &CtlReply) -> String {
    safety_trips(r).map(|(name, n)| format!("{name} {n}")).collect::<Vec<_>>().join(", ")
}

/// The robot's electrical power in words: "123.4 W" or "unknown (no fresh robot state)".
pub fn power_text(w: f64) -> String {
    if w.is_finite() {
        format!("{w:.1} W")
    } else {
        "unknown (no fresh robot state with cell voltages)".into()
    }
}

/// What the remote did since start, and which buttons it holds now.
pub fn remote_text(s: &obqac_ipc::ControllerStatus) -> String {
    format!(
        "{} pauses, {} resumes ({} refused), {} takeovers (last: {}), {} implausible blocks; buttons now {}",
        s.remote_pauses,
        s.remote_resumes,
        s.remote_refused,
        s.remote_takeovers,
        obqac_ipc::remote::TakeoverCause::from_u8(s.remote_last_takeover).name(),
        s.remote_invalid,
        obqac_ipc::remote::combo_name(s.remote_buttons)
    )
}

/// The recorder's state in words: "recording", "disabled" or "stopped: No space left on device".
pub fn recorder_text(r: &CtlReply) -> String {
    match RecorderState::from_u8(r.recorder) {
        RecorderState::Stopped if r.recorder_errno != 0 => {
            let e = std::io::Error::from_raw_os_error(r.recorder_errno).to_string();
            // "No space left on device (os error 28)" -> "No space left on device"
            let words = e.split(" (os error").next().unwrap_or(&e).to_string();
            format!("stopped: {words}")
        }
        RecorderState::Stopped => "stopped (see the daemon's log)".into(),
        s => s.name().into(),
    }
}

/// The daemon's CPU latency request in words: "held (0 us)", "off (cpu_latency_us = -1)" or
/// "not held: no permission (Permission denied; asked 0 us)".
pub fn cpu_latency_text(r: &CtlReply) -> String {
    CpuLatencyState::from_u8(r.cpu_latency).describe(r.cpu_latency_errno, r.cpu_latency_us)
}

fn reply_json(r: &CtlReply) -> serde_json::Value {
    let s = &r.status;
    serde_json::json!({
        "command": CtlCommand::from_u8(r.command).map_or("unknown", |c| c.name()),
        "outcome": CtlOutcome::from_u8(r.outcome).describe(),
        "accepted": r.outcome == CtlOutcome::Accepted as u8,
        "state": ControllerState::from_u8(s.state).name(),
        "hold_causes": cause_names(s.hold_causes),
        "warnings": warning_names(s.warnings),
        "pose": s.pose.map(|x| if x.is_finite() { Some(x) } else { None }),
        "reference": s.reference.map(|x| if x.is_finite() { Some(x) } else { None }),
        "u": s.u,
        "pos_err_m": if s.pos_err_m.is_finite() { Some(s.pos_err_m) } else { None },
        "ref_index": s.ref_index,
        "cycle": s.cycle,
        "overruns": s.overruns,
        "missed_cycles": s.missed_cycles,
        "input_age_ns": s.input_age_ns,
        "lateness_p99_ns": r.lateness_p99_ns,
        "lateness_max_ns": r.lateness_max_ns,
        "compute_p99_ns": r.compute_p99_ns,
        "config_generation": r.config_generation,
        "reloads_processed": r.reloads_processed,
        "reload_failures": r.reload_failures,
        "safety_trips": safety_trips(r).map(|(name, n)| (name.to_string(), serde_json::json!(n))).collect::<serde_json::Map<_, _>>(),
        "telemetry_drops": r.telemetry_drops,
        "pid": r.pid,
        "accepted_generation": r.accepted_generation,
        "config_file": r.origin(),
        "config_digest": format!("{:016x}", r.config_digest),
        "recorder": recorder_text(r),
        "cpu_latency": cpu_latency_text(r),
        "cpu_latency_held": r.cpu_latency == CpuLatencyState::Held as u8,
        "cpu_latency_us": r.cpu_latency_us,
        "power_w": if s.power_w.is_finite() { Some(s.power_w) } else { None },
        "remote": {
            "pauses": s.remote_pauses,
            "resumes": s.remote_resumes,
            "refused": s.remote_refused,
            "takeovers": s.remote_takeovers,
            "last_takeover": obqac_ipc::remote::TakeoverCause::from_u8(s.remote_last_takeover).name(),
            "implausible": s.remote_invalid,
            "buttons": obqac_ipc::remote::combo_name(s.remote_buttons),
        },
    })
}

/// Sends one command and waits for the answer.
pub fn call(ipc: &IpcConfig, command: CtlCommand, timeout: Duration) -> Result<CtlReply, CliError> {
    let node = create_node(ipc, &format!("obqac_ctl_{}", std::process::id()))
        .map_err(|e| CliError::Runtime(e.into()))?;
    let mut client = CtlClient::new(&node, ipc).map_err(|e| CliError::Runtime(e.into()))?;
    client.call(command, timeout).map_err(|e| CliError::Runtime(e.into()))
}

/// After an accepted `reload`: waits until the daemon processed it and, when the file was valid,
/// until the loop runs the generation it became (or a newer one).
fn wait_for_reload(ipc: &IpcConfig, sent: &CtlReply, timeout: Duration) -> Result<CtlReply, CliError> {
    let deadline = Instant::now() + timeout.max(Duration::from_secs(5));
    loop {
        std::thread::sleep(Duration::from_millis(20));
        let r = call(ipc, CtlCommand::Status, timeout)?;
        let processed = r.reloads_processed > sent.reloads_processed;
        let rejected = r.reload_failures > sent.reload_failures;
        if processed && (rejected || r.config_generation >= r.accepted_generation) {
            return Ok(r);
        }
        if Instant::now() > deadline {
            return Err(CliError::Runtime(anyhow::anyhow!("the daemon did not process the reload in time")));
        }
    }
}

/// What `reload` reports: the generation now running, the file it came from, and whether that is
/// the file on disk now.
fn reload_text(r: &CtlReply, config: &std::path::Path) -> String {
    let on_disk = std::fs::read(r.origin())
        .or_else(|_| std::fs::read(config))
        .map(|b| obqac_ipc::config::fnv1a64(&b) == r.config_digest);
    let disk = match on_disk {
        Ok(true) => "the file on disk now",
        Ok(false) => "the file on disk has changed since",
        Err(_) => "the file cannot be read here",
    };
    format!(
        "reloaded: generation {} is running, from {} (digest {:016x}, {disk})",
        r.config_generation,
        r.origin(),
        r.config_digest
    )
}

/// Runs `obqac ctl`.
pub fn run(args: &CtlArgs) -> Result<(), CliError> {
    let file = load_config(Some(&args.config))?;
    let ipc: IpcConfig = file.section("ipc").map_err(CliError::usage)?;
    let timeout = Duration::from_millis(args.timeout_ms);
    let reply = call(&ipc, args.verb.command(), timeout)?;
    let outcome = CtlOutcome::from_u8(reply.outcome);
    let mut final_reply = reply;
    if args.verb == Verb::Reload && outcome == CtlOutcome::Accepted {
        final_reply = wait_for_reload(&ipc, &reply, timeout)?;
    }
    if args.json {
        crate::outln!(
            "{}",
            serde_json::to_string_pretty(&reply_json(&final_reply)).expect("JSON of plain values")
        );
    }
    if outcome != CtlOutcome::Accepted {
        if !args.json {
            eprintln!("{}", status_text(&reply));
        }
        let standing = if outcome == CtlOutcome::SafetyFault {
            let safety = reply.status.hold_causes & obqac_daemon::safety::SAFETY_CAUSES;
            format!(": {}", cause_names(safety))
        } else {
            String::new()
        };
        return Err(CliError::Runtime(anyhow::anyhow!(
            "{}: {}{standing}",
            args.verb.command().name(),
            outcome.describe()
        )));
    }
    if args.verb == Verb::Reload {
        if final_reply.reload_failures > reply.reload_failures {
            // Say why, from the same file the daemon read.
            let why = match Prepared::from_file(&load_config(Some(&args.config))?, None) {
                Err(e) => e.to_string(),
                Ok(_) => "see the daemon's log".into(),
            };
            return Err(CliError::Runtime(anyhow::anyhow!(
                "reload rejected, the daemon keeps generation {}: {why}",
                final_reply.config_generation
            )));
        }
        if !args.json {
            crate::outln!("{}", reload_text(&final_reply, &args.config));
        }
        return Ok(());
    }
    if !args.json {
        match args.verb {
            Verb::Status => crate::outln!("{}", status_text(&final_reply)),
            v => crate::outln!(
                "{}: accepted (state was {})",
                v.command().name(),
                ControllerState::from_u8(reply.status.state).name()
            ),
        }
    }
    Ok(())
}
