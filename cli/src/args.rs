//! Command-line values named by the core's own lists (controller kinds, scenarios), so the tool
//! keeps no second list of them.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::Scenario;

/// Parser of `--controller`/`--kind`: one of [`ControllerKind::ALL`] by name.
pub fn controller_kind() -> impl TypedValueParser<Value = ControllerKind> {
    let values = ControllerKind::ALL.map(|k| PossibleValue::new(k.name()).help(k.about()));
    PossibleValuesParser::new(values).map(|s| ControllerKind::from_name(&s).expect("a listed name"))
}

/// Parser of `--scenario`: one of [`Scenario::ALL`] by name.
pub fn scenario() -> impl TypedValueParser<Value = Scenario> {
    let values = Scenario::ALL.map(|s| PossibleValue::new(s.name()).help(s.about()));
    PossibleValuesParser::new(values).map(|s| Scenario::from_name(&s).expect("a listed name"))
}

/// Largest `--bounded-within`, m: beyond it every run of our scenarios would count as bounded.
pub const BOUNDED_WITHIN_MAX_M: f64 = 100.0;

/// Parser of `--bounded-within M`: a distance in (0, [`BOUNDED_WITHIN_MAX_M`]] m.
pub fn bounded_within(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= BOUNDED_WITHIN_MAX_M {
        Ok(v)
    } else {
        Err(format!("must be a distance in (0, {BOUNDED_WITHIN_MAX_M}] m"))
    }
}
