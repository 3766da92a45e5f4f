//! Simulated RTK receiver and VN-200 on pseudo-terminals, for hardware-in-the-loop tests and the
//! demo. They follow the fake Go1's ground truth when it is published (else a scripted
//! trajectory) and inject the configured faults: noise, latency, dropouts, garbage bursts, a
//! fix-quality script, and ports that vanish for a while. The IMU also answers `$VNWRG` register
//! writes like the real sensor (echo, and switches its output accordingly); a vanished IMU comes
//! back with its configured (factory) output, like a power-cycled sensor.

pub mod output;
pub mod trajectory;

use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use obqac_ipc::config::in_windows;
use obqac_ipc::{GroundTruth, TopicSubscriber, mono_ns};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::config::{FakeSensorsConfig, GpsConfig, ImuConfig, ImuFormat};
use crate::driver::stopped;
use crate::frames::{Mounting, yaw_ned_from_heading_enu};
use crate::framing::Step;
use crate::geodesy::Datum;
use crate::pty::Pty;
use crate::vectornav::ascii::{self, AsciiMessage, Unchecked, push_with_xor};
use crate::vectornav::command::{REG_ASYNC_TYPE, REG_BINARY_OUTPUT_1};
use output::{Epoch, ImuOut};
use trajectory::{Truth, antenna_position, scripted};

/// What can stop the simulator.
#[derive(Debug, thiserror::Error)]
pub enum FakeError {
    /// A pseudo-terminal or its link could not be created.
    #[error("pseudo-terminal for {link}: {source}")]
    Pty {
        /// Link path.
        link: String,
        /// OS error.
        source: std::io::Error,
    },
}

fn normal(sigma: f64) -> Normal<f64> {
    Normal::new(0.0, sigma.max(0.0)).unwrap_or_else(|_| Normal::new(0.0, 0.0).expect("zero sigma"))
}

/// GGA quality at `t` from the script (the last entry at or before `t`), else the default.
pub fn scripted_quality(cfg: &FakeSensorsConfig, t: f64) -> u8 {
    cfg.gps_quality_script.iter().rfind(|[ts, _]| *ts <= t).map(|[_, q]| *q as u8).unwrap_or(cfg.gps_quality)
}

/// One simulated serial device: its pty (absent while vanished) and the bytes waiting for their
/// latency to pass.
struct Port {
    link: std::path::PathBuf,
    pty: Option<Pty>,
    queue: VecDeque<(Instant, Vec<u8>)>,
    vanished: bool,
}

impl Port {
    fn open(link: &Path) -> Result<Self, FakeError> {
        let pty =
            Pty::create(link).map_err(|e| FakeError::Pty { link: link.display().to_string(), source: e })?;
        tracing::info!(link = %link.display(), slave = %pty.slave_path().display(), "simulated port ready");
        Ok(Self { link: link.to_path_buf(), pty: Some(pty), queue: VecDeque::new(), vanished: false })
    }

    /// Applies a vanish window: close and unlink inside it, recreate after it. Returns true when
    /// the port just came back.
    fn set_vanished(&mut self, gone: bool) -> bool {
        if gone == self.vanished {
            return false;
        }
        self.vanished = gone;
        if gone {
            tracing::info!(link = %self.link.display(), "port vanishes");
            self.pty = None;
            self.queue.clear();
        } else {
            match Pty::create(&self.link) {
                Ok(p) => {
                    tracing::info!(link = %self.link.display(), "port is back");
                    self.pty = Some(p);
                }
                Err(e) => tracing::error!(link = %self.link.display(), "cannot recreate port: {e}"),
            }
        }
        !gone
    }

    fn send_later(&mut self, due: Instant, bytes: Vec<u8>) {
        if self.pty.is_some() {
            self.queue.push_back((due, bytes));
        }
    }

    fn flush_due(&mut self, now: Instant) {
        while self.queue.front().is_some_and(|(due, _)| *due <= now) {
            let (_, bytes) = self.queue.pop_front().expect("front exists");
            if let Some(p) = &self.pty
                && let Err(e) = p.write(&bytes)
            {
                tracing::debug!("pty write: {e}");
            }
        }
    }

