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

/// Reads a waypoint file.
pub fn load(path: &Path) -> Result<Polyline, CsvError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CsvError::Read { file: file.clone(), reason: e.to_string() })?;
    parse(&text, &file)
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
        if values.iter().any(|v| !v.is_finite()) {
            return Err(err("values must be finite".into()));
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
    fn empty_or_single_point_files_are_rejected() {
        assert_eq!(parse("", "w.csv").unwrap_err(), CsvError::TooShort { file: "w.csv".into(), found: 0 });
        assert!(matches!(parse("x,y\n1,2\n", "w.csv"), Err(CsvError::TooShort { found: 1, .. })));
    }
}
