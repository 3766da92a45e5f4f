//! The Foxglove channels of the stack, defined once for the live view (`obqac-live`, over the
//! Foxglove WebSocket protocol) and the recorder (the same channels in its MCAP), so a recording and
//! the live robot open in the same layout (`systemd/foxglove-layout.json`).
//!
//! Poses, the transform, the path and the GNSS fix use the SDK's built-in schemas (protobuf); the
//! controller's numbers (command, errors, state, timing, input ages, drivers) are JSON with a JSON
//! schema, which Foxglove's plot and state panels read. Everything here allocates: it runs on the
//! recorder's non-real-time thread or in `obqac-live`, never in the loop.

use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, GeoJson, LinePrimitive, LocationFix, Point3, Pose, PoseInFrame,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3, line_primitive, location_fix,
};
use obqac_core::geo::Datum;
use obqac_core::path::Reference;
use obqac_ipc::{ControllerState, ControllerStatus, DriverStatus, GnssFix, NEVER, RobotState};
use serde_json::{Value, json};

use super::telemetry::{CycleRecord, RemoteRecord, flags};
use obqac_ipc::remote::TakeoverCause;

/// The world frame (ENU about the datum).
pub const MAP_FRAME: &str = "map";
/// The robot's body frame (FLU).
pub const BODY_FRAME: &str = "base_link";

/// The robot's pose in `map` (`PoseInFrame`).
pub const POSE: &str = "/obqac/pose";
/// The reference pose of the cycle in `map` (`PoseInFrame`).
pub const REFERENCE: &str = "/obqac/reference";
/// The transform `map -> base_link` (`FrameTransform`).
pub const TF: &str = "/tf";
/// The whole path as a line strip, and the robot's body (`SceneUpdate`).
pub const PATH: &str = "/obqac/path";
/// The GNSS fix (`LocationFix`) for the Map panel.
pub const FIX: &str = "/obqac/gnss/fix";
/// The path in latitude/longitude and the datum (`GeoJson`), for the Map panel.
pub const ROUTE: &str = "/obqac/route";
/// The published command `(omega, vx, vy, vz)` and the hold flag (JSON).
pub const COMMAND: &str = "/obqac/command";
/// The tracking errors `d_s` (position, m) and `d_theta` (wrapped heading, rad) (JSON).
pub const ERRORS: &str = "/obqac/errors";
/// The controller state and its hold causes (JSON).
pub const CONTROLLER: &str = "/obqac/controller";
/// Loop lateness and compute time (JSON).
pub const TIMING: &str = "/obqac/timing";
/// Ages of the GNSS fix, IMU sample and robot state (JSON).
pub const INPUT_AGES: &str = "/obqac/input_ages";
/// Each driver's status and the bridge's robot link (JSON).
pub const DRIVERS: &str = "/obqac/drivers";
/// The electrical power the robot draws, W (JSON).
pub const POWER: &str = "/obqac/power";
/// The remote's counters, the cause of its last takeover and its hold now (JSON).
pub const REMOTE: &str = "/obqac/remote";

/// Schema of a channel, as both the WebSocket server and the MCAP writer take it.
#[derive(Debug, Clone)]
pub struct ChannelSpec {
    /// Topic.
    pub topic: &'static str,
    /// Message encoding (`protobuf` or `json`).
    pub encoding: String,
    /// The schema.
    pub schema: foxglove::Schema,
}

fn builtin<T: Encode>(topic: &'static str) -> ChannelSpec {
    let schema = T::get_schema().expect("the SDK's built-in types have schemas");
    ChannelSpec { topic, encoding: T::get_message_encoding(), schema }
}

fn json_spec(topic: &'static str, name: &str, properties: Value) -> ChannelSpec {
    let schema = json!({"title": name, "type": "object", "properties": properties});
    let data = serde_json::to_vec(&schema).expect("a JSON value serialises");
    ChannelSpec { topic, encoding: "json".into(), schema: foxglove::Schema::new(name, "jsonschema", data) }
}

fn numbers(names: &[&str]) -> Value {
    Value::Object(names.iter().map(|n| (n.to_string(), json!({"type": ["number", "null"]}))).collect())
}

