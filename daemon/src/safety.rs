//! The field safety net: five hold causes decided in the loop from the newest inputs, the pose
//! and the reference of this cycle (`geofence`, `off_path`, `gnss_jump`, `battery_low`, `tilt`,
//! `robot_mode`). Pure and allocation-free: the fence is indexed when the configuration is
//! prepared; the watch keeps only a few numbers from cycle to cycle.
//!
//! Each check reports two bit sets: `trip` (latch this cause now, if tracking) and `standing`
//! (the fault still stands: a resume, or a start, is refused while it does).

use obqac_core::analysis::metrics::{REACH_HEADING_RAD, REACH_POS_M};
use obqac_core::geo::Fence;
use obqac_ipc::{ControllerStatus as C, GnssFix, ImuSample, RobotState};

/// Every safety-net cause.
pub const SAFETY_CAUSES: u32 = C::HOLD_GEOFENCE
    | C::HOLD_OFF_PATH
    | C::HOLD_GNSS_JUMP
    | C::HOLD_BATTERY_LOW
    | C::HOLD_TILT
    | C::HOLD_ROBOT_MODE;

/// The robot modes in which it may track (HighState `mode`): 0 idle stand, 1 force stand, 2
/// velocity walking. Anything else (stand down, damping, recovery, ...) is `robot_mode`.
pub const WALKING_MODES: [u8; 3] = [0, 1, 2];

/// The safety settings in loop units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// `controller.max_path_error_m` (0: off).
    pub max_path_error_m: f64,
    /// `controller.min_battery_soc`, percent.
    pub min_battery_soc: u8,
    /// `controller.warn_battery_soc`, percent.
    pub warn_battery_soc: u8,
    /// `controller.max_tilt_rad`.
    pub max_tilt_rad: f64,
    /// `gps.max_jump_m` (0: off).
    pub max_jump_m: f64,
    /// `gps.jump_settle_s`, ns.
    pub jump_settle_ns: u64,
    /// The VN-200's roll and pitch count too (it is the heading source).
    pub imu_tilt: bool,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            max_path_error_m: 1.0,
            min_battery_soc: 15,
            warn_battery_soc: 25,
            max_tilt_rad: 0.6,
            max_jump_m: 0.3,
            jump_settle_ns: 2_000_000_000,
            imu_tilt: true,
        }
    }
}

/// Status warning bits (`ControllerStatus::warnings`).
pub mod warn {
    /// The state of charge is below `controller.warn_battery_soc`.
    pub const BATTERY: u8 = 1 << 0;
    /// The battery check is off: no robot state, or it reports no state of charge (0 or 255).
    pub const BATTERY_UNKNOWN: u8 = 1 << 1;
}

/// Something worth one log line and one recorded event (made in the loop, logged off it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SafetyEvent {
    /// A GNSS fix jumped: its distance to the predicted position, m, and the fix qualities
    /// before and after.
    GnssJump {
        /// Distance to the prediction, m.
        jump_m: f64,
        /// GGA quality of the previous fix.
        quality_before: u8,
        /// GGA quality of the jumping fix.
        quality_after: u8,
    },
    /// The fixes have been consistent for `gps.jump_settle_s`.
    GnssSettled,
    /// The state of charge fell below `controller.warn_battery_soc` (once).
    BatteryWarn {
        /// Percent.
        soc: u8,
    },
    /// The battery check is off (once): no robot state, or it reports 0 or 255.
    BatteryUnknown {
        /// The reported value (0 when there is no robot state).
        soc: u8,
    },
}

/// What the inputs of one cycle tell the watch.
#[derive(Debug, Clone, Copy)]
pub struct SafetyInputs<'a> {
    /// Now, ns.
    pub now_ns: u64,
    /// The pose `(theta, x, y, z)` (NaN when unknown).
    pub q: [f64; 4],
    /// The loop is tracking.
    pub tracking: bool,
    /// The newest robot state, when fresh with a live link.
    pub robot: Option<&'a RobotState>,
    /// The newest IMU sample, when fresh.
    pub imu: Option<&'a ImuSample>,
    /// The newest GNSS fix.
    pub gnss: Option<&'a GnssFix>,
    /// The previous cycle's command (body frame), for the GNSS prediction without a robot state.
    pub u_prev: [f64; 4],
}

/// The checks' verdict of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyVerdict {
    /// Causes to latch now (only while tracking).
    pub trip: u32,
    /// Causes whose fault still stands (resume and start are refused).
    pub standing: u32,
    /// `warn::*` bits.
    pub warnings: u8,
}

