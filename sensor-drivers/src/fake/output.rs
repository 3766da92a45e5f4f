//! The byte streams the simulated sensors send: NMEA GGA/RMC/GST like an RTK receiver, and
//! VectorNav binary or ASCII messages.

use crate::frames::quat_xyzw_of_ypr_deg;
use crate::gps::date_from_days;
use crate::nmea::frame::xor_checksum;
use crate::vectornav::ascii::push_with_xor;
use crate::vectornav::binary::{BinaryPacket, encode_common};

/// UTC date (`yyyymmdd`) and time of day (s) of a Unix time.
pub fn utc_of_unix(unix_s: f64) -> (u32, f64) {
    let days = (unix_s / 86400.0).floor();
    (date_from_days(days as i64), unix_s - days * 86400.0)
}

fn hhmmss(t: f64) -> String {
    let cs = (t * 100.0).round() as u64 % 8_640_000;
    format!("{:02}{:02}{:02}.{:02}", cs / 360_000, (cs / 6000) % 60, (cs / 100) % 60, cs % 100)
}

fn angle(v: f64, is_lat: bool) -> String {
    let hemi = match (is_lat, v < 0.0) {
        (true, false) => 'N',
        (true, true) => 'S',
        (false, false) => 'E',
        (false, true) => 'W',
    };
    let a = v.abs();
    let mut deg = a.floor();
    let mut min = (a - deg) * 60.0;
    if (min * 1e8).round() >= 60e8 {
        deg += 1.0;
        min = 0.0;
    }
    if is_lat {
        format!("{:02}{:011.8},{hemi}", deg as u32, min)
    } else {
        format!("{:03}{:011.8},{hemi}", deg as u32, min)
    }
}

fn push_sentence(body: &str, out: &mut Vec<u8>) {
    out.push(b'$');
    out.extend_from_slice(body.as_bytes());
    out.extend_from_slice(format!("*{:02X}\r\n", xor_checksum(body.as_bytes())).as_bytes());
}

/// One receiver epoch's inputs.
#[derive(Debug, Clone, Copy)]
pub struct Epoch {
    /// UTC date `yyyymmdd`.
    pub date: u32,
    /// UTC time of day, s.
    pub utc_s: f64,
    /// Latitude, longitude (deg), ellipsoidal height (m).
    pub lla: (f64, f64, f64),
    /// GGA quality.
    pub quality: u8,
    /// Satellites.
    pub sats: u8,
    /// HDOP.
    pub hdop: f64,
    /// Geoid separation, m.
    pub geoid_sep_m: f64,
    /// Correction age (s) and station id, sent for differential qualities.
    pub correction: (f64, u32),
    /// Speed (m/s) and course (deg true).
    pub sog_cog: (f64, f64),
    /// 1-sigma east, north, up, m (GST).
    pub sigma_enu: [f64; 3],
}

impl Epoch {
    /// Epoch `i` of a 10 Hz RTK-fixed receiver at rest from noon UTC, 2026-03-14, at `lla`: the
    /// recording that tests and benchmarks decode, written once.
    pub fn rtk_fixed_at(i: usize, lla: (f64, f64, f64)) -> Self {
        Self {
            date: 20260314,
            utc_s: 43200.0 + 0.1 * i as f64,
            lla,
            quality: 4,
            sats: 20,
            hdop: 0.6,
            geoid_sep_m: 48.0,
            correction: (0.8, 12),
            sog_cog: (0.0, 0.0),
            sigma_enu: [0.01, 0.01, 0.02],
        }
    }
}

/// Appends the GGA of an epoch.
pub fn gga(e: &Epoch, out: &mut Vec<u8>) {
    let (lat, lon, h) = e.lla;
    let diff = matches!(e.quality, 2 | 3 | 4 | 5 | 9);
    let (age, sta) = if diff {
        (format!("{:.1}", e.correction.0), format!("{:04}", e.correction.1))
    } else {
        Default::default()
    };
    let body = format!(
        "GNGGA,{},{},{},{},{:02},{:.1},{:.3},M,{:.3},M,{age},{sta}",
        hhmmss(e.utc_s),
        angle(lat, true),
        angle(lon, false),
        e.quality,
        e.sats,
        e.hdop,
        h - e.geoid_sep_m,
        e.geoid_sep_m
    );
    push_sentence(&body, out);
}

