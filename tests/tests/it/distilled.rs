//! The distilled law through the whole stack (`controller.kind = "distilled"`, the shipped policy
//! compiled into the daemon): it moves the robot as it does in `obqac sim` (same Xi and RMS error
//! within 25 %, the reach step where it is well conditioned), and every command it sent stays
//! inside the velocity box and the rate box (checked by `track_and_compare` against the scenario's
//! limits, the steps beside a deadline hold left out).

use obqac_core::sim::Scenario;

use crate::tracking::track_and_compare;

#[test]
fn the_distilled_law_tracks_the_field_circle_like_the_simulator() {
    let log = track_and_compare("distilled", Scenario::FieldCircle, "[controller]\nkind = \"distilled\"\n");
    assert!(log.iter().any(|r| r.u[1].hypot(r.u[2]) > 0.1), "the law never moved the robot");
}
