//! The declared keys of `[go2]` and `[fake_go2]` (see [`obqac_ipc::config::schema`]).

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};

use crate::config::GO2_LIMITS;

/// The declared keys of `[go2]`.
pub const GO2_KEYS: Keys = Keys {
    section: "go2",
    keys: &[
        key(
            "domain_id",
            Some("0"),
            Allowed::int(0, 232),
            Apply::Start,
            "obqac-go2-bridge: the Go2 EDU over DDS (unitree_sdk2); DDS domain id (the robot uses 0)",
        ),
        key(
            "network_interface",
            Some("\"eth0\""),
            Allowed::Rule(
                "an interface name of 1..15 characters (letters, digits, . _ -) with an IPv4 address",
            ),
            Apply::Start,
            "The network interface facing the robot; DDS traffic stays on it (\"lo\" in tests)",
        ),
        key(
            "move_rate_hz",
            Some("50.0"),
            Allowed::closed(10.0, 200.0),
            Apply::Start,
            "Move requests per second while the command is fresh (and zero Move otherwise), Hz",
        ),
        key(
            "command_timeout_s",
            Some("0.1"),
            Allowed::positive(1.0),
            Apply::Start,
            "A command older than this (by its t_computed_ns) is stale, s",
        ),
        key(
            "max_forward_mps",
            Some("1.5"),
            Allowed::closed(0.0, GO2_LIMITS.forward),
            Apply::Start,
            "Forward speed limit, m/s",
        ),
        key(
            "max_backward_mps",
            Some("1.0"),
            Allowed::closed(0.0, GO2_LIMITS.backward),
            Apply::Start,
            "Backward speed limit (magnitude), m/s",
        ),
        key(
            "max_lateral_mps",
            Some("0.6"),
            Allowed::closed(0.0, GO2_LIMITS.lateral),
            Apply::Start,
            "Lateral speed limit, m/s",
        ),
        key(
            "max_yaw_rate_rps",
            Some("2.0"),
            Allowed::closed(0.0, GO2_LIMITS.yaw),
            Apply::Start,
            "Yaw rate limit, rad/s",
        ),
        key(
            "link_loss_timeout_s",
            Some("0.5"),
            Allowed::positive(10.0),
            Apply::Start,
            "No rt/sportmodestate for this long flags link loss in RobotState, s",
        ),
        key(
            "shutdown_zero_s",
            Some("0.1"),
            Allowed::closed(0.05, 5.0),
            Apply::Start,
            "On SIGTERM/SIGINT, StopMove and then zero Move this long before exiting, s",
        ),
        key(
            "core",
            None,
            Allowed::int(0, 1023),
            Apply::Start,
            "CPU core the Go2 bridge's loop is pinned to (absent: not pinned)",
        ),
        key(
            "priority",
            None,
            Allowed::int(0, 99),
            Apply::Start,
            "SCHED_FIFO priority of the Go2 bridge's loop (absent: 0, stay SCHED_OTHER)",
        ),
        key("lock_memory", Some("false"), Allowed::Bool, Apply::Start, "mlockall the process"),
    ],
};

/// The declared keys of `[fake_go2]`.
pub const FAKE_GO2_KEYS: Keys = Keys {
    section: "fake_go2",
    keys: &[
        key(
            "velocity_tau_s",
            Some("0.1"),
            Allowed::closed(0.0, 5.0),
            Apply::Start,
            "obqac-fake-go2, the simulated Go2 on [go2]'s domain and interface (demo and tests only); first-order lag of the body velocity and height, s",
        ),
        key(
            "initial_pose",
            Some("[0.0, 0.0, 0.0, 0.32]"),
            Allowed::closed(-1e6, 1e6),
            Apply::Start,
            "Initial true pose [theta, x, y, z], world ENU (z = body height, m)",
        ),
        key(
            "default_body_height_m",
            Some("0.32"),
            Allowed::closed(0.15, 0.45),
            Apply::Start,
            "Standing body height, m",
        ),
        key(
            "physics_rate_hz",
            Some("500.0"),
            Allowed::closed(100.0, 5000.0),
            Apply::Start,
            "Physics steps per second (GroundTruth is published every step)",
        ),
        key(
            "sport_state_rate_hz",
            Some("100.0"),
            Allowed::Rule("a finite number in [1, physics_rate_hz]"),
            Apply::Start,
            "rt/sportmodestate samples per second",
        ),
        key(
            "low_state_rate_hz",
            Some("20.0"),
            Allowed::Rule("a finite number in [1, physics_rate_hz]"),
            Apply::Start,
            "rt/lowstate and rt/wirelesscontroller samples per second",
        ),
        key(
            "on_command_loss",
            Some("\"stop\""),
            Allowed::OneOf(&["stop", "keep_last"]),
            Apply::Start,
            "When Move requests stop: \"stop\" (after command_loss_timeout_s, stand) or \"keep_last\" (keep walking at the last Move forever: the unsafe case)",
        ),
        key(
            "command_loss_timeout_s",
            Some("0.5"),
            Allowed::positive(60.0),
            Apply::Start,
            "After this long without a Move, \"stop\" applies, s",
        ),
        key(
            "initial_soc_pct",
            Some("90.0"),
            Allowed::closed(0.0, 100.0),
            Apply::Start,
            "Battery state of charge at start, percent",
        ),
        key(
            "battery_low_windows",
            Some("[]"),
            Allowed::Rule("[[t_start, t_end], ...], t_start in [0, 1e6], t_end after t_start"),
            Apply::Start,
            "[[t_start, t_end], ...] s after start: the state of charge reads battery_low_soc",
        ),
        key(
            "battery_low_soc",
            Some("10"),
            Allowed::int(0, 100),
            Apply::Start,
            "The state of charge of battery_low_windows, percent",
        ),
        key(
            "mode_windows",
            Some("[]"),
            Allowed::Rule("[[t_start, t_end], ...], t_start in [0, 1e6], t_end after t_start"),
            Apply::Start,
            "[[t_start, t_end], ...] s after start: the reported mode is fault_mode and Move is refused",
        ),
        key(
            "fault_mode",
            Some("7"),
            Allowed::int(0, 255),
            Apply::Start,
            "The mode of mode_windows (5: lie down, 7: damping)",
        ),
    ],
};
