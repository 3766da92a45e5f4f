//! From VectorNav frames to [`ImuSample`]s in the stack's frames (via [`crate::frames`]), plus the
//! register replies the device-configuration step waits for.

use obqac_ipc::{ImuSample, NEVER};

use crate::config::ImuConfig;
use crate::frames::{Mounting, ypr_deg_of_quat_xyzw};
use crate::framing::{Reject, RejectCounts, RxBuffer, Step};
use crate::gps::printable;
use crate::plausibility::{self, Implausible};
use crate::ratelog::RateLimit;
use crate::vectornav::ascii::{self, AsciiMessage, RegisterReply, Unchecked};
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

/// The sample fields common to every source, filled from sensor-frame values after the
/// plausibility checks ([`crate::plausibility`]): any value out of range refuses the whole sample.
fn fill(
    s: &mut ImuSample,
    m: &Mounting,
    ypr_deg: Option<[f64; 3]>,
    gyro: Option<[f64; 3]>,
    accel: Option<[f64; 3]>,
    status: Option<u16>,
) -> Result<(), Implausible> {
    let ypr = ypr_deg.map(plausibility::check_ypr_deg).transpose()?;
    let gyro = gyro.map(plausibility::check_gyro).transpose()?;
    let accel = accel.map(plausibility::check_accel).transpose()?;
    if let Some(ypr) = ypr {
        let a = m.attitude_from_ypr_deg(ypr);
        s.ypr_ned_deg = ypr;
        s.heading_enu_rad = a.heading_enu;
        s.roll_rad = a.roll_flu;
        s.pitch_rad = a.pitch_flu;
        s.flags |= ImuSample::FLAG_HAS_ATTITUDE;
    }
    if let Some(g) = gyro {
        s.gyro_flu = m.body_vector(g);
        s.flags |= ImuSample::FLAG_HAS_GYRO;
    }
    if let Some(a) = accel {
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
    Ok(())
}

fn f3(v: Option<[f32; 3]>) -> Option<[f64; 3]> {
    v.map(|a| a.map(f64::from))
}

/// Yaw, pitch, roll (degrees) of a quaternion that is a unit one within
/// [`plausibility::QUAT_NORM_TOL`] (normalised first).
fn ypr_of_quaternion(q: [f64; 4]) -> Result<[f64; 3], Implausible> {
    plausibility::unit_quaternion(q).map(ypr_deg_of_quat_xyzw)
}

/// Sample of a decoded binary packet; `Ok(None)` when it carries none of the attitude/rate
/// fields, an error when a value is implausible (a quaternion the packet carries is checked even
/// when its yaw/pitch/roll are used).
pub fn sample_from_binary(p: &BinaryPacket, m: &Mounting) -> Result<Option<ImuSample>, Implausible> {
    let quat = p.quaternion_xyzw.map(|q| plausibility::unit_quaternion(q.map(f64::from))).transpose()?;
    let ypr = f3(p.ypr_deg).or_else(|| quat.map(ypr_deg_of_quat_xyzw));
    if ypr.is_none() && p.angular_rate.is_none() {
        return Ok(None);
    }
    let mut s = ImuSample { sensor_time_ns: p.time_startup_ns.unwrap_or(NEVER), ..ImuSample::default() };
    fill(&mut s, m, ypr, f3(p.angular_rate), f3(p.accel), p.ins_status)?;
    Ok(Some(s))
}

/// Sample of an ASCII message, with its source and GPS time of week; `Ok(None)` for other
/// messages, an error when a value is implausible.
pub fn sample_from_ascii(
    msg: &AsciiMessage,
    m: &Mounting,
) -> Result<Option<(ImuSample, Source, Option<f64>)>, Implausible> {
    let mut s = ImuSample::default();
    Ok(match msg {
        AsciiMessage::Ymr(y) => {
            fill(&mut s, m, Some(y.ypr_deg), Some(y.gyro), Some(y.accel), None)?;
            Some((s, Source::Ymr, None))
        }
        AsciiMessage::Qmr(q) => {
            let ypr = ypr_of_quaternion(q.quat_xyzw)?;
            fill(&mut s, m, Some(ypr), Some(q.gyro), Some(q.accel), None)?;
            Some((s, Source::Qmr, None))
        }
        AsciiMessage::Ins(i) => {
            fill(&mut s, m, Some(i.ypr_deg), None, None, Some(i.status))?;
            Some((s, Source::Ins, Some(i.tow_s)))
        }
        _ => None,
    })
}

/// Why a complete frame produced nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Refused {
    /// Checksum, syntax or layout.
    Frame(Reject),
    /// Well-formed but physically implausible.
    Implausible(Implausible),
}

