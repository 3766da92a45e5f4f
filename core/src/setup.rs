//! The controller-side sections of the stack's configuration file: `[controller]`, `[limits]`,
//! `[obqac]` (and the baselines' sections, in their modules), with their validation.

use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, ConfigFile, Validate, check_positive, check_range};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

use crate::control::obqac::SolverChoice;
use crate::control::obqac_braking::BrakingParams;
use crate::control::{Limits, ObqacGains, ObqacLaw};
use crate::path::{HeadingMode, PathConfig};

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's controller.
    #[default]
    Obqac,
    /// Nonlinear MPC.
    Nmpc,
    /// Nonlinear MPC with integral action.
    Inmpc,
    /// LTV LQR.
    Lqr,
    /// The paper's RL baseline (a trained DDPG actor).
    Rl,
    /// The whole-run optimum distilled into a network (`obqac train distil`).
    Distilled,
}

impl ControllerKind {
    /// Every kind, in the order the tools list them.
    pub const ALL: [Self; 6] = [Self::Obqac, Self::Nmpc, Self::Inmpc, Self::Lqr, Self::Rl, Self::Distilled];

    /// The kind of a config or command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// One line on what the kind is (for help texts).
    pub fn about(self) -> &'static str {
        match self {
            Self::Obqac => "The paper's controller",
            Self::Nmpc => "Nonlinear MPC",
            Self::Inmpc => "Nonlinear MPC with integral action",
            Self::Lqr => "LTV LQR",
            Self::Rl => "The paper's RL baseline (DDPG policy of [rl] policy)",
            Self::Distilled => "The whole-run optimum distilled into a network ([distilled] policy)",
        }
    }

    /// Config and command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Obqac => "obqac",
            Self::Nmpc => "nmpc",
            Self::Inmpc => "inmpc",
            Self::Lqr => "lqr",
            Self::Rl => "rl",
            Self::Distilled => "distilled",
        }
    }
}

/// Where the daemon's pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// x, y from the GPS antenna corrected by the lever arm; theta from the IMU.
    #[default]
    GnssImu,
    /// The Go1's own odometry and IMU from `RobotState` (indoors, no GPS).
    Odometry,
}

/// Where the daemon's z comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZSource {
    /// The robot's reported body height.
    #[default]
    Robot,
    /// `controller.z_constant_m`.
    Constant,
}

