//! Physical plausibility of decoded values, judged after the checksum and the syntax: a checksum
//! (8-bit XOR above all) proves only that the bytes arrived as sent, not that they describe a
//! robot on the Earth's surface. A value outside these bounds withholds the position (GNSS) or
//! drops the sample (IMU); the decoders count it as [`crate::framing::Reject::Implausible`] and
//! log it (rate-limited), and keep running.
//!
//! The bounds are those of a ground robot with an RTK receiver and a VN-200, with margins well
//! beyond anything the hardware reports when it works, and far inside what an overflowing or
//! corrupted field produces.

#![forbid(unsafe_code)]

use obqac_ipc::GnssFix;

use crate::nmea::Gga;

/// Altitude above mean sea level (GGA field 9), m: from 1000 m below sea level (the lowest land,
/// the Dead Sea shore, is at -430 m) to 10000 m (above every summit); the same range as
/// `gps.datum_height_m`.
pub const ALT_MSL_M: (f64, f64) = (-1000.0, 10000.0);
/// Geoid separation (GGA field 11), m: the EGM96 undulation lies within about -107..+86 m.
pub const GEOID_SEP_M: (f64, f64) = (-120.0, 90.0);
/// Largest HDOP: the GGA field holds at most `99.99` (receivers send it for "no geometry").
pub const HDOP_MAX: f64 = 100.0;
/// Largest distance of a fix from the datum, m, in any ENU axis: a bound that only a non-finite or
/// overflowing conversion exceeds (twice the Earth's diameter).
pub const ENU_MAX_M: f64 = 2.6e7;
/// Slack on the attitude bounds for the sensor's single-precision rounding, degrees.
pub const ANGLE_SLACK_DEG: f64 = 1e-3;
/// VectorNav yaw, degrees: the VN-200 reports yaw in [-180, 180] (pitch in [-90, 90], roll in
/// [-180, 180]).
pub const YAW_DEG: (f64, f64) = (-180.0, 180.0);
/// VectorNav pitch, degrees.
pub const PITCH_DEG: (f64, f64) = (-90.0, 90.0);
/// VectorNav roll, degrees.
pub const ROLL_DEG: (f64, f64) = (-180.0, 180.0);
/// Largest deviation of a quaternion's norm from 1; closer ones are normalised.
pub const QUAT_NORM_TOL: f64 = 0.01;
/// Largest angular rate per axis, rad/s: the VN-200's gyro full scale is 2000 deg/s (34.9 rad/s).
pub const GYRO_MAX_RAD_S: f64 = 40.0;
/// Largest acceleration per axis, m/s^2: the VN-200's accelerometer full scale is 16 g (157 m/s^2).
pub const ACCEL_MAX_MPS2: f64 = 200.0;

/// Why a value was judged implausible (the offending value is kept for the log).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Implausible {
    /// GGA latitude outside [-90, 90] degrees.
    #[error("latitude {0} deg outside [-90, 90]")]
    Latitude(f64),
    /// GGA longitude outside [-180, 180] degrees.
    #[error("longitude {0} deg outside [-180, 180]")]
    Longitude(f64),
    /// GGA altitude outside [`ALT_MSL_M`].
    #[error("altitude MSL {0} m outside [{lo}, {hi}] m", lo = ALT_MSL_M.0, hi = ALT_MSL_M.1)]
    AltitudeMsl(f64),
    /// GGA geoid separation outside [`GEOID_SEP_M`].
    #[error("geoid separation {0} m outside [{lo}, {hi}] m", lo = GEOID_SEP_M.0, hi = GEOID_SEP_M.1)]
    GeoidSeparation(f64),
    /// GGA HDOP above [`HDOP_MAX`] or negative.
    #[error("HDOP {0} outside [0, {HDOP_MAX}]")]
    Hdop(f64),
    /// The ENU position is not finite or beyond [`ENU_MAX_M`].
    #[error("ENU position {0:?} m is not finite or beyond {ENU_MAX_M} m")]
    Enu([f64; 3]),
    /// Yaw outside [`YAW_DEG`].
    #[error("yaw {0} deg outside [{lo}, {hi}]", lo = YAW_DEG.0, hi = YAW_DEG.1)]
    Yaw(f64),
    /// Pitch outside [`PITCH_DEG`].
    #[error("pitch {0} deg outside [{lo}, {hi}]", lo = PITCH_DEG.0, hi = PITCH_DEG.1)]
    Pitch(f64),
    /// Roll outside [`ROLL_DEG`].
    #[error("roll {0} deg outside [{lo}, {hi}]", lo = ROLL_DEG.0, hi = ROLL_DEG.1)]
    Roll(f64),
    /// A quaternion whose norm is not within [`QUAT_NORM_TOL`] of 1 (or not finite).
    #[error("quaternion norm {0} is not within {QUAT_NORM_TOL} of 1")]
    QuaternionNorm(f64),
    /// An angular rate component not finite or above [`GYRO_MAX_RAD_S`].
    #[error("angular rate {0} rad/s is not finite or beyond {GYRO_MAX_RAD_S} rad/s")]
    AngularRate(f64),
    /// An acceleration component not finite or above [`ACCEL_MAX_MPS2`].
    #[error("acceleration {0} m/s^2 is not finite or beyond {ACCEL_MAX_MPS2} m/s^2")]
    Acceleration(f64),
}

