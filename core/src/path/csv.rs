//! Waypoint files: one `x,y[,z][,heading]` per line (metres, radians), `#` comments and one
//! header line allowed.

use std::path::Path;

use super::shapes::Polyline;

/// A problem with a waypoint file, naming the line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("path.csv_file {file}: {reason}")]
    Read {
        /// File name.
        file: String,
        /// OS error.
        reason: String,
    },
    /// A malformed or non-finite line.
    #[error("path.csv_file {file}, line {line}: {reason}")]
    Line {
        /// File name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// Fewer than two waypoints.
    #[error("path.csv_file {file}: needs at least 2 waypoints, found {found}")]
    TooShort {
        /// File name.
        file: String,
        /// Waypoints found.
        found: usize,
    },
}

/// The largest waypoint file read, bytes (about 400,000 waypoints of 40 characters).
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// The most waypoints a file may hold.
pub const MAX_WAYPOINTS: usize = 200_000;

/// Waypoint `x` and `y` lie within this distance of the datum, m (the same bound as every path
/// point, `path::MAX_COORDINATE_M`).
pub const MAX_WAYPOINT_M: f64 = super::MAX_COORDINATE_M;

/// Waypoint heights are body heights, m, in `[0, MAX_Z_M]` (as `path.z_m`).
pub const MAX_Z_M: f64 = 1.0;

/// Waypoint headings lie in `[-MAX_HEADING_RAD, MAX_HEADING_RAD]` (continuous, so several turns).
pub const MAX_HEADING_RAD: f64 = 1000.0;

/// Reads a waypoint file (at most [`MAX_FILE_BYTES`], checked before reading).
pub fn load(path: &Path) -> Result<Polyline, CsvError> {
    use std::io::Read;
    let file = path.display().to_string();
    let read_err = |e: std::io::Error| CsvError::Read { file: file.clone(), reason: e.to_string() };
    let f = std::fs::File::open(path).map_err(read_err)?;
    let too_big = || CsvError::Read {
        file: file.clone(),
        reason: format!("larger than the limit of {MAX_FILE_BYTES} bytes"),
    };
    if f.metadata().map_err(read_err)?.len() > MAX_FILE_BYTES {
        return Err(too_big());
    }
    // The size is checked again while reading: a file may grow, or be a pipe.
    let mut text = String::new();
    f.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(read_err)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(too_big());
    }
    parse(&text, &file)
}

/// Checks one row's values against the physical ranges.
fn check_row(values: &[f64]) -> Result<(), String> {
    if values.iter().any(|v| !v.is_finite()) {
        return Err("values must be finite".into());
    }
    for (name, v) in ["x", "y"].iter().zip(values) {
        if v.abs() > MAX_WAYPOINT_M {
            return Err(format!("{name} = {v:.3e} m is outside [-{MAX_WAYPOINT_M}, {MAX_WAYPOINT_M}] m"));
        }
    }
    if values.len() == 4 && values[3].abs() > MAX_HEADING_RAD {
        return Err(format!(
            "heading = {:.3e} rad is outside [-{MAX_HEADING_RAD}, {MAX_HEADING_RAD}] rad",
            values[3]
        ));
    }
    if values.len() >= 3 && !(0.0..=MAX_Z_M).contains(&values[2]) {
        return Err(format!("z = {:.3e} m is outside [0, {MAX_Z_M}] m (a body height)", values[2]));
    }
    Ok(())
}

/// Parses waypoint text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Polyline, CsvError> {
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut header_seen = false;
    for (idx, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let err = |reason: String| CsvError::Line { file: file.to_string(), line: idx + 1, reason };
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let values = match parsed {
            Ok(v) => v,
            Err(_) if rows.is_empty() && !header_seen => {
                header_seen = true;
                continue;
            }
            Err(_) => return Err(err(format!("expected numbers x,y[,z][,heading], got `{line}`"))),
        };
        if !(2..=4).contains(&values.len()) {
            return Err(err(format!("expected 2 to 4 columns, got {}", values.len())));
        }
        if let Some(first) = rows.first()
            && first.len() != values.len()
        {
            return Err(err(format!(
                "expected {} columns like the first row, got {}",
                first.len(),
                values.len()
            )));
        }
        check_row(&values).map_err(err)?;
        if rows.len() == MAX_WAYPOINTS {
            return Err(err(format!("more than {MAX_WAYPOINTS} waypoints")));
        }
        rows.push(values);
    }
    if rows.len() < 2 {
        return Err(CsvError::TooShort { file: file.to_string(), found: rows.len() });
    }
    let cols = rows[0].len();
    let xy = rows.iter().map(|r| [r[0], r[1]]).collect();
    let z = (cols >= 3).then(|| rows.iter().map(|r| r[2]).collect());
    let heading = (cols == 4).then(|| rows.iter().map(|r| r[3]).collect());
    Ok(Polyline { xy, z, heading })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_comments_and_columns() {
        let p = parse("x,y,z\n# start\n0,0,0.3\n1,0,0.3 # east\n1,1,0.25\n", "w.csv").unwrap();
        assert_eq!(p.xy, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        assert_eq!(p.z, Some(vec![0.3, 0.3, 0.25]));
        assert_eq!(p.heading, None);
    }

    #[test]
    fn malformed_line_is_reported_with_its_number() {
        let e = parse("0,0\n1,zz\n", "w.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "path.csv_file w.csv, line 2: expected numbers x,y[,z][,heading], got `1,zz`"
        );
        let e = parse("0,0\n1,1,1\n", "w.csv").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = parse("0,0\nnan,1\n", "w.csv").unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
    }

    #[test]
    fn waypoints_out_of_their_physical_range_are_rejected() {
        for (text, what) in [
            ("0,0\n2e5,1\n", "x = 2.000e5"),
            ("0,0\n1,-1e300\n", "y = -1.000e300"),
            ("0,0,0.3\n1,1,7\n", "z = 7.000e0"),
            ("0,0,0.3,0\n1,1,0.3,1e9\n", "heading = 1.000e9"),
        ] {
            let e = parse(text, "w.csv").unwrap_err().to_string();
            assert!(e.contains("line 2") && e.contains(what), "{text}: {e}");
        }
    }

    #[test]
    fn files_over_the_size_limit_are_refused_before_reading() {
        let p = std::env::temp_dir().join(format!("obqac_csv_big_{}.csv", std::process::id()));
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(MAX_FILE_BYTES + 1).unwrap();
        let e = load(&p).unwrap_err().to_string();
        std::fs::remove_file(&p).unwrap();
        assert!(e.contains("larger than the limit"), "{e}");
    }

    #[test]
    fn empty_or_single_point_files_are_rejected() {
        assert_eq!(parse("", "w.csv").unwrap_err(), CsvError::TooShort { file: "w.csv".into(), found: 0 });
        assert!(matches!(parse("x,y\n1,2\n", "w.csv"), Err(CsvError::TooShort { found: 1, .. })));
    }
}
