//! What goes over DDS between the Go2 and us: the types ([`types`]), the topic names, and the
//! XCDR1 encoding of one sample with its 4-byte encapsulation header (what CycloneDDS 0.10.2 on
//! the robot writes for Unitree's `@final` types). Pure: no I/O, and decoding never panics on any
//! bytes.

mod array;
pub mod types;

#[cfg(test)]
mod golden;

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

pub use types::*;

/// Requests to the sport service (`"rt/api/" + service + "/request"`).
pub const TOPIC_SPORT_REQUEST: &str = "rt/api/sport/request";
/// The sport service's responses.
pub const TOPIC_SPORT_RESPONSE: &str = "rt/api/sport/response";
/// `SportModeState_`, at the robot's full rate.
pub const TOPIC_SPORT_MODE_STATE: &str = "rt/sportmodestate";
/// `LowState_`.
pub const TOPIC_LOW_STATE: &str = "rt/lowstate";
/// `WirelessController_`.
pub const TOPIC_WIRELESS_CONTROLLER: &str = "rt/wirelesscontroller";

/// Encapsulation header of classic CDR, little endian (`CDR_LE`, options 0).
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of classic CDR, big endian (`CDR_BE`).
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why bytes are not a sample of the expected type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("{len} bytes: shorter than the encapsulation header")]
    Short {
        /// Bytes given.
        len: usize,
    },
    /// A representation other than classic CDR (XCDR2, PL_CDR, ...).
    #[error("encapsulation {0:#06x} is not classic CDR")]
    Representation(u16),
    /// The body does not decode as the type (too short, a bad string, a bad bool).
    #[error("body: {0}")]
    Body(String),
}

/// Why a sample could not be encoded (only a type serde cannot express in CDR; none of ours).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot encode: {0}")]
pub struct EncodeError(String);

/// The XCDR1 little-endian bytes of `v`, encapsulation header first.
pub fn encode<T: Serialize>(v: &T) -> Result<Vec<u8>, EncodeError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(v).map_err(|e| EncodeError(e.to_string()))?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes one sample (encapsulation header first, either byte order); trailing padding is
/// ignored, as a DDS reader does.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let Some((head, body)) = bytes.split_first_chunk::<4>() else {
        return Err(DecodeError::Short { len: bytes.len() });
    };
    let body_err = |e: cdr_encoding::Error| DecodeError::Body(e.to_string());
    match u16::from_be_bytes([head[0], head[1]]) {
        0x0001 => cdr_encoding::from_bytes::<T, LittleEndian>(body).map(|(v, _)| v).map_err(body_err),
        0x0000 => cdr_encoding::from_bytes::<T, BigEndian>(body).map(|(v, _)| v).map_err(body_err),
        other => Err(DecodeError::Representation(other)),
    }
}
