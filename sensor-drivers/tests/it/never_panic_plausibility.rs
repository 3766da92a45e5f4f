//! Property tests of the plausibility layer and of the ASCII policy for lines without a checksum:
//! no panic on arbitrary values, and never a valid position or attitude outside the bounds.

use obqac_ipc::ImuSample;
use obqac_sensors::framing::Step;
use obqac_sensors::geodesy::Datum;
use obqac_sensors::gps::{Gate, GpsDecoder};
use obqac_sensors::imu::{ImuDecoder, ImuEvent};
use obqac_sensors::nmea::frame::xor_checksum;
use obqac_sensors::plausibility::{ALT_MSL_M, GEOID_SEP_M};
use obqac_sensors::vectornav::ascii::{self, Unchecked};
use obqac_sensors::vectornav::binary::{BinaryPacket, common, encode_common};
use obqac_sensors::vectornav::frame as vnframe;
use proptest::prelude::*;

fn checksummed(body: &str) -> String {
    format!("${body}*{:02X}\r\n", xor_checksum(body.as_bytes()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn a_valid_fix_always_has_a_plausible_height(
        alt in prop_oneof![-1500.0f64..11000.0, -1e18f64..1e18],
        sep in prop_oneof![-200.0f64..200.0, -1e18f64..1e18],
        hdop in prop_oneof![0.0f64..120.0, 0.0f64..1e6],
    ) {
        let gate = Gate { min_quality: 1, max_correction_age_s: 10.0, require_correction_age: false };
        let mut d = GpsDecoder::with(gate, Datum { lat_deg: 41.575, lon_deg: -93.75, height_m: 250.0 }, 1.5);
        let body = format!(
            "GNGGA,133859.80,4134.50180205,N,09345.03586649,W,4,19,{hdop:.2},{alt:.3},M,{sep:.3},M,1.0,0002"
        );
        let mut n = 0;
        d.push(checksummed(&body).as_bytes(), 1, |f| {
            n += 1;
            if f.position_valid() {
                assert!((ALT_MSL_M.0..=ALT_MSL_M.1).contains(&f.alt_msl_m), "{f:?}");
                assert!((GEOID_SEP_M.0..=GEOID_SEP_M.1).contains(&f.geoid_sep_m), "{f:?}");
                assert!(f.enu.iter().all(|v| v.is_finite()) && f.hdop <= 100.0);
            } else {
                assert!(f.enu[0].is_nan() || (ALT_MSL_M.0..=ALT_MSL_M.1).contains(&f.alt_msl_m));
            }
        });
        // Sentences over the length bound are rejected by the framer; the others give one fix.
        prop_assert!(n <= 1);
        if n == 1 && (-1000.0..=10000.0).contains(&alt) && (-120.0..=90.0).contains(&sep) && hdop <= 99.99 {
            prop_assert_eq!(d.counts.ok, 1, "a plausible fix is accepted");
        }
    }

    #[test]
    fn an_attitude_is_always_in_range(ypr in proptest::array::uniform3(any::<f32>()), q in proptest::array::uniform4(-2.0f32..2.0)) {
        let mut d = ImuDecoder::new(0.3);
        let p = BinaryPacket { ypr_deg: Some(ypr), quaternion_xyzw: Some(q), ..Default::default() };
        let mut buf = vec![];
        encode_common(common::YPR, &p, &mut buf);
        encode_common(common::QUATERNION, &p, &mut buf);
        d.push(&buf, 1, |e| if let ImuEvent::Sample(s, _, _) = e {
            assert!(s.flags & ImuSample::FLAG_HAS_ATTITUDE != 0);
            let [y, pi, r] = s.ypr_ned_deg;
            assert!(y.abs() <= 180.001 && pi.abs() <= 90.001 && r.abs() <= 180.001, "{s:?}");
            assert!(s.heading_enu_rad.is_finite() && s.heading_enu_rad.abs() <= std::f64::consts::PI);
        });
    }

    #[test]
    fn lenient_ascii_framing_survives_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..1500)) {
        for policy in [Unchecked::Reject, Unchecked::Marker, Unchecked::Accept] {
            let mut input = &bytes[..];
            while !input.is_empty() {
                let n = match vnframe::extract_unchecked(input, policy) {
                    Step::Frame { start, end, consumed } => {
                        assert!(start < end && end <= input.len() && consumed >= end);
                        let _ = ascii::parse(ascii::body(&input[start..end]));
                        consumed
                    }
                    Step::Reject { consumed, .. } | Step::Skip { consumed, .. } => consumed,
                    Step::NeedMore { .. } => break,
                };
                assert!(n > 0 && n <= input.len());
                input = &input[n..];
            }
            let _ = ascii::verify_with(&bytes, policy);
            let _ = ascii::body(&bytes);
        }
        let mut d = ImuDecoder::new(0.0).unchecked_ascii(Unchecked::Accept);
        d.push(&bytes, 1, |_| {});
    }

    #[test]
    fn unchecked_ascii_with_arbitrary_fields_never_panics(
        kind in prop::sample::select(vec!["VNYMR", "VNQMR", "VNINS", "VNWRG", "VNRRG", "VNERR"]),
        fields in proptest::collection::vec("[-+0-9.]{0,40}", 0..20),
        star in any::<bool>(),
    ) {
        let line = format!("${kind},{}{}\r\n", fields.join(","), if star { "*XX" } else { "" });
        let mut d = ImuDecoder::new(0.0).unchecked_ascii(Unchecked::Accept);
        d.push(line.as_bytes(), 1, |e| if let ImuEvent::Sample(s, _, _) = e {
            assert!(s.ypr_ned_deg.iter().all(|v| v.is_finite() && v.abs() <= 180.001), "{line}: {s:?}");
            assert!(s.gyro_flu.iter().all(|v| v.abs() <= 40.0) || s.flags & ImuSample::FLAG_HAS_GYRO == 0);
        });
    }
}
