//! Decoding of the sentence bodies the GPS driver uses: GGA (all 14 fields), RMC, GST (1-sigma;
//! NavCom's 95 % `PNCTGST` is proprietary and deliberately not mixed in), VTG and GNS, from any
//! talker. Field counts and ranges are checked after the checksum, because an 8-bit XOR passes
//! many truncated lines.

use super::fields::{Bad, Fields, opt_angle, opt_char, opt_date, opt_f64, opt_time, opt_u32};

/// Knots to metres per second.
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// Two-letter talker id (`GN`, `GP`, `GL`, `GA`, `GB`, `BD`, ...).
pub type Talker = [u8; 2];

/// GGA: the fix. Every field is kept, including the correction age and station id that RTK
/// staleness checks need.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gga {
    /// Talker id.
    pub talker: Talker,
    /// UTC time of day, s.
    pub utc_s: Option<f64>,
    /// Latitude, degrees.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees.
    pub lon_deg: Option<f64>,
    /// Fix quality 0..=9; empty is `None` (treat as no fix, like gpsd).
    pub quality: Option<u8>,
    /// Satellites used.
    pub sats: Option<u8>,
    /// Horizontal dilution of precision.
    pub hdop: Option<f64>,
    /// Altitude above mean sea level, m.
    pub alt_msl_m: Option<f64>,
    /// Geoid separation (ellipsoid minus geoid), m.
    pub geoid_sep_m: Option<f64>,
    /// Age of the differential/RTK corrections, s.
    pub correction_age_s: Option<f64>,
    /// Reference station id.
    pub station_id: Option<u32>,
}

/// RMC: recommended minimum, the only common sentence with a date.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rmc {
    /// Talker id.
    pub talker: Talker,
    /// UTC time of day, s.
    pub utc_s: Option<f64>,
    /// Status `A` (valid).
    pub valid: bool,
    /// Latitude, degrees.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees.
    pub lon_deg: Option<f64>,
    /// Speed over ground, m/s.
    pub sog_mps: Option<f64>,
    /// Course over ground, degrees from true north clockwise.
    pub cog_deg: Option<f64>,
    /// Date as `yyyymmdd`.
    pub date: Option<u32>,
    /// Magnetic variation, degrees (east positive).
    pub magvar_deg: Option<f64>,
    /// FAA mode letter (NMEA >= 2.3): A, D, E, F (RTK float), R (RTK fixed), N, ...
    pub mode: Option<u8>,
    /// Navigational status letter (NMEA 4.1).
    pub nav_status: Option<u8>,
}

/// GST: pseudorange error statistics, 1-sigma metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gst {
    /// Talker id.
    pub talker: Talker,
    /// UTC time of day, s.
    pub utc_s: Option<f64>,
    /// RMS of the pseudorange residuals.
    pub rms: Option<f64>,
    /// Error ellipse semi-major axis sigma, m.
    pub semi_major_m: Option<f64>,
    /// Error ellipse semi-minor axis sigma, m.
    pub semi_minor_m: Option<f64>,
    /// Error ellipse orientation, degrees from true north.
    pub orient_deg: Option<f64>,
    /// Latitude (north) sigma, m.
    pub sigma_lat_m: Option<f64>,
    /// Longitude (east) sigma, m.
    pub sigma_lon_m: Option<f64>,
    /// Altitude sigma, m.
    pub sigma_alt_m: Option<f64>,
}

/// VTG: course and speed over ground.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vtg {
    /// Talker id.
    pub talker: Talker,
    /// Course over ground, degrees true.
    pub cog_true_deg: Option<f64>,
    /// Course over ground, degrees magnetic.
    pub cog_mag_deg: Option<f64>,
    /// Speed over ground, m/s (from knots, else km/h).
    pub sog_mps: Option<f64>,
    /// FAA mode letter.
    pub mode: Option<u8>,
}

