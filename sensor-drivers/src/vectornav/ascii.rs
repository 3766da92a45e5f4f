//! VectorNav ASCII messages: `$VNYMR`, `$VNQMR`, `$VNINS`, and the register replies and errors the
//! device-configuration step reads. Checksums are the NMEA 8-bit XOR (2 hex digits) or CRC-16 (4
//! hex digits). `*XX` is the protocol's "not checked" marker: a device accepts it on input, but a
//! driver reading sensor output treats it like a missing checksum and accepts such a line only
//! when told to ([`Unchecked::Accept`], `imu.accept_ascii_without_checksum`).
//!
//! The parser checks syntax (field counts, numbers); the physical ranges of the values are judged
//! afterwards by [`crate::plausibility`].

use super::crc::crc16;
use crate::framing::Reject;
use crate::nmea::fields::{Bad, Fields, opt_f64, opt_u32};
use crate::nmea::frame::{hex2, hex4, split_sentence, xor_checksum};

/// Longest ASCII message accepted, `$` through the checksum (`$VNINS` is about 150 bytes).
pub const MAX_MESSAGE: usize = 256;

/// What to do with an ASCII line that carries no checksum: no `*` at all, or `*XX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unchecked {
    /// Reject it ([`Reject::NoChecksum`]); the driver's default.
    #[default]
    Reject,
    /// Accept `*XX` unchecked, reject a line without `*`: a VN-200's command input (the simulated
    /// device's).
    Marker,
    /// Accept both unchecked (a sensor whose checksums are switched off).
    Accept,
}

/// Verifies a `$VN...*hh` or `$VN...*hhhh` line (`$` through the digits); a line without a
/// checksum (`*XX` or no `*`) is rejected.
pub fn verify(line: &[u8]) -> Result<(), Reject> {
    verify_with(line, Unchecked::Reject)
}

/// [`verify`] with a policy for lines without a checksum. A checksum that is present must match:
/// two hex digits are the XOR, four the CRC-16; anything else after the `*` is a bad checksum.
pub fn verify_with(line: &[u8], unchecked: Unchecked) -> Result<(), Reject> {
    let Some((body, sum)) = split_sentence(line) else {
        return if unchecked == Unchecked::Accept && line.first() == Some(&b'$') {
            Ok(())
        } else {
            Err(Reject::NoChecksum)
        };
    };
    match sum.len() {
        2 if sum == b"XX" => {
            if unchecked == Unchecked::Reject {
                Err(Reject::NoChecksum)
            } else {
                Ok(())
            }
        }
        2 => match hex2(sum) {
            Some(want) if xor_checksum(body) == want => Ok(()),
            _ => Err(Reject::Checksum),
        },
        4 => match hex4(sum) {
            Some(want) if crc16(body) == want => Ok(()),
            _ => Err(Reject::Checksum),
        },
        0 => Err(Reject::NoChecksum),
        _ => Err(Reject::Checksum),
    }
}

/// The body of a verified line (between `$` and `*`, or after `$` when it has no `*`).
pub fn body(line: &[u8]) -> &[u8] {
    match split_sentence(line) {
        Some((body, _)) => body,
        None => line.get(1..).unwrap_or(&[]),
    }
}

/// Appends `$body*hh\r\n` with the XOR checksum (commands to the sensor, simulator output).
pub fn push_with_xor(body: &str, out: &mut Vec<u8>) {
    out.push(b'$');
    out.extend_from_slice(body.as_bytes());
    out.extend_from_slice(format!("*{:02X}\r\n", xor_checksum(body.as_bytes())).as_bytes());
}

/// Appends `$body*hhhh\r\n` with the CRC-16 checksum.
pub fn push_with_crc(body: &str, out: &mut Vec<u8>) {
    out.push(b'$');
    out.extend_from_slice(body.as_bytes());
    out.extend_from_slice(format!("*{:04X}\r\n", crc16(body.as_bytes())).as_bytes());
}

/// `$VNYMR`: yaw, pitch, roll (deg), magnetic (Gauss), acceleration (m/s^2), angular rate (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ymr {
    /// Yaw, pitch, roll, degrees (NED/FRD).
    pub ypr_deg: [f64; 3],
    /// Magnetic field, Gauss, FRD.
    pub mag: [f64; 3],
    /// Acceleration, m/s^2, FRD.
    pub accel: [f64; 3],
    /// Angular rate, rad/s, FRD.
    pub gyro: [f64; 3],
}

/// `$VNQMR`: quaternion (x, y, z, w), magnetic, acceleration, angular rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Qmr {
    /// Quaternion x, y, z, w (scalar last), body FRD to NED.
    pub quat_xyzw: [f64; 4],
    /// Magnetic field, Gauss, FRD.
    pub mag: [f64; 3],
    /// Acceleration, m/s^2, FRD.
    pub accel: [f64; 3],
    /// Angular rate, rad/s, FRD.
    pub gyro: [f64; 3],
}

