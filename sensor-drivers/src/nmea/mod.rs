//! NMEA 0183, written for this project: the `nmea` crate drops GGA's correction age and station id
//! and rejects empty quality fields, both of which the RTK gate needs.

#![forbid(unsafe_code)]

pub mod fields;
pub mod frame;
pub mod sentence;

pub use sentence::{Gga, Gns, Gst, Rmc, Sentence, Vtg, parse};