/// Every channel, in the order the live view advertises them.
pub fn channels() -> Vec<ChannelSpec> {
    let mut controller = numbers(&["cycle", "state_code", "hold_causes", "ref_index", "lap", "generation"]);
    controller["state"] = json!({"type": "string"});
    controller["hold"] = json!({"type": "boolean"});
    controller["hold_cause_names"] = json!({"type": "array", "items": {"type": "string"}});
    controller["warning_names"] = json!({"type": "array", "items": {"type": "string"}});
    let mut remote = numbers(&["pauses", "resumes", "refused", "takeovers", "implausible", "buttons_bits"]);
    remote["last_takeover"] = json!({"type": "string"});
    remote["buttons"] = json!({"type": "string"});
    remote["hold"] = json!({"type": ["string", "null"]});
    vec![
        builtin::<PoseInFrame>(POSE),
        builtin::<PoseInFrame>(REFERENCE),
        builtin::<FrameTransform>(TF),
        builtin::<SceneUpdate>(PATH),
        builtin::<LocationFix>(FIX),
        builtin::<GeoJson>(ROUTE),
        json_spec(COMMAND, "obqac.Command", {
            let mut p = numbers(&["omega", "vx", "vy", "vz"]);
            p["hold"] = json!({"type": "boolean"});
            p
        }),
        json_spec(ERRORS, "obqac.Errors", numbers(&["d_s", "d_theta"])),
        json_spec(CONTROLLER, "obqac.Controller", controller),
        json_spec(
            TIMING,
            "obqac.Timing",
            numbers(&["lateness_ms", "compute_ms", "overruns", "missed_cycles"]),
        ),
        json_spec(INPUT_AGES, "obqac.InputAges", numbers(&["gnss_s", "imu_s", "robot_s"])),
        json_spec(DRIVERS, "obqac.Drivers", drivers_schema()),
        json_spec(POWER, "obqac.Power", numbers(&["power_w"])),
        json_spec(REMOTE, "obqac.Remote", remote),
    ]
}

/// Fields of each entry of the drivers channel (besides `alive`, a boolean).
const SERIAL_DRIVER_FIELDS: [&str; 8] = [
    "status_age_s",
    "port_open",
    "bytes_per_s",
    "frames_ok",
    "frames_bad",
    "last_valid_age_s",
    "reopen_count",
    "status_seq",
];
const FIX_FIELDS: [&str; 5] = ["fix_quality", "fix_sats", "fix_hdop", "fix_age_s", "fix_position_valid"];
const ROBOT_FIELDS: [&str; 13] = [
    "seen_age_s",
    "link_lost",
    "last_rx_age_s",
    "packets_sent",
    "packets_received",
    "crc_errors",
    "malformed",
    "wrong_source_drops",
    "battery_soc",
    "mode",
    "gait_type",
    "crc_form",
    "seq",
];

fn drivers_schema() -> Value {
    let entry = |fields: &[&str]| {
        let mut p = numbers(fields);
        p["alive"] = json!({"type": "boolean"});
        json!({"type": ["object", "null"], "properties": p})
    };
    let gnss: Vec<&str> = SERIAL_DRIVER_FIELDS.iter().chain(FIX_FIELDS.iter()).copied().collect();
    json!({"gnss": entry(&gnss), "imu": entry(&SERIAL_DRIVER_FIELDS), "robot": entry(&ROBOT_FIELDS)})
}

/// One encoded message of a channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Its channel's topic.
    pub topic: &'static str,
    /// Encoded as the channel says.
    pub data: Vec<u8>,
}

fn encoded<T: Encode>(topic: &'static str, msg: &T) -> Message {
    let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    msg.encode(&mut data).expect("a Vec grows as needed");
    Message { topic, data }
}

fn json_msg(topic: &'static str, value: &Value) -> Message {
    // serde_json writes NaN and infinities as null.
    Message { topic, data: serde_json::to_vec(value).expect("a JSON value serialises") }
}

/// Nanoseconds as a Foxglove timestamp.
pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32, (ns % 1_000_000_000) as u32)
}

/// The pose `(theta, x, y, z)` as a Foxglove pose (a yaw about +z).
pub fn pose_of(q: [f64; 4]) -> Pose {
    let half = q[0] / 2.0;
    Pose {
        position: Some(Vector3 { x: q[1], y: q[2], z: q[3] }),
        orientation: Some(Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }),
    }
}

