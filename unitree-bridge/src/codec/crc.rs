//! The SDK's CRC-32 (`UNITREE_LEGGED_SDK::crc32`) and its "encrypted" form.
//!
//! The SDK reads `nwords` little-endian 32-bit words from the packet start and shifts each in MSB
//! first through polynomial 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR. For a whole
//! packet `nwords = (len >> 2) - 1`, so the unaligned tail before the CRC field is *not* covered
//! (HighCmd byte 124, HighState bytes 1080..1082).
//!
//! Feeding a 32-bit word into a 32-bit MSB-first CRC equals XOR-ing it into the register and shifting
//! 32 zero bits, which is linear in the register, so 256-entry tables do a word per step; eight
//! tables (slice-by-8) do two independent words per step.

/// The CRC polynomial (CRC-32/MPEG-2's, non-reflected).
pub const POLY: u32 = 0x04C1_1DB7;

/// Key XOR-ed in by the SDK's `encryptCRC`.
pub const ENCRYPT_KEY: u32 = 0xEDCA_B9DE;

/// Which CRC form a datagram carries in its CRC field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WireCrc {
    /// The plain SDK CRC, as `UDP::SetSend(HighCmd&)` writes it.
    Plain,
    /// `encryptCRC(crc)`, as `SetSend("[encryptCRC]")` writes it.
    Encrypted,
}

/// Shifts 32 zero bits through the register (the step after XOR-ing in one word).
const fn shift32(mut crc: u32) -> u32 {
    let mut i = 0;
    while i < 32 {
        let top = crc >> 31;
        crc <<= 1;
        if top != 0 {
            crc ^= POLY;
        }
        i += 1;
    }
    crc
}

/// `T[k][b]` = register after shifting 32 zero bits through `b << 8k`; `T[4 + k][b]` = the same
/// after 64 zero bits (for the first word of a pair, slice-by-8).
const fn make_tables() -> [[u32; 256]; 8] {
    let mut t = [[0u32; 256]; 8];
    let mut b = 0;
    while b < 256 {
        let mut k = 0;
        while k < 4 {
            t[k][b] = shift32((b as u32) << (8 * k));
            t[4 + k][b] = shift32(t[k][b]);
            k += 1;
        }
        b += 1;
    }
    t
}

static TABLES: [[u32; 256]; 8] = make_tables();

#[inline(always)]
fn spread(x: u32, base: usize) -> u32 {
    TABLES[base + 3][(x >> 24) as usize]
        ^ TABLES[base + 2][((x >> 16) & 0xFF) as usize]
        ^ TABLES[base + 1][((x >> 8) & 0xFF) as usize]
        ^ TABLES[base][(x & 0xFF) as usize]
}

/// `crc32(p, nwords)` of the SDK: `nwords` little-endian words from the start of `data`. Words past the
/// end of `data` are not read (the result is then that of the whole words present).
pub fn sdk_crc32(data: &[u8], nwords: usize) -> u32 {
    let nwords = nwords.min(data.len() / 4);
    let data = &data[..nwords * 4];
    let mut crc = 0xFFFF_FFFFu32;
    let mut pairs = data.chunks_exact(8);
    for p in &mut pairs {
        let w0 = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
        let w1 = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
        // shift32(shift32(crc ^ w0) ^ w1) = shift64(crc ^ w0) ^ shift32(w1), by linearity.
        crc = spread(crc ^ w0, 4) ^ spread(w1, 0);
    }
    let rest = pairs.remainder();
    if rest.len() == 4 {
        crc = spread(crc ^ u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]), 0);
    }
    crc
}

/// The CRC the SDK computes for a whole datagram: `(len >> 2) - 1` words (0 words for `len < 4`).
pub fn packet_crc(packet: &[u8]) -> u32 {
    sdk_crc32(packet, (packet.len() >> 2).saturating_sub(1))
}

/// `encryptCRC`: XOR with the key, then rotate right by 8 (LE bytes `b0 b1 b2 b3` -> `b1 b2 b3 b0`).
pub const fn encrypt_crc(crc: u32) -> u32 {
    (crc ^ ENCRYPT_KEY).rotate_right(8)
}

/// `decryptCRC`, the inverse of [`encrypt_crc`].
pub const fn decrypt_crc(raw: u32) -> u32 {
    raw.rotate_left(8) ^ ENCRYPT_KEY
}

