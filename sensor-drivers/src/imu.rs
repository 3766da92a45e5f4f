//! From VectorNav frames to [`ImuSample`]s in the stack's frames (via [`crate::frames`]), plus the
//! register replies the device-configuration step waits for.

use obqac_ipc::{ImuSample, NEVER};

use crate::frames::{Mounting, ypr_deg_of_quat_xyzw};
use crate::framing::{Reject, RejectCounts, RxBuffer, Step};
use crate::gps::printable;
use crate::nmea::frame::split_sentence;
use crate::ratelog::RateLimit;
use crate::vectornav::ascii::{self, AsciiMessage, RegisterReply};
use crate::vectornav::binary::{self, BinaryPacket, MAX_PACKET};
use crate::vectornav::frame::{self, Kind};
use crate::vectornav::{INS_STATUS_ERRORS, ins_mode, mask_ins_status};

/// Which message a sample came from (for `--json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Binary output packet.
    Binary,
    /// `$VNYMR`.
    Ymr,
    /// `$VNQMR`.
    Qmr,
    /// `$VNINS`.
    Ins,
}

impl Source {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Source::Binary => "binary",
            Source::Ymr => "vnymr",
            Source::Qmr => "vnqmr",
            Source::Ins => "vnins",
        }
    }
}

/// A decoded IMU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImuEvent {
    /// An attitude/rate sample (seq and receive time filled in), with its source and, for
    /// `$VNINS`, the GPS time of week.
    Sample(ImuSample, Source, Option<f64>),
    /// A register read/write reply.
    Register(RegisterReply),
    /// `$VNERR` with its code.
    DeviceError(u8),
}

/// The sample fields common to every source, filled from sensor-frame values.
fn fill(
    s: &mut ImuSample,
    m: &Mounting,
    ypr_deg: Option<[f64; 3]>,
    gyro: Option<[f64; 3]>,
    accel: Option<[f64; 3]>,
    status: Option<u16>,
) {
    if let Some(ypr) = ypr_deg.filter(|v| v.iter().all(|x| x.is_finite())) {
        let a = m.attitude_from_ypr_deg(ypr);
        s.ypr_ned_deg = ypr;
        s.heading_enu_rad = a.heading_enu;
        s.roll_rad = a.roll_flu;
        s.pitch_rad = a.pitch_flu;
        s.flags |= ImuSample::FLAG_HAS_ATTITUDE;
    }
    if let Some(g) = gyro.filter(|v| v.iter().all(|x| x.is_finite())) {
        s.gyro_flu = m.body_vector(g);
        s.flags |= ImuSample::FLAG_HAS_GYRO;
    }
    if let Some(a) = accel.filter(|v| v.iter().all(|x| x.is_finite())) {
        s.accel_flu = m.body_vector(a);
    }
    if let Some(raw) = status {
        let st = mask_ins_status(raw);
        s.ins_status = st;
        s.ins_mode = ins_mode(st);
        s.flags |= ImuSample::FLAG_HAS_INS_STATUS;
        if st & INS_STATUS_ERRORS != 0 {
            s.flags |= ImuSample::FLAG_SENSOR_ERROR;
        }
    }
}

fn f3(v: Option<[f32; 3]>) -> Option<[f64; 3]> {
    v.map(|a| a.map(f64::from))
}

/// Sample of a decoded binary packet; `None` when it carries none of the attitude/rate fields.
pub fn sample_from_binary(p: &BinaryPacket, m: &Mounting) -> Option<ImuSample> {
    let ypr = f3(p.ypr_deg).or_else(|| p.quaternion_xyzw.map(|q| ypr_deg_of_quat_xyzw(q.map(f64::from))));
    if ypr.is_none() && p.angular_rate.is_none() {
        return None;
    }
    let mut s = ImuSample { sensor_time_ns: p.time_startup_ns.unwrap_or(NEVER), ..ImuSample::default() };
    fill(&mut s, m, ypr, f3(p.angular_rate), f3(p.accel), p.ins_status);
    Some(s)
}