fn age_s(ns: u64) -> Option<f64> {
    (ns != NEVER).then_some(ns as f64 * 1e-9)
}

/// What one control cycle shows, from the live status or from a recorded cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleView {
    /// Cycle counter.
    pub cycle: u64,
    /// Pose `(theta, x, y, z)` (NaN when unknown).
    pub pose: [f64; 4],
    /// Reference `(theta, x, y, z)` (NaN before an anchored start).
    pub reference: [f64; 4],
    /// Published command.
    pub u: [f64; 4],
    /// The published command is a hold.
    pub hold: bool,
    /// Position error `d_s`, m.
    pub d_s: f64,
    /// Wrapped heading error `d_theta`, rad.
    pub d_theta: f64,
    /// [`ControllerState`] byte.
    pub state: u8,
    /// Hold-cause bits.
    pub hold_causes: u32,
    /// Warning bits (`ControllerStatus::WARN_*`).
    pub warnings: u8,
    /// Reference index.
    pub ref_index: u64,
    /// Lap (None in a recording: it is not recorded).
    pub lap: Option<u32>,
    /// Configuration generation (None live: the status does not carry it).
    pub generation: Option<u64>,
    /// Wake-up lateness, ns.
    pub lateness_ns: u64,
    /// Compute time, ns.
    pub compute_ns: u64,
    /// Overruns so far.
    pub overruns: u64,
    /// Missed grid slots so far.
    pub missed_cycles: u64,
    /// Ages of the GNSS fix, IMU sample, robot state, ns.
    pub input_age_ns: [u64; 3],
    /// Electrical power drawn from the battery, W (NaN: no fresh robot state).
    pub power_w: f64,
    /// Remote button bits of the newest fresh robot state.
    pub remote_buttons: u16,
    /// What the remote did since start.
    pub remote: RemoteRecord,
}

impl From<&ControllerStatus> for CycleView {
    fn from(s: &ControllerStatus) -> Self {
        Self {
            cycle: s.cycle,
            pose: s.pose,
            reference: s.reference,
            u: s.u,
            // The loop publishes hold in every state but tracking, and in tracking on any cause.
            hold: ControllerState::from_u8(s.state) != ControllerState::Tracking || s.hold_causes != 0,
            d_s: s.pos_err_m,
            d_theta: s.heading_err_rad,
            state: s.state,
            hold_causes: s.hold_causes,
            warnings: s.warnings,
            ref_index: s.ref_index,
            lap: Some(s.lap),
            generation: None,
            lateness_ns: s.lateness_ns,
            compute_ns: s.compute_ns,
            overruns: s.overruns,
            missed_cycles: s.missed_cycles,
            input_age_ns: s.input_age_ns,
            power_w: s.power_w,
            remote_buttons: s.remote_buttons,
            remote: RemoteRecord {
                pauses: s.remote_pauses,
                resumes: s.remote_resumes,
                refused: s.remote_refused,
                takeovers: s.remote_takeovers,
                invalid: s.remote_invalid,
                last_takeover: s.remote_last_takeover,
            },
        }
    }
}

impl From<&CycleRecord> for CycleView {
    fn from(r: &CycleRecord) -> Self {
        let d_s = (r.reference[1] - r.pose[1]).hypot(r.reference[2] - r.pose[2]);
        let d_theta = obqac_core::angle::wrap(r.reference[0] - r.pose[0]);
        Self {
            cycle: r.cycle,
            pose: r.pose,
            reference: r.reference,
            u: r.u,
            hold: r.has(flags::HOLD),
            d_s,
            d_theta,
            state: r.state,
            hold_causes: r.hold_causes,
            warnings: r.warnings,
            ref_index: r.ref_index,
            lap: None,
            generation: Some(r.generation),
            lateness_ns: r.lateness_ns,
            compute_ns: r.compute_ns,
            overruns: r.overruns,
            missed_cycles: r.missed_cycles,
            input_age_ns: r.input_age_ns,
            power_w: r.power_w,
            remote_buttons: r.remote_buttons,
            remote: r.remote,
        }
    }
}

