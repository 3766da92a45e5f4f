//! `--json` output: one line per decoded sample, with the field names the README documents
//! (missing values are `null`).

use obqac_ipc::{GnssFix, ImuSample, NEVER};
use serde_json::{Value, json};

use crate::imu::Source;

fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// ISO-8601 UTC time of a fix when its date is known.
pub fn iso_time(date: u32, utc_s: f64) -> Option<String> {
    if date == 0 || !utc_s.is_finite() {
        return None;
    }
    let ms = (utc_s * 1000.0).round() as u64;
    let (h, m, s, ms) = (ms / 3_600_000, (ms / 60_000) % 60, (ms / 1000) % 60, ms % 1000);
    Some(format!(
        "{:04}-{:02}-{:02}T{h:02}:{m:02}:{s:02}.{ms:03}Z",
        date / 10000,
        (date / 100) % 100,
        date % 100
    ))
}

/// The JSON object of a GNSS fix.
pub fn gnss_fix(f: &GnssFix) -> Value {
    json!({
        "seq": f.seq,
        "t_rx_ns": f.t_rx_ns,
        "time": iso_time(f.utc_date, f.utc_time_s),
        "utc_s": num(f.utc_time_s),
        "date": if f.utc_date == 0 { Value::Null } else { json!(f.utc_date) },
        "lat": num(f.lat_deg),
        "lon": num(f.lon_deg),
        "alt_msl": num(f.alt_msl_m),
        "geoid_sep": num(f.geoid_sep_m),
        "quality": f.quality,
        "sats": f.sats,
        "hdop": num(f.hdop),
        "age": num(f.correction_age_s),
        "station": f.station_id,
        "east": num(f.enu[0]),
        "north": num(f.enu[1]),
        "up": num(f.enu[2]),
        "sigma_e": num(f.sigma_enu[0]),
        "sigma_n": num(f.sigma_enu[1]),
        "sigma_u": num(f.sigma_enu[2]),
        "valid": f.position_valid(),
    })
}

/// The JSON object of an IMU sample.
pub fn imu_sample(s: &ImuSample, source: Source, gps_tow_s: Option<f64>) -> Value {
    let has_att = s.flags & ImuSample::FLAG_HAS_ATTITUDE != 0;
    let has_gyro = s.flags & ImuSample::FLAG_HAS_GYRO != 0;
    json!({
        "seq": s.seq,
        "t_rx_ns": s.t_rx_ns,
        "source": source.name(),
        "sensor_time": if s.sensor_time_ns == NEVER { Value::Null } else { json!(s.sensor_time_ns as f64 * 1e-9) },
        "gps_tow": gps_tow_s,
        "yaw_ned_deg": num(s.ypr_ned_deg[0]),
        "pitch_deg": num(s.ypr_ned_deg[1]),
        "roll_deg": num(s.ypr_ned_deg[2]),
        "heading_enu_rad": if has_att { num(s.heading_enu_rad) } else { Value::Null },
        "roll_flu_rad": num(s.roll_rad),
        "pitch_flu_rad": num(s.pitch_rad),
        "gyro": if has_gyro { json!(s.gyro_flu.map(num)) } else { Value::Null },
        "accel": if s.accel_flu[0].is_finite() { json!(s.accel_flu.map(num)) } else { Value::Null },
        "status": if s.flags & ImuSample::FLAG_HAS_INS_STATUS != 0 { json!(s.ins_status) } else { Value::Null },
        "mode": s.ins_mode,
        "sensor_error": s.flags & ImuSample::FLAG_SENSOR_ERROR != 0,
    })
}

/// Writes one JSON line (`--json` output of both drivers); flushes when the output follows a live
/// stream, so a reader sees each sample at once. The caller decides what a failed write means
/// (the drivers stop: see [`crate::cli::JsonOut`]).
pub fn write_line(
    out: &mut impl std::io::Write,
    value: &impl serde::Serialize,
    flush: bool,
) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, value)?;
    out.write_all(b"\n")?;
    if flush {
        out.flush()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_time_formats_and_nulls() {
        assert_eq!(
            iso_time(20200318, 13.0 * 3600.0 + 28.0 * 60.0 + 19.6).as_deref(),
            Some("2020-03-18T13:28:19.600Z")
        );
        assert_eq!(iso_time(0, 1.0), None);
        let v = gnss_fix(&GnssFix::default());
        assert!(v["lat"].is_null() && v["time"].is_null() && v["quality"] == 0);
    }
}
