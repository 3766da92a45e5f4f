//! Shared plumbing of the byte-stream framers: a bounded receive buffer that remembers when the
//! bytes of the frame being assembled arrived, and the counters of rejected input.
//!
//! The framers themselves are pure functions over a byte slice (`nmea::frame::extract`,
//! `vectornav::frame::extract`); this buffer feeds them and keeps what they could not yet use.

#![forbid(unsafe_code)]

/// Why a frame was rejected. Counted per reason, so a log of a bad link says what is wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reject {
    /// The checksum or CRC did not match.
    Checksum,
    /// An ASCII sentence without a `*hh` checksum.
    NoChecksum,
    /// A second `$` before the end of a sentence: truncated or merged sentences.
    Truncated,
    /// A non-printable byte inside an ASCII sentence.
    Binary,
    /// Longer than any valid frame of the protocol.
    Overlong,
    /// Framing and checksum were fine but the fields were not (count, range, syntax).
    Syntax,
    /// A VectorNav binary layout this decoder cannot size or does not know.
    UnsupportedLayout,
    /// Well-formed, but a value is physically implausible (see [`crate::plausibility`]): the
    /// position or attitude is not published.
    Implausible,
}

impl Reject {
    /// All reasons, in the order of [`RejectCounts::counts`].
    pub const ALL: [Reject; 8] = [
        Reject::Checksum,
        Reject::NoChecksum,
        Reject::Truncated,
        Reject::Binary,
        Reject::Overlong,
        Reject::Syntax,
        Reject::UnsupportedLayout,
        Reject::Implausible,
    ];

    /// Short name for logs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Reject::Checksum => "checksum",
            Reject::NoChecksum => "no_checksum",
            Reject::Truncated => "truncated",
            Reject::Binary => "binary",
            Reject::Overlong => "overlong",
            Reject::Syntax => "syntax",
            Reject::UnsupportedLayout => "unsupported_layout",
            Reject::Implausible => "implausible",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Counters of accepted and rejected frames; plain integers so the hot path never allocates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    /// Frames accepted (checksum and fields fine), including types that are then ignored.
    pub ok: u64,
    /// Rejected frames per [`Reject`] reason.
    pub counts: [u64; Reject::ALL.len()],
    /// Bytes outside any frame (line ends excluded).
    pub garbage_bytes: u64,
}

impl RejectCounts {
    /// Counts one rejected frame.
    pub fn reject(&mut self, why: Reject) {
        self.counts[why.index()] += 1;
    }

    /// Rejected frames of one reason.
    pub fn get(&self, why: Reject) -> u64 {
        self.counts[why.index()]
    }

    /// All rejected frames.
    pub fn bad(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// `reason=count` list of the non-zero reasons, for summaries.
    pub fn summary(&self) -> String {
        let mut s = format!("ok={} bad={}", self.ok, self.bad());
        for r in Reject::ALL {
            if self.get(r) > 0 {
                s.push_str(&format!(" {}={}", r.name(), self.get(r)));
            }
        }
        s.push_str(&format!(" garbage_bytes={}", self.garbage_bytes));
        s
    }
}

/// What a framer found at the start of the unconsumed input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// A complete frame at `start..end` (bounds of the whole frame); consume `consumed` bytes.
    Frame {
        /// First byte of the frame.
        start: usize,
        /// One past the last byte of the frame.
        end: usize,
        /// Bytes to drop from the input after handling the frame.
        consumed: usize,
    },
    /// A rejected frame starting at `start`; consume `consumed` bytes and look again.
    Reject {
        /// First byte of the rejected frame.
        start: usize,
        /// Bytes to drop from the input.
        consumed: usize,
        /// Why.
        why: Reject,
    },
    /// Only bytes that cannot start a frame: drop `consumed` bytes (`garbage` of them count as garbage).
    Skip {
        /// Bytes to drop.
        consumed: usize,
        /// Of those, bytes that are not line ends or padding.
        garbage: usize,
    },
    /// A frame may start at `start` but is incomplete: keep the input from `start` on.
    NeedMore {
        /// First byte to keep.
        start: usize,
    },
}

/// Receive buffer of a framer: appends reads, lends the unconsumed bytes to the framer, and
/// stamps each frame with the monotonic time of the read that delivered its first byte.
#[derive(Debug)]
pub struct RxBuffer {
    buf: Vec<u8>,
    pos: usize,
    /// Bytes before this offset arrived in an earlier read, stamped `carry_t`.
    boundary: usize,
    carry_t: u64,
    last_t: u64,
    cap: usize,
}

impl RxBuffer {
    /// A buffer that never holds more than `cap` unconsumed bytes (a framer needs at most one
    /// maximum-length frame; the rest is dropped as garbage at the next push).
    pub fn new(cap: usize) -> Self {
        Self { buf: Vec::with_capacity(cap * 2), pos: 0, boundary: 0, carry_t: 0, last_t: 0, cap }
    }

    /// Appends one read's bytes, received at monotonic time `t_ns`. Returns the bytes dropped to
    /// keep the bound: a leftover longer than `cap` cannot be the start of a valid frame (the
    /// framers bound their frames below it), so it is discarded as garbage.
    pub fn push(&mut self, bytes: &[u8], t_ns: u64) -> usize {
        self.compact();
        let mut dropped = 0;
        if self.buf.len() > self.cap {
            dropped = self.buf.len();
            self.buf.clear();
            self.boundary = 0;
        }
        self.boundary = self.buf.len();
        self.buf.extend_from_slice(bytes);
        self.last_t = t_ns;
        dropped
    }

    /// The unconsumed bytes.
    pub fn data(&self) -> &[u8] {
        &self.buf[self.pos..]
    }

    /// Receive time of the byte at `offset` into [`Self::data`].
    pub fn stamp(&self, offset: usize) -> u64 {
        if self.pos + offset < self.boundary { self.carry_t } else { self.last_t }
    }

    /// Drops `n` bytes from the front of [`Self::data`].
    pub fn consume(&mut self, n: usize) {
        self.pos = (self.pos + n).min(self.buf.len());
    }

    /// Forgets everything (after a port was reopened: old bytes belong to another stream).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.pos = 0;
        self.boundary = 0;
    }

    fn compact(&mut self) {
        if self.pos > 0 {
            if self.pos >= self.boundary {
                self.carry_t = self.last_t;
            }
            self.buf.drain(..self.pos);
            self.boundary = self.boundary.saturating_sub(self.pos);
            self.pos = 0;
        }
        if self.boundary == 0 && !self.buf.is_empty() {
            // Everything left came from the last read.
            self.carry_t = self.last_t;
        }
        // Whatever remains is from earlier reads now.
        self.boundary = self.buf.len();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_reads_keep_the_partial_frame_before_them() {
        let mut b = RxBuffer::new(16);
        b.push(b"0123456789", 1);
        b.consume(8);
        b.push(&[b'x'; 100], 2);
        assert_eq!(&b.data()[..3], b"89x");
        assert_eq!(b.stamp(0), 1);
    }

    #[test]
    fn stamps_follow_the_read_that_carried_the_first_byte() {
        let mut b = RxBuffer::new(64);
        b.push(b"abc", 10);
        assert_eq!(b.stamp(0), 10);
        b.consume(1);
        b.push(b"def", 20);
        // "bc" came with the first read, "def" with the second.
        assert_eq!(b.data(), b"bcdef");
        assert_eq!(b.stamp(0), 10);
        assert_eq!(b.stamp(2), 20);
        b.consume(5);
        b.push(b"g", 30);
        assert_eq!(b.stamp(0), 30);
    }
}
