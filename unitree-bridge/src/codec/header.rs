//! The 22-byte header every SDK datagram starts with, HighCmd and HighState alike (notes §3, §4):
//! `head` (`FE EF`), `levelFlag`, `frameReserve`, `SN[2]`, `version[2]`, `bandWidth`. One codec for
//! both packet types, so the two can never disagree on it.
//!
//! Contract: [`Header::parse`] takes any byte slice and returns a typed [`DecodeError`] instead of
//! panicking; [`Header::emit`] writes all [`HEADER_LEN`] bytes of its buffer. The CRC trailer is
//! not part of the header (`check_frame` and `seal` in the codec module handle it).

#![forbid(unsafe_code)]

use super::{DecodeError, HIGH_LEVEL, Reader, Writer};

/// The two bytes every SDK datagram starts with (`HEAD` in the SDK library).
pub const HEAD: [u8; 2] = [0xFE, 0xEF];

/// Size of the common header; the packet's own fields start here.
pub const HEADER_LEN: usize = 22;

/// Byte offsets of the header fields, the same in HighCmd and HighState.
pub mod field {
    use core::ops::Range;
    /// `head`, `FE EF`.
    pub const HEAD: Range<usize> = 0..2;
    /// `levelFlag`.
    pub const LEVEL_FLAG: usize = 2;
    /// `frameReserve`.
    pub const FRAME_RESERVE: usize = 3;
    /// `SN`, `u32[2]`.
    pub const SN: Range<usize> = 4..12;
    /// `version`, `u32[2]`.
    pub const VERSION: Range<usize> = 12..20;
    /// `bandWidth`, u16.
    pub const BAND_WIDTH: Range<usize> = 20..22;
}

/// Every header field except `head` (always [`HEAD`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// `levelFlag`: 0xEE (SDK default, EDU) or 0x00 (non-EDU community setting) in HighCmd; in
    /// HighState 0xEE with an encrypted CRC or another flag with a plain one (notes §2.4).
    pub level_flag: u8,
    /// `frameReserve`.
    pub frame_reserve: u8,
    /// `SN` (HighState, community reading: byte 4 type, 4 = Go1; byte 5 model, 1 AIR, 2 PRO, 3 EDU).
    pub sn: [u32; 2],
    /// `version`.
    pub version: [u32; 2],
    /// `bandWidth`.
    pub band_width: u16,
}

impl Header {
    /// What the SDK's `InitCmdData` writes into a zeroed struct: levelFlag 0xEE, all else zero.
    pub const fn high_level() -> Self {
        Self { level_flag: HIGH_LEVEL, frame_reserve: 0, sn: [0; 2], version: [0; 2], band_width: 0 }
    }

    /// The header bytes, `head` included.
    pub fn emit(&self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        self.write(&mut Writer::new(&mut out));
        out
    }

    /// Reads the header at the start of any datagram (only its first [`HEADER_LEN`] bytes are
    /// looked at, the length and CRC of the whole datagram are not checked).
    pub fn parse(bytes: &[u8]) -> Result<Self, DecodeError> {
        if bytes.len() < HEADER_LEN {
            return Err(DecodeError::WrongLength { got: bytes.len(), expected: HEADER_LEN });
        }
        let head = [bytes[0], bytes[1]];
        if head != HEAD {
            return Err(DecodeError::BadHead(head));
        }
        Ok(Self::read(&mut Reader::new(bytes, 0)))
    }

    /// Writes the header at the writer's position, which must be 0.
    pub(crate) fn write(&self, w: &mut Writer) {
        debug_assert_eq!(w.pos, 0);
        w.bytes(&HEAD);
        w.u8(self.level_flag);
        w.u8(self.frame_reserve);
        w.u32(self.sn[0]);
        w.u32(self.sn[1]);
        w.u32(self.version[0]);
        w.u32(self.version[1]);
        w.u16(self.band_width);
        debug_assert_eq!(w.pos, HEADER_LEN);
    }

    /// Reads the header from a reader at position 0 of a datagram whose length and head were
    /// already checked (`head` is skipped, not checked again).
    pub(crate) fn read(r: &mut Reader) -> Self {
        debug_assert_eq!(r.pos, 0);
        let _head: [u8; 2] = r.bytes();
        let h = Self {
            level_flag: r.u8(),
            frame_reserve: r.u8(),
            sn: [r.u32(), r.u32()],
            version: [r.u32(), r.u32()],
            band_width: r.u16(),
        };
        debug_assert_eq!(r.pos, HEADER_LEN);
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The first 22 bytes of the notes' TV1 (`InitCmdData`): `FE EF EE`, then zeros.
    #[test]
    fn the_sdk_init_header_is_fe_ef_ee_then_zeros() {
        let mut expected = [0u8; HEADER_LEN];
        expected[..3].copy_from_slice(&[0xFE, 0xEF, 0xEE]);
        assert_eq!(Header::high_level().emit(), expected);
        assert_eq!(Header::parse(&expected), Ok(Header::high_level()));
    }

    #[test]
    fn fields_land_at_the_documented_offsets_and_every_byte_is_written() {
        let h = Header {
            level_flag: 0x12,
            frame_reserve: 0x34,
            sn: [0x0403_0201, 0x0807_0605],
            version: [0x0C0B_0A09, 0x100F_0E0D],
            band_width: 0x2211,
        };
        let mut buf = [0xA5u8; HEADER_LEN];
        h.write(&mut Writer::new(&mut buf));
        assert_eq!(&buf[field::HEAD], &HEAD);
        assert_eq!(buf[field::LEVEL_FLAG], 0x12);
        assert_eq!(buf[field::FRAME_RESERVE], 0x34);
        assert_eq!(&buf[field::SN], &[1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(&buf[field::VERSION], &[9, 10, 11, 12, 13, 14, 15, 16]);
        assert_eq!(&buf[field::BAND_WIDTH], &[0x11, 0x22]);
        assert_eq!(buf, h.emit(), "no byte is left from the buffer's previous contents");
    }

    #[test]
    fn parse_rejects_a_short_slice_and_a_wrong_head() {
        let good = Header::high_level().emit();
        assert_eq!(
            Header::parse(&good[..HEADER_LEN - 1]),
            Err(DecodeError::WrongLength { got: HEADER_LEN - 1, expected: HEADER_LEN })
        );
        assert_eq!(Header::parse(&[]), Err(DecodeError::WrongLength { got: 0, expected: HEADER_LEN }));
        let mut bad = good;
        bad[1] = 0xEE;
        assert_eq!(Header::parse(&bad), Err(DecodeError::BadHead([0xFE, 0xEE])));
        let mut longer = good.to_vec();
        longer.extend_from_slice(&[0x55; 100]);
        assert_eq!(Header::parse(&longer), Ok(Header::high_level()), "the rest is not the header's");
    }

    proptest! {
        #[test]
        fn every_header_round_trips(
            level_flag in any::<u8>(), frame_reserve in any::<u8>(), sn in any::<[u32; 2]>(),
            version in any::<[u32; 2]>(), band_width in any::<u16>(),
        ) {
            let h = Header { level_flag, frame_reserve, sn, version, band_width };
            prop_assert_eq!(Header::parse(&h.emit()), Ok(h));
        }

        #[test]
        fn parsing_arbitrary_bytes_never_panics(raw in proptest::collection::vec(any::<u8>(), 0..64)) {
            let _ = Header::parse(&raw);
        }
    }
}