/// GNS: the multi-constellation fix.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gns {
    /// Talker id.
    pub talker: Talker,
    /// UTC time of day, s.
    pub utc_s: Option<f64>,
    /// Latitude, degrees.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees.
    pub lon_deg: Option<f64>,
    /// Mode letters, one per constellation (GPS, GLONASS, Galileo, BeiDou, ...), zero padded.
    pub mode: [u8; 8],
    /// Satellites used.
    pub sats: Option<u8>,
    /// HDOP.
    pub hdop: Option<f64>,
    /// Altitude MSL, m.
    pub alt_msl_m: Option<f64>,
    /// Geoid separation, m.
    pub geoid_sep_m: Option<f64>,
    /// Age of corrections, s.
    pub correction_age_s: Option<f64>,
    /// Reference station id.
    pub station_id: Option<u32>,
    /// Navigational status letter (NMEA 4.1).
    pub nav_status: Option<u8>,
}

/// A decoded sentence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sentence {
    /// GGA.
    Gga(Gga),
    /// RMC.
    Rmc(Rmc),
    /// GST.
    Gst(Gst),
    /// VTG.
    Vtg(Vtg),
    /// GNS.
    Gns(Gns),
    /// A well-formed standard sentence of a type the driver does not use (GSA, GSV, ZDA, ...).
    Other {
        /// Talker id.
        talker: Talker,
        /// Sentence type.
        kind: [u8; 3],
    },
    /// A proprietary `$P...` sentence (including NavCom's `PNCTGST`, which is 95 %, not 1-sigma).
    Proprietary,
}

/// Decodes a sentence body (the bytes between `$` and `*`, checksum already verified).
pub fn parse(body: &[u8]) -> Result<Sentence, Bad> {
    let f = Fields::split(body).ok_or(Bad)?;
    let tag = f.get(0);
    if tag.first() == Some(&b'P') && tag.len() >= 2 && tag.iter().all(u8::is_ascii_alphanumeric) {
        return Ok(Sentence::Proprietary);
    }
    if tag.len() != 5 || !tag.iter().all(|b| b.is_ascii_uppercase() || b.is_ascii_digit()) {
        return Err(Bad);
    }
    let talker = [tag[0], tag[1]];
    let kind = [tag[2], tag[3], tag[4]];
    Ok(match &kind {
        b"GGA" => Sentence::Gga(gga(talker, &f)?),
        b"RMC" => Sentence::Rmc(rmc(talker, &f)?),
        b"GST" => Sentence::Gst(gst(talker, &f)?),
        b"VTG" => Sentence::Vtg(vtg(talker, &f)?),
        b"GNS" => Sentence::Gns(gns(talker, &f)?),
        _ => Sentence::Other { talker, kind },
    })
}

fn non_negative(v: Option<f64>) -> Result<Option<f64>, Bad> {
    match v {
        Some(x) if x < 0.0 => Err(Bad),
        _ => Ok(v),
    }
}

fn sats(f: &[u8]) -> Result<Option<u8>, Bad> {
    match opt_u32(f)? {
        Some(n) if n > 99 => Err(Bad),
        n => Ok(n.map(|n| n as u8)),
    }
}

fn unit_m(f: &[u8]) -> Result<(), Bad> {
    if f.is_empty() || f == b"M" { Ok(()) } else { Err(Bad) }
}

fn station(f: &[u8]) -> Result<Option<u32>, Bad> {
    match opt_u32(f)? {
        Some(n) if n > 9999 => Err(Bad),
        n => Ok(n),
    }
}

fn gga(talker: Talker, f: &Fields) -> Result<Gga, Bad> {
    // 14 fields after the tag; some receivers stop after the geoid unit.
    if !(13..=15).contains(&f.len()) {
        return Err(Bad);
    }
    let quality = match opt_u32(f.get(6))? {
        Some(q) if q > 9 => return Err(Bad),
        q => q.map(|q| q as u8),
    };
    unit_m(f.get(10))?;
    unit_m(f.get(12))?;
    Ok(Gga {
        talker,
        utc_s: opt_time(f.get(1))?,
        lat_deg: opt_angle(f.get(2), f.get(3), true)?,
        lon_deg: opt_angle(f.get(4), f.get(5), false)?,
        quality,
        sats: sats(f.get(7))?,
        hdop: non_negative(opt_f64(f.get(8))?)?,
        alt_msl_m: opt_f64(f.get(9))?,
        geoid_sep_m: opt_f64(f.get(11))?,
        correction_age_s: non_negative(opt_f64(f.get(13))?)?,
        station_id: station(f.get(14))?,
    })
}