/// Sample of an ASCII message, with its source and GPS time of week; `None` for other messages.
pub fn sample_from_ascii(msg: &AsciiMessage, m: &Mounting) -> Option<(ImuSample, Source, Option<f64>)> {
    let mut s = ImuSample::default();
    match msg {
        AsciiMessage::Ymr(y) => {
            fill(&mut s, m, Some(y.ypr_deg), Some(y.gyro), Some(y.accel), None);
            Some((s, Source::Ymr, None))
        }
        AsciiMessage::Qmr(q) => {
            fill(&mut s, m, Some(ypr_deg_of_quat_xyzw(q.quat_xyzw)), Some(q.gyro), Some(q.accel), None);
            Some((s, Source::Qmr, None))
        }
        AsciiMessage::Ins(i) => {
            fill(&mut s, m, Some(i.ypr_deg), None, None, Some(i.status));
            Some((s, Source::Ins, Some(i.tow_s)))
        }
        _ => None,
    }
}

/// Streaming IMU decoder: bytes in, samples and replies out. Never panics on any input.
#[derive(Debug)]
pub struct ImuDecoder {
    rx: RxBuffer,
    /// Accepted and rejected frame counts.
    pub counts: RejectCounts,
    mounting: Mounting,
    seq: u64,
    log_limit: RateLimit,
}

impl ImuDecoder {
    /// A decoder for a sensor mounted with `mount_yaw_offset_rad`.
    pub fn new(mount_yaw_offset_rad: f64) -> Self {
        Self {
            rx: RxBuffer::new(MAX_PACKET * 2),
            counts: RejectCounts::default(),
            mounting: Mounting::new(mount_yaw_offset_rad),
            seq: 0,
            log_limit: RateLimit::new(1_000_000_000),
        }
    }

    /// Forgets partial input (after a reopen).
    pub fn reset(&mut self) {
        self.rx.clear();
    }

    /// Feeds one read's bytes received at `t_ns`.
    pub fn push(&mut self, bytes: &[u8], t_ns: u64, mut on_event: impl FnMut(ImuEvent)) {
        self.rx.push(bytes, t_ns);
        loop {
            let data = self.rx.data();
            if data.is_empty() {
                break;
            }
            match frame::extract(data) {
                Step::Frame { start, end, consumed } => {
                    let t = self.rx.stamp(start);
                    let f = &data[start..end];
                    match Self::decode(f, &self.mounting) {
                        Ok(Some(mut ev)) => {
                            self.counts.ok += 1;
                            if let ImuEvent::Sample(s, _, _) = &mut ev {
                                s.t_rx_ns = t;
                                s.seq = self.seq;
                                self.seq += 1;
                            }
                            on_event(ev);
                        }
                        Ok(None) => self.counts.ok += 1,
                        Err(why) => {
                            self.counts.reject(why);
                            if let Some(n) = self.log_limit.allow(t_ns) {
                                tracing::debug!(
                                    reason = why.name(),
                                    suppressed = n,
                                    "rejected VectorNav frame {:?}",
                                    printable(f)
                                );
                            }
                        }
                    }
                    self.rx.consume(consumed);
                }
                Step::Reject { consumed, why, .. } => {
                    self.counts.reject(why);
                    if let Some(n) = self.log_limit.allow(t_ns) {
                        let shown = &data[..consumed.clamp(1, data.len())];
                        tracing::debug!(
                            reason = why.name(),
                            suppressed = n,
                            "rejected VectorNav bytes {:?}",
                            printable(shown)
                        );
                    }
                    self.rx.consume(consumed);
                }
                Step::Skip { consumed, garbage } => {
                    self.counts.garbage_bytes += garbage as u64;
                    self.rx.consume(consumed);
                }
                Step::NeedMore { start } => {
                    self.rx.consume(start);
                    break;
                }
            }
        }
    }

