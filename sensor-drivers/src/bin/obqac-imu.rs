//! `obqac-imu`: the VectorNav VN-200 driver. Reads binary or ASCII output from the sensor's serial
//! port (or a recording), optionally configures the output registers first, and publishes an
//! `ImuSample` per message plus a `DriverStatus` about once a second.

use std::collections::VecDeque;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use obqac_ipc::config::Validate;
use obqac_ipc::services::{IMU_SAMPLE, IMU_STATUS};
use obqac_ipc::{DriverKind, IpcConfig, NEVER, TopicPublisher, create_node, mono_ns};
use obqac_sensors::cli::{self, DriverArgs, DriverError, JsonOut};
use obqac_sensors::config::ImuConfig;
use obqac_sensors::driver::{
    Latency, ServiceManager, Source, StatusTracker, init_logging, stop_flag, stopped,
};
use obqac_sensors::imu::{ImuDecoder, ImuEvent};
use obqac_sensors::json;
use obqac_sensors::serial::ReadOutcome;
use obqac_sensors::vectornav::command::{WriteRegister, binary_output_setup};

#[derive(Debug, Parser)]
#[command(version, about = "VectorNav VN-200 driver of the obqac stack")]
struct Args {
    #[command(flatten)]
    common: DriverArgs,
    /// Write the output registers at start, overriding `imu.configure_device`.
    #[arg(long)]
    configure: bool,
    /// Mounting yaw offset (rad), overriding `imu.mount_yaw_offset_rad`.
    #[arg(long, allow_hyphen_values = true)]
    mount_yaw_offset: Option<f64>,
}

/// The register writes of the device configuration, sent one at a time after each (re)open.
struct Configurator {
    setup: Vec<WriteRegister>,
    pending: VecDeque<WriteRegister>,
    awaiting: Option<(WriteRegister, Instant, u32)>,
    timeout: Duration,
}

impl Configurator {
    const ATTEMPTS: u32 = 3;

    fn restart(&mut self) {
        self.pending = self.setup.iter().cloned().collect();
        self.awaiting = None;
    }

    /// Sends the next command or a retry; returns the bytes to write.
    fn poll(&mut self) -> Option<Vec<u8>> {
        let now = Instant::now();
        if let Some((cmd, sent, attempts)) = &mut self.awaiting {
            if now.duration_since(*sent) < self.timeout {
                return None;
            }
            if *attempts >= Self::ATTEMPTS {
                tracing::error!(
                    register = cmd.register,
                    "device did not confirm {:?}; giving up on it",
                    cmd.values
                );
                self.awaiting = None;
            } else {
                *attempts += 1;
                *sent = now;
                tracing::warn!(register = cmd.register, "no reply to register write; retrying");
                return Some(cmd.line());
            }
        }
        let cmd = self.pending.pop_front()?;
        let line = cmd.line();
        self.awaiting = Some((cmd, now, 1));
        Some(line)
    }

    fn on_event(&mut self, ev: &ImuEvent) {
        match ev {
            ImuEvent::Register(r) => {
                if let Some((cmd, _, _)) = &self.awaiting
                    && cmd.confirmed_by(r)
                {
                    tracing::info!(register = cmd.register, values = %cmd.values, "device confirmed register write");
                    self.awaiting = None;
                }
            }
            ImuEvent::DeviceError(code) => {
                if let Some((cmd, _, _)) = &self.awaiting {
                    tracing::error!(register = cmd.register, code, "device rejected register write ($VNERR)");
                    // Retry after the timeout, like a lost reply.
                }
            }
            ImuEvent::Sample(..) => {}
        }
    }
}

fn main() -> ExitCode {
    init_logging();
    let args = Args::parse();
    cli::exit("obqac-imu", run(args))
}

fn run(args: Args) -> Result<(), DriverError> {
    let file = args.common.load()?;
    let mut cfg: ImuConfig = file.section("imu")?;
    let ipc: IpcConfig = file.section("ipc")?;
    if let Some(d) = &args.common.device {
        cfg.device = d.clone();
    }
    if let Some(b) = args.common.baud {
        cfg.baud = b;
    }
    if let Some(o) = args.mount_yaw_offset {
        cfg.mount_yaw_offset_rad = o;
    }
    cfg.configure_device |= args.configure;
    cfg.validate().map_err(DriverError::overridden)?;
    Ok(drive(&args, &cfg, &ipc)?)
}