fn rmc(talker: Talker, f: &Fields) -> Result<Rmc, Bad> {
    if !(12..=14).contains(&f.len()) {
        return Err(Bad);
    }
    let valid = match f.get(2) {
        b"A" => true,
        b"V" | b"" => false,
        _ => return Err(Bad),
    };
    let magvar = opt_f64(f.get(10))?;
    let magvar_deg = match (magvar, f.get(11)) {
        (None, _) => None,
        (Some(v), b"E") => Some(v),
        (Some(v), b"W") => Some(-v),
        (Some(v), b"") => Some(v),
        _ => return Err(Bad),
    };
    let cog = opt_f64(f.get(8))?;
    if cog.is_some_and(|c| !(0.0..=360.0).contains(&c)) {
        return Err(Bad);
    }
    Ok(Rmc {
        talker,
        utc_s: opt_time(f.get(1))?,
        valid,
        lat_deg: opt_angle(f.get(3), f.get(4), true)?,
        lon_deg: opt_angle(f.get(5), f.get(6), false)?,
        sog_mps: non_negative(opt_f64(f.get(7))?)?.map(|k| k * KNOT_MPS),
        cog_deg: cog,
        date: opt_date(f.get(9))?,
        magvar_deg,
        mode: opt_char(f.get(12))?,
        nav_status: opt_char(f.get(13))?,
    })
}

fn gst(talker: Talker, f: &Fields) -> Result<Gst, Bad> {
    if f.len() != 9 {
        return Err(Bad);
    }
    let nn = |i: usize| non_negative(opt_f64(f.get(i))?);
    Ok(Gst {
        talker,
        utc_s: opt_time(f.get(1))?,
        rms: nn(2)?,
        semi_major_m: nn(3)?,
        semi_minor_m: nn(4)?,
        orient_deg: opt_f64(f.get(5))?,
        sigma_lat_m: nn(6)?,
        sigma_lon_m: nn(7)?,
        sigma_alt_m: nn(8)?,
    })
}

fn vtg(talker: Talker, f: &Fields) -> Result<Vtg, Bad> {
    if f.get(2) == b"T" {
        // $--VTG,cog,T,cogm,M,kn,N,kmh,K[,mode]
        if !(9..=10).contains(&f.len()) || f.get(4) != b"M" && !f.get(4).is_empty() {
            return Err(Bad);
        }
        let kn = non_negative(opt_f64(f.get(5))?)?;
        let kmh = non_negative(opt_f64(f.get(7))?)?;
        Ok(Vtg {
            talker,
            cog_true_deg: opt_f64(f.get(1))?,
            cog_mag_deg: opt_f64(f.get(3))?,
            sog_mps: kn.map(|k| k * KNOT_MPS).or(kmh.map(|k| k / 3.6)),
            mode: opt_char(f.get(9))?,
        })
    } else {
        // Pre-2.3 form without the unit letters: $--VTG,cog,cogm,kn,kmh
        if f.len() != 5 {
            return Err(Bad);
        }
        let kn = non_negative(opt_f64(f.get(3))?)?;
        let kmh = non_negative(opt_f64(f.get(4))?)?;
        Ok(Vtg {
            talker,
            cog_true_deg: opt_f64(f.get(1))?,
            cog_mag_deg: opt_f64(f.get(2))?,
            sog_mps: kn.map(|k| k * KNOT_MPS).or(kmh.map(|k| k / 3.6)),
            mode: None,
        })
    }
}

