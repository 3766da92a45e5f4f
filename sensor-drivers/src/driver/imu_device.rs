//! The VN-200 as a [`Device`]: binary or ASCII bytes in, an [`ImuSample`] per message out, and
//! with `imu.configure_device` the register writes of [`DeviceSetup`] after every (re)open, each
//! confirmed by the sensor's echo (the state machine is pure; this is where it is logged and fed).

use std::path::Path;

use obqac_ipc::services::{IMU_SAMPLE, IMU_STATUS};
use obqac_ipc::{DriverKind, ImuSample, NEVER};

use super::PortSettings;
use super::device::{Device, Identity};
use crate::config::ImuConfig;
use crate::framing::RejectCounts;
use crate::imu::{ImuDecoder, ImuEvent, Source};
use crate::json;
use crate::vectornav::command::binary_output_setup;
use crate::vectornav::setup::{Action, DeviceSetup, ReplyOutcome};

/// The device part of `obqac-imu`.
#[derive(Debug)]
pub struct ImuDevice {
    decoder: ImuDecoder,
    setup: Option<DeviceSetup>,
}

impl ImuDevice {
    /// The sensor of an `[imu]` section: its decoder, and its set-up when `configure_device`.
    pub fn new(cfg: &ImuConfig) -> Self {
        let setup = cfg.configure_device.then(|| {
            DeviceSetup::new(
                binary_output_setup(cfg.device_port, cfg.binary_rate_divisor, cfg.binary_common_fields),
                cfg.reply_timeout_s,
            )
        });
        Self { decoder: ImuDecoder::from_config(cfg), setup }
    }

    /// The set-up, if `configure_device`.
    pub fn setup(&self) -> Option<&DeviceSetup> {
        self.setup.as_ref()
    }
}

fn log_reply(outcome: Option<ReplyOutcome<'_>>) {
    match outcome {
        Some(ReplyOutcome::Confirmed(cmd)) => {
            tracing::info!(target: "obqac_imu", register = cmd.register, values = %cmd.values, "device confirmed register write");
        }
        Some(ReplyOutcome::Rejected { write, code }) => {
            tracing::error!(target: "obqac_imu", register = write.register, code, "device rejected register write ($VNERR)");
        }
        None => {}
    }
}

impl Device for ImuDevice {
    type Sample = ImuSample;
    type Extra = (Source, Option<f64>);

    const ID: Identity<ImuSample> = Identity {
        kind: DriverKind::Imu,
        name: "imu",
        sample_type: "ImuSample",
        node: "obqac_imu",
        samples: IMU_SAMPLE,
        status: IMU_STATUS,
    };

    fn decode(
        &mut self,
        bytes: &[u8],
        t_rx_ns: u64,
        mut on_sample: impl FnMut(ImuSample, (Source, Option<f64>)),
    ) {
        let setup = &mut self.setup;
        self.decoder.push(bytes, t_rx_ns, |ev| match ev {
            ImuEvent::Sample(s, src, tow) => on_sample(s, (src, tow)),
            ImuEvent::Register(r) => log_reply(setup.as_mut().and_then(|c| c.on_register(&r))),
            ImuEvent::DeviceError(code) => log_reply(setup.as_mut().and_then(|c| c.on_device_error(code))),
        });
    }

    fn reset(&mut self) {
        self.decoder.reset();
    }

    fn counts(&self) -> &RejectCounts {
        &self.decoder.counts
    }

    fn rx_time(s: &mut ImuSample) -> &mut u64 {
        &mut s.t_rx_ns
    }

    fn is_valid(s: &ImuSample) -> bool {
        s.flags & ImuSample::FLAG_HAS_ATTITUDE != 0
    }

    /// TimeStartup (clock 0) when the message has it, else the `$VNINS` GPS time of week
    /// (clock 1).
    fn replay_clock(s: &ImuSample, &(_, tow): &(Source, Option<f64>)) -> Option<(u8, f64)> {
        if s.sensor_time_ns != NEVER {
            Some((0, s.sensor_time_ns as f64 * 1e-9))
        } else {
            tow.map(|t| (1, t))
        }
    }

    fn json(s: &ImuSample, &(src, tow): &(Source, Option<f64>)) -> serde_json::Value {
        json::imu_sample(s, src, tow)
    }

    fn log_running(&self, device: &Path) {
        tracing::info!(target: "obqac_imu", device = %device.display(), configure = self.setup.is_some(), "obqac-imu running");
    }

    fn opened(&mut self) {
        if let Some(s) = &mut self.setup {
            s.restart();
        }
    }

    fn poll_setup(&mut self, now_ns: u64) -> Option<&[u8]> {
        let setup = self.setup.as_mut()?;
        // A write given up is followed at once by the next one.
        loop {
            match setup.poll(now_ns)? {
                Action::Send { write, attempt } => {
                    if attempt > 1 {
                        tracing::warn!(target: "obqac_imu", register = write.register, "no reply to register write; retrying");
                    }
                    break;
                }
                Action::GaveUp { write } => {
                    tracing::error!(
                        target: "obqac_imu", register = write.register,
                        "device did not confirm {:?}; giving up on it",
                        write.values
                    );
                }
            }
        }
        setup.awaited_line()
    }
}

impl<'a> From<&'a ImuConfig> for PortSettings<'a> {
    fn from(c: &'a ImuConfig) -> Self {
        PortSettings {
            device: &c.device,
            baud: c.baud,
            backoff: c.backoff(),
            status_period_s: c.status_period_s,
        }
    }
}