/// `[controller]`: which controller, at which period, and how the daemon runs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Controller kind.
    pub kind: ControllerKind,
    /// Sampling period `Ts`, s. Restart-only.
    pub period_s: f64,
    /// CPU core the loop thread is pinned to (none: not pinned). Restart-only.
    pub core: Option<usize>,
    /// SCHED_FIFO priority of the loop thread, 1..=99 (0: stay SCHED_OTHER). Restart-only.
    pub priority: i32,
    /// `mlockall` the process (no page faults in the loop). Restart-only.
    pub lock_memory: bool,
    /// CPU latency request held while the daemon runs (`/dev/cpu_dma_latency`), us; -1 leaves
    /// the idle governor alone. Best effort. Restart-only.
    pub cpu_latency_us: i32,
    /// Compute budget per cycle, s (default `period_s / 2`).
    pub budget_s: Option<f64>,
    /// A cycle waking up later than this publishes hold, s.
    pub max_lateness_s: f64,
    /// Consecutive deadline misses that latch a fault.
    pub overrun_burst: u32,
    /// Pose source.
    pub pose_source: PoseSource,
    /// Freshness limit of the GNSS fix, s.
    pub gnss_max_age_s: f64,
    /// Freshness limit of the IMU sample, s.
    pub imu_max_age_s: f64,
    /// Freshness limit of the robot state, s.
    pub robot_max_age_s: f64,
    /// Require a fresh robot state with a live link also with `pose_source = "gnss_imu"`.
    pub require_robot_state: bool,
    /// Lowest accepted GGA quality, ranked 0 none < 1 GPS < 2 DGPS < 5 RTK float < 4 RTK fixed.
    pub min_gnss_quality: u8,
    /// Source of z.
    pub z_source: ZSource,
    /// z for `z_source = "constant"` (and when the robot state has none), m.
    pub z_constant_m: f64,
    /// Inputs must be healthy this long before a resume (or an auto resume), s.
    pub healthy_before_resume_s: f64,
    /// Leave a hold by itself once the inputs are healthy long enough (never after an operator pause).
    pub auto_resume: bool,
    /// A command is valid this long after it was computed, s (default `2 * period_s`).
    pub command_valid_for_s: Option<f64>,
    /// A gap between two cycles longer than this (the loop was stopped, swapped out or frozen)
    /// latches a `stall` hold that only an operator resume leaves, s (default: the longest
    /// freshness limit of the inputs the pose uses).
    pub max_stall_s: Option<f64>,
    /// Debug: busy-wait this long inside every controller step (overrun injection), s.
    pub debug_extra_compute_s: f64,
    /// Once on the path, a position error above this holds (`off_path`), m; 0: off.
    pub max_path_error_m: f64,
    /// A state of charge below this holds (`battery_low`), percent.
    pub min_battery_soc: u8,
    /// A state of charge below this is a warning, percent.
    pub warn_battery_soc: u8,
    /// Roll or pitch beyond this holds (`tilt`), rad.
    pub max_tilt_rad: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Obqac,
            period_s: 0.05,
            core: None,
            priority: 80,
            lock_memory: true,
            cpu_latency_us: 0,
            budget_s: None,
            max_lateness_s: 0.01,
            overrun_burst: 3,
            pose_source: PoseSource::GnssImu,
            gnss_max_age_s: 0.3,
            imu_max_age_s: 0.1,
            robot_max_age_s: 0.2,
            require_robot_state: true,
            min_gnss_quality: 4,
            z_source: ZSource::Robot,
            z_constant_m: 0.29,
            healthy_before_resume_s: 0.5,
            auto_resume: false,
            command_valid_for_s: None,
            max_stall_s: None,
            debug_extra_compute_s: 0.0,
            max_path_error_m: 1.0,
            min_battery_soc: 15,
            warn_battery_soc: 25,
            max_tilt_rad: 0.6,
        }
    }
}

impl ControllerConfig {
    /// The compute budget, s.
    pub fn budget(&self) -> f64 {
        self.budget_s.unwrap_or(self.period_s / 2.0)
    }

    /// How long a command stays valid, s.
    pub fn command_valid_for(&self) -> f64 {
        self.command_valid_for_s.unwrap_or(2.0 * self.period_s)
    }

    /// The longest freshness limit of the inputs the pose uses, s: a loop that stalled longer
    /// than this would have judged one of them stale, had it been awake.
    pub fn input_freshness_limit(&self) -> f64 {
        match self.pose_source {
            PoseSource::Odometry => self.robot_max_age_s,
            PoseSource::GnssImu => {
                let robot = if self.require_robot_state { self.robot_max_age_s } else { 0.0 };
                self.gnss_max_age_s.max(self.imu_max_age_s).max(robot)
            }
        }
    }

    /// The stall limit, s.
    pub fn max_stall(&self) -> f64 {
        self.max_stall_s.unwrap_or_else(|| self.input_freshness_limit())
    }
}

impl Validate for ControllerConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        CONTROLLER_KEYS.number("period_s", self.period_s)?;
        if let Some(core) = self.core {
            CONTROLLER_KEYS.integer("core", core as i64)?;
        }
        CONTROLLER_KEYS.integer("priority", self.priority as i64)?;
        CONTROLLER_KEYS.integer("cpu_latency_us", self.cpu_latency_us as i64)?;
        if let Some(b) = self.budget_s {
            check_positive("controller.budget_s", b, self.period_s)?;
        }
        check_range("controller.max_lateness_s", self.max_lateness_s, 0.0, self.period_s)?;
        CONTROLLER_KEYS.integer("overrun_burst", self.overrun_burst as i64)?;
        CONTROLLER_KEYS.number("gnss_max_age_s", self.gnss_max_age_s)?;
        CONTROLLER_KEYS.number("imu_max_age_s", self.imu_max_age_s)?;
        CONTROLLER_KEYS.number("robot_max_age_s", self.robot_max_age_s)?;
        if ![1, 2, 3, 4, 5].contains(&self.min_gnss_quality) {
            return Err(CONTROLLER_KEYS.broken("min_gnss_quality", self.min_gnss_quality));
        }
        CONTROLLER_KEYS.number("z_constant_m", self.z_constant_m)?;
        CONTROLLER_KEYS.number("healthy_before_resume_s", self.healthy_before_resume_s)?;
        if let Some(v) = self.command_valid_for_s {
            CONTROLLER_KEYS.number("command_valid_for_s", v)?;
        }
        if let Some(v) = self.max_stall_s {
            check_range("controller.max_stall_s", v, self.max_lateness_s, 10.0)?;
        }
        CONTROLLER_KEYS.number("debug_extra_compute_s", self.debug_extra_compute_s)?;
        CONTROLLER_KEYS.number("max_path_error_m", self.max_path_error_m)?;
        CONTROLLER_KEYS.integer("min_battery_soc", self.min_battery_soc as i64)?;
        if self.warn_battery_soc < self.min_battery_soc || self.warn_battery_soc > 100 {
            return Err(CONTROLLER_KEYS.broken("warn_battery_soc", self.warn_battery_soc));
        }
        CONTROLLER_KEYS.number("max_tilt_rad", self.max_tilt_rad)?;
        Ok(())
    }
}

