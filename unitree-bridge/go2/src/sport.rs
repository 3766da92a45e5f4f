//! The sport service's API as Unitree's `SportClient` calls it: API ids, the `Move` parameter,
//! request ids (monotonic nanoseconds, as the client makes them) and the request headers. The
//! bridge only ever builds `Move` and `StopMove`: it walks or stops, and never changes posture.

use crate::wire::{Request, RequestHeader, RequestIdentity, RequestLease, RequestPolicy};

/// `Damp` (posture: never sent by the bridge).
pub const API_DAMP: i64 = 1001;
/// `BalanceStand`.
pub const API_BALANCE_STAND: i64 = 1002;
/// `StopMove`: stop walking, stay standing.
pub const API_STOP_MOVE: i64 = 1003;
/// `StandUp` (posture: never sent by the bridge).
pub const API_STAND_UP: i64 = 1004;
/// `StandDown` (posture: never sent by the bridge).
pub const API_STAND_DOWN: i64 = 1005;
/// `RecoveryStand` (posture: never sent by the bridge).
pub const API_RECOVERY_STAND: i64 = 1006;
/// `Move`: walk at `{"x": vx, "y": vy, "z": vyaw}` (body frame, m/s and rad/s).
pub const API_MOVE: i64 = 1008;

/// `SportModeState_.mode` values (unitree_sdk2's sport mode documentation; not checked on a robot).
pub mod mode {
    /// Idle, default stand.
    pub const IDLE: u8 = 0;
    /// Balance stand.
    pub const BALANCE_STAND: u8 = 1;
    /// Pose (the body follows the sticks on the spot).
    pub const POSE: u8 = 2;
    /// Locomotion (walking).
    pub const LOCOMOTION: u8 = 3;
    /// Lying down.
    pub const LIE_DOWN: u8 = 5;
    /// Damping.
    pub const DAMPING: u8 = 7;
}

/// The Go1 mode with the same meaning, as `RobotState.mode` carries it for the whole stack (the
/// controller's safety net tracks only in the Go1's 0 idle, 1 stand, 2 walking): locomotion is the
/// Go1's walking (2), the pose mode its "not walking" 3; idle, stand, lie down (5) and damping (7)
/// have the same numbers on both.
pub fn go1_mode(go2_mode: u8) -> u8 {
    match go2_mode {
        mode::LOCOMOTION => 2,
        mode::POSE => 3,
        m => m,
    }
}

/// True when the robot can walk on `Move` in this mode (standing or already walking).
pub fn walk_capable(mode: u8) -> bool {
    matches!(mode, mode::IDLE | mode::BALANCE_STAND | mode::LOCOMOTION)
}

/// Request ids as Unitree's client makes them: monotonic nanoseconds, here made strictly
/// increasing so two requests in the same nanosecond still differ.
#[derive(Debug, Clone, Copy, Default)]
pub struct RequestIds {
    last: i64,
}

impl RequestIds {
    /// The id of a request made at monotonic time `now_ns`.
    pub fn next(&mut self, now_ns: u64) -> i64 {
        let id = (now_ns.min(i64::MAX as u64) as i64).max(self.last.saturating_add(1));
        self.last = id;
        id
    }
}

/// The `Move` parameter: `{"x": vx, "y": vy, "z": vyaw}`; non-finite values become 0.
pub fn move_parameter(vx: f64, vy: f64, vyaw: f64) -> String {
    let f = |v: f64| if v.is_finite() { v } else { 0.0 };
    serde_json::json!({"x": f(vx), "y": f(vy), "z": f(vyaw)}).to_string()
}

/// A request of `api_id` with id `id` and `parameter`; `noreply` as the client sends the call.
pub fn request(id: i64, api_id: i64, parameter: String, noreply: bool) -> Request {
    Request {
        header: RequestHeader {
            identity: RequestIdentity { id, api_id },
            lease: RequestLease { id: 0 },
            policy: RequestPolicy { priority: 0, noreply },
        },
        parameter,
        binary: Vec::new(),
    }
}

/// `Move` at `(vx, vy, vyaw)`, sent `noreply` (as the Python client sends it).
pub fn move_request(id: i64, vx: f64, vy: f64, vyaw: f64) -> Request {
    request(id, API_MOVE, move_parameter(vx, vy, vyaw), true)
}

/// `StopMove`, with a reply (its error code is logged and counted).
pub fn stop_move_request(id: i64) -> Request {
    request(id, API_STOP_MOVE, "{}".into(), false)
}

/// The parameter of a `Move` request: `(x, y, z)`, `None` when it is not that JSON object of
/// three finite numbers.
pub fn parse_move(parameter: &str) -> Option<[f64; 3]> {
    let v: serde_json::Value = serde_json::from_str(parameter).ok()?;
    let get = |k: &str| v.get(k)?.as_f64().filter(|x| x.is_finite());
    Some([get("x")?, get("y")?, get("z")?])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ids_are_monotonic_nanoseconds_and_strictly_increasing() {
        let mut ids = RequestIds::default();
        assert_eq!(ids.next(1_000), 1_000);
        assert_eq!(ids.next(1_000), 1_001);
        assert_eq!(ids.next(900), 1_002);
        assert_eq!(ids.next(5_000), 5_000);
    }

    #[test]
    fn move_is_noreply_with_the_velocity_json_and_stop_move_wants_a_reply() {
        let m = move_request(7, 0.5, -0.25, 1.0);
        assert_eq!(
            (m.header.identity.id, m.header.identity.api_id, m.header.policy.noreply),
            (7, 1008, true)
        );
        assert_eq!(parse_move(&m.parameter), Some([0.5, -0.25, 1.0]));
        let s = stop_move_request(8);
        assert_eq!(
            (s.header.identity.api_id, s.header.policy.noreply, s.parameter.as_str()),
            (1003, false, "{}")
        );
        assert_eq!(parse_move(&move_parameter(f64::NAN, f64::INFINITY, 0.1)), Some([0.0, 0.0, 0.1]));
    }

    #[test]
    fn go2_modes_read_as_the_go1_modes_of_the_same_meaning() {
        let go1: Vec<u8> = [0, 1, 2, 3, 5, 7].into_iter().map(go1_mode).collect();
        assert_eq!(go1, [0, 1, 3, 2, 5, 7]);
    }

    #[test]
    fn only_standing_and_walking_modes_walk() {
        assert!(walk_capable(mode::BALANCE_STAND) && walk_capable(mode::LOCOMOTION));
        assert!(!walk_capable(mode::DAMPING) && !walk_capable(mode::LIE_DOWN));
    }

    proptest! {
        #[test]
        fn parse_move_never_panics(s in ".{0,64}") {
            let _ = parse_move(&s);
        }
    }
}
