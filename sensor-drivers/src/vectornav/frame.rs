//! Framing of a VectorNav serial stream as a pure function. Binary (`0xFA`) packets and ASCII
//! (`$VN...`) messages may be interleaved (both outputs enabled); a bad CRC or an unknown layout
//! drops only the sync byte, so a `0xFA` inside a payload never costs the next real packet.

use super::ascii::{self, Unchecked};
use super::binary::{self, BinaryError, SYNC};
use crate::framing::{Reject, Step};
use crate::nmea::frame::extract_with;

/// Which kind of frame [`extract`] found; the caller looks at the first byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A binary packet (sync byte through CRC).
    Binary,
    /// An ASCII message (`$` through the checksum digits).
    Ascii,
}

/// The kind of a frame returned by [`extract`].
pub fn kind(frame: &[u8]) -> Kind {
    if frame.first() == Some(&SYNC) { Kind::Binary } else { Kind::Ascii }
}

/// Finds the next binary packet or ASCII message at the front of `input`; ASCII lines without a
/// checksum are rejected.
#[inline]
pub fn extract(input: &[u8]) -> Step {
    extract_unchecked(input, Unchecked::Reject)
}

/// [`extract`] with a policy for ASCII lines without a checksum (`*XX` or no `*`).
#[inline]
pub fn extract_unchecked(input: &[u8], unchecked: Unchecked) -> Step {
    match input.first() {
        None => Step::NeedMore { start: 0 },
        Some(&SYNC) => extract_binary(input),
        Some(b'$') => extract_with(input, ascii::MAX_MESSAGE, |l| ascii::verify_with(l, unchecked)),
        Some(_) => {
            let next = input.iter().position(|&b| b == SYNC || b == b'$').unwrap_or(input.len());
            let garbage = input[..next].iter().filter(|&&b| !matches!(b, b'\r' | b'\n' | 0)).count();
            Step::Skip { consumed: next, garbage }
        }
    }
}

fn extract_binary(input: &[u8]) -> Step {
    match binary::packet_len(input) {
        Ok(None) => Step::NeedMore { start: 0 },
        Ok(Some((_, total))) if input.len() < total => Step::NeedMore { start: 0 },
        Ok(Some((_, total))) => {
            if super::crc::crc16(&input[1..total]) == 0 {
                Step::Frame { start: 0, end: total, consumed: total }
            } else {
                Step::Reject { start: 0, consumed: 1, why: Reject::Checksum }
            }
        }
        Err(BinaryError::Crc) => Step::Reject { start: 0, consumed: 1, why: Reject::Checksum },
        Err(BinaryError::TooLong(_)) => Step::Reject { start: 0, consumed: 1, why: Reject::Overlong },
        Err(_) => Step::Reject { start: 0, consumed: 1, why: Reject::UnsupportedLayout },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vectornav::binary::{BinaryPacket, common, encode_common};

    fn packet() -> Vec<u8> {
        let src = BinaryPacket { ypr_deg: Some([10.0, 1.0, 2.0]), ins_status: Some(2), ..Default::default() };
        let mut v = vec![];
        encode_common(common::YPR | common::INS_STATUS, &src, &mut v);
        v
    }

    fn run(mut input: &[u8]) -> (Vec<Kind>, Vec<Reject>) {
        let (mut ok, mut bad) = (vec![], vec![]);
        while !input.is_empty() {
            match extract(input) {
                Step::Frame { start, end, consumed } => {
                    ok.push(kind(&input[start..end]));
                    input = &input[consumed..];
                }
                Step::Reject { consumed, why, .. } => {
                    bad.push(why);
                    input = &input[consumed..];
                }
                Step::Skip { consumed, .. } => input = &input[consumed..],
                Step::NeedMore { .. } => break,
            }
        }
        (ok, bad)
    }

    #[test]
    fn interleaved_binary_and_ascii_with_garbage() {
        let mut s = b"junk\xfa\x81".to_vec();
        s.extend(packet());
        s.extend_from_slice(b"$VNYMR,+100.949,-007.330,+000.715,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551*69\r\n");
        let mut corrupt = packet();
        corrupt[5] ^= 0xff;
        s.extend(corrupt);
        s.extend(packet());
        let (ok, bad) = run(&s);
        assert_eq!(ok, vec![Kind::Binary, Kind::Ascii, Kind::Binary]);
        assert_eq!(bad, vec![Reject::UnsupportedLayout, Reject::Checksum]);
    }

    #[test]
    fn a_packet_split_anywhere_waits_for_the_rest() {
        let p = packet();
        for cut in 1..p.len() {
            assert_eq!(extract(&p[..cut]), Step::NeedMore { start: 0 }, "cut at {cut}");
        }
        assert!(matches!(extract(&p), Step::Frame { end, .. } if end == p.len()));
    }
}