/// `[limits]`: the velocity box and the acceleration limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// `|omega_z|, |v_x|, |v_y|, |v_z|` maxima (rad/s, m/s).
    pub velocity_max: [f64; 4],
    /// Acceleration maxima (rad/s^2, m/s^2).
    pub accel_max: [f64; 4],
}

impl Default for LimitsConfig {
    fn default() -> Self {
        let l = Limits::default();
        Self { velocity_max: l.velocity_max, accel_max: l.accel_max }
    }
}

impl Validate for LimitsConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        const AXES: [&str; 4] = ["omega_z", "v_x", "v_y", "v_z"];
        LIMITS_KEYS.numbers("velocity_max", &self.velocity_max, Some(&AXES))?;
        LIMITS_KEYS.numbers("accel_max", &self.accel_max, Some(&AXES))
    }
}

impl LimitsConfig {
    /// The limits as the controllers use them.
    pub fn limits(&self) -> Limits {
        Limits { velocity_max: self.velocity_max, accel_max: self.accel_max }
    }
}

/// `[obqac]`: gains of the OBQAC law. Defaults are the authors'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObqacConfig {
    /// Error gain `k`, in [0, 1): `delta_e = 1 - k` of the error is corrected per step.
    pub k: f64,
    /// First integrator gain.
    pub k1: f64,
    /// Second integrator gain.
    pub k2: f64,
    /// First integrator forgetting factor, in [0, 1].
    pub l1: f64,
    /// Second integrator forgetting factor, in [0, 1].
    pub l2: f64,
    /// Diagonal of the QP weight `W` (ignored when `w` is given).
    pub w_diag: [f64; 4],
    /// Full 4x4 QP weight, row-major; must be symmetric positive definite.
    pub w: Option<[[f64; 4]; 4]>,
    /// QP solver: "auto" (closed form for diagonal W), "clamp" or "clarabel".
    pub solver: SolverChoice,
    /// Correction law: "authors" or "braking".
    pub law: ObqacLaw,
    /// Braking law: linear position gain near the path, 1/s.
    pub brake_gain_pos: f64,
    /// Braking law: linear heading gain near the path, 1/s.
    pub brake_gain_heading: f64,
    /// Braking law: fraction of the acceleration limits its braking curves assume.
    pub brake_accel_fraction: f64,
    /// Braking law: preview steps scanned for the intercept.
    pub intercept_steps: usize,
    /// Braking law: fraction of the velocity limits the intercept assumes.
    pub intercept_speed_fraction: f64,
    /// Braking law: position error (m) within which it brakes; the authors' law beyond twice it.
    pub brake_near_m: f64,
}

impl Default for ObqacConfig {
    fn default() -> Self {
        let g = ObqacGains::default();
        Self {
            k: g.k,
            k1: g.k1,
            k2: g.k2,
            l1: g.l1,
            l2: g.l2,
            w_diag: [1.0; 4],
            w: None,
            solver: SolverChoice::Auto,
            law: g.law,
            brake_gain_pos: g.braking.gain_pos,
            brake_gain_heading: g.braking.gain_heading,
            brake_accel_fraction: g.braking.accel_fraction,
            intercept_steps: g.braking.intercept_steps,
            intercept_speed_fraction: g.braking.intercept_speed_fraction,
            brake_near_m: g.braking.near_m,
        }
    }
}

