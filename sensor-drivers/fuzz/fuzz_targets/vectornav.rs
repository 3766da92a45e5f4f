//! Fuzzes the VectorNav binary decoder, the ASCII parser and the whole IMU decoder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use obqac_sensors::imu::ImuDecoder;
use obqac_sensors::vectornav::{ascii, binary};

fuzz_target!(|data: &[u8]| {
    let _ = binary::decode(data);
    let _ = ascii::parse(data);
    let _ = ascii::verify(data);
    let mut d = ImuDecoder::new(0.3);
    let mid = data.len() / 3;
    d.push(&data[..mid], 1, |_| {});
    d.push(&data[mid..], 2, |_| {});
});