/// Streaming IMU decoder: bytes in, samples and replies out. Never panics on any input.
#[derive(Debug)]
pub struct ImuDecoder {
    rx: RxBuffer,
    /// Accepted and rejected frame counts.
    pub counts: RejectCounts,
    mounting: Mounting,
    unchecked: Unchecked,
    seq: u64,
    log_limit: RateLimit,
    implausible_log: RateLimit,
}

impl ImuDecoder {
    /// A decoder for a sensor mounted with `mount_yaw_offset_rad`; ASCII lines without a
    /// checksum are rejected.
    pub fn new(mount_yaw_offset_rad: f64) -> Self {
        Self {
            rx: RxBuffer::new(MAX_PACKET * 2),
            counts: RejectCounts::default(),
            mounting: Mounting::new(mount_yaw_offset_rad),
            unchecked: Unchecked::Reject,
            seq: 0,
            log_limit: RateLimit::new(1_000_000_000),
            implausible_log: RateLimit::new(1_000_000_000),
        }
    }

    /// The decoder of an `[imu]` section (mounting, `accept_ascii_without_checksum`).
    pub fn from_config(cfg: &ImuConfig) -> Self {
        Self::new(cfg.mount_yaw_offset_rad).unchecked_ascii(if cfg.accept_ascii_without_checksum {
            Unchecked::Accept
        } else {
            Unchecked::Reject
        })
    }