impl ObqacConfig {
    /// The weight matrix this section describes.
    pub fn weight(&self) -> Matrix4<f64> {
        match self.w {
            Some(rows) => Matrix4::from_fn(|i, j| rows[i][j]),
            None => Matrix4::from_diagonal(&self.w_diag.into()),
        }
    }

    /// The gains.
    pub fn gains(&self) -> ObqacGains {
        ObqacGains {
            k: self.k,
            k1: self.k1,
            k2: self.k2,
            l1: self.l1,
            l2: self.l2,
            w: self.weight(),
            solver: self.solver,
            law: self.law,
            braking: BrakingParams {
                gain_pos: self.brake_gain_pos,
                gain_heading: self.brake_gain_heading,
                accel_fraction: self.brake_accel_fraction,
                intercept_steps: self.intercept_steps,
                intercept_speed_fraction: self.intercept_speed_fraction,
                near_m: self.brake_near_m,
            },
        }
    }
}

impl Validate for ObqacConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        OBQAC_KEYS.number("k", self.k)?;
        OBQAC_KEYS.number("k1", self.k1)?;
        OBQAC_KEYS.number("k2", self.k2)?;
        OBQAC_KEYS.number("l1", self.l1)?;
        OBQAC_KEYS.number("l2", self.l2)?;
        OBQAC_KEYS.numbers("w_diag", &self.w_diag, None)?;
        OBQAC_KEYS.number("brake_gain_pos", self.brake_gain_pos)?;
        OBQAC_KEYS.number("brake_gain_heading", self.brake_gain_heading)?;
        OBQAC_KEYS.number("brake_accel_fraction", self.brake_accel_fraction)?;
        OBQAC_KEYS.integer("intercept_steps", self.intercept_steps as i64)?;
        OBQAC_KEYS.number("intercept_speed_fraction", self.intercept_speed_fraction)?;
        OBQAC_KEYS.number("brake_near_m", self.brake_near_m)?;
        let w = self.weight();
        if let Err(e) = crate::control::qp::check_spd(&w) {
            let shown = format!("{:?}", self.w.unwrap_or_default());
            return Err(ConfigError::invalid(
                "obqac.w",
                shown,
                format!("must be symmetric positive definite: {e}"),
            ));
        }
        if self.solver == SolverChoice::Clamp && !crate::control::qp::is_diagonal(&w) {
            return Err(ConfigError::invalid(
                "obqac.solver",
                "\"clamp\"",
                "the closed form needs a diagonal W; use \"auto\" or \"clarabel\"",
            ));
        }
        Ok(())
    }
}

/// Cross-section check: the reference must be slower than the robot may go, or the robot can
/// never catch up (the paper's assumption `|V| < |𝒱|`).
pub fn check_speed_feasible(path: &PathConfig, limits: &LimitsConfig) -> Result<(), ConfigError> {
    let vmax = match path.heading {
        HeadingMode::Tangent => limits.velocity_max[1],
        _ => limits.velocity_max[1].min(limits.velocity_max[2]),
    };
    if path.speed_mps < vmax {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            "path.speed_mps",
            path.speed_mps,
            format!(
                "must be below the velocity limit {vmax} m/s (limits.velocity_max) so the robot can catch up"
            ),
        ))
    }
}

