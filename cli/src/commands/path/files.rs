//! `obqac path export` and `import`: a route between the configuration and the files of map tools.

use std::io::Write;
use std::path::Path;

use obqac_core::geo::{self, Datum, GeoPoint};
use obqac_core::path::PathConfig;

use super::{CliError, ExportArgs, ImportArgs};
use crate::commands::load_config;

/// The formats `export` writes, chosen by the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutFormat {
    GeoJson,
    Gpx,
    Kml,
    Csv,
}

fn out_format(out: &Path) -> Result<OutFormat, CliError> {
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("geojson" | "json") => Ok(OutFormat::GeoJson),
        Some("gpx") => Ok(OutFormat::Gpx),
        Some("kml") => Ok(OutFormat::Kml),
        Some("csv") => Ok(OutFormat::Csv),
        _ => Err(CliError::Usage(format!(
            "--out {}: the extension chooses the format: .geojson, .gpx, .kml or .csv",
            out.display()
        ))),
    }
}

/// Writes `text` to `out` through a temporary file in the same folder and a rename, so a reader
/// (or a crash) never sees half a file.
pub fn write_atomically(out: &Path, text: &str) -> std::io::Result<()> {
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, out)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// ENU `x,y` lines with a header, millimetres kept.
fn csv_text(xy: &[[f64; 2]]) -> String {
    let mut text = String::from("x,y\n");
    for p in xy {
        text += &format!("{:.4},{:.4}\n", p[0], p[1]);
    }
    text
}

/// The datum, refused when it is the placeholder (a lat/lon file about 0, 0 is meaningless).
fn real_datum(datum: Datum, what: &str) -> Result<Datum, CliError> {
    if datum.is_placeholder() {
        return Err(CliError::Usage(format!(
            "{what} needs the site's datum, and [gps] has the placeholder 0, 0: set datum_lat_deg and \
             datum_lon_deg (or datum = \"route_start\" with a geographic route)"
        )));
    }
    Ok(datum)
}

/// Runs `obqac path export`.
pub fn export(args: &ExportArgs) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    let file = load_config(args.config.as_ref())?;
    let path = PathConfig::from_file(&file).map_err(CliError::usage)?;
    let line = path.polyline().map_err(CliError::usage)?;
    let name = args.out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let text = if format == OutFormat::Csv {
        csv_text(&line.xy)
    } else {
        let datum = real_datum(geo::site::datum(&file).map_err(CliError::usage)?, "a lat/lon export")?;
        let points: Vec<GeoPoint> = line
            .xy
            .iter()
            .map(|p| {
                let (lat_deg, lon_deg, _) = datum.to_geodetic([p[0], p[1], 0.0]);
                GeoPoint { lat_deg, lon_deg }
            })
            .collect();
        match format {
            OutFormat::GeoJson => geo::to_geojson(&points, &name),
            OutFormat::Gpx => geo::to_gpx(&points, &name),
            OutFormat::Kml => geo::to_kml(&points, &name),
            OutFormat::Csv => unreachable!("handled above"),
        }
    };
    write_atomically(&args.out, &text)
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing {}: {e}", args.out.display())))?;
    crate::outln!("{}: {} points, {:.1} m", args.out.display(), line.xy.len(), line.length());
    Ok(())
}

/// Runs `obqac path import`.
pub fn import(args: &ImportArgs) -> Result<(), CliError> {
    if out_format(&args.out)? != OutFormat::Csv {
        return Err(CliError::Usage(format!("--out {}: import writes a .csv", args.out.display())));
    }
    let file = load_config(args.config.as_ref())?;
    let datum = real_datum(geo::site::datum(&file).map_err(CliError::usage)?, "an import")?;
    let route = geo::load_route(&args.file).map_err(CliError::usage)?;
    let xy: Vec<[f64; 2]> = route.points.iter().map(|p| datum.to_east_north(*p)).collect();
    if let Some(p) = xy.iter().find(|p| p[0].abs().max(p[1].abs()) > obqac_core::path::MAX_COORDINATE_M) {
        return Err(CliError::Usage(format!(
            "{}: the route reaches ({:.0}, {:.0}) m, farther than {} m from the datum",
            args.file.display(),
            p[0],
            p[1],
            obqac_core::path::MAX_COORDINATE_M
        )));
    }
    write_atomically(&args.out, &csv_text(&xy))
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing {}: {e}", args.out.display())))?;
    crate::outln!("{}: {} points ({}) about {:?}", args.out.display(), xy.len(), route.format, datum);
    Ok(())
}