/// The names of the set hold-cause bits.
pub fn hold_cause_names(causes: u32) -> Vec<&'static str> {
    ControllerStatus::hold_cause_names(causes)
}

/// The names of the set warning bits.
pub fn warning_names(warnings: u8) -> Vec<&'static str> {
    ControllerStatus::warning_names(warnings)
}

/// The messages of one cycle, stamped `stamp_ns` (Unix time live, the recording's clock in a file).
pub fn cycle_messages(v: &CycleView, stamp_ns: u64) -> Vec<Message> {
    let ts = Some(timestamp(stamp_ns));
    let mut out = Vec::with_capacity(10);
    if v.pose.iter().all(|x| x.is_finite()) {
        out.push(encoded(
            POSE,
            &PoseInFrame { timestamp: ts, frame_id: MAP_FRAME.into(), pose: Some(pose_of(v.pose)) },
        ));
        let p = pose_of(v.pose);
        out.push(encoded(
            TF,
            &FrameTransform {
                timestamp: ts,
                parent_frame_id: MAP_FRAME.into(),
                child_frame_id: BODY_FRAME.into(),
                translation: p.position,
                rotation: p.orientation,
            },
        ));
    }
    if v.reference.iter().all(|x| x.is_finite()) {
        out.push(encoded(
            REFERENCE,
            &PoseInFrame { timestamp: ts, frame_id: MAP_FRAME.into(), pose: Some(pose_of(v.reference)) },
        ));
    }
    let [omega, vx, vy, vz] = v.u;
    out.push(json_msg(COMMAND, &json!({"omega": omega, "vx": vx, "vy": vy, "vz": vz, "hold": v.hold})));
    out.push(json_msg(ERRORS, &json!({"d_s": v.d_s, "d_theta": v.d_theta})));
    out.push(json_msg(
        CONTROLLER,
        &json!({
            "cycle": v.cycle,
            "state": ControllerState::from_u8(v.state).name(),
            "state_code": v.state,
            "hold": v.hold,
            "hold_causes": v.hold_causes,
            "hold_cause_names": hold_cause_names(v.hold_causes),
            "warning_names": warning_names(v.warnings),
            "ref_index": v.ref_index,
            "lap": v.lap,
            "generation": v.generation,
        }),
    ));
    out.push(json_msg(
        TIMING,
        &json!({
            "lateness_ms": v.lateness_ns as f64 * 1e-6,
            "compute_ms": v.compute_ns as f64 * 1e-6,
            "overruns": v.overruns,
            "missed_cycles": v.missed_cycles,
        }),
    ));
    let [g, i, r] = v.input_age_ns.map(age_s);
    out.push(json_msg(INPUT_AGES, &json!({"gnss_s": g, "imu_s": i, "robot_s": r})));
    out.push(json_msg(POWER, &json!({"power_w": v.power_w})));
    out.push(remote_message(v));
    out
}

/// The remote's counters, the cause of its last takeover, its buttons now and the remote hold
/// cause now (`remote_pause`, `remote_takeover`, or null).
fn remote_message(v: &CycleView) -> Message {
    let rc = &v.remote;
    let hold = hold_cause_names(
        v.hold_causes & (ControllerStatus::HOLD_REMOTE_PAUSE | ControllerStatus::HOLD_REMOTE_TAKEOVER),
    )
    .join("+");
    json_msg(
        REMOTE,
        &json!({
            "pauses": rc.pauses,
            "resumes": rc.resumes,
            "refused": rc.refused,
            "takeovers": rc.takeovers,
            "implausible": rc.invalid,
            "last_takeover": TakeoverCause::from_u8(rc.last_takeover).name(),
            "buttons": obqac_ipc::remote::combo_name(v.remote_buttons),
            "buttons_bits": v.remote_buttons,
            "hold": (!hold.is_empty()).then_some(hold),
        }),
    )
}