/// Cycle-to-cycle state of the checks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyWatch {
    /// The robot came onto the path since the last start or resume.
    reached: bool,
    /// The position error at the first tracking cycle after a start or resume (None: not yet).
    start_err_m: Option<f64>,
    /// Previous fix: seq, receive time, east/north, quality.
    last_fix: Option<(u64, u64, [f64; 2], u8)>,
    /// The newest jumping fix's receive time.
    last_jump_ns: Option<u64>,
    battery_warned: bool,
    battery_unknown_warned: bool,
}

fn finite2(v: [f64; 4]) -> bool {
    v[1].is_finite() && v[2].is_finite()
}

impl SafetyWatch {
    /// Tracking (re)starts from here: the off-path limit starts again from the distance to the path.
    pub fn rearm(&mut self) {
        self.reached = false;
        self.start_err_m = None;
    }

    /// The off-path check of a tracking cycle against its reference `p_k`: true when the
    /// position error exceeds the limit (`max_path_error_m` once the robot reached the path, the
    /// start distance plus it before).
    pub fn off_path(&mut self, cfg: &SafetyConfig, q: [f64; 4], p_k: [f64; 4]) -> bool {
        if cfg.max_path_error_m <= 0.0 || !finite2(q) || !finite2(p_k) {
            return false;
        }
        let err = (q[1] - p_k[1]).hypot(q[2] - p_k[2]);
        let start = *self.start_err_m.get_or_insert(err);
        let heading = obqac_core::angle::wrap(q[0] - p_k[0]).abs();
        if err < REACH_POS_M && heading < REACH_HEADING_RAD {
            self.reached = true;
        }
        let limit = if self.reached { cfg.max_path_error_m } else { start + cfg.max_path_error_m };
        err > limit
    }

    /// The checks of one cycle but the off-path one (they need no reference, so they run before
    /// the operator's commands); `event` takes the events (at most a few per cycle).
    pub fn check(
        &mut self,
        cfg: &SafetyConfig,
        fence: Option<&Fence>,
        i: &SafetyInputs<'_>,
        mut event: impl FnMut(SafetyEvent),
    ) -> SafetyVerdict {
        let mut standing = 0;
        let mut warnings = 0;
        let mut trip = 0;
        // geofence
        if let Some(f) = fence
            && finite2(i.q)
            && !f.clear([i.q[1], i.q[2]])
        {
            standing |= C::HOLD_GEOFENCE;
        }
        // battery
        match i.robot.map(|r| r.battery_soc) {
            Some(soc) if soc != 0 && soc != 255 => {
                if soc < cfg.min_battery_soc {
                    standing |= C::HOLD_BATTERY_LOW;
                }
                if soc < cfg.warn_battery_soc {
                    warnings |= warn::BATTERY;
                    if !self.battery_warned {
                        self.battery_warned = true;
                        event(SafetyEvent::BatteryWarn { soc });
                    }
                }
            }
            soc => {
                warnings |= warn::BATTERY_UNKNOWN;
                if i.tracking && !self.battery_unknown_warned {
                    self.battery_unknown_warned = true;
                    event(SafetyEvent::BatteryUnknown { soc: soc.unwrap_or(0) });
                }
            }
        }
        // tilt and robot mode
        let tilted = |roll: f64, pitch: f64| roll.abs() > cfg.max_tilt_rad || pitch.abs() > cfg.max_tilt_rad;
        if let Some(r) = i.robot {
            if tilted(r.imu_rpy[0], r.imu_rpy[1]) {
                standing |= C::HOLD_TILT;
            }
            if !WALKING_MODES.contains(&r.mode) {
                standing |= C::HOLD_ROBOT_MODE;
            }
        }
        if cfg.imu_tilt
            && let Some(s) = i.imu.filter(|s| s.flags & ImuSample::FLAG_HAS_ATTITUDE != 0)
            && tilted(s.roll_rad, s.pitch_rad)
        {
            standing |= C::HOLD_TILT;
        }
        // gnss_jump
        if cfg.max_jump_m > 0.0 {
            self.watch_fixes(cfg, i, &mut event);
            if let Some(t) = self.last_jump_ns {
                if i.now_ns.saturating_sub(t) < cfg.jump_settle_ns {
                    standing |= C::HOLD_GNSS_JUMP;
                } else {
                    self.last_jump_ns = None;
                    event(SafetyEvent::GnssSettled);
                }
            }
        }
        if i.tracking {
            trip |= standing;
        }
        SafetyVerdict { trip, standing, warnings }
    }