fn gns(talker: Talker, f: &Fields) -> Result<Gns, Bad> {
    if !(13..=14).contains(&f.len()) {
        return Err(Bad);
    }
    let mode_field = f.get(6);
    if mode_field.len() > 8 || !mode_field.iter().all(u8::is_ascii_uppercase) {
        return Err(Bad);
    }
    let mut mode = [0u8; 8];
    mode[..mode_field.len()].copy_from_slice(mode_field);
    Ok(Gns {
        talker,
        utc_s: opt_time(f.get(1))?,
        lat_deg: opt_angle(f.get(2), f.get(3), true)?,
        lon_deg: opt_angle(f.get(4), f.get(5), false)?,
        mode,
        sats: sats(f.get(7))?,
        hdop: non_negative(opt_f64(f.get(8))?)?,
        alt_msl_m: opt_f64(f.get(9))?,
        geoid_sep_m: opt_f64(f.get(10))?,
        correction_age_s: non_negative(opt_f64(f.get(11))?)?,
        station_id: station(f.get(12))?,
        nav_status: opt_char(f.get(13))?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmea::frame::{split_sentence, xor_checksum};

    fn body(line: &str) -> &[u8] {
        let (b, sum) = split_sentence(line.as_bytes()).unwrap();
        assert_eq!(
            format!("{:02X}", xor_checksum(b)),
            core::str::from_utf8(sum).unwrap().to_ascii_uppercase(),
            "test vector checksum"
        );
        b
    }

    #[test]
    fn gga_all_fields_trimble_rtk() {
        let line =
            "$GNGGA,132819.60,4134.49795459,N,09345.03431408,W,2,10,0.9,278.161,M,-31.442,M,6.6,0133*6A";
        let Sentence::Gga(g) = parse(body(line)).unwrap() else { panic!() };
        assert_eq!(&g.talker, b"GN");
        assert!((g.utc_s.unwrap() - (13.0 * 3600.0 + 28.0 * 60.0 + 19.6)).abs() < 1e-9);
        assert!((g.lat_deg.unwrap() - 41.574965910).abs() < 1e-9);
        assert!((g.lon_deg.unwrap() + 93.750571901).abs() < 1e-9);
        assert_eq!(g.quality, Some(2));
        assert_eq!(g.sats, Some(10));
        assert_eq!(g.hdop, Some(0.9));
        assert_eq!(g.alt_msl_m, Some(278.161));
        assert_eq!(g.geoid_sep_m, Some(-31.442));
        assert_eq!(g.correction_age_s, Some(6.6));
        assert_eq!(g.station_id, Some(133));
    }

    #[test]
    fn gga_no_fix_forms() {
        let Sentence::Gga(g) = parse(body("$GPGGA,,,,,,0,,,,M,,M,,*66")).unwrap() else { panic!() };
        assert_eq!((g.utc_s, g.lat_deg, g.quality, g.correction_age_s), (None, None, Some(0), None));
        let Sentence::Gga(g) = parse(body("$GPGGA,,,,,,0,00,99.99,,,,,,*48")).unwrap() else { panic!() };
        assert_eq!(g.hdop, Some(99.99));
        // Empty quality with a position: kept as None, the gate treats it as no fix.
        let line = "$GPGGA,005947.00,3715.6616,N,12157.6709,W,,11,0.8,86.0,M,-30.1,M,,*56";
        let Sentence::Gga(g) = parse(body(line)).unwrap() else { panic!() };
        assert_eq!(g.quality, None);
    }

    #[test]
    fn gga_rejects_truncated_line_with_valid_xor() {
        // NeoGPS PR #38: the checksum holds but fields are missing.
        assert_eq!(parse(body("$GPGGA,201019.00,3249.20458,N,1,-25.6,M,,*6A")), Err(Bad));
        // Quality out of range (garbage seen in a cold-boot log).
        let mut line =
            String::from("GPGGA,000343.03,4808.9993,N,01135.0798,E,23,04,01.4,00460.0,M,0046.2,M,,");
        assert_eq!(parse(line.as_bytes()), Err(Bad));
        line = line.replace(",23,", ",1,");
        assert!(parse(line.as_bytes()).is_ok());
    }

    #[test]
    fn navcom_manual_gga_with_recomputed_checksum() {
        // TRM example; its printed checksum *42 is wrong, *71 is right (notes §1.2).
        let line = "$GNGGA,161611.00,3350.4771,N,11820.6248,W,2,15,0.8,8.911,M,0.0,M,10.0,2*71";
        let Sentence::Gga(g) = parse(body(line)).unwrap() else { panic!() };
        assert_eq!(
            (g.quality, g.sats, g.correction_age_s, g.station_id),
            (Some(2), Some(15), Some(10.0), Some(2))
        );
        assert!((g.lat_deg.unwrap() - (33.0 + 50.4771 / 60.0)).abs() < 1e-12);
        assert!((g.lon_deg.unwrap() + (118.0 + 20.6248 / 60.0)).abs() < 1e-12);
    }

    #[test]
    fn rmc_with_mode_and_date() {
        let line = "$GNRMC,132819.60,A,4134.49795459,N,09345.03431408,W,0.148,124.888,180320,11.5985,E,D*3F";
        let Sentence::Rmc(r) = parse(body(line)).unwrap() else { panic!() };
        assert!(r.valid);
        assert_eq!(r.date, Some(20200318));
        assert_eq!(r.mode, Some(b'D'));
        assert!((r.sog_mps.unwrap() - 0.148 * KNOT_MPS).abs() < 1e-12);
        assert_eq!(r.cog_deg, Some(124.888));
        assert_eq!(r.magvar_deg, Some(11.5985));
        let Sentence::Rmc(r) = parse(body("$GPRMC,,V,,,,,,,,,,N*53")).unwrap() else { panic!() };
        assert!(!r.valid && r.lat_deg.is_none() && r.mode == Some(b'N'));
    }

    #[test]
    fn gst_with_empty_ellipse() {
        let Sentence::Gst(g) = parse(body("$GNGST,185847.40,1.471,,,,1.868,2.242,5.333*60")).unwrap() else {
            panic!()
        };
        assert_eq!(
            (g.semi_major_m, g.sigma_lat_m, g.sigma_lon_m, g.sigma_alt_m),
            (None, Some(1.868), Some(2.242), Some(5.333))
        );
    }

    #[test]
    fn vtg_both_forms_and_empty() {
        let Sentence::Vtg(v) = parse(body("$GPVTG,000.0,T,357.0,M,000.1,N,0000.1,K,A*12")).unwrap() else {
            panic!()
        };
        assert_eq!((v.cog_true_deg, v.cog_mag_deg, v.mode), (Some(0.0), Some(357.0), Some(b'A')));
        let Sentence::Vtg(v) = parse(body("$GPVTG,,T,,M,,N,,K,N*2C")).unwrap() else { panic!() };
        assert_eq!((v.sog_mps, v.mode), (None, Some(b'N')));
        let Sentence::Vtg(v) = parse(b"GPVTG,054.7,034.4,005.5,010.2").unwrap() else { panic!() };
        assert_eq!(v.cog_true_deg, Some(54.7));
    }

    #[test]
    fn gns_no_fix() {
        let Sentence::Gns(g) = parse(body("$GNGNS,181604.00,,,,,NN,00,99.99,,,,*59")).unwrap() else {
            panic!()
        };
        assert_eq!(&g.mode[..2], b"NN");
        assert_eq!(g.sats, Some(0));
    }

    #[test]
    fn any_talker_and_other_types() {
        for t in ["GP", "GN", "GL", "GA", "GB", "BD", "QZ"] {
            let b = format!("{t}GGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
            let Sentence::Gga(g) = parse(b.as_bytes()).unwrap() else { panic!() };
            assert_eq!(&g.talker, t.as_bytes());
        }
        assert!(matches!(parse(b"GPGSV,3,1,12"), Ok(Sentence::Other { kind, .. }) if &kind == b"GSV"));
        assert_eq!(parse(b"PNCTGST,1,2,3"), Ok(Sentence::Proprietary));
        assert_eq!(parse(b"gpgga,1"), Err(Bad));
    }
}