    fn decode(f: &[u8], m: &Mounting) -> Result<Option<ImuEvent>, Reject> {
        match frame::kind(f) {
            Kind::Binary => {
                let p = binary::decode(f).map_err(|_| Reject::Checksum)?;
                Ok(sample_from_binary(&p, m).map(|s| ImuEvent::Sample(s, Source::Binary, None)))
            }
            Kind::Ascii => {
                let (body, _) = split_sentence(f).ok_or(Reject::NoChecksum)?;
                let msg = ascii::parse(body).map_err(|_| Reject::Syntax)?;
                Ok(match msg {
                    AsciiMessage::Register(r) => Some(ImuEvent::Register(r)),
                    AsciiMessage::Error(c) => Some(ImuEvent::DeviceError(c)),
                    other => sample_from_ascii(&other, m).map(|(s, src, tow)| ImuEvent::Sample(s, src, tow)),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vectornav::binary::{common, encode_common};

    fn samples(d: &mut ImuDecoder, bytes: &[u8]) -> Vec<ImuSample> {
        let mut out = vec![];
        d.push(bytes, 5, |e| {
            if let ImuEvent::Sample(s, _, _) = e {
                out.push(s)
            }
        });
        out
    }

    #[test]
    fn vnins_vector_to_enu_sample() {
        let line = b"$VNINS,224159.474991,2048,8085,-149.042,+013.639,+010.915,+40.09623362,-088.20139124,+00204.179,+000.023,+000.007,-000.248,20.5,02.5,0.20*6F\r\n";
        let s = samples(&mut ImuDecoder::new(0.0), line);
        assert_eq!(s.len(), 1);
        let s = s[0];
        // theta = 90 - (-149.042) = 239.042 deg -> wrapped -120.958 deg.
        assert!((s.heading_enu_rad.to_degrees() + 120.958).abs() < 1e-9);
        assert!((s.pitch_rad.to_degrees() + 13.639).abs() < 1e-9);
        assert!((s.roll_rad.to_degrees() - 10.915).abs() < 1e-9);
        assert_eq!((s.ins_status, s.ins_mode), (0x0005, 1));
        assert_eq!(s.sensor_time_ns, NEVER);
        assert!(s.flags & ImuSample::FLAG_HAS_GYRO == 0);
    }

    #[test]
    fn binary_sample_with_quaternion_only_and_errors() {
        let h = f32::to_radians(15.0);
        let src = BinaryPacket {
            time_startup_ns: Some(1_000_000),
            quaternion_xyzw: Some([0.0, 0.0, h.sin(), h.cos()]),
            angular_rate: Some([0.0, 0.0, 0.5]),
            ins_status: Some(0x0012),
            ..Default::default()
        };
        let mut buf = vec![];
        let fields = common::TIME_STARTUP | common::QUATERNION | common::ANGULAR_RATE | common::INS_STATUS;
        encode_common(fields, &src, &mut buf);
        let s = samples(&mut ImuDecoder::new(0.0), &buf)[0];
        assert!((s.ypr_ned_deg[0] - 30.0).abs() < 1e-4);
        assert!((s.heading_enu_rad.to_degrees() - 60.0).abs() < 1e-4);
        assert_eq!(s.gyro_flu, [0.0, 0.0, -0.5]);
        assert_eq!(s.sensor_time_ns, 1_000_000);
        assert!(s.flags & ImuSample::FLAG_SENSOR_ERROR != 0);
        assert_eq!(s.ins_mode, 2);
    }

    #[test]
    fn sequence_numbers_and_garbage_between() {
        let mut d = ImuDecoder::new(0.0);
        let src = BinaryPacket { ypr_deg: Some([1.0, 2.0, 3.0]), ..Default::default() };
        let mut buf = b"\xfa\xfa\x00garbage$VN".to_vec();
        for _ in 0..3 {
            encode_common(common::YPR, &src, &mut buf);
            buf.extend_from_slice(b"\xfa\x01");
        }
        // A stray sync byte claims a long packet: the real ones behind it are found once enough
        // bytes arrived to refute it by CRC.
        buf.extend_from_slice(&[0u8; 600]);
        let s = samples(&mut d, &buf);
        assert_eq!(s.iter().map(|s| s.seq).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert!(d.counts.bad() >= 2, "{:?}", d.counts);
    }
}