fn drive(args: &Args, cfg: &ImuConfig, ipc: &IpcConfig) -> anyhow::Result<()> {
    let stop = stop_flag().context("installing signal handlers")?;
    let replay = args.common.replay.is_some();
    let mut source = args.common.open_source(&cfg.device, cfg.baud, cfg.backoff())?;
    let ipc_ports = if args.common.publishes() {
        let node = create_node(ipc, "obqac_imu")?;
        let samples = TopicPublisher::new(&node, IMU_SAMPLE)?;
        let status = TopicPublisher::new(&node, IMU_STATUS)?;
        Some((node, samples, status))
    } else {
        None
    };
    let mut configurator = (cfg.configure_device && !replay).then(|| Configurator {
        setup: binary_output_setup(cfg.device_port, cfg.binary_rate_divisor, cfg.binary_common_fields),
        pending: VecDeque::new(),
        awaiting: None,
        timeout: Duration::from_secs_f64(cfg.reply_timeout_s),
    });
    let mut decoder = ImuDecoder::from_config(cfg);
    let mut status = StatusTracker::new(DriverKind::Imu, cfg.status_period_s);
    let mut latency = Latency::new(if args.common.latency_report { 1 << 20 } else { 0 });
    let mut out = JsonOut::stdout(!replay);
    let deadline = args.common.exit_after.map(|s| mono_ns() + (s * 1e9) as u64);
    let mut buf = [0u8; 4096];
    let mut manager = ServiceManager::from_env();
    manager.ready(if matches!(source, Source::Replay(_)) {
        "replaying"
    } else {
        "running; opening the port"
    });
    let mut opens_seen = 0;
    tracing::info!(device = %cfg.device.display(), configure = cfg.configure_device, "obqac-imu running");

    while !stopped(&stop) && deadline.is_none_or(|d| mono_ns() < d) {
        manager.tick(mono_ns(), source.is_open());
        let outcome = source.read(&mut buf);
        if let Some(c) = configurator.as_mut() {
            if source.open_count() != opens_seen {
                opens_seen = source.open_count();
                c.restart();
            }
            if source.is_open()
                && let (Some(line), Source::Serial(link)) = (c.poll(), &mut source)
            {
                link.write_all(&line);
            }
        }
        match outcome {
            ReadOutcome::Data(n) => {
                let t = mono_ns();
                status.bytes(n);
                decoder.push(&buf[..n], t, |ev| {
                    if let Some(c) = configurator.as_mut() {
                        c.on_event(&ev);
                    }
                    let ImuEvent::Sample(mut s, src, tow) = ev else { return };
                    if let Some(p) = source.pacer() {
                        if s.sensor_time_ns != NEVER {
                            p.sample(0, s.sensor_time_ns as f64 * 1e-9);
                        } else if let Some(tow) = tow {
                            p.sample(1, tow);
                        }
                        s.t_rx_ns = mono_ns();
                    }
                    if let Some((_, pubr, _)) = &ipc_ports
                        && let Err(e) = pubr.publish(s)
                    {
                        tracing::error!("publishing ImuSample: {e}");
                    }
                    if args.common.latency_report {
                        latency.record(mono_ns().saturating_sub(s.t_rx_ns));
                    }
                    if s.flags & obqac_ipc::ImuSample::FLAG_HAS_ATTITUDE != 0 {
                        status.last_valid_ns = s.t_rx_ns;
                    }
                    if args.common.json {
                        out.write(&json::imu_sample(&s, src, tow));
                    }
                });
            }
            ReadOutcome::Idle => {}
            ReadOutcome::Closed => {
                decoder.reset();
                if source.finished() {
                    break;
                }
            }
        }
        if out.closed() {
            break; // the --json reader went away (`| head`): stop quietly
        }
        if let Some(s) = status.due(mono_ns(), source.is_open(), &decoder.counts, source.open_count()) {
            if let Some((_, _, pubs)) = &ipc_ports
                && let Err(e) = pubs.publish(s)
            {
                tracing::error!("publishing DriverStatus: {e}");
            }
            if args.common.latency_report && !replay {
                tracing::info!("{}", latency.report("imu"));
            }
        }
    }
    if stopped(&stop) {
        manager.stopping();
    }
    tracing::info!("frames: {}", decoder.counts.summary());
    if args.common.latency_report {
        cli::report_line(&latency.report("imu"));
    }
    out.finish()
}
