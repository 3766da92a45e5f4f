//! VectorNav VN-200 protocols: binary output packets, ASCII messages, and the register commands of
//! the optional device configuration. No Rust VectorNav crate exists; this one is ~600 lines.

#![forbid(unsafe_code)]

pub mod ascii;
pub mod binary;
pub mod command;
pub mod crc;
pub mod frame;
pub mod setup;

/// INS status bits that carry meaning (mode 0..1, GNSS fix 2, errors 3..6, VN-300 heading bits
/// 8..9); the others are reserved and "will toggle", so they are masked off before use.
pub const INS_STATUS_MASK: u16 = 0x037F;
/// INS status error bits (time, IMU, magnetometer/pressure, GNSS).
pub const INS_STATUS_ERRORS: u16 = 0x0078;

/// INS status with reserved bits cleared.
pub fn mask_ins_status(raw: u16) -> u16 {
    raw & INS_STATUS_MASK
}

/// INS mode (0 not tracking, 1 aligning, 2 tracking, 3 GNSS lost for more than 45 s).
pub fn ins_mode(status: u16) -> u8 {
    (status & 0x3) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reserved_bits_are_masked() {
        // 0x8085 from a public VN-200 log: mode 1, GNSS fix, reserved bits 7 and 15.
        assert_eq!(mask_ins_status(0x8085), 0x0005);
        assert_eq!(ins_mode(mask_ins_status(0x8085)), 1);
        assert_eq!(mask_ins_status(0x8206), 0x0206);
        assert_eq!(ins_mode(0x0206), 2);
        assert_ne!(mask_ins_status(0x0010) & INS_STATUS_ERRORS, 0);
    }
}
