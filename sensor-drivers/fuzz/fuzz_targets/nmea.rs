//! Fuzzes the NMEA framer, the sentence parser and the whole GPS decoder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use obqac_sensors::geodesy::Datum;
use obqac_sensors::gps::{Gate, GpsDecoder};

fuzz_target!(|data: &[u8]| {
    let _ = obqac_sensors::nmea::parse(data);
    let gate = Gate { min_quality: 1, max_correction_age_s: 10.0, require_correction_age: false };
    let mut d = GpsDecoder::with(gate, Datum { lat_deg: 47.0, lon_deg: 8.0, height_m: 400.0 }, 1.5);
    let mid = data.len() / 2;
    d.push(&data[..mid], 1, |_| {});
    d.push(&data[mid..], 2, |_| {});
});
