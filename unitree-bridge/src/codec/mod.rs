//! Byte-exact encode/decode of the Go1 high-level UDP structs (`#pragma pack(1)`, little-endian,
//! IEEE-754 `f32`), as laid out in `comm.h` of `unitree_legged_sdk` v3.8.x and documented in
//! `shared/notes/go1-high-level-udp.md`.
//!
//! Contract: decoders take any byte slice and return a typed [`DecodeError`] instead of panicking;
//! encoders write every byte of the datagram (nothing is left from a previous use of the buffer).

#![forbid(unsafe_code)]

pub mod crc;
pub mod header;
pub mod high_cmd;
pub mod high_state;
pub mod limits;
pub mod remote;

pub use crc::{WireCrc, decrypt_crc, encrypt_crc, packet_crc, sdk_accepts, sdk_crc32};
pub use header::{HEAD, HEADER_LEN, Header};
pub use high_cmd::{BmsCmd, HIGH_CMD_LEN, HighCmd, Led};
pub use high_state::{BmsState, Cartesian, HIGH_STATE_LEN, HighState, ImuState, MotorState};
pub use remote::{Buttons, WirelessRemote};

/// `levelFlag` of high-level packets as the SDK's `InitCmdData` sets it (`HIGHLEVEL`).
pub const HIGH_LEVEL: u8 = 0xEE;

/// `HighCmd.mode` / `HighState.mode` values (comm.h v3.8.6).
pub mod mode {
    /// Idle, default stand.
    pub const IDLE: u8 = 0;
    /// Force stand: posture from `euler` and `bodyHeight`.
    pub const FORCE_STAND: u8 = 1;
    /// Target-velocity walking.
    pub const WALK: u8 = 2;
    /// Target-position walking (reserve).
    pub const WALK_POSITION: u8 = 3;
    /// Path walking (reserve).
    pub const WALK_PATH: u8 = 4;
    /// Position stand down.
    pub const STAND_DOWN: u8 = 5;
    /// Position stand up.
    pub const STAND_UP: u8 = 6;
    /// Damping: all motors soft.
    pub const DAMPING: u8 = 7;
    /// Recovery stand.
    pub const RECOVERY: u8 = 8;
}

/// `gaitType` values. Note 3 = climb stair and 4 = trot obstacle (free-dog-sdk once mixed them up).
pub mod gait {
    /// Idle.
    pub const IDLE: u8 = 0;
    /// Trot.
    pub const TROT: u8 = 1;
    /// Trot running.
    pub const TROT_RUNNING: u8 = 2;
    /// Climb stair.
    pub const CLIMB_STAIR: u8 = 3;
    /// Trot obstacle.
    pub const TROT_OBSTACLE: u8 = 4;
}

/// A datagram that is not a valid HighCmd / HighState. Each variant is something a peer on the wire
/// can cause, so the caller drops the datagram and counts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The length is not the struct size: another packet type, another SDK version (v3.4 is 117/1075
    /// bytes, A1 is 113/265) or a truncated datagram.
    #[error("datagram is {got} bytes, expected {expected}")]
    WrongLength {
        /// Received length.
        got: usize,
        /// Size of the struct.
        expected: usize,
    },
    /// The first two bytes are not `FE EF`: not an SDK v3.5+ packet.
    #[error("head {0:02x?} is not [fe, ef]")]
    BadHead([u8; 2]),
    /// The CRC field matches neither the plain nor the encrypted CRC: corrupted in transit, or a
    /// layout that differs from ours.
    #[error("crc field {stored:#010x} matches neither the plain crc {plain:#010x} nor its encrypted form")]
    BadCrc {
        /// The CRC field as received.
        stored: u32,
        /// The plain CRC computed over the received bytes.
        plain: u32,
    },
}

/// A decoded packet and the CRC form it carried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded<T> {
    /// The packet's fields.
    pub packet: T,
    /// Which CRC form matched.
    pub crc: WireCrc,
}

/// Checks length, head and CRC of a datagram of a struct `expected` bytes long; returns the CRC form.
pub(crate) fn check_frame(bytes: &[u8], expected: usize) -> Result<WireCrc, DecodeError> {
    if bytes.len() != expected {
        return Err(DecodeError::WrongLength { got: bytes.len(), expected });
    }
    let head = [bytes[0], bytes[1]];
    if head != HEAD {
        return Err(DecodeError::BadHead(head));
    }
    let n = expected;
    let stored = u32::from_le_bytes([bytes[n - 4], bytes[n - 3], bytes[n - 2], bytes[n - 1]]);
    let plain = packet_crc(bytes);
    if stored == plain {
        Ok(WireCrc::Plain)
    } else if stored == encrypt_crc(plain) {
        Ok(WireCrc::Encrypted)
    } else {
        Err(DecodeError::BadCrc { stored, plain })
    }
}

/// Writes the CRC of a fully encoded datagram into its last four bytes.
pub(crate) fn seal(buf: &mut [u8], form: WireCrc) {
    let n = buf.len();
    let plain = packet_crc(buf);
    let value = match form {
        WireCrc::Plain => plain,
        WireCrc::Encrypted => encrypt_crc(plain),
    };
    buf[n - 4..].copy_from_slice(&value.to_le_bytes());
}

/// Sequential little-endian reader over a datagram whose length was already checked.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pub(crate) pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8], pos: usize) -> Self {
        Self { buf, pos }
    }
    pub(crate) fn bytes<const K: usize>(&mut self) -> [u8; K] {
        let mut out = [0u8; K];
        out.copy_from_slice(&self.buf[self.pos..self.pos + K]);
        self.pos += K;
        out
    }
    pub(crate) fn u8(&mut self) -> u8 {
        let v = self.buf[self.pos];
        self.pos += 1;
        v
    }
    pub(crate) fn i8(&mut self) -> i8 {
        self.u8() as i8
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.bytes())
    }
    pub(crate) fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.bytes())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    pub(crate) fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.bytes())
    }
    pub(crate) fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.bytes())
    }
    pub(crate) fn array<T, const K: usize>(&mut self, mut read: impl FnMut(&mut Self) -> T) -> [T; K] {
        core::array::from_fn(|_| read(self))
    }
}

/// Sequential little-endian writer into a datagram buffer of the exact struct size.
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pub(crate) pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.buf[self.pos] = v;
        self.pos += 1;
    }
    pub(crate) fn i8(&mut self, v: i8) {
        self.u8(v as u8);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn i16(&mut self, v: i16) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn i32(&mut self, v: i32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.f32(*x);
        }
    }
}