/// The GNSS fix as a `LocationFix` (covariance from the GST sigmas when the receiver sent them);
/// `None` while the fix has no position.
pub fn fix_message(fix: &GnssFix, stamp_ns: u64) -> Option<Message> {
    if !(fix.lat_deg.is_finite() && fix.lon_deg.is_finite()) {
        return None;
    }
    let has_gst = fix.flags & GnssFix::FLAG_HAS_GST != 0 && fix.sigma_enu.iter().all(|s| s.is_finite());
    let (covariance, kind) = if has_gst {
        let [e, n, u] = fix.sigma_enu.map(|s| s * s);
        (vec![e, 0.0, 0.0, 0.0, n, 0.0, 0.0, 0.0, u], location_fix::PositionCovarianceType::DiagonalKnown)
    } else {
        (vec![0.0; 9], location_fix::PositionCovarianceType::Unknown)
    };
    let altitude = fix.alt_msl_m + if fix.geoid_sep_m.is_finite() { fix.geoid_sep_m } else { 0.0 };
    Some(encoded(
        FIX,
        &LocationFix {
            timestamp: Some(timestamp(stamp_ns)),
            frame_id: MAP_FRAME.into(),
            latitude: fix.lat_deg,
            longitude: fix.lon_deg,
            altitude: if altitude.is_finite() { altitude } else { 0.0 },
            position_covariance: covariance,
            position_covariance_type: kind as i32,
            ..LocationFix::default()
        },
    ))
}

/// A GNSS or IMU driver counts as alive while its status (published about once a second) is
/// at most this old, ns.
pub const DRIVER_ALIVE_NS: u64 = 3_000_000_000;
/// The bridge counts as alive while a new robot state (published for every HighState and at least
/// every 20 ms without one) arrived at most this long ago, ns.
pub const BRIDGE_ALIVE_NS: u64 = 1_000_000_000;

/// The newest sample of each driver and the bridge, and when each was seen (monotonic ns), for
/// the drivers channel. Plain data: the live view and the recorder fill it from their own
/// subscribers.
#[derive(Debug, Clone, Copy, Default)]
pub struct Drivers {
    /// `obqac-gps`'s status.
    pub gnss: Option<DriverStatus>,
    /// `obqac-imu`'s status.
    pub imu: Option<DriverStatus>,
    /// The newest GNSS fix.
    pub fix: Option<GnssFix>,
    /// The bridge's newest robot state and when it was taken (the sample carries no publish time).
    pub robot: Option<(RobotState, u64)>,
}

impl Drivers {
    /// Keeps `r` as the newest robot state, seen at `now_ns` when it is a new one.
    pub fn robot_seen(&mut self, r: RobotState, now_ns: u64) {
        let seen = match self.robot {
            Some((old, at)) if old.seq == r.seq => at,
            _ => now_ns,
        };
        self.robot = Some((r, seen));
    }

    /// Which of the GNSS driver, the IMU driver and the bridge are alive at `now_ns` (bits 0, 1, 2),
    /// with their port and link state (bits 3, 4, 5): changes of this are worth a message at once.
    pub fn liveness(&self, now_ns: u64) -> u8 {
        let d = |s: Option<&DriverStatus>| {
            s.map_or((false, false), |s| (driver_alive(s, now_ns), s.port_open != 0))
        };
        let (g, gp) = d(self.gnss.as_ref());
        let (i, ip) = d(self.imu.as_ref());
        let (r, rl) =
            self.robot.map_or((false, false), |(r, at)| (bridge_alive(at, now_ns), r.link_lost == 0));
        [g, i, r, gp, ip, rl].iter().enumerate().fold(0, |acc, (k, b)| acc | (u8::from(*b) << k))
    }
}

fn driver_alive(s: &DriverStatus, now_ns: u64) -> bool {
    s.t_ns != 0 && now_ns.saturating_sub(s.t_ns) <= DRIVER_ALIVE_NS
}

fn bridge_alive(seen_ns: u64, now_ns: u64) -> bool {
    now_ns.saturating_sub(seen_ns) <= BRIDGE_ALIVE_NS
}

fn since_s(t_ns: u64, now_ns: u64) -> Option<f64> {
    (t_ns != 0).then(|| now_ns.saturating_sub(t_ns) as f64 * 1e-9)
}

