//! The datum and the WGS-84 transform to local ENU metres; they live in the core
//! (`obqac_core::geo`), with the route and fence files, so the drivers and the controller share one.

pub use obqac_core::geo::Datum;