/// The controller-side sections of one configuration, validated together.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSetup {
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[path]`.
    pub path: PathConfig,
    /// `[limits]`.
    pub limits: LimitsConfig,
    /// `[obqac]`.
    pub obqac: ObqacConfig,
}

impl ControlSetup {
    /// Reads and validates the sections from a configuration file.
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let setup = Self {
            controller: file.section("controller")?,
            path: PathConfig::from_file(file)?,
            limits: file.section("limits")?,
            obqac: file.section("obqac")?,
        };
        check_speed_feasible(&setup.path, &setup.limits)?;
        Ok(setup)
    }
}

/// The declared keys of `[controller]`.
pub const CONTROLLER_KEYS: Keys = Keys {
    section: "controller",
    keys: &[
        key(
            "kind",
            Some("\"obqac\""),
            Allowed::OneOf(&["obqac", "nmpc", "inmpc", "lqr", "rl", "distilled"]),
            Apply::Reload,
            "Controller kind: \"obqac\" (the paper's controller), \"nmpc\" (nonlinear MPC), \"inmpc\" (nonlinear MPC with integral action), \"lqr\" (LTV LQR), \"rl\" (the paper's RL baseline, [rl] policy) or \"distilled\" (the whole-run optimum distilled into a network, [distilled] policy)",
        ),
        key("period_s", Some("0.05"), Allowed::closed(0.001, 1.0), Apply::Restart, "Sampling period Ts, s"),
        key(
            "core",
            None,
            Allowed::int(0, 1023),
            Apply::Restart,
            "CPU core the loop thread is pinned to (absent: not pinned)",
        ),
        key(
            "priority",
            Some("80"),
            Allowed::int(0, 99),
            Apply::Restart,
            "SCHED_FIFO priority of the loop thread",
        ),
        key("lock_memory", Some("true"), Allowed::Bool, Apply::Restart, "mlockall the process"),
        key(
            "cpu_latency_us",
            Some("0"),
            Allowed::int(-1, 100_000),
            Apply::Restart,
            "CPU latency bound held for the process's life (PM QoS /dev/cpu_dma_latency): no core enters an idle state with a longer exit latency, us (-1: leave the idle governor alone; 0: no deep idle)",
        ),
        key(
            "budget_s",
            None,
            Allowed::Rule("a finite number in (0, period_s]"),
            Apply::Reload,
            "Compute budget per cycle, s (absent: period_s / 2)",
        ),
        key(
            "max_lateness_s",
            Some("0.01"),
            Allowed::Rule("a finite number in [0, period_s]"),
            Apply::Reload,
            "A cycle waking up later than this publishes hold, s",
        ),
        key(
            "overrun_burst",
            Some("3"),
            Allowed::int(1, 1000),
            Apply::Reload,
            "Consecutive deadline misses that latch a fault",
        ),
        key(
            "pose_source",
            Some("\"gnss_imu\""),
            Allowed::OneOf(&["gnss_imu", "odometry"]),
            Apply::Reload,
            "Pose source: \"gnss_imu\" (x, y from the GPS antenna corrected by the lever arm, theta from the IMU) or \"odometry\" (the Go1's own odometry and IMU from RobotState; indoors, no GPS)",
        ),
        key(
            "gnss_max_age_s",
            Some("0.3"),
            Allowed::positive(10.0),
            Apply::Reload,
            "Freshness limit of the GNSS fix, s",
        ),
        key(
            "imu_max_age_s",
            Some("0.1"),
            Allowed::positive(10.0),
            Apply::Reload,
            "Freshness limit of the IMU sample, s",
        ),
        key(
            "robot_max_age_s",
            Some("0.2"),
            Allowed::positive(10.0),
            Apply::Reload,
            "Freshness limit of the robot state, s",
        ),
        key(
            "require_robot_state",
            Some("true"),
            Allowed::Bool,
            Apply::Reload,
            "Require a fresh robot state with a live link also with pose_source = \"gnss_imu\"",
        ),
        key(
            "min_gnss_quality",
            Some("4"),
            Allowed::Rule(
                "must be a GGA quality code 1 (GPS), 2 (DGPS), 3 (PPS), 5 (RTK float) or 4 (RTK fixed)",
            ),
            Apply::Reload,
            "Lowest accepted GGA quality: 1 (GPS), 2 (DGPS), 3 (PPS), 5 (RTK float) or 4 (RTK fixed), ranked none < GPS < DGPS < RTK float < RTK fixed",
        ),
        key(
            "z_source",
            Some("\"robot\""),
            Allowed::OneOf(&["robot", "constant"]),
            Apply::Reload,
            "Source of z: \"robot\" (the robot's reported body height) or \"constant\" (z_constant_m)",
        ),
        key(
            "z_constant_m",
            Some("0.29"),
            Allowed::closed(0.0, 1.0),
            Apply::Reload,
            "z for z_source = \"constant\" (and when the robot state has none), m",
        ),
        key(
            "healthy_before_resume_s",
            Some("0.5"),
            Allowed::closed(0.0, 60.0),
            Apply::Reload,
            "Inputs must be healthy this long before a resume (or an auto resume), s",
        ),
        key(
            "auto_resume",
            Some("false"),
            Allowed::Bool,
            Apply::Reload,
            "Leave a hold by itself once the inputs are healthy long enough (never after an operator pause)",
        ),
        key(
            "command_valid_for_s",
            None,
            Allowed::positive(1.0),
            Apply::Reload,
            "A command is valid this long after it was computed, s (absent: 2 * period_s)",
        ),
        key(
            "max_stall_s",
            None,
            Allowed::Rule("a finite number in [max_lateness_s, 10]"),
            Apply::Reload,
            "A gap between two cycles longer than one period plus this (the loop was stopped, swapped out or frozen) latches a \"stall\" hold that only `obqac ctl resume` leaves, s (absent: the longest freshness limit of the inputs the pose uses)",
        ),
        key(
            "debug_extra_compute_s",
            Some("0.0"),
            Allowed::closed(0.0, 1.0),
            Apply::Reload,
            "Debug: busy-wait this long inside every controller step (overrun injection), s",
        ),
        key(
            "max_path_error_m",
            Some("1.0"),
            Allowed::closed(0.0, 100.0),
            Apply::Reload,
            "Once the robot has reached the path, a position error above this holds with cause \"off_path\" until `obqac ctl resume` (before: the start distance plus this), m; 0: off",
        ),
        key(
            "min_battery_soc",
            Some("15"),
            Allowed::int(0, 100),
            Apply::Reload,
            "A robot state of charge below this holds with cause \"battery_low\"; resume is refused while below, percent (0 or 255 reported: the check is off, with a warning)",
        ),
        key(
            "warn_battery_soc",
            Some("25"),
            Allowed::Rule("an integer in [min_battery_soc, 100]"),
            Apply::Reload,
            "A robot state of charge below this is a warning (logged once, shown in the status), percent",
        ),
        key(
            "max_tilt_rad",
            Some("0.6"),
            Allowed::positive(1.6),
            Apply::Reload,
            "Roll or pitch beyond this (the robot's IMU, and the VN-200 with pose_source = \"gnss_imu\") holds with cause \"tilt\", rad",
        ),
    ],
};

/// The declared keys of `[limits]`.
pub const LIMITS_KEYS: Keys = Keys {
    section: "limits",
    keys: &[
        key(
            "velocity_max",
            Some("[1.5707963267948966, 0.5, 0.5, 0.5]"),
            Allowed::positive(10.0),
            Apply::Reload,
            "|omega_z|, |v_x|, |v_y|, |v_z| maxima (rad/s, m/s, m/s, m/s)",
        ),
        key(
            "accel_max",
            Some("[1.5707963267948966, 0.25, 0.25, 0.25]"),
            Allowed::positive(100.0),
            Apply::Reload,
            "Acceleration maxima (rad/s^2, m/s^2, m/s^2, m/s^2)",
        ),
    ],
};

/// The declared keys of `[obqac]`.
pub const OBQAC_KEYS: Keys = Keys {
    section: "obqac",
    keys: &[
        key(
            "k",
            Some("0.9802"),
            Allowed::closed(0.0, 0.999999),
            Apply::Reload,
            "Gains of the OBQAC law; the defaults are the authors'. Error gain k",
        ),
        key("k1", Some("0.01"), Allowed::closed(0.0, 100.0), Apply::Reload, "First integrator gain"),
        key("k2", Some("0.01"), Allowed::closed(0.0, 100.0), Apply::Reload, "Second integrator gain"),
        key(
            "l1",
            Some("0.47"),
            Allowed::closed(0.0, 1.0),
            Apply::Reload,
            "First integrator forgetting factor",
        ),
        key(
            "l2",
            Some("0.53"),
            Allowed::closed(0.0, 1.0),
            Apply::Reload,
            "Second integrator forgetting factor",
        ),
        key(
            "w_diag",
            Some("[1.0, 1.0, 1.0, 1.0]"),
            Allowed::positive(1e6),
            Apply::Reload,
            "Diagonal of the QP weight W",
        ),
        key(
            "w",
            None,
            Allowed::Rule("a symmetric positive definite 4x4 matrix"),
            Apply::Reload,
            "Full 4x4 QP weight, row-major (absent: diag(w_diag))",
        ),
        key(
            "solver",
            Some("\"auto\""),
            Allowed::OneOf(&["auto", "clamp", "clarabel"]),
            Apply::Reload,
            "QP solver: \"auto\" (closed form for diagonal W, Clarabel otherwise), \"clamp\" (closed form; only for a diagonal W) or \"clarabel\"",
        ),
        key(
            "law",
            Some("\"authors\""),
            Allowed::OneOf(&["authors", "braking"]),
            Apply::Reload,
            "Correction law: \"authors\" (the linear (1 - k) e of the paper's code) or \"braking\" (square-root braking curve and intercept; the brake_* and intercept_* keys)",
        ),
        key(
            "brake_gain_pos",
            Some("1.5"),
            Allowed::positive(100.0),
            Apply::Reload,
            "Braking law: linear position gain near the path, 1/s",
        ),
        key(
            "brake_gain_heading",
            Some("0.5"),
            Allowed::positive(100.0),
            Apply::Reload,
            "Braking law: linear heading gain near the path, 1/s",
        ),
        key(
            "brake_accel_fraction",
            Some("0.6"),
            Allowed::positive(1.0),
            Apply::Reload,
            "Braking law: fraction of limits.accel_max its braking curves assume",
        ),
        key(
            "intercept_steps",
            Some("0"),
            Allowed::int(0, 200),
            Apply::Reload,
            "Braking law: preview steps scanned for the intercept (0: chase P_k)",
        ),
        key(
            "intercept_speed_fraction",
            Some("0.9"),
            Allowed::positive(1.0),
            Apply::Reload,
            "Braking law: fraction of limits.velocity_max the intercept assumes the robot reaches",
        ),
        key(
            "brake_near_m",
            Some("0.5"),
            Allowed::positive(1000.0),
            Apply::Reload,
            "Braking law: position error (m) within which it brakes; beyond twice it the authors' correction, blended between (1000: braking everywhere)",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ControlSetup, ConfigError> {
        ControlSetup::from_file(&ConfigFile::parse(text, "t.toml").unwrap())
    }

    #[test]
    fn defaults_are_the_authors() {
        let s = parse("").unwrap();
        assert_eq!(s.obqac.k, 0.9802);
        assert_eq!(s.obqac.weight(), Matrix4::identity());
        assert_eq!(s.controller.period_s, 0.05);
    }

    #[test]
    fn errors_name_the_key_and_range() {
        let e = parse("[controller]\nperiod_s = 0.0\n").unwrap_err().to_string();
        assert_eq!(e, "controller.period_s = 0: must be a finite number in [0.001, 1]");
        let e = parse("[limits]\nvelocity_max = [1.0, -0.5, 0.5, 0.5]\n").unwrap_err().to_string();
        assert!(e.starts_with("limits.velocity_max[1] (v_x) = -0.5"), "{e}");
        let e = parse("[path]\nspeed_mps = 0.6\n").unwrap_err().to_string();
        assert!(e.starts_with("path.speed_mps = 0.6: must be below"), "{e}");
        let e = parse("[obqac]\nk = nan\n").unwrap_err().to_string();
        assert!(e.starts_with("obqac.k = NaN"), "{e}");
    }

    #[test]
    fn non_spd_weight_is_rejected() {
        let e = parse("[obqac]\nw = [[1,2,0,0],[2,1,0,0],[0,0,1,0],[0,0,0,1]]\n").unwrap_err().to_string();
        assert!(e.starts_with("obqac.w = ") && e.contains("positive definite"), "{e}");
        let e = parse("[obqac]\nw = [[1,0.5,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n").unwrap_err().to_string();
        assert!(e.contains("not symmetric"), "{e}");
        let e = parse("[obqac]\nsolver = \"clamp\"\nw = [[2,0.5,0,0],[0.5,1,0,0],[0,0,1,0],[0,0,0,1]]\n")
            .unwrap_err();
        assert!(e.to_string().starts_with("obqac.solver"), "{e}");
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let e = parse("[obqac]\nkk = 1.0\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `kk`"), "{e}");
    }
}