/// Each driver's status and the bridge's robot link as far as they are known at `now_ns`
/// (monotonic): alive, ages, counters, the GNSS fix quality.
pub fn drivers_message(d: &Drivers, now_ns: u64) -> Message {
    let driver = |s: Option<&DriverStatus>| {
        s.map(|s| {
            json!({
                "alive": driver_alive(s, now_ns),
                "status_age_s": since_s(s.t_ns, now_ns),
                "status_seq": s.seq,
                "port_open": s.port_open,
                "bytes_per_s": s.bytes_per_s,
                "frames_ok": s.frames_ok,
                "frames_bad": s.frames_bad,
                "last_valid_age_s": age_s(s.last_valid_age_ns),
                "reopen_count": s.reopen_count,
            })
        })
    };
    let mut gnss = driver(d.gnss.as_ref());
    if let (Some(Value::Object(g)), Some(f)) = (gnss.as_mut(), d.fix.as_ref()) {
        g.insert("fix_quality".into(), json!(f.quality));
        g.insert("fix_sats".into(), json!(f.sats));
        g.insert("fix_hdop".into(), json!(f.hdop));
        g.insert("fix_age_s".into(), json!(since_s(f.t_rx_ns, now_ns)));
        g.insert("fix_position_valid".into(), json!(u8::from(f.position_valid())));
    }
    let robot = d.robot.map(|(r, seen)| {
        json!({
            "alive": bridge_alive(seen, now_ns),
            "seen_age_s": since_s(seen, now_ns),
            "seq": r.seq,
            "link_lost": r.link_lost,
            "last_rx_age_s": age_s(r.last_rx_age_ns),
            "packets_sent": r.packets_sent,
            "packets_received": r.packets_received,
            "crc_errors": r.crc_errors,
            "malformed": r.malformed,
            "wrong_source_drops": r.wrong_source_drops,
            "battery_soc": r.battery_soc,
            "mode": r.mode,
            "gait_type": r.gait_type,
            "crc_form": r.crc_form,
        })
    });
    json_msg(DRIVERS, &json!({"gnss": gnss, "imu": driver(d.imu.as_ref()), "robot": robot}))
}

/// At most this many points in the path's line strip (a long reference is thinned evenly).
pub const MAX_PATH_POINTS: usize = 4000;

/// The first lap of `reference` (or the open path), anchored at `anchor` (a `start_pose` path, from
/// the recorded anchor) or as it is (`None`: absolute), thinned to [`MAX_PATH_POINTS`].
pub fn path_points(reference: &Reference, anchor: Option<[f64; 4]>) -> Vec<[f64; 3]> {
    path_poses(reference, anchor).into_iter().map(|p| [p[1], p[2], p[3]]).collect()
}

/// [`path_points`] with the heading: poses `(theta, x, y, z)`.
pub fn path_poses(reference: &Reference, anchor: Option<[f64; 4]>) -> Vec<[f64; 4]> {
    let anchored;
    let r = match anchor {
        Some(a) if a.iter().all(|x| x.is_finite()) => {
            anchored = reference.anchored_at(&a.into());
            &anchored
        }
        _ => reference,
    };
    let lap = (reference.steps_per_lap.ceil() as usize).clamp(1, reference.last_index.max(1));
    let step = lap.div_ceil(MAX_PATH_POINTS).max(1);
    let pose = |k: usize| -> [f64; 4] { r.at(k).into() };
    let mut poses: Vec<[f64; 4]> = (0..=lap).step_by(step).map(pose).collect();
    let last = pose(lap);
    if poses.last().map(|p| [p[1], p[2], p[3]]) != Some([last[1], last[2], last[3]]) {
        poses.push(last);
    }
    poses
}

/// The anchor pose that puts reference sample `k` of the unanchored `reference` at `seen` (the
/// reference the controller reported for index `k`): how the live view anchors the path it reads
/// from the configuration without the recorded anchor.
pub fn anchor_from(reference: &Reference, k: u64, seen: [f64; 4]) -> [f64; 4] {
    let p0 = reference.at(0);
    let pk = reference.at(k as usize);
    let rot = obqac_core::angle::wrap(seen[0] - pk[0]);
    let (s, c) = rot.sin_cos();
    let (dx, dy) = (pk[1] - p0[1], pk[2] - p0[2]);
    [p0[0] + rot, seen[1] - (c * dx - s * dy), seen[2] - (s * dx + c * dy), p0[3]]
}

