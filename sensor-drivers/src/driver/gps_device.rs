//! The RTK GNSS receiver as a [`Device`]: NMEA bytes in, a [`GnssFix`] per GGA epoch out. No
//! set-up step (the receiver is configured once by hand, see the README).

use std::path::Path;

use obqac_ipc::services::{GNSS_FIX, GNSS_STATUS};
use obqac_ipc::{DriverKind, GnssFix};

use super::PortSettings;
use super::device::{Device, Identity};
use crate::config::GpsConfig;
use crate::framing::RejectCounts;
use crate::gps::GpsDecoder;
use crate::json;

/// The device part of `obqac-gps`.
#[derive(Debug)]
pub struct GpsDevice {
    decoder: GpsDecoder,
    min_quality: u8,
}

impl GpsDevice {
    /// The receiver of a `[gps]` section (gate, datum).
    pub fn new(cfg: &GpsConfig) -> Self {
        Self { decoder: GpsDecoder::new(cfg), min_quality: cfg.min_quality }
    }
}

impl Device for GpsDevice {
    type Sample = GnssFix;
    type Extra = ();

    const ID: Identity<GnssFix> = Identity {
        kind: DriverKind::Gnss,
        name: "gps",
        sample_type: "GnssFix",
        node: "obqac_gps",
        samples: GNSS_FIX,
        status: GNSS_STATUS,
    };

    fn decode(&mut self, bytes: &[u8], t_rx_ns: u64, mut on_sample: impl FnMut(GnssFix, ())) {
        self.decoder.push(bytes, t_rx_ns, |fix| on_sample(*fix, ()));
    }

    fn reset(&mut self) {
        self.decoder.reset();
    }

    fn counts(&self) -> &RejectCounts {
        &self.decoder.counts
    }

    fn rx_time(fix: &mut GnssFix) -> &mut u64 {
        &mut fix.t_rx_ns
    }

    fn is_valid(fix: &GnssFix) -> bool {
        fix.position_valid()
    }

    fn replay_clock(fix: &GnssFix, _: &()) -> Option<(u8, f64)> {
        Some((0, fix.utc_time_s))
    }

    fn json(fix: &GnssFix, _: &()) -> serde_json::Value {
        json::gnss_fix(fix)
    }

    fn log_running(&self, device: &Path) {
        tracing::info!(target: "obqac_gps", device = %device.display(), min_quality = self.min_quality, "obqac-gps running");
    }
}

impl<'a> From<&'a GpsConfig> for PortSettings<'a> {
    fn from(c: &'a GpsConfig) -> Self {
        PortSettings {
            device: &c.device,
            baud: c.baud,
            backoff: c.backoff(),
            status_period_s: c.status_period_s,
        }
    }
}