    /// Compares a new fix with the position predicted from the previous one and the velocity.
    fn watch_fixes(&mut self, cfg: &SafetyConfig, i: &SafetyInputs<'_>, event: &mut impl FnMut(SafetyEvent)) {
        let Some(f) = i.gnss.filter(|f| f.enu[0].is_finite() && f.enu[1].is_finite()) else { return };
        let en = [f.enu[0], f.enu[1]];
        match self.last_fix {
            Some((seq, _, _, _)) if seq == f.seq => return,
            Some((_, t_prev, prev, q_prev)) if f.t_rx_ns > t_prev => {
                let dt = (f.t_rx_ns - t_prev) as f64 * 1e-9;
                // the velocity in the body frame: the robot's report, else the command
                let (vx, vy) = match i.robot {
                    Some(r) if r.odom_velocity[0].is_finite() && r.odom_velocity[1].is_finite() => {
                        (r.odom_velocity[0], r.odom_velocity[1])
                    }
                    _ => (i.u_prev[1], i.u_prev[2]),
                };
                let theta = if i.q[0].is_finite() { i.q[0] } else { 0.0 };
                let (s, c) = theta.sin_cos();
                let (vx, vy) = if vx.is_finite() && vy.is_finite() { (vx, vy) } else { (0.0, 0.0) };
                // a gap longer than a second predicts nothing
                if dt <= 1.0 {
                    let pred = [prev[0] + (c * vx - s * vy) * dt, prev[1] + (s * vx + c * vy) * dt];
                    let jump_m = (en[0] - pred[0]).hypot(en[1] - pred[1]);
                    if jump_m > cfg.max_jump_m {
                        self.last_jump_ns = Some(i.now_ns);
                        event(SafetyEvent::GnssJump {
                            jump_m,
                            quality_before: q_prev,
                            quality_after: f.quality,
                        });
                    }
                }
            }
            _ => {}
        }
        self.last_fix = Some((f.seq, f.t_rx_ns, en, f.quality));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn inputs(q: [f64; 4], robot: Option<&RobotState>) -> SafetyInputs<'_> {
        SafetyInputs { now_ns: 0, q, tracking: true, robot, imu: None, gnss: None, u_prev: [0.0; 4] }
    }

    fn robot(soc: u8) -> RobotState {
        RobotState { battery_soc: soc, mode: 2, ..RobotState::default() }
    }

    fn run(
        w: &mut SafetyWatch,
        cfg: &SafetyConfig,
        fence: Option<&Fence>,
        i: &SafetyInputs,
    ) -> SafetyVerdict {
        w.check(cfg, fence, i, |_| {})
    }