    /// Sets what happens to ASCII lines without a checksum (`*XX` or no `*`).
    pub fn unchecked_ascii(mut self, unchecked: Unchecked) -> Self {
        self.unchecked = unchecked;
        self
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
            match frame::extract_unchecked(data, self.unchecked) {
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
                        Err(Refused::Frame(why)) => {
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
                        Err(Refused::Implausible(why)) => {
                            self.counts.reject(Reject::Implausible);
                            if let Some(n) = self.implausible_log.allow(t_ns) {
                                tracing::warn!(
                                    suppressed = n,
                                    "implausible VectorNav sample dropped: {why}: {:?}",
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

    fn decode(f: &[u8], m: &Mounting) -> Result<Option<ImuEvent>, Refused> {
        match frame::kind(f) {
            Kind::Binary => {
                let p = binary::decode(f).map_err(|_| Refused::Frame(Reject::Checksum))?;
                let s = sample_from_binary(&p, m).map_err(Refused::Implausible)?;
                Ok(s.map(|s| ImuEvent::Sample(s, Source::Binary, None)))
            }
            Kind::Ascii => {
                // The framer verified the checksum (or the policy accepted a line without one).
                let msg = ascii::parse(ascii::body(f)).map_err(|_| Refused::Frame(Reject::Syntax))?;
                Ok(match msg {
                    AsciiMessage::Register(r) => Some(ImuEvent::Register(r)),
                    AsciiMessage::Error(c) => Some(ImuEvent::DeviceError(c)),
                    other => sample_from_ascii(&other, m)
                        .map_err(Refused::Implausible)?
                        .map(|(s, src, tow)| ImuEvent::Sample(s, src, tow)),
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

    fn binary(fields: u16, p: &BinaryPacket) -> Vec<u8> {
        let mut buf = vec![];
        encode_common(fields, p, &mut buf);
        buf
    }

    #[test]
    fn implausible_binary_samples_are_dropped_and_counted() {
        let ok = BinaryPacket {
            ypr_deg: Some([10.0, 1.0, 2.0]),
            quaternion_xyzw: Some([0.0, 0.0, 0.0, 1.0]),
            angular_rate: Some([0.0, 0.0, 0.1]),
            accel: Some([0.0, 0.0, -9.8]),
            ..Default::default()
        };
        let all = common::YPR | common::QUATERNION | common::ANGULAR_RATE | common::ACCEL;
        let bad = [
            BinaryPacket { ypr_deg: Some([1e30, 0.0, 0.0]), ..ok },
            BinaryPacket { ypr_deg: Some([0.0, 500.0, 0.0]), ..ok },
            BinaryPacket { ypr_deg: Some([0.0, 0.0, 181.0]), ..ok },
            BinaryPacket { ypr_deg: Some([f32::NAN, 0.0, 0.0]), ..ok },
            BinaryPacket { quaternion_xyzw: Some([0.0, 0.0, 0.0, 2.0]), ..ok },
            BinaryPacket { angular_rate: Some([0.0, f32::INFINITY, 0.0]), ..ok },
            BinaryPacket { angular_rate: Some([0.0, 100.0, 0.0]), ..ok },
            BinaryPacket { accel: Some([0.0, 0.0, f32::NAN]), ..ok },
            BinaryPacket { accel: Some([0.0, 0.0, 1e6]), ..ok },
        ];
        let mut d = ImuDecoder::new(0.0);
        for p in &bad {
            assert!(samples(&mut d, &binary(all, p)).is_empty(), "{p:?}");
        }
        // A non-unit quaternion alone: refused; a nearly unit one is normalised.
        let quat_only = |q| binary(common::QUATERNION, &BinaryPacket { quaternion_xyzw: Some(q), ..ok });
        assert!(samples(&mut d, &quat_only([0.0, 0.0, 0.0, 1.5])).is_empty());
        assert_eq!(d.counts.get(Reject::Implausible), bad.len() as u64 + 1);
        assert_eq!(d.counts.ok, 0);
        let h = f32::to_radians(15.0);
        let s = samples(&mut d, &quat_only([0.0, 0.0, 1.005 * h.sin(), 1.005 * h.cos()]));
        assert!((s[0].ypr_ned_deg[0] - 30.0).abs() < 1e-4);
        let s = samples(&mut d, &binary(all, &ok));
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].seq, 1, "dropped samples take no sequence number");
    }

    fn ymr(ypr: &str) -> Vec<u8> {
        let mut out = vec![];
        ascii::push_with_xor(
            &format!(
                "VNYMR,{ypr},-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551"
            ),
            &mut out,
        );
        out
    }

    #[test]
    fn implausible_ascii_samples_are_dropped_and_counted() {
        let mut d = ImuDecoder::new(0.0);
        for ypr in [
            "+1000000000000000000000000000000,+000.0,+000.0",
            "+000.0,+500.000,+000.0",
            "+000.0,+000.0,-180.5",
        ] {
            assert!(samples(&mut d, &ymr(ypr)).is_empty(), "{ypr}");
        }
        let mut qmr = vec![];
        ascii::push_with_xor("VNQMR,0,0,0,1.2,0,0,0,0,0,-9.8,0,0,0", &mut qmr);
        assert!(samples(&mut d, &qmr).is_empty());
        assert_eq!(d.counts.get(Reject::Implausible), 4);
        assert_eq!(samples(&mut d, &ymr("+100.949,-007.330,+000.715")).len(), 1);
    }

    #[test]
    fn ascii_without_checksum_only_when_allowed() {
        let body = "VNYMR,+100.949,-007.330,+000.715,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551";
        let unchecked = format!("${body}*XX\r\n${body}\r\n");
        let mut strict = ImuDecoder::new(0.0);
        assert!(samples(&mut strict, unchecked.as_bytes()).is_empty());
        assert_eq!(strict.counts.get(Reject::NoChecksum), 2);
        let mut lenient = ImuDecoder::new(0.0).unchecked_ascii(Unchecked::Accept);
        let s = samples(&mut lenient, unchecked.as_bytes());
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|s| s.ypr_ned_deg == [100.949, -7.330, 0.715]));
        // A checksum that is present must match, whatever the policy.
        let wrong = format!("${body}*68\r\n${body}*ZZ\r\n");
        assert!(samples(&mut lenient, wrong.as_bytes()).is_empty());
        assert_eq!(lenient.counts.get(Reject::Checksum), 2);
        let cfg = ImuConfig { accept_ascii_without_checksum: true, ..ImuConfig::default() };
        assert_eq!(samples(&mut ImuDecoder::from_config(&cfg), unchecked.as_bytes()).len(), 2);
        assert!(
            samples(&mut ImuDecoder::from_config(&ImuConfig::default()), unchecked.as_bytes()).is_empty()
        );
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