/// `$VNINS`: the INS solution.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ins {
    /// GPS time of week, s.
    pub tow_s: f64,
    /// GPS week.
    pub week: u16,
    /// INS status word as sent (4 hex digits).
    pub status: u16,
    /// Yaw, pitch, roll, degrees.
    pub ypr_deg: [f64; 3],
    /// Latitude, longitude (deg), altitude (m, ellipsoidal).
    pub lla: [f64; 3],
    /// Velocity north, east, down, m/s.
    pub vel_ned: [f64; 3],
    /// Attitude uncertainty, deg.
    pub att_unc_deg: f64,
    /// Position uncertainty, m.
    pub pos_unc_m: f64,
    /// Velocity uncertainty, m/s.
    pub vel_unc_mps: f64,
}

/// A register read or write reply (`$VNRRG` / `$VNWRG`), with its fields after the register id.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegisterReply {
    /// True for a write reply.
    pub write: bool,
    /// Register number.
    pub register: u16,
    body: [u8; 96],
    len: usize,
}

impl RegisterReply {
    /// The reply's text after `VNxRG,<reg>,` (may be empty).
    pub fn values(&self) -> &str {
        core::str::from_utf8(&self.body[..self.len]).unwrap_or("")
    }
}

/// A decoded ASCII message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AsciiMessage {
    /// `$VNYMR`.
    Ymr(Ymr),
    /// `$VNQMR`.
    Qmr(Qmr),
    /// `$VNINS`.
    Ins(Ins),
    /// `$VNRRG` / `$VNWRG` reply.
    Register(RegisterReply),
    /// `$VNERR,<code>`.
    Error(u8),
    /// Another well-formed `$VN...` message.
    Other,
}

fn num(f: &Fields, i: usize) -> Result<f64, Bad> {
    let v = opt_f64(f.get(i))?.ok_or(Bad)?;
    if v.is_finite() { Ok(v) } else { Err(Bad) }
}

fn arr<const N: usize>(f: &Fields, first: usize) -> Result<[f64; N], Bad> {
    let mut out = [0.0; N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = num(f, first + k)?;
    }
    Ok(out)
}