    #[test]
    fn the_geofence_trips_near_the_edge_and_outside_and_stands_until_back_inside() {
        let fence = Fence::new(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]], 0.5).unwrap();
        let cfg = SafetyConfig::default();
        let mut w = SafetyWatch::default();
        let r = robot(80);
        let at = |x: f64| inputs([0.0, x, 5.0, 0.3], Some(&r));
        assert_eq!(run(&mut w, &cfg, Some(&fence), &at(5.0)), SafetyVerdict::default());
        let v = run(&mut w, &cfg, Some(&fence), &at(9.6));
        assert_eq!((v.trip, v.standing), (C::HOLD_GEOFENCE, C::HOLD_GEOFENCE));
        let v = run(&mut w, &cfg, Some(&fence), &at(11.0));
        assert_eq!(v.standing, C::HOLD_GEOFENCE);
        let mut idle = at(11.0);
        idle.tracking = false;
        let v = run(&mut w, &cfg, Some(&fence), &idle);
        assert_eq!((v.trip, v.standing), (0, C::HOLD_GEOFENCE), "not tracking: stands, trips nothing");
        assert_eq!(run(&mut w, &cfg, None, &at(11.0)).standing, 0, "no fence, no check");
    }

    #[test]
    fn off_path_allows_the_start_distance_before_the_path_is_reached_then_the_limit() {
        let cfg = SafetyConfig::default();
        let mut w = SafetyWatch::default();
        let p = [0.0, 0.0, 0.0, 0.3];
        let at = |x: f64| [0.0, x, 0.0, 0.3];
        // starts 3 m away: the limit is 3 + 1 m until it reaches the path
        assert!(!w.off_path(&cfg, at(3.0), p));
        assert!(!w.off_path(&cfg, at(3.9), p));
        assert!(w.off_path(&cfg, at(4.1), p));
        w.rearm();
        assert!(!w.off_path(&cfg, at(0.01), p));
        assert!(!w.off_path(&cfg, at(0.9), p));
        assert!(w.off_path(&cfg, at(1.1), p), "reached: the limit alone");
        let off = SafetyConfig { max_path_error_m: 0.0, ..cfg };
        assert!(!w.off_path(&off, at(50.0), p));
        assert!(!w.off_path(&cfg, at(50.0), [f64::NAN; 4]), "no reference yet");
    }

    #[test]
    fn the_battery_warns_once_holds_below_the_minimum_and_an_unknown_charge_never_holds() {
        let cfg = SafetyConfig::default();
        let mut w = SafetyWatch::default();
        let p = [0.0; 4];
        let mut events = Vec::new();
        for soc in [30, 24, 20, 14] {
            let r = robot(soc);
            let v = w.check(&cfg, None, &inputs(p, Some(&r)), |e| events.push(e));
            let expect_warn = if soc < 25 { warn::BATTERY } else { 0 };
            assert_eq!(v.warnings, expect_warn, "{soc}");
            assert_eq!(v.standing, if soc < 15 { C::HOLD_BATTERY_LOW } else { 0 }, "{soc}");
        }
        assert_eq!(events, [SafetyEvent::BatteryWarn { soc: 24 }]);
        events.clear();
        for soc in [0, 255, 0] {
            let r = robot(soc);
            let v = w.check(&cfg, None, &inputs(p, Some(&r)), |e| events.push(e));
            assert_eq!((v.standing, v.warnings), (0, warn::BATTERY_UNKNOWN));
        }
        let v = w.check(&cfg, None, &inputs(p, None), |e| events.push(e));
        assert_eq!((v.standing, v.warnings), (0, warn::BATTERY_UNKNOWN));
        assert_eq!(events, [SafetyEvent::BatteryUnknown { soc: 0 }], "one warning, never a hold");
    }

    #[test]
    fn tilt_from_the_robot_or_the_vn200_and_a_mode_outside_walking_stand() {
        let cfg = SafetyConfig::default();
        let mut w = SafetyWatch::default();
        let p = [0.0; 4];
        let mut r = robot(80);
        r.imu_rpy = [0.0, -0.7, 0.0];
        assert_eq!(run(&mut w, &cfg, None, &inputs(p, Some(&r))).standing, C::HOLD_TILT);
        r.imu_rpy = [0.1, 0.1, 3.0];
        r.mode = 7;
        assert_eq!(run(&mut w, &cfg, None, &inputs(p, Some(&r))).standing, C::HOLD_ROBOT_MODE);
        r.mode = 2;
        let imu = ImuSample { roll_rad: 0.65, flags: ImuSample::FLAG_HAS_ATTITUDE, ..ImuSample::default() };
        let mut i = inputs(p, Some(&r));
        i.imu = Some(&imu);
        assert_eq!(run(&mut w, &cfg, None, &i).standing, C::HOLD_TILT);
        let no_imu = SafetyConfig { imu_tilt: false, ..cfg };
        assert_eq!(run(&mut w, &no_imu, None, &i).standing, 0);
    }

    #[test]
    fn a_fix_far_from_its_prediction_is_a_jump_that_settles_after_consistent_fixes() {
        let cfg = SafetyConfig::default();
        let mut w = SafetyWatch::default();
        let mut r = robot(80);
        r.odom_velocity = [0.5, 0.0, 0.0];
        let mut events = Vec::new();
        let verdict = |w: &mut SafetyWatch, seq: u64, t_ms: u64, east: f64, events: &mut Vec<SafetyEvent>| {
            let fix =
                GnssFix { seq, t_rx_ns: t_ms * MS, enu: [east, 0.0, 0.0], quality: 4, ..GnssFix::default() };
            let mut i = inputs([0.0, east, 0.0, 0.3], Some(&r));
            i.now_ns = t_ms * MS;
            i.gnss = Some(&fix);
            w.check(&cfg, None, &i, |e| events.push(e)).standing
        };
        // 0.5 m/s east: 0.05 m per 100 ms fix
        for n in 0..10 {
            assert_eq!(verdict(&mut w, n, n * 100, n as f64 * 0.05, &mut events), 0, "{n}");
        }
        assert_eq!(verdict(&mut w, 10, 1000, 0.5 + 0.5, &mut events), C::HOLD_GNSS_JUMP);
        assert!(matches!(events[..], [SafetyEvent::GnssJump { jump_m, quality_before: 4, quality_after: 4 }]
            if (jump_m - 0.5).abs() < 1e-9));
        for n in 11..30 {
            assert_eq!(
                verdict(&mut w, n, n * 100, 1.0 + (n - 10) as f64 * 0.05, &mut events),
                C::HOLD_GNSS_JUMP
            );
        }
        assert_eq!(verdict(&mut w, 30, 3000, 2.0, &mut events), 0, "settled after 2 s of consistent fixes");
        assert_eq!(events.last(), Some(&SafetyEvent::GnssSettled));
    }
}