    fn next_due(&self) -> Option<Instant> {
        self.queue.front().map(|(d, _)| *d)
    }
}

/// The simulator's state.
pub struct FakeSensors {
    cfg: FakeSensorsConfig,
    datum: Datum,
    lever_arm: [f64; 3],
    mounting: Mounting,
    rng: ChaCha8Rng,
    gps: Port,
    imu: Port,
    imu_format: ImuFormat,
    imu_fields: u16,
    imu_period: Duration,
    cmd_buf: Vec<u8>,
    start: Instant,
    start_mono_ns: u64,
    last_truth: Option<(u64, GroundTruth)>,
}

impl FakeSensors {
    /// Creates both pseudo-terminals and their links.
    pub fn new(cfg: &FakeSensorsConfig, gps: &GpsConfig, imu: &ImuConfig) -> Result<Self, FakeError> {
        Ok(Self {
            datum: gps.datum(),
            lever_arm: gps.antenna_lever_arm_m,
            mounting: Mounting::new(imu.mount_yaw_offset_rad),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            gps: Port::open(&cfg.gps_link)?,
            imu: Port::open(&cfg.imu_link)?,
            imu_format: cfg.imu_format,
            imu_fields: cfg.imu_binary_fields,
            imu_period: Duration::from_secs_f64(1.0 / cfg.imu_rate_hz),
            cmd_buf: Vec::new(),
            start: Instant::now(),
            start_mono_ns: mono_ns(),
            last_truth: None,
            cfg: cfg.clone(),
        })
    }

    /// The truth now: fresh ground truth if there is some, else the script.
    fn truth(&mut self, t_s: f64, gt: Option<&TopicSubscriber<GroundTruth>>) -> Truth {
        if let Some(sub) = gt
            && let Ok(Some(g)) = sub.latest()
        {
            self.last_truth = Some((mono_ns(), g));
        }
        let timeout_ns = (self.cfg.ground_truth_timeout_s * 1e9) as u64;
        match self.last_truth {
            Some((t, g)) if self.cfg.use_ground_truth && mono_ns().saturating_sub(t) < timeout_ns => {
                Truth { q: g.q, omega: g.u_true[0], v: g.u_true[1] }
            }
            _ => scripted(&self.cfg, t_s),
        }
    }

    fn garbage(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.rng.r#gen::<u8>()).collect()
    }

