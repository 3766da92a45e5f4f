//! NMEA 0183 framing as a pure function: find the next `$...*hh` sentence in a byte slice, verify
//! its checksum, and say how many bytes to drop. Resyncs at every `$`, so garbage, binary bytes,
//! doubled `$`, merged or truncated sentences and over-long lines cost only themselves.

use crate::framing::{Reject, Step};

/// Longest sentence accepted, from `$` to the checksum digits. The standard says 82 with CRLF,
/// real receivers exceed it (high-precision GGA, proprietary sentences); 128 bounds garbage.
pub const MAX_SENTENCE: usize = 128;

/// XOR of all bytes (the NMEA checksum of the text between `$` and `*`).
#[inline]
pub fn xor_checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0u8, |acc, b| acc ^ b)
}

#[inline]
fn hex_val(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

/// Parses 2 hex digits (either case).
#[inline]
pub fn hex2(b: &[u8]) -> Option<u8> {
    match b {
        [h, l] => Some(hex_val(*h)? << 4 | hex_val(*l)?),
        _ => None,
    }
}

/// Parses 4 hex digits (either case).
#[inline]
pub fn hex4(b: &[u8]) -> Option<u16> {
    match b {
        [a, b2, c, d] => Some(
            (hex_val(*a)? as u16) << 12
                | (hex_val(*b2)? as u16) << 8
                | (hex_val(*c)? as u16) << 4
                | hex_val(*d)? as u16,
        ),
        _ => None,
    }
}

/// Splits a sentence `$body*hh` (as returned in [`Step::Frame`]) into its body (between `$` and
/// `*`) and the checksum digits.
#[inline]
pub fn split_sentence(frame: &[u8]) -> Option<(&[u8], &[u8])> {
    let star = frame.iter().rposition(|&b| b == b'*').filter(|&s| s >= 1)?;
    Some((&frame[1..star], &frame[star + 1..]))
}

/// Checks a `$body*hh` line with the NMEA XOR checksum.
fn verify_xor(line: &[u8]) -> Result<(), Reject> {
    let (body, sum) = split_sentence(line).ok_or(Reject::NoChecksum)?;
    // Trailing blanks after the digits are tolerated (some receivers pad).
    let sum = trim_trailing_blanks(sum);
    let want = hex2(sum).ok_or(if sum.is_empty() { Reject::NoChecksum } else { Reject::Checksum })?;
    if xor_checksum(body) == want { Ok(()) } else { Err(Reject::Checksum) }
}

fn trim_trailing_blanks(mut s: &[u8]) -> &[u8] {
    while let [rest @ .., b' '] = s {
        s = rest;
    }
    s
}

/// Finds the next NMEA sentence in `input`. The returned frame spans `$` through the checksum
/// digits (no line end). A sentence must end with CR or LF.
///
/// `max_len` bounds the sentence from `$` to the checksum digits; `verify` decides whether a candidate line is acceptable (the XOR checksum for NMEA; the
/// VectorNav ASCII framer passes its own that also knows CRC16 and `*XX`).
#[inline]
pub fn extract_with(input: &[u8], max_len: usize, verify: impl Fn(&[u8]) -> Result<(), Reject>) -> Step {
    let Some(start) = input.iter().position(|&b| b == b'$') else {
        return Step::Skip { consumed: input.len(), garbage: count_garbage(input) };
    };
    if start > 0 {
        return Step::Skip { consumed: start, garbage: count_garbage(&input[..start]) };
    }
    let limit = input.len().min(max_len + 1);
    // Scan the sentence's body for its end.
    for i in 1..limit {
        let b = input[i];
        match b {
            b'\r' | b'\n' => {
                return match verify(&input[..i]) {
                    Ok(()) => Step::Frame { start: 0, end: i, consumed: i },
                    Err(why) => Step::Reject { start: 0, consumed: i, why },
                };
            }
            b'$' => {
                // A second `$` before the line end: the sentence was cut off or merged with the
                // next. Even a matching checksum is not trusted (gpsd agrees: cold-boot logs
                // contain `...*1E$GPRMC,...` fragments).
                return Step::Reject { start: 0, consumed: i, why: Reject::Truncated };
            }
            0x20..=0x7e => {}
            _ => return Step::Reject { start: 0, consumed: i, why: Reject::Binary },
        }
    }
    if input.len() > max_len {
        Step::Reject { start: 0, consumed: max_len + 1, why: Reject::Overlong }
    } else {
        Step::NeedMore { start: 0 }
    }
}

/// [`extract_with`] with the NMEA XOR checksum.
#[inline]
pub fn extract(input: &[u8]) -> Step {
    extract_with(input, MAX_SENTENCE, verify_xor)
}

fn count_garbage(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| !matches!(b, b'\r' | b'\n' | 0)).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs the framer over a whole slice, returning the accepted frames and rejected reasons.
    fn run(mut input: &[u8]) -> (Vec<String>, Vec<Reject>) {
        let (mut ok, mut bad) = (vec![], vec![]);
        loop {
            match extract(input) {
                Step::Frame { start, end, consumed } => {
                    ok.push(String::from_utf8(input[start..end].to_vec()).unwrap());
                    input = &input[consumed..];
                }
                Step::Reject { consumed, why, .. } => {
                    bad.push(why);
                    input = &input[consumed..];
                }
                Step::Skip { consumed, .. } => input = &input[consumed..],
                Step::NeedMore { .. } => break,
            }
            if input.is_empty() {
                break;
            }
        }
        (ok, bad)
    }

    const GGA: &str =
        "$GNGGA,132819.60,4134.49795459,N,09345.03431408,W,2,10,0.9,278.161,M,-31.442,M,6.6,0133*6A";

    #[test]
    fn accepts_a_verified_sentence_with_any_line_end() {
        for end in ["\r\n", "\n", "\r"] {
            let (ok, bad) = run(format!("{GGA}{end}").as_bytes());
            assert_eq!(ok, vec![GGA.to_string()]);
            assert!(bad.is_empty());
        }
    }

    #[test]
    fn accepts_lower_case_checksum_but_not_a_sentence_run_into_the_next() {
        let lower = GGA.replace("*6A", "*6a");
        let (ok, bad) = run(format!("{lower}\n{lower}{GGA}\r\n").as_bytes());
        assert_eq!(ok, vec![lower, GGA.to_string()]);
        assert_eq!(bad, vec![Reject::Truncated]);
    }

    #[test]
    fn bad_checksum_is_rejected_and_neighbours_kept() {
        let bad_line = GGA.replace("*6A", "*6B");
        let (ok, bad) = run(format!("{GGA}\r\n{bad_line}\r\n{GGA}\r\n").as_bytes());
        assert_eq!(ok.len(), 2);
        assert_eq!(bad, vec![Reject::Checksum]);
    }

    #[test]
    fn merged_sentence_is_truncated_and_the_second_kept() {
        let (ok, bad) = run(format!("$GPGGA,030130{GGA}\r\n").as_bytes());
        assert_eq!(ok, vec![GGA.to_string()]);
        assert_eq!(bad, vec![Reject::Truncated]);
    }

    #[test]
    fn doubled_dollar_resyncs_on_the_second() {
        let (ok, bad) = run(format!("${GGA}\r\n").as_bytes());
        assert_eq!(ok, vec![GGA.to_string()]);
        assert_eq!(bad, vec![Reject::Truncated]);
    }

    #[test]
    fn binary_garbage_and_overlong_lines_are_skipped() {
        let mut input = b"\x00\xff\xfa$o\x01".to_vec();
        input.extend_from_slice(format!("${}\r\n", "A".repeat(300)).as_bytes());
        input.extend_from_slice(format!("{GGA}\r\n").as_bytes());
        let (ok, bad) = run(&input);
        assert_eq!(ok, vec![GGA.to_string()]);
        assert_eq!(bad, vec![Reject::Binary, Reject::Overlong]);
    }

    #[test]
    fn missing_checksum_is_rejected() {
        let (ok, bad) = run(b"$GPGGA,1,2,3\r\n");
        assert!(ok.is_empty());
        assert_eq!(bad, vec![Reject::NoChecksum]);
    }

    #[test]
    fn incomplete_sentence_waits_for_more() {
        assert_eq!(extract(&GGA.as_bytes()[..40]), Step::NeedMore { start: 0 });
    }
}