#[inline]
fn within(v: f64, (lo, hi): (f64, f64)) -> bool {
    // NaN fails both comparisons.
    v >= lo && v <= hi
}

/// Checks the values of a GGA that carry a position: latitude, longitude, altitude, geoid
/// separation and HDOP (absent fields are not judged).
pub fn check_gga(g: &Gga) -> Result<(), Implausible> {
    if let Some(lat) = g.lat_deg
        && !within(lat, (-90.0, 90.0))
    {
        return Err(Implausible::Latitude(lat));
    }
    if let Some(lon) = g.lon_deg
        && !within(lon, (-180.0, 180.0))
    {
        return Err(Implausible::Longitude(lon));
    }
    if let Some(alt) = g.alt_msl_m
        && !within(alt, ALT_MSL_M)
    {
        return Err(Implausible::AltitudeMsl(alt));
    }
    if let Some(sep) = g.geoid_sep_m
        && !within(sep, GEOID_SEP_M)
    {
        return Err(Implausible::GeoidSeparation(sep));
    }
    if let Some(hdop) = g.hdop
        && !within(hdop, (0.0, HDOP_MAX))
    {
        return Err(Implausible::Hdop(hdop));
    }
    Ok(())
}

/// Checks a fix's ENU position: east and north always, up when the fix has an altitude.
pub fn check_enu(fix: &GnssFix, has_height: bool) -> Result<(), Implausible> {
    let n = if has_height { 3 } else { 2 };
    if fix.enu[..n].iter().all(|v| within(*v, (-ENU_MAX_M, ENU_MAX_M))) {
        Ok(())
    } else {
        Err(Implausible::Enu(fix.enu))
    }
}

/// Checks a VectorNav yaw, pitch, roll (degrees).
pub fn check_ypr_deg(ypr: [f64; 3]) -> Result<[f64; 3], Implausible> {
    let s = ANGLE_SLACK_DEG;
    let [y, p, r] = ypr;
    if !within(y, (YAW_DEG.0 - s, YAW_DEG.1 + s)) {
        return Err(Implausible::Yaw(y));
    }
    if !within(p, (PITCH_DEG.0 - s, PITCH_DEG.1 + s)) {
        return Err(Implausible::Pitch(p));
    }
    if !within(r, (ROLL_DEG.0 - s, ROLL_DEG.1 + s)) {
        return Err(Implausible::Roll(r));
    }
    Ok(ypr)
}

/// Normalises a quaternion whose norm is within [`QUAT_NORM_TOL`] of 1; refuses any other.
pub fn unit_quaternion(q: [f64; 4]) -> Result<[f64; 4], Implausible> {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if within(n, (1.0 - QUAT_NORM_TOL, 1.0 + QUAT_NORM_TOL)) {
        Ok(q.map(|x| x / n))
    } else {
        Err(Implausible::QuaternionNorm(n))
    }
}

/// Checks a body angular rate (rad/s).
pub fn check_gyro(v: [f64; 3]) -> Result<[f64; 3], Implausible> {
    match v.iter().find(|x| !within(**x, (-GYRO_MAX_RAD_S, GYRO_MAX_RAD_S))) {
        Some(x) => Err(Implausible::AngularRate(*x)),
        None => Ok(v),
    }
}