/// Appends the RMC of an epoch (FAA mode R for RTK fixed, F for float).
pub fn rmc(e: &Epoch, out: &mut Vec<u8>) {
    let (lat, lon, _) = e.lla;
    let (status, mode) = match e.quality {
        0 => ('V', 'N'),
        4 => ('A', 'R'),
        5 => ('A', 'F'),
        2 | 3 | 9 => ('A', 'D'),
        _ => ('A', 'A'),
    };
    let d = e.date;
    let body = format!(
        "GNRMC,{},{status},{},{},{:.3},{:.2},{:02}{:02}{:02},,,{mode}",
        hhmmss(e.utc_s),
        angle(lat, true),
        angle(lon, false),
        e.sog_cog.0 / (1852.0 / 3600.0),
        e.sog_cog.1,
        d % 100,
        (d / 100) % 100,
        (d / 10000) % 100
    );
    push_sentence(&body, out);
}

/// Appends the GST of an epoch (1-sigma, metres).
pub fn gst(e: &Epoch, out: &mut Vec<u8>) {
    let [se, sn, su] = e.sigma_enu;
    let body = format!(
        "GNGST,{},{:.3},{:.3},{:.3},0.0,{:.3},{:.3},{:.3}",
        hhmmss(e.utc_s),
        se.hypot(sn),
        se.max(sn),
        se.min(sn),
        sn,
        se,
        su
    );
    push_sentence(&body, out);
}

/// One IMU message's inputs, all in the sensor's frames (NED world, FRD body).
#[derive(Debug, Clone, Copy)]
pub struct ImuOut {
    /// Time since start-up, ns.
    pub time_startup_ns: u64,
    /// Yaw, pitch, roll, deg.
    pub ypr_deg: [f64; 3],
    /// Angular rate, rad/s.
    pub gyro: [f64; 3],
    /// Acceleration, m/s^2.
    pub accel: [f64; 3],
    /// INS status word.
    pub ins_status: u16,
    /// GPS time of week (s) and week.
    pub gps_time: (f64, u16),
    /// Latitude, longitude (deg), altitude (m) for `$VNINS`.
    pub lla: (f64, f64, f64),
    /// Velocity NED, m/s, for `$VNINS`.
    pub vel_ned: [f64; 3],
}

impl ImuOut {
    /// Sample `i` of a VN-200 at rest, `period_s` apart from 1 s after start-up, INS tracking,
    /// near Zurich: the recording that tests and benchmarks decode, written once (they change
    /// the field they are about).
    pub fn at_rest_at(i: usize, period_s: f64) -> Self {
        Self {
            time_startup_ns: 1_000_000_000 + (i as f64 * period_s * 1e9) as u64,
            ypr_deg: [-120.0, 5.0, -7.0],
            gyro: [0.01, 0.02, 0.3],
            accel: [0.0, 0.0, -9.8],
            ins_status: 0x0006,
            gps_time: (1000.0, 2400),
            lla: (47.3, 8.5, 400.0),
            vel_ned: [0.0; 3],
        }
    }
}

/// Appends a Common-group binary packet with `fields`.
pub fn vn_binary(m: &ImuOut, fields: u16, out: &mut Vec<u8>) {
    let f = |v: [f64; 3]| v.map(|x| x as f32);
    let q = quat_xyzw_of_ypr_deg(m.ypr_deg).map(|x| x as f32);
    let p = BinaryPacket {
        groups: 1,
        time_startup_ns: Some(m.time_startup_ns),
        ypr_deg: Some(f(m.ypr_deg)),
        quaternion_xyzw: Some(q),
        angular_rate: Some(f(m.gyro)),
        accel: Some(f(m.accel)),
        ins_status: Some(m.ins_status),
    };
    encode_common(fields, &p, out);
}

fn s3(v: [f64; 3], w: usize, prec: usize) -> String {
    v.iter().map(|x| format!("{x:+0w$.prec$}")).collect::<Vec<_>>().join(",")
}

/// Appends `$VNYMR`.
pub fn vnymr(m: &ImuOut, out: &mut Vec<u8>) {
    let body = format!(
        "VNYMR,{},{},{},{}",
        s3(m.ypr_deg, 8, 3),
        s3([0.2, 0.0, 0.45], 8, 4),
        s3(m.accel, 7, 3),
        s3(m.gyro, 10, 6)
    );
    push_with_xor(&body, out);
}

