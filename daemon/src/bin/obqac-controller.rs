//! `obqac-controller`: the real-time path-tracking daemon. Reads `--config FILE`, opens its iceoryx2
//! services in `[ipc] prefix`, and runs the configured controller on an absolute time grid. The robot
//! never moves at start-up: tracking begins only on `obqac ctl start`.
//!
//! Signals: SIGHUP reloads the file (validated off the loop; an invalid file is logged and ignored),
//! SIGTERM/SIGINT publish hold for three cycles and exit 0. systemd: READY/RELOADING/WATCHDOG/STATUS
//! when `NOTIFY_SOCKET` is set.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::recorder::Recorder;
use obqac_daemon::runtime::{self, Handover};
use obqac_daemon::supervisor::Supervisor;
use obqac_daemon::telemetry::{self, Shared};
use obqac_ipc::ConfigFile;
use obqac_ipc::sd_notify::SdNotify;

/// The loop thread's small allocations (iceoryx2's loan records) come from a fixed pool.
#[global_allocator]
static ALLOCATOR: obqac_ipc::pool_alloc::PoolAllocator =
    obqac_ipc::pool_alloc::PoolAllocator::new(std::alloc::System);

#[derive(Parser, Debug)]
#[command(name = "obqac-controller", version, about = "OBQAC real-time path-tracking daemon")]
struct Args {
    /// The stack's configuration file.
    #[arg(long, default_value = obqac_ipc::config::DEFAULT_CONFIG_PATH)]
    config: PathBuf,
    /// Validate the configuration and exit (status 0 when valid, 2 when not).
    #[arg(long)]
    check: bool,
}

fn main() -> ExitCode {
    obqac_ipc::logging::init("info");
    let args = Args::parse();
    let prepared = match ConfigFile::load(&args.config)
        .map_err(anyhow::Error::from)
        .and_then(|f| Prepared::from_file(&f, None).map_err(anyhow::Error::from))
    {
        Ok(p) => Box::new(p),
        Err(e) => {
            tracing::error!("{}: {e:#}", args.config.display());
            return ExitCode::from(2);
        }
    };
    if args.check {
        return match obqac_ipc::exit::write_stdout(format_args!("{}: valid\n", args.config.display())) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                tracing::error!("writing to stdout: {e}");
                ExitCode::from(1)
            }
        };
    }
    match run(args, prepared) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(args: Args, prepared: Box<Prepared>) -> anyhow::Result<()> {
    let shared = Arc::new(Shared::default());
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&shared.term)).context("installing signal handlers")?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&shared.hup))
        .context("installing signal handlers")?;

    let cfg = prepared.cfg.clone();
    let recorder = if cfg.recorder.enabled {
        match Recorder::create(&cfg.recorder, "obqac", prepared.generation, &prepared.toml) {
            Ok(mut r) => {
                tracing::info!("recording to {}", r.files()[0].display());
                r.set_reference(prepared.reference.clone());
                r.set_datum(cfg.datum);
                Ok(Some(r))
            }
            Err(e) => {
                tracing::error!("recorder: {e}; running without recording");
                Err(e)
            }
        }
    } else {
        Ok(None)
    };
    let (tx, rx) = telemetry::channel(telemetry::QUEUE_CAPACITY);
    // One configuration in flight to the loop; a newer one waits in the supervisor.
    let (to_loop, incoming) = rtrb::RingBuffer::new(1);
    let (retired, from_loop) = rtrb::RingBuffer::new(4);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let kind = prepared.spec.label();
    let period = cfg.controller().period_s;
    let handle = runtime::spawn(prepared, tx, Arc::clone(&shared), Handover { incoming, retired }, ready_tx)
        .context("spawning the loop thread")?;
    let setup = match ready_rx.recv_timeout(Duration::from_secs(10)) {
        Ok(Ok(setup)) => setup,
        Ok(Err(e)) => {
            let _ = handle.join();
            anyhow::bail!("cannot open the iceoryx2 services: {e}");
        }
        Err(_) => anyhow::bail!("the loop thread did not start within 10 s"),
    };
    match &setup.pinned {
        Some(Ok(core)) => tracing::info!("loop thread pinned to core {core}"),
        Some(Err(e)) => tracing::warn!("{e}; running unpinned"),
        None => {}
    }
    match &setup.fifo {
        Some(Ok(p)) => tracing::info!("loop thread SCHED_FIFO priority {p}"),
        Some(Err(e)) => tracing::warn!("{e}; running SCHED_OTHER"),
        None => tracing::info!("controller.priority = 0: running SCHED_OTHER"),
    }
    if let Some(Err(e)) = &setup.mlock {
        tracing::warn!("{e}; memory not locked");
    }
    if let Err(e) = &setup.slack {
        tracing::warn!("{e}; default timer slack");
    }
    if let Some(Err(e)) = &setup.cpu_latency {
        tracing::warn!("{e} (continuing without it)");
    }
    // `setup` holds the CPU latency request until this function returns, i.e. until exit.
    let sd = SdNotify::from_env();
    tracing::info!(
        "obqac-controller ready: {kind} at {:.1} Hz, ipc.prefix `{}`, CPU latency request {}, idle until `obqac ctl start`",
        1.0 / period,
        cfg.ipc.prefix,
        setup.cpu_latency_text()
    );
    sd.ready("idle (generation 1)");
    let mut sup =
        Supervisor::new(args.config, cfg.clone(), Arc::clone(&shared), to_loop, from_loop, rx, recorder, sd);
    sup.watch_drivers(&cfg.ipc);
    let mut stopping_logged = false;
    while !shared.loop_done.load(Ordering::Acquire) {
        if shared.term.load(Ordering::Relaxed) && !stopping_logged {
            stopping_logged = true;
            tracing::info!("termination requested: publishing hold, then exiting");
        }
        let hup = shared.hup.swap(false, Ordering::Relaxed);
        let ctl = shared.reload_requested.swap(false, Ordering::Relaxed);
        if (hup || ctl) && !stopping_logged {
            tracing::info!("reload requested ({})", if hup { "SIGHUP" } else { "obqac ctl reload" });
            sup.reload();
        }
        sup.poll();
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = handle.join();
    sup.finish();
    SdNotify::from_env().stopping();
    tracing::info!("stopped (generation {})", sup.generation());
    Ok(())
}
