//! `obqac path check`: the route's figures and whether it fits the limits.

use obqac_core::geo::{self, Datum};
use obqac_core::path::fit::{Place, RouteFit, route_fit};
use obqac_core::setup::ControlSetup;
use serde_json::{Value, json};

use super::{CheckArgs, CliError};
use crate::commands::load_config;

/// Runs `obqac path check`.
pub fn run(args: &CheckArgs) -> Result<(), CliError> {
    let file = load_config(args.config.as_ref())?;
    let setup = ControlSetup::from_file(&file).map_err(CliError::usage)?;
    let datum = geo::site::datum(&file).map_err(CliError::usage)?;
    let datum = (!datum.is_placeholder()).then_some(datum);
    let fit = route_fit(&setup.path, &setup.limits, setup.controller.period_s).map_err(CliError::usage)?;
    if args.json {
        let text = serde_json::to_string_pretty(&to_json(&fit, datum, &setup)).expect("JSON of plain values");
        crate::outln!("{text}");
    } else {
        crate::out!("{}", to_text(&fit, datum, &setup));
    }
    if fit.fits() {
        Ok(())
    } else {
        Err(CliError::Runtime(anyhow::anyhow!(
            "the route needs more than the limits in {} stretch(es) (listed above)",
            fit.over.len() + fit.more_over
        )))
    }
}

fn lat_lon(datum: Option<Datum>, enu: [f64; 2]) -> Option<[f64; 2]> {
    datum.map(|d| {
        let (lat, lon, _) = d.to_geodetic([enu[0], enu[1], 0.0]);
        [lat, lon]
    })
}

fn place_json(p: &Place, datum: Option<Datum>) -> Value {
    json!({ "index": p.index, "s_m": p.s_m, "enu": p.enu, "lat_lon": lat_lon(datum, p.enu) })
}

/// A number, or null when infinite (JSON has no infinity).
fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The JSON of `obqac path check --json` (the README documents its fields).
pub fn to_json(fit: &RouteFit, datum: Option<Datum>, setup: &ControlSetup) -> Value {
    let b = fit.bbox_enu;
    let corners = datum.map(|_| [lat_lon(datum, [b[0], b[1]]), lat_lon(datum, [b[2], b[3]])]);
    json!({
        "kind": format!("{:?}", setup.path.kind).to_lowercase(),
        "heading": format!("{:?}", setup.path.heading).to_lowercase(),
        "points": fit.points,
        "samples": fit.samples,
        "length_m": fit.length_m,
        "closed": fit.closed,
        "speed_mps": setup.path.speed_mps,
        "lap_time_s": fit.lap_time_s,
        "bbox_enu_m": b,
        "bbox_lat_lon_deg": corners,
        "datum": datum.map(|d| json!({"lat_deg": d.lat_deg, "lon_deg": d.lon_deg, "height_m": d.height_m})),
        "max_distance_from_datum_m": fit.farthest.0,
        "farthest": place_json(&fit.farthest.1, datum),
        "min_turn_radius_m": finite(fit.min_turn_radius.0),
        "tightest": place_json(&fit.min_turn_radius.1, datum),
        "needs": fit.needs.iter().map(|n| json!({
            "what": n.what, "key": n.key, "unit": n.unit, "needed": n.needed, "limit": n.limit,
            "at": place_json(&n.at, datum),
        })).collect::<Vec<_>>(),
        "over": fit.over.iter().map(|s| json!({
            "what": s.what, "from_m": s.from_m, "to_m": s.to_m, "worst": s.worst, "limit": s.limit,
            "at": place_json(&s.at, datum),
        })).collect::<Vec<_>>(),
        "more_over": fit.more_over,
        "fits": fit.fits(),
    })
}

fn place_text(p: &Place, datum: Option<Datum>) -> String {
    let ll = lat_lon(datum, p.enu).map(|[la, lo]| format!(", {la:.7}, {lo:.7}")).unwrap_or_default();
    format!("{:.1} m along (E {:.2}, N {:.2} m{ll})", p.s_m, p.enu[0], p.enu[1])
}

fn to_text(fit: &RouteFit, datum: Option<Datum>, setup: &ControlSetup) -> String {
    let b = fit.bbox_enu;
    let mut t = format!(
        "route: {} ({} points, heading {:?}), {:.2} m, {}; {} reference samples\n",
        format!("{:?}", setup.path.kind).to_lowercase(),
        fit.points,
        setup.path.heading,
        fit.length_m,
        if fit.closed { "closed" } else { "open" },
        fit.samples
    );
    t += &format!("lap: {:.1} s at {} m/s\n", fit.lap_time_s, setup.path.speed_mps);
    t += &format!("box: E {:.2} .. {:.2} m, N {:.2} .. {:.2} m", b[0], b[2], b[1], b[3]);
    if let (Some(lo), Some(hi)) = (lat_lon(datum, [b[0], b[1]]), lat_lon(datum, [b[2], b[3]])) {
        t += &format!(" (lat {:.7} .. {:.7}, lon {:.7} .. {:.7})", lo[0], hi[0], lo[1], hi[1]);
    }
    t += "\n";
    match datum {
        Some(d) => t += &format!("datum: {:.7}, {:.7}, {:.1} m\n", d.lat_deg, d.lon_deg, d.height_m),
        None => t += "datum: the placeholder 0, 0 (no latitude/longitude shown)\n",
    }
    t += &format!(
        "farthest from the datum: {:.1} m, {}\n",
        fit.farthest.0,
        place_text(&fit.farthest.1, datum)
    );
    match fit.min_turn_radius.0 {
        r if r.is_finite() => {
            t += &format!("tightest turn: radius {r:.2} m at {}\n", place_text(&fit.min_turn_radius.1, datum))
        }
        _ => t += "tightest turn: none (straight)\n",
    }
    for n in &fit.needs {
        t += &format!(
            "{}: needs up to {:.3} {} ({}), limit {:.3} ({}): {}\n",
            n.what,
            n.needed,
            n.unit,
            place_text(&n.at, datum),
            n.limit,
            n.key,
            if n.needed <= n.limit { "ok" } else { "OVER" }
        );
    }
    for s in &fit.over {
        t += &format!(
            "  over: {} from {:.1} to {:.1} m along, up to {:.3} (limit {:.3}) at {}\n",
            s.what,
            s.from_m,
            s.to_m,
            s.worst,
            s.limit,
            place_text(&s.at, datum)
        );
    }
    if fit.more_over > 0 {
        t += &format!("  ... and {} more stretches over the limits\n", fit.more_over);
    }
    t += if fit.fits() { "fits the limits\n" } else { "DOES NOT FIT the limits\n" };
    t
}