/// Appends `$VNQMR`.
pub fn vnqmr(m: &ImuOut, out: &mut Vec<u8>) {
    let q = quat_xyzw_of_ypr_deg(m.ypr_deg);
    let qs = q.iter().map(|x| format!("{x:+09.6}")).collect::<Vec<_>>().join(",");
    let body =
        format!("VNQMR,{qs},{},{},{}", s3([0.2, 0.0, 0.45], 8, 4), s3(m.accel, 7, 3), s3(m.gyro, 10, 6));
    push_with_xor(&body, out);
}

/// Appends `$VNINS`.
pub fn vnins(m: &ImuOut, out: &mut Vec<u8>) {
    let (lat, lon, alt) = m.lla;
    let body = format!(
        "VNINS,{:.6},{},{:04X},{},{:+012.8},{:+013.8},{:+010.3},{},0.5,0.10,0.05",
        m.gps_time.0,
        m.gps_time.1,
        m.ins_status,
        s3(m.ypr_deg, 8, 3),
        lat,
        lon,
        alt,
        s3(m.vel_ned, 8, 3)
    );
    push_with_xor(&body, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesy::Datum;
    use crate::gps::{Gate, GpsDecoder};
    use crate::imu::{ImuDecoder, ImuEvent};
    use crate::vectornav::binary::common;

    #[test]
    fn generated_epoch_decodes_back_to_its_inputs() {
        let datum = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let (lat, lon, h) = datum.to_geodetic([12.345, -6.789, 0.5]);
        let e = Epoch {
            utc_s: 86399.95,
            sats: 18,
            hdop: 0.7,
            geoid_sep_m: 48.3,
            correction: (1.0, 7),
            sog_cog: (0.5, 90.0),
            sigma_enu: [0.01, 0.02, 0.03],
            ..Epoch::rtk_fixed_at(0, (lat, lon, h))
        };
        let mut bytes = vec![];
        rmc(&e, &mut bytes);
        gst(&e, &mut bytes);
        gga(&e, &mut bytes);
        let gate = Gate { min_quality: 4, max_correction_age_s: 5.0, require_correction_age: true };
        let mut d = GpsDecoder::with(gate, datum, 1.5);
        let mut fixes = vec![];
        d.push(&bytes, 1, |f| fixes.push(*f));
        assert_eq!(d.counts.bad(), 0, "{}", core::str::from_utf8(&bytes).unwrap());
        let f = fixes[0];
        assert!(f.position_valid());
        // 8 decimals of minutes: 2e-5 m; the height is printed to a millimetre.
        assert!(
            (f.enu[0] - 12.345).abs() < 1e-4
                && (f.enu[1] + 6.789).abs() < 1e-4
                && (f.enu[2] - 0.5).abs() < 2e-3
        );
        assert_eq!((f.utc_date, f.station_id, f.sigma_enu), (20260314, 7, [0.01, 0.02, 0.03]));
        assert!((f.utc_time_s - 86399.95).abs() < 1e-9);
    }

    #[test]
    fn generated_imu_messages_decode_in_every_format() {
        let m = ImuOut {
            time_startup_ns: 5_000_000_000,
            ypr_deg: [-120.0, 5.0, -7.0],
            gyro: [0.01, -0.02, 0.3],
            accel: [0.1, 0.0, -9.8],
            ins_status: 0x0006,
            gps_time: (1234.5, 2400),
            lla: (47.0, 8.0, 400.0),
            vel_ned: [0.1, 0.2, 0.0],
        };
        let mut bytes = vec![];
        vn_binary(
            &m,
            common::TIME_STARTUP | common::QUATERNION | common::ANGULAR_RATE | common::INS_STATUS,
            &mut bytes,
        );
        vnymr(&m, &mut bytes);
        vnqmr(&m, &mut bytes);
        vnins(&m, &mut bytes);
        let mut d = ImuDecoder::new(0.0);
        let mut n = 0;
        d.push(&bytes, 1, |e| {
            let ImuEvent::Sample(s, _, _) = e else { panic!("{e:?}") };
            assert!((s.heading_enu_rad.to_degrees() + 150.0).abs() < 1e-3, "{s:?}");
            assert!((s.pitch_rad.to_degrees() + 5.0).abs() < 1e-3);
            n += 1;
        });
        assert_eq!((n, d.counts.bad()), (4, 0));
    }
}