/// Decodes an ASCII message body (between `$` and `*`, checksum already verified). Numbers must be
/// finite; their ranges are judged by [`crate::plausibility`].
pub fn parse(body: &[u8]) -> Result<AsciiMessage, Bad> {
    let f = Fields::split(body).ok_or(Bad)?;
    let tag = f.get(0);
    if tag.len() != 5 || !tag.starts_with(b"VN") {
        return Err(Bad);
    }
    Ok(match &tag[2..] {
        b"YMR" => {
            if f.len() != 13 {
                return Err(Bad);
            }
            AsciiMessage::Ymr(Ymr {
                ypr_deg: arr(&f, 1)?,
                mag: arr(&f, 4)?,
                accel: arr(&f, 7)?,
                gyro: arr(&f, 10)?,
            })
        }
        b"QMR" => {
            if f.len() != 14 {
                return Err(Bad);
            }
            AsciiMessage::Qmr(Qmr {
                quat_xyzw: arr(&f, 1)?,
                mag: arr(&f, 5)?,
                accel: arr(&f, 8)?,
                gyro: arr(&f, 11)?,
            })
        }
        b"INS" => {
            if f.len() != 16 {
                return Err(Bad);
            }
            let week = opt_u32(f.get(2))?.ok_or(Bad)?;
            let status = hex4(f.get(3)).ok_or(Bad)?;
            AsciiMessage::Ins(Ins {
                tow_s: num(&f, 1)?,
                week: u16::try_from(week).map_err(|_| Bad)?,
                status,
                ypr_deg: arr(&f, 4)?,
                lla: arr(&f, 7)?,
                vel_ned: arr(&f, 10)?,
                att_unc_deg: num(&f, 13)?,
                pos_unc_m: num(&f, 14)?,
                vel_unc_mps: num(&f, 15)?,
            })
        }
        b"RRG" | b"WRG" => {
            let register = opt_u32(f.get(1))?.ok_or(Bad)?;
            let reg_field_end = 5 + 1 + f.get(1).len();
            let rest = body.get(reg_field_end + 1..).unwrap_or(&[]);
            let mut reply = RegisterReply {
                write: tag[2] == b'W',
                register: u16::try_from(register).map_err(|_| Bad)?,
                body: [0; 96],
                len: rest.len().min(96),
            };
            reply.body[..reply.len].copy_from_slice(&rest[..reply.len]);
            AsciiMessage::Register(reply)
        }
        b"ERR" => {
            let code = opt_u32(f.get(1))?.ok_or(Bad)?;
            AsciiMessage::Error(u8::try_from(code).map_err(|_| Bad)?)
        }
        _ => AsciiMessage::Other,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_line(line: &str) -> AsciiMessage {
        verify(line.as_bytes()).expect("checksum");
        let (body, _) = split_sentence(line.as_bytes()).unwrap();
        parse(body).unwrap()
    }

    #[test]
    fn vnymr_vector_from_the_c_library() {
        let line = "$VNYMR,+100.949,-007.330,+000.715,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551*69";
        let AsciiMessage::Ymr(m) = parse_line(line) else { panic!() };
        assert_eq!(m.ypr_deg, [100.949, -7.330, 0.715]);
        assert_eq!(m.accel, [-1.258, -0.100, -9.701]);
        assert_eq!(m.gyro, [-0.000018, 0.001122, -0.000551]);
    }

    #[test]
    fn vnins_vectors_from_public_readmes() {
        let line = "$VNINS,224159.474991,2048,8085,-149.042,+013.639,+010.915,+40.09623362,-088.20139124,+00204.179,+000.023,+000.007,-000.248,20.5,02.5,0.20*6F";
        let AsciiMessage::Ins(m) = parse_line(line) else { panic!() };
        assert_eq!((m.week, m.status), (2048, 0x8085));
        assert_eq!(m.ypr_deg, [-149.042, 13.639, 10.915]);
        assert_eq!(m.lla, [40.09623362, -88.20139124, 204.179]);
        assert_eq!(m.vel_unc_mps, 0.20);
        let line = "$VNINS,125176.941097,2332,8206,+082.014,+000.014,+001.063,+51.51992529,-000.11006359,+00089.216,-000.001,-000.008,-000.125,03.9,01.2,0.10*65";
        let AsciiMessage::Ins(m) = parse_line(line) else { panic!() };
        assert_eq!(m.status, 0x8206);
    }

    #[test]
    fn checksum_forms() {
        let body = "VNYMR,+100.949,-007.330,+000.715,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551";
        let mut crc_line = vec![];
        push_with_crc(body, &mut crc_line);
        let crc_line = core::str::from_utf8(&crc_line).unwrap().trim_end();
        assert!(verify(crc_line.as_bytes()).is_ok());
        assert!(verify(format!("${body}*69").as_bytes()).is_ok());
        assert!(verify(crc_line.to_lowercase().replace("$vnymr", "$VNYMR").as_bytes()).is_ok());
        assert_eq!(verify(format!("${body}*68").as_bytes()), Err(Reject::Checksum));
        assert_eq!(verify(format!("${body}*0000").as_bytes()), Err(Reject::Checksum));
        // No checksum, or the "not checked" marker: rejected unless the policy accepts them.
        for unchecked in [format!("${body}*XX"), format!("${body}")] {
            assert_eq!(verify(unchecked.as_bytes()), Err(Reject::NoChecksum), "{unchecked}");
            assert_eq!(verify_with(unchecked.as_bytes(), Unchecked::Accept), Ok(()), "{unchecked}");
            assert_eq!(self::body(unchecked.as_bytes()), body.as_bytes());
        }
        // The device side takes the `*XX` marker only.
        assert_eq!(verify_with(format!("${body}*XX").as_bytes(), Unchecked::Marker), Ok(()));
        assert_eq!(verify_with(format!("${body}").as_bytes(), Unchecked::Marker), Err(Reject::NoChecksum));
        // A checksum field that is present must be valid whatever the policy.
        for bad in ["*xx", "*X1", "*ZZ", "*6", "*069", "*GGGG", "*", "*69 x"] {
            let line = format!("${body}{bad}");
            for policy in [Unchecked::Reject, Unchecked::Marker, Unchecked::Accept] {
                assert!(verify_with(line.as_bytes(), policy).is_err(), "{line} {policy:?}");
            }
        }
    }

    #[test]
    fn register_replies_and_errors() {
        let mut out = vec![];
        push_with_xor("VNWRG,75,1,8,01,1139", &mut out);
        let line = core::str::from_utf8(&out).unwrap().trim_end();
        let AsciiMessage::Register(r) = parse_line(line) else { panic!() };
        assert!(r.write);
        assert_eq!((r.register, r.values()), (75, "1,8,01,1139"));
        assert_eq!(parse(b"VNERR,3"), Ok(AsciiMessage::Error(3)));
    }

    #[test]
    fn short_or_malformed_messages_are_rejected() {
        assert_eq!(parse(b"VNYMR,1,2,3"), Err(Bad));
        assert_eq!(parse(b"VNYMR,1e30,0,0,0,0,0,0,0,0,0,0,0"), Err(Bad));
        assert_eq!(parse(b"VNYMR,,0,0,0,0,0,0,0,0,0,0,0"), Err(Bad));
        assert_eq!(parse(b"GPGGA,1"), Err(Bad));
        // Out of range is well-formed: crate::plausibility judges it (the decoder drops it).
        assert!(matches!(parse(b"VNYMR,+400.0,0,0,0,0,0,0,0,0,0,0,0"), Ok(AsciiMessage::Ymr(_))));
        assert!(matches!(parse(b"VNQMR,0,0,0,0,0,0,0,0,0,0,0,0,0"), Ok(AsciiMessage::Qmr(_))));
    }
}