    fn gps_epoch(&mut self, t_s: f64, truth: &Truth, now: Instant) {
        if self.rng.r#gen::<f64>() < self.cfg.gps_dropout_prob {
            return;
        }
        let mut ant = antenna_position(truth.q, self.lever_arm);
        if in_windows(&self.cfg.gps_jump_windows, t_s) {
            ant[0] += self.cfg.gps_jump_m;
        }
        let n = self.cfg.gps_noise_m;
        let noisy = [
            ant[0] + normal(n[0]).sample(&mut self.rng),
            ant[1] + normal(n[1]).sample(&mut self.rng),
            ant[2] + normal(n[2]).sample(&mut self.rng),
        ];
        let unix = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        let (date, utc_s) = output::utc_of_unix(unix);
        let e = Epoch {
            date,
            utc_s,
            lla: self.datum.to_geodetic(noisy),
            quality: scripted_quality(&self.cfg, t_s),
            sats: self.cfg.sats,
            hdop: self.cfg.hdop,
            geoid_sep_m: self.cfg.geoid_sep_m,
            correction: (self.cfg.correction_age_s, self.cfg.station_id),
            sog_cog: (truth.v.abs(), yaw_ned_from_heading_enu(truth.q[0]).to_degrees().rem_euclid(360.0)),
            sigma_enu: n,
        };
        let mut bytes = Vec::with_capacity(300);
        if self.rng.r#gen::<f64>() < self.cfg.gps_garbage_prob {
            bytes = self.garbage(self.cfg.garbage_burst_len);
        }
        output::gga(&e, &mut bytes);
        if self.cfg.gps_send_gst {
            output::gst(&e, &mut bytes);
        }
        output::rmc(&e, &mut bytes);
        let due = now + Duration::from_secs_f64(self.cfg.gps_latency_s);
        self.gps.send_later(due, bytes);
    }

    fn imu_message(&mut self, t_s: f64, truth: &Truth, now: Instant) {
        if self.rng.r#gen::<f64>() < self.cfg.imu_dropout_prob {
            return;
        }
        let c = &self.cfg;
        let (nh, nt, ng, na) = (
            normal(c.heading_noise_rad),
            normal(c.tilt_noise_rad),
            normal(c.gyro_noise_rad_s),
            normal(c.accel_noise_mps2),
        );
        let r = &mut self.rng;
        let heading = truth.q[0] + nh.sample(r);
        let ypr = self.mounting.ypr_deg_from_body(heading, nt.sample(r), nt.sample(r));
        let gyro_flu = [ng.sample(r), ng.sample(r), truth.omega + ng.sample(r)];
        let accel_flu = [na.sample(r), truth.v * truth.omega + na.sample(r), 9.80665 + na.sample(r)];
        let pos = antenna_position(truth.q, [0.0; 3]);
        let (s, co) = truth.q[0].sin_cos();
        let m = ImuOut {
            time_startup_ns: mono_ns() - self.start_mono_ns + 1_000_000_000,
            ypr_deg: ypr,
            gyro: self.mounting.sensor_vector(gyro_flu),
            accel: self.mounting.sensor_vector(accel_flu),
            ins_status: c.ins_status,
            gps_time: ((t_s + 100_000.0) % 604_800.0, 2400),
            lla: self.datum.to_geodetic(pos),
            vel_ned: [truth.v * s, truth.v * co, 0.0],
        };
        let mut bytes = Vec::with_capacity(160);
        if in_windows(&self.cfg.imu_garbage_script, t_s) {
            bytes = self.garbage(self.cfg.garbage_burst_len);
        } else {
            if self.rng.r#gen::<f64>() < self.cfg.imu_garbage_prob {
                bytes = self.garbage(self.cfg.garbage_burst_len);
            }
            match self.imu_format {
                ImuFormat::Binary => output::vn_binary(&m, self.imu_fields, &mut bytes),
                ImuFormat::Vnymr => output::vnymr(&m, &mut bytes),
                ImuFormat::Vnqmr => output::vnqmr(&m, &mut bytes),
                ImuFormat::Vnins => output::vnins(&m, &mut bytes),
            }
        }
        let due = now + Duration::from_secs_f64(self.cfg.imu_latency_s);
        self.imu.send_later(due, bytes);
    }

    /// Reads register writes from the IMU driver and answers them like a VN-200.
    fn serve_commands(&mut self) {
        let Some(pty) = &self.imu.pty else { return };
        let mut buf = [0u8; 512];
        while let Ok(n) = pty.read(&mut buf) {
            if n == 0 {
                break;
            }
            self.cmd_buf.extend_from_slice(&buf[..n]);
        }
        let mut replies = Vec::new();
        loop {
            // Like a VN-200, the simulated device takes commands with `*XX` (not checked).
            match crate::vectornav::frame::extract_unchecked(&self.cmd_buf, Unchecked::Marker) {
                Step::Frame { start, end, consumed } => {
                    let line = self.cmd_buf[start..end].to_vec();
                    self.cmd_buf.drain(..consumed);
                    self.answer(&line, &mut replies);
                }
                Step::Reject { consumed, .. } => {
                    push_with_xor("VNERR,03", &mut replies);
                    self.cmd_buf.drain(..consumed);
                }
                Step::Skip { consumed, .. } => {
                    self.cmd_buf.drain(..consumed);
                }
                Step::NeedMore { start } => {
                    self.cmd_buf.drain(..start);
                    break;
                }
            }
        }
        if !replies.is_empty() {
            self.imu.send_later(Instant::now(), replies);
        }
    }

    fn answer(&mut self, line: &[u8], replies: &mut Vec<u8>) {
        match ascii::parse(ascii::body(line)) {
            Ok(AsciiMessage::Register(r)) if r.write => {
                let values = r.values().to_string();
                let fields: Vec<&str> = values.split(',').collect();
                match (r.register, fields.as_slice()) {
                    (REG_ASYNC_TYPE, [v]) => {
                        if v.trim_start_matches('0').is_empty() && self.imu_format != ImuFormat::Binary {
                            self.imu_format = ImuFormat::Binary;
                        }
                    }
                    (REG_BINARY_OUTPUT_1, [_port, div, groups, f]) => {
                        let div: u32 = div.parse().unwrap_or(0);
                        let groups = u8::from_str_radix(groups, 16).unwrap_or(0);
                        let f = u16::from_str_radix(f, 16).unwrap_or(0);
                        if div == 0 || groups != 1 || f == 0 || f & 0x8000 != 0 {
                            push_with_xor("VNERR,07", replies);
                            return;
                        }
                        self.imu_format = ImuFormat::Binary;
                        self.imu_fields = f;
                        self.imu_period = Duration::from_secs_f64(div as f64 / 800.0);
                    }
                    _ => {
                        push_with_xor("VNERR,08", replies);
                        return;
                    }
                }
                tracing::info!(register = r.register, %values, "simulated IMU: register written");
                push_with_xor(&format!("VNWRG,{:02},{values}", r.register), replies);
            }
            _ => push_with_xor("VNERR,04", replies),
        }
    }

    /// Runs until `stop` is set or `duration_s` passed.
    pub fn run(
        &mut self,
        gt: Option<&TopicSubscriber<GroundTruth>>,
        stop: &AtomicBool,
        duration_s: Option<f64>,
    ) {
        let gps_period = Duration::from_secs_f64(1.0 / self.cfg.gps_rate_hz);
        let mut next_gps = self.start;
        let mut next_imu = self.start;
        while !stopped(stop) {
            let now = Instant::now();
            let t_s = now.duration_since(self.start).as_secs_f64();
            if duration_s.is_some_and(|d| t_s >= d) {
                break;
            }
            self.gps.set_vanished(in_windows(&self.cfg.gps_vanish, t_s));
            if self.imu.set_vanished(in_windows(&self.cfg.imu_vanish, t_s)) {
                // Like a power-cycled sensor whose settings were not saved: factory output again,
                // so the driver must configure it anew after reopening.
                self.imu_format = self.cfg.imu_format;
                self.imu_fields = self.cfg.imu_binary_fields;
                self.imu_period = Duration::from_secs_f64(1.0 / self.cfg.imu_rate_hz);
            }
            if now >= next_gps {
                let truth = self.truth(t_s, gt);
                self.gps_epoch(t_s, &truth, now);
                next_gps += gps_period;
                if next_gps < now {
                    next_gps = now + gps_period;
                }
            }
            if now >= next_imu {
                let truth = self.truth(t_s, gt);
                self.imu_message(t_s, &truth, now);
                next_imu += self.imu_period;
                if next_imu < now {
                    next_imu = now + self.imu_period;
                }
            }
            self.serve_commands();
            self.gps.flush_due(now);
            self.imu.flush_due(now);
            let mut wake = next_gps.min(next_imu);
            for d in [self.gps.next_due(), self.imu.next_due()].into_iter().flatten() {
                wake = wake.min(d);
            }
            // Wake at least every 2 ms to serve commands promptly.
            let sleep = wake.saturating_duration_since(Instant::now()).min(Duration::from_millis(2));
            if !sleep.is_zero() {
                std::thread::sleep(sleep);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quality_script_steps() {
        let cfg = FakeSensorsConfig {
            gps_quality_script: vec![[0.0, 4.0], [1.0, 5.0], [2.0, 0.0], [3.0, 4.0]],
            gps_quality: 1,
            ..Default::default()
        };
        let q: Vec<u8> = [0.5, 1.5, 2.5, 3.5].iter().map(|t| scripted_quality(&cfg, *t)).collect();
        assert_eq!(q, vec![4, 5, 0, 4]);
        let cfg =
            FakeSensorsConfig { gps_quality_script: vec![[1.0, 5.0]], gps_quality: 4, ..Default::default() };
        assert_eq!(scripted_quality(&cfg, 0.5), 4);
    }
}
