//! The shipped Foxglove layout (`systemd/foxglove-layout.json`) fits the channels the live view and
//! the recorder serve (`obqac_daemon::view::channels`): every topic a panel refers to is a channel,
//! every field of a JSON channel that a panel plots is in that channel's schema, every panel type
//! is one of Foxglove's built-in panels, and the layout tree and the panel configurations name the
//! same panels. Foxglove itself cannot be opened here: this checks the file, not how it renders.

use std::collections::BTreeSet;

use obqac_daemon::view;
use serde_json::Value;

/// Foxglove's built-in panel types (the `type` of each panel in its panel catalogue).
const FOXGLOVE_PANELS: [&str; 21] = [
    "3D",
    "DiagnosticStatusPanel",
    "DiagnosticSummary",
    "ImageViewPanel",
    "Indicator",
    "Gauge",
    "Teleop",
    "map",
    "Parameters",
    "Plot",
    "Publish",
    "RawMessages",
    "RosOut",
    "StateTransitions",
    "Table",
    "URDFViewer",
    "TopicGraph",
    "SourceInfo",
    "GlobalVariableSliderPanel",
    "NodePlayground",
    "Tab",
];

fn layout() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../systemd/foxglove-layout.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).expect("the layout is JSON")
}

/// Every topic reference in a panel's configuration: object keys and string values that start
/// with `/` (a topic, or a message path `/topic.field.sub`), with the panel's id.
fn references(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) if s.starts_with('/') => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| references(x, out)),
        Value::Object(m) => {
            for (k, x) in m {
                if k.starts_with('/') {
                    out.push(k.clone());
                }
                references(x, out);
            }
        }
        _ => {}
    }
}

/// `/obqac/errors.d_s` -> (`/obqac/errors`, [`d_s`]); a message path's filters and slices
/// (`{...}`, `[...]`) end the field list.
fn split_path(path: &str) -> (&str, Vec<&str>) {
    let end = path.find(['{', '[']).unwrap_or(path.len());
    let mut parts = path[..end].split('.');
    let topic = parts.next().unwrap();
    (topic, parts.filter(|p| !p.is_empty()).collect())
}

/// The leaves (panel ids) of the layout tree.
fn leaves(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Object(m) => {
            for k in ["first", "second"] {
                leaves(m.get(k).unwrap_or_else(|| panic!("a split without {k}: {v}")), out);
            }
        }
        _ => panic!("not a layout node: {v}"),
    }
}

#[test]
fn every_topic_of_the_layout_is_a_channel_of_the_view() {
    let channels = view::channels();
    let l = layout();
    let configs = l["configById"].as_object().expect("configById");
    let mut checked = 0;
    for (id, config) in configs {
        let mut refs = vec![];
        references(config, &mut refs);
        for r in refs {
            let (topic, fields) = split_path(&r);
            let spec = channels.iter().find(|c| c.topic == topic).unwrap_or_else(|| {
                panic!("panel {id} refers to {r}: `{topic}` is no channel of daemon/src/view.rs")
            });
            if spec.encoding == "json" && !fields.is_empty() {
                let schema: Value = serde_json::from_slice(&spec.schema.data).unwrap();
                let mut at = &schema;
                for f in &fields {
                    at = at["properties"].get(*f).unwrap_or_else(|| {
                        panic!("panel {id} plots {r}: `{f}` is not in {}'s schema", spec.topic)
                    });
                }
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} topic references found: is the layout empty?");
}

#[test]
fn every_panel_is_a_foxglove_panel_and_placed_once() {
    let l = layout();
    let configs = l["configById"].as_object().expect("configById");
    for id in configs.keys() {
        let kind = id.split('!').next().unwrap();
        assert!(FOXGLOVE_PANELS.contains(&kind), "panel {id}: `{kind}` is not a Foxglove panel type");
    }
    let mut placed = vec![];
    leaves(&l["layout"], &mut placed);
    let unique: BTreeSet<&String> = placed.iter().collect();
    assert_eq!(unique.len(), placed.len(), "a panel placed twice: {placed:?}");
    let configured: BTreeSet<&String> = configs.keys().collect();
    assert_eq!(unique, configured, "the layout tree and configById name different panels");
    // The panels the operator needs: a 3D panel, a map, plots of the errors, the command, the
    // power and the remote's events.
    for want in ["3D!", "map!", "Plot!", "StateTransitions!"] {
        assert!(configs.keys().any(|k| k.starts_with(want)), "no {want} panel");
    }
    let mut refs = vec![];
    references(&l["configById"], &mut refs);
    for topic in [view::POSE, view::PATH, view::FIX, view::ERRORS, view::COMMAND, view::POWER, view::REMOTE] {
        assert!(refs.iter().any(|r| split_path(r).0 == topic), "the layout does not show {topic}");
    }
}

#[test]
fn a_topic_that_is_no_channel_is_found() {
    // The check above can fail: a reference to an unknown topic and to an unknown field.
    let mut refs = vec![];
    references(&serde_json::json!({"paths": [{"value": "/obqac/nope.x"}], "topics": {"/tf": {}}}), &mut refs);
    assert_eq!(refs, ["/obqac/nope.x", "/tf"]);
    assert_eq!(split_path("/obqac/errors.d_s"), ("/obqac/errors", vec!["d_s"]));
    assert_eq!(split_path("/obqac/remote.hold{x==1}"), ("/obqac/remote", vec!["hold"]));
    assert!(view::channels().iter().all(|c| c.topic != "/obqac/nope"));
}
