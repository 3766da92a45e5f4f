//! What a recording holds and how: its topics, the JSON schemas of its messages, the event record
//! and the CSV columns.

use serde::{Deserialize, Serialize};

use crate::telemetry::CycleRecord;

/// Topic of the cycle records.
pub const CYCLE_TOPIC: &str = "/obqac/cycle";
/// Topic of the events.
pub const EVENT_TOPIC: &str = "/obqac/event";
/// Name of the metadata record holding the configuration.
pub const CONFIG_METADATA: &str = "config";

const VEC4: &str = r#"{"type":"array","items":{"type":["number","null"]},"minItems":4,"maxItems":4}"#;

/// The JSON schema of the cycle records.
pub(super) fn cycle_schema() -> String {
    let ints = [
        "cycle",
        "t_grid_ns",
        "t_wake_ns",
        "t_pub_ns",
        "lateness_ns",
        "compute_ns",
        "state",
        "hold_causes",
        "flags",
        "generation",
        "ref_index",
        "overruns",
        "missed_cycles",
        "remote_buttons",
    ];
    let vecs = ["pose", "anchor", "reference", "reference_next", "u_prev", "u_ctrl", "u", "slack"];
    let mut props: Vec<String> = ints.iter().map(|k| format!(r#""{k}":{{"type":"integer"}}"#)).collect();
    props.extend(vecs.iter().map(|k| format!(r#""{k}":{VEC4}"#)));
    props.push(r#""power_w":{"type":["number","null"]}"#.to_string());
    for k in ["input_age_ns", "input_seq"] {
        props.push(format!(r#""{k}":{{"type":"array","items":{{"type":"integer"}}}}"#));
    }
    format!(r#"{{"title":"obqac.CycleRecord","type":"object","properties":{{{}}}}}"#, props.join(","))
}

/// The JSON schema of the events.
pub(super) const EVENT_SCHEMA: &str = r#"{"title":"obqac.Event","type":"object","properties":{"cycle":{"type":"integer"},"kind":{"type":"string"},"text":{"type":"string"}}}"#;

/// One event as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// Cycle.
    pub cycle: u64,
    /// Kind (`state`, `ctl`, `deadline`, `missed`, `reload`, ...).
    pub kind: String,
    /// Human-readable description.
    pub text: String,
}

/// The columns of the CSV file beside each MCAP file.
pub(super) const CSV_HEADER: &str = "cycle,t_grid_ns,t_wake_ns,t_pub_ns,lateness_ns,compute_ns,state,hold_causes,flags,\
generation,ref_index,theta,x,y,z,ref_theta,ref_x,ref_y,ref_z,u_omega,u_vx,u_vy,u_vz,\
gnss_age_ns,imu_age_ns,robot_age_ns,overruns,missed_cycles\n";

/// One CSV line of a cycle record, in [`CSV_HEADER`]'s columns.
pub(super) fn csv_line(r: &CycleRecord) -> String {
    let v = |a: &[f64; 4]| a.map(|x| x.to_string()).join(",");
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
        r.cycle,
        r.t_grid_ns,
        r.t_wake_ns,
        r.t_pub_ns,
        r.lateness_ns,
        r.compute_ns,
        r.state,
        r.hold_causes,
        r.flags,
        r.generation,
        r.ref_index,
        v(&r.pose),
        v(&r.reference),
        v(&r.u),
        r.input_age_ns[0],
        r.input_age_ns[1],
        r.input_age_ns[2],
        r.overruns,
        r.missed_cycles,
    )
}