/// The path's points (ENU, as [`path_points`] gives them) in latitude/longitude, with the datum
/// as a point, as GeoJSON for the Map panel; `None` with the placeholder datum (0, 0), which puts
/// no path anywhere real.
pub fn route_message(points: &[[f64; 3]], datum: &Datum) -> Option<Message> {
    if datum.is_placeholder() {
        return None;
    }
    let lon_lat = |e: f64, n: f64| {
        let (lat, lon, _) = datum.to_geodetic([e, n, 0.0]);
        json!([lon, lat])
    };
    let line: Vec<Value> = points.iter().map(|p| lon_lat(p[0], p[1])).collect();
    let geojson = json!({
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"name": "path"},
             "geometry": {"type": "LineString", "coordinates": line}},
            {"type": "Feature", "properties": {"name": "datum"},
             "geometry": {"type": "Point", "coordinates": [datum.lon_deg, datum.lat_deg]}},
        ],
    });
    Some(encoded(ROUTE, &GeoJson { geojson: geojson.to_string() }))
}

/// The path as a line strip in `map`, plus a box for the robot's body locked to `base_link`.
pub fn path_message(points: &[[f64; 3]], stamp_ns: u64) -> Message {
    let ts = Some(timestamp(stamp_ns));
    let line = LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose_of([0.0; 4])),
        thickness: 0.03,
        scale_invariant: false,
        points: points.iter().map(|p| Point3 { x: p[0], y: p[1], z: p[2] }).collect(),
        color: Some(Color { r: 0.2, g: 0.6, b: 1.0, a: 1.0 }),
        ..LinePrimitive::default()
    };
    let body = CubePrimitive {
        pose: Some(pose_of([0.0; 4])),
        size: Some(Vector3 { x: 0.65, y: 0.28, z: 0.25 }),
        color: Some(Color { r: 1.0, g: 0.5, b: 0.1, a: 0.8 }),
    };
    let update = SceneUpdate {
        deletions: vec![],
        entities: vec![
            SceneEntity {
                timestamp: ts,
                frame_id: MAP_FRAME.into(),
                id: "path".into(),
                lines: vec![line],
                ..SceneEntity::default()
            },
            SceneEntity {
                timestamp: ts,
                frame_id: BODY_FRAME.into(),
                id: "robot".into(),
                frame_locked: true,
                cubes: vec![body],
                ..SceneEntity::default()
            },
        ],
    };
    encoded(PATH, &update)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    #[test]
    fn every_message_has_a_channel_and_decodes_with_its_schema() {
        let specs = channels();
        let status = ControllerStatus {
            pose: [0.5, 1.0, 2.0, 0.29],
            reference: [0.6, 1.1, 2.1, 0.29],
            u: [0.1, 0.3, 0.0, 0.0],
            warnings: ControllerStatus::WARN_BATTERY,
            ..ControllerStatus::default()
        };
        let msgs = cycle_messages(&(&status).into(), 1_500_000_000);
        let controller = msgs.iter().find(|m| m.topic == CONTROLLER).unwrap();
        let controller: Value = serde_json::from_slice(&controller.data).unwrap();
        assert_eq!(controller["warning_names"], json!(["battery_low_warn"]), "the battery warning is shown");
        for m in &msgs {
            let spec = specs.iter().find(|s| s.topic == m.topic).expect("a channel");
            if spec.encoding == "json" {
                serde_json::from_slice::<Value>(&m.data).unwrap();
            }
        }
        let pose =
            PoseInFrame::decode(msgs.iter().find(|m| m.topic == POSE).unwrap().data.as_slice()).unwrap();
        let p = pose.pose.unwrap();
        assert_eq!(p.position.unwrap().x, 1.0);
        let yaw = 2.0 * p.orientation.unwrap().z.atan2(p.orientation.unwrap().w);
        assert!((yaw - 0.5).abs() < 1e-12);
        assert_eq!(pose.timestamp, Some(Timestamp::new(1, 500_000_000)));
    }

    #[test]
    fn the_route_is_geojson_in_lat_lon_and_absent_without_a_datum() {
        let d = Datum { lat_deg: 47.3769, lon_deg: 8.5417, height_m: 408.0 };
        let m = route_message(&[[0.0, 0.0, 0.29], [100.0, 0.0, 0.29]], &d).unwrap();
        assert_eq!(m.topic, ROUTE);
        let g: Value = serde_json::from_str(&GeoJson::decode(m.data.as_slice()).unwrap().geojson).unwrap();
        let line = &g["features"][0]["geometry"];
        assert_eq!(line["type"], "LineString");
        let end = &line["coordinates"][1];
        let [e, n, _] = d.to_enu(end[1].as_f64().unwrap(), end[0].as_f64().unwrap(), d.height_m);
        assert!((e - 100.0).abs() < 1e-6 && n.abs() < 1e-6, "{e}, {n}");
        assert_eq!(g["features"][1]["geometry"]["coordinates"], json!([d.lon_deg, d.lat_deg]));
        let placeholder = Datum { lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0 };
        assert!(route_message(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], &placeholder).is_none());
    }

    #[test]
    fn an_unknown_pose_publishes_no_pose_and_nan_becomes_null() {
        let status = ControllerStatus { pose: [f64::NAN; 4], pos_err_m: f64::NAN, ..Default::default() };
        let msgs = cycle_messages(&(&status).into(), 0);
        assert!(msgs.iter().all(|m| m.topic != POSE && m.topic != TF));
        let e = msgs.iter().find(|m| m.topic == ERRORS).unwrap();
        assert_eq!(serde_json::from_slice::<Value>(&e.data).unwrap()["d_s"], Value::Null);
    }

    #[test]
    fn the_remote_and_the_power_come_from_the_status() {
        let status = ControllerStatus {
            power_w: 55.5,
            remote_pauses: 2,
            remote_resumes: 1,
            remote_refused: 3,
            remote_takeovers: 4,
            remote_invalid: 5,
            remote_last_takeover: TakeoverCause::Stick as u8,
            remote_buttons: obqac_ipc::remote::Buttons::L1 | obqac_ipc::remote::Buttons::X,
            state: ControllerState::Hold as u8,
            hold_causes: ControllerStatus::HOLD_REMOTE_PAUSE | ControllerStatus::HOLD_IMU,
            ..Default::default()
        };
        let msgs = cycle_messages(&(&status).into(), 0);
        let json = |topic| {
            serde_json::from_slice::<Value>(&msgs.iter().find(|m| m.topic == topic).unwrap().data).unwrap()
        };
        assert_eq!(json(POWER)["power_w"], 55.5);
        let r = json(REMOTE);
        assert_eq!(
            [&r["pauses"], &r["resumes"], &r["refused"], &r["takeovers"], &r["implausible"]],
            [2, 1, 3, 4, 5]
        );
        assert_eq!(r["last_takeover"], "stick");
        assert_eq!(r["buttons"], "L1+X");
        assert_eq!(r["hold"], "remote_pause", "only the remote's own hold causes");
        let idle = cycle_messages(&(&ControllerStatus { power_w: f64::NAN, ..Default::default() }).into(), 0);
        let r: Value =
            serde_json::from_slice(&idle.iter().find(|m| m.topic == REMOTE).unwrap().data).unwrap();
        assert_eq!((&r["hold"], &r["last_takeover"]), (&Value::Null, &Value::from("none")));
        let p: Value = serde_json::from_slice(&idle.iter().find(|m| m.topic == POWER).unwrap().data).unwrap();
        assert_eq!(p["power_w"], Value::Null);
    }

    #[test]
    fn the_anchor_found_from_one_reference_rebuilds_the_anchored_path() {
        let line = obqac_core::path::Polyline {
            xy: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]],
            z: None,
            heading: None,
        };
        let r = Reference::build(
            &line,
            0.5,
            0.1,
            obqac_core::path::Heading::Tangent,
            0.3,
            obqac_core::path::End::Stop,
            0,
        );
        let a = [1.0, 10.0, -5.0, 0.3];
        let anchored = r.anchored_at(&a.into());
        let k = 50;
        let found = anchor_from(&r, k, anchored.at(k as usize).into());
        for i in 0..3 {
            assert!((found[i] - a[i]).abs() < 1e-9, "{found:?}");
        }
        let pts = path_points(&r, Some(found));
        let want = anchored.at(r.last_index);
        assert!((pts.last().unwrap()[0] - want[1]).abs() < 1e-9);
    }
}