/// Checks a body acceleration (m/s^2).
pub fn check_accel(v: [f64; 3]) -> Result<[f64; 3], Implausible> {
    match v.iter().find(|x| !within(**x, (-ACCEL_MAX_MPS2, ACCEL_MAX_MPS2))) {
        Some(x) => Err(Implausible::Acceleration(*x)),
        None => Ok(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gga() -> Gga {
        Gga {
            lat_deg: Some(41.5),
            lon_deg: Some(-93.7),
            quality: Some(4),
            hdop: Some(0.7),
            alt_msl_m: Some(280.8),
            geoid_sep_m: Some(-31.4),
            ..Gga::default()
        }
    }

    #[test]
    fn gga_bounds() {
        assert_eq!(check_gga(&gga()), Ok(()));
        assert_eq!(check_gga(&Gga { alt_msl_m: None, geoid_sep_m: None, hdop: None, ..gga() }), Ok(()));
        for (g, want) in [
            (Gga { geoid_sep_m: Some(-1e17), ..gga() }, Implausible::GeoidSeparation(-1e17)),
            (Gga { geoid_sep_m: Some(90.5), ..gga() }, Implausible::GeoidSeparation(90.5)),
            (Gga { alt_msl_m: Some(1e17), ..gga() }, Implausible::AltitudeMsl(1e17)),
            (Gga { alt_msl_m: Some(-6.4e6), ..gga() }, Implausible::AltitudeMsl(-6.4e6)),
            (Gga { hdop: Some(120.0), ..gga() }, Implausible::Hdop(120.0)),
            (Gga { lat_deg: Some(91.0), ..gga() }, Implausible::Latitude(91.0)),
            (Gga { lon_deg: Some(f64::NAN), ..gga() }, Implausible::Longitude(f64::NAN)),
        ] {
            let got = check_gga(&g).unwrap_err();
            // NaN != NaN: compare the messages.
            assert_eq!(got.to_string(), want.to_string());
        }
        // The edges are inside.
        let edge = Gga { alt_msl_m: Some(-1000.0), geoid_sep_m: Some(90.0), hdop: Some(99.99), ..gga() };
        assert_eq!(check_gga(&edge), Ok(()));
        assert_eq!(check_gga(&Gga { alt_msl_m: Some(10000.0), geoid_sep_m: Some(-120.0), ..gga() }), Ok(()));
    }

    #[test]
    fn enu_must_be_finite() {
        let mut f = GnssFix { enu: [1.0, 2.0, f64::NAN], ..GnssFix::default() };
        assert!(check_enu(&f, false).is_ok());
        assert!(check_enu(&f, true).is_err());
        f.enu = [f64::INFINITY, 0.0, 0.0];
        assert!(check_enu(&f, false).is_err());
    }

    #[test]
    fn attitude_bounds() {
        assert!(check_ypr_deg([-180.0, 90.0, 180.0]).is_ok());
        assert!(check_ypr_deg([180.0004, -90.0004, -180.0]).is_ok());
        assert_eq!(check_ypr_deg([1e30, 0.0, 0.0]), Err(Implausible::Yaw(1e30)));
        assert_eq!(check_ypr_deg([0.0, 500.0, 0.0]), Err(Implausible::Pitch(500.0)));
        assert_eq!(check_ypr_deg([0.0, 0.0, -181.0]), Err(Implausible::Roll(-181.0)));
        assert_eq!(check_ypr_deg([270.0, 0.0, 0.0]), Err(Implausible::Yaw(270.0)));
        assert!(check_ypr_deg([f64::NAN, 0.0, 0.0]).is_err());
    }

    #[test]
    fn quaternions_are_normalised_or_refused() {
        let q = unit_quaternion([0.0, 0.0, 0.0, 1.005]).unwrap();
        assert!((q[3] - 1.0).abs() < 1e-15);
        assert!(unit_quaternion([0.0, 0.0, 0.0, 0.99]).is_ok());
        assert_eq!(unit_quaternion([0.0, 0.0, 0.0, 1.02]), Err(Implausible::QuaternionNorm(1.02)));
        assert_eq!(unit_quaternion([0.0; 4]), Err(Implausible::QuaternionNorm(0.0)));
        assert!(unit_quaternion([1e30, 0.0, 0.0, 0.0]).is_err());
        assert!(unit_quaternion([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn rates_and_accelerations() {
        assert!(check_gyro([0.1, -34.9, 0.0]).is_ok());
        assert_eq!(check_gyro([0.0, 41.0, 0.0]), Err(Implausible::AngularRate(41.0)));
        assert!(check_gyro([0.0, f64::NAN, 0.0]).is_err());
        assert!(check_accel([0.0, 0.0, -9.81]).is_ok());
        assert!(check_accel([0.0, 0.0, -1e9]).is_err());
        assert!(check_accel([f64::INFINITY, 0.0, 0.0]).is_err());
    }
}
