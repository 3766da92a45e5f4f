//! Property tests: no parser, framer or decoder panics on arbitrary bytes, on valid frames with
//! arbitrary corruption, or on arbitrary read boundaries; and corruption never fabricates frames.

use obqac_sensors::framing::Step;
use obqac_sensors::geodesy::Datum;
use obqac_sensors::gps::{Gate, GpsDecoder};
use obqac_sensors::imu::{ImuDecoder, ImuEvent};
use obqac_sensors::nmea;
use obqac_sensors::nmea::frame::xor_checksum;
use obqac_sensors::vectornav::binary::{self, BinaryPacket, common, encode_common};
use obqac_sensors::vectornav::{ascii, frame as vnframe};
use proptest::prelude::*;

fn gps_decoder() -> GpsDecoder {
    let gate = Gate { min_quality: 4, max_correction_age_s: 5.0, require_correction_age: false };
    GpsDecoder::with(gate, Datum { lat_deg: 47.0, lon_deg: 8.0, height_m: 400.0 }, 1.5)
}

/// Runs a pure framer over the whole input, checking its step contract.
fn drive(mut input: &[u8], extract: fn(&[u8]) -> Step) {
    while !input.is_empty() {
        let n = match extract(input) {
            Step::Frame { start, end, consumed } => {
                assert!(start < end && end <= input.len() && consumed >= end);
                consumed
            }
            Step::Reject { consumed, .. } | Step::Skip { consumed, .. } => consumed,
            Step::NeedMore { start } => {
                assert!(start < input.len());
                break;
            }
        };
        assert!(n > 0 && n <= input.len(), "framer must make progress");
        input = &input[n..];
    }
}

const GGA: &str =
    "$GNGGA,133859.80,4134.50180205,N,09345.03586649,W,4,19,0.7,280.827,M,-31.442,M,5.8,0002*6D\r\n";

/// Sentence-like text with a correct checksum, so the field parsers see arbitrary fields.
fn checksummed(body: &str) -> String {
    format!("${body}*{:02X}\r\n", xor_checksum(body.as_bytes()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn nmea_framer_and_parser_survive_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        drive(&bytes, nmea::frame::extract);
        let _ = nmea::parse(&bytes);
        let mut d = gps_decoder();
        d.push(&bytes, 1, |_| {});
    }

    #[test]
    fn nmea_parser_survives_arbitrary_checksummed_fields(
        kind in prop::sample::select(vec!["GPGGA", "GNRMC", "GNGST", "GPVTG", "GNGNS", "PNCTGST", "GPGSV"]),
        fields in proptest::collection::vec("[-+0-9.NSEWMAVTKX]{0,14}", 0..20),
    ) {
        let body = format!("{kind},{}", fields.join(","));
        let _ = nmea::parse(body.as_bytes());
        let mut d = gps_decoder();
        let mut fixes = 0;
        d.push(checksummed(&body).as_bytes(), 1, |f| {
            fixes += 1;
            // A published position is always finite and comes only from an accepted quality.
            if f.position_valid() {
                assert!(f.lat_deg.abs() <= 90.0 && f.lon_deg.abs() <= 180.0 && f.quality == 4);
            }
        });
        prop_assert!(fixes <= 1);
    }

    #[test]
    fn corrupting_one_byte_of_a_gga_never_yields_a_different_fix(pos in 0usize..GGA.len() - 2, byte in any::<u8>()) {
        let mut s = GGA.as_bytes().to_vec();
        let changed = s[pos] != byte;
        s[pos] = byte;
        let mut d = gps_decoder();
        let mut out = vec![];
        d.push(&s, 1, |f| out.push(*f));
        if changed && out.len() == 1 {
            // Only a change the XOR cannot see, in a field that changes nothing, may pass... but
            // a single-byte change always changes the XOR, except in the checksum digits' case.
            let digits = &GGA[GGA.len() - 4..GGA.len() - 2];
            prop_assert!(pos >= GGA.len() - 4 && s[pos].eq_ignore_ascii_case(&digits.as_bytes()[pos - (GGA.len() - 4)]));
        }
    }

    #[test]
    fn split_reads_give_the_same_fixes(cuts in proptest::collection::vec(1usize..40, 1..20)) {
        let stream = GGA.repeat(5);
        let mut whole = vec![];
        gps_decoder().push(stream.as_bytes(), 1, |f| whole.push((f.lat_deg, f.quality)));
        let mut d = gps_decoder();
        let mut parts = vec![];
        let (mut at, mut k) = (0, 0);
        while at < stream.len() {
            let n = cuts[k % cuts.len()].min(stream.len() - at);
            d.push(&stream.as_bytes()[at..at + n], 1, |f| parts.push((f.lat_deg, f.quality)));
            at += n;
            k += 1;
        }
        prop_assert_eq!(whole.len(), 5);
        prop_assert_eq!(whole, parts);
    }

    #[test]
    fn vectornav_framers_and_parsers_survive_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..1500)) {
        drive(&bytes, vnframe::extract);
        let _ = binary::decode(&bytes);
        let _ = binary::packet_len(&bytes);
        let _ = ascii::parse(&bytes);
        let _ = ascii::verify(&bytes);
        let mut d = ImuDecoder::new(0.3);
        d.push(&bytes, 1, |_| {});
    }

    #[test]
    fn binary_packets_with_arbitrary_headers_never_panic(
        groups in any::<u8>(),
        masks in proptest::collection::vec(any::<u16>(), 0..8),
        payload in proptest::collection::vec(any::<u8>(), 0..700),
    ) {
        let mut pkt = vec![];
        binary::encode_raw(groups, &masks, &payload, &mut pkt);
        let _ = binary::decode(&pkt);
        let mut d = ImuDecoder::new(0.0);
        d.push(&pkt, 1, |_| {});
    }

    #[test]
    fn ascii_messages_with_arbitrary_fields_never_panic(
        kind in prop::sample::select(vec!["VNYMR", "VNQMR", "VNINS", "VNWRG", "VNRRG", "VNERR", "VNXYZ"]),
        fields in proptest::collection::vec("[-+0-9.A-F]{0,12}", 0..20),
    ) {
        let body = format!("{kind},{}", fields.join(","));
        let _ = ascii::parse(body.as_bytes());
        let mut d = ImuDecoder::new(0.0);
        d.push(checksummed(&body).as_bytes(), 1, |_| {});
    }

    #[test]
    fn binary_stream_with_garbage_keeps_every_good_packet(
        garbage in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 5),
        yaw in -180.0f32..180.0,
    ) {
        let src = BinaryPacket { time_startup_ns: Some(7), ypr_deg: Some([yaw, 1.0, 2.0]), ..Default::default() };
        let mut stream = vec![];
        for g in &garbage {
            stream.extend_from_slice(g);
            encode_common(common::TIME_STARTUP | common::YPR, &src, &mut stream);
        }
        // Enough trailing bytes to refute any stray sync byte's claimed length.
        stream.extend_from_slice(&[0u8; 600]);
        let mut d = ImuDecoder::new(0.0);
        let mut n = 0;
        d.push(&stream, 1, |e| if let ImuEvent::Sample(s, _, _) = e
            && s.sensor_time_ns == 7 && s.ypr_ned_deg[0] == yaw as f64 { n += 1; });
        prop_assert!(n >= 5, "found {} of 5 packets", n);
    }
}