/// Whether the SDK's `UDP::Recv()` accepts a datagram with this `levelFlag` and CRC form.
///
/// With `levelFlag == 0xEE` a default client (`developer == false`) accepts only the encrypted form,
/// a developer client either form; any other flag needs the plain CRC. The fake Go1 uses this rule to
/// model how the robot might judge our commands (notes §2.4).
pub fn sdk_accepts(level_flag: u8, form: WireCrc, developer: bool) -> bool {
    match (level_flag == super::HIGH_LEVEL, form) {
        (true, WireCrc::Encrypted) => true,
        (true, WireCrc::Plain) => developer,
        (false, WireCrc::Plain) => true,
        (false, WireCrc::Encrypted) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The notes' reference algorithm, bit by bit, for checking the table version.
    fn crc32_bitwise(buf: &[u8], nwords: usize) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for i in 0..nwords {
            let w = u32::from_le_bytes(buf[4 * i..4 * i + 4].try_into().unwrap());
            for bit in (0..32).rev() {
                let top = crc >> 31;
                crc <<= 1;
                if top ^ ((w >> bit) & 1) != 0 {
                    crc ^= POLY;
                }
            }
        }
        crc
    }

    #[test]
    fn small_vectors_of_the_notes() {
        assert_eq!(sdk_crc32(&[0, 0, 0, 0], 1), 0xC704_DD7B);
        assert_eq!(sdk_crc32(&[0xFF; 4], 1), 0x0000_0000);
        assert_eq!(sdk_crc32(&[1, 2, 3, 4, 5, 6, 7, 8], 2), 0xA314_1BDA);
        assert_eq!(sdk_crc32(&[], 0), 0xFFFF_FFFF);
    }

    /// Plain CRC-32/MPEG-2, byte-wise MSB first.
    fn crc32_mpeg2(bytes: &[u8]) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for &b in bytes {
            crc ^= (b as u32) << 24;
            for _ in 0..8 {
                crc = if crc & 0x8000_0000 != 0 { (crc << 1) ^ POLY } else { crc << 1 };
            }
        }
        crc
    }

    #[test]
    fn equals_crc32_mpeg2_over_byte_reversed_words() {
        assert_eq!(crc32_mpeg2(b"123456789"), 0x0376_E6E7, "reference MPEG-2 check value");
        let data: Vec<u8> = (0u8..124).map(|i| i.wrapping_mul(37).wrapping_add(5)).collect();
        let reversed: Vec<u8> = data.chunks_exact(4).flat_map(|w| [w[3], w[2], w[1], w[0]]).collect();
        assert_eq!(sdk_crc32(&data, 31), crc32_mpeg2(&reversed));
    }

    #[test]
    fn encryption_matches_tv4_and_tv5() {
        assert_eq!(encrypt_crc(0x62CF_DE74), 0xAA8F_0567);
        assert_eq!(encrypt_crc(0x62C7_3823), 0xFD8F_0D81);
        assert_eq!(decrypt_crc(0xAA8F_0567), 0x62CF_DE74);
    }

    #[test]
    fn encryption_is_a_byte_rotation_of_the_xored_value() {
        let x = 0x1122_3344u32 ^ ENCRYPT_KEY;
        let b = x.to_le_bytes();
        assert_eq!(encrypt_crc(0x1122_3344).to_le_bytes(), [b[1], b[2], b[3], b[0]]);
    }

    #[test]
    fn packet_crc_ignores_the_unaligned_tail() {
        let mut a = [7u8; 129];
        let c = packet_crc(&a);
        a[124] ^= 0xFF; // last reserve byte: not covered
        a[125] ^= 0xFF; // crc field: not covered
        assert_eq!(packet_crc(&a), c);
        a[123] ^= 1;
        assert_ne!(packet_crc(&a), c);
        assert_eq!(packet_crc(&[1, 2, 3]), 0xFFFF_FFFF);
    }

    #[test]
    fn sdk_receive_rule_matches_the_loopback_results() {
        assert!(!sdk_accepts(0xEE, WireCrc::Plain, false));
        assert!(sdk_accepts(0xEE, WireCrc::Encrypted, false));
        assert!(sdk_accepts(0x00, WireCrc::Plain, false));
        assert!(!sdk_accepts(0x00, WireCrc::Encrypted, false));
        assert!(sdk_accepts(0xFF, WireCrc::Plain, false));
        assert!(sdk_accepts(0xEE, WireCrc::Plain, true));
        assert!(!sdk_accepts(0x00, WireCrc::Encrypted, true));
    }

    proptest! {
        #[test]
        fn table_crc_equals_the_bitwise_reference(data in proptest::collection::vec(any::<u8>(), 0..1100)) {
            let n = data.len() / 4;
            prop_assert_eq!(sdk_crc32(&data, n), crc32_bitwise(&data, n));
        }

        #[test]
        fn decrypt_inverts_encrypt(x in any::<u32>()) {
            prop_assert_eq!(decrypt_crc(encrypt_crc(x)), x);
        }

        #[test]
        fn crc_never_panics_on_any_length(data in proptest::collection::vec(any::<u8>(), 0..64), n in 0usize..100) {
            let _ = sdk_crc32(&data, n);
            let _ = packet_crc(&data);
        }
    }
}
