//! The watchdog and the HighCmd it produces: pure functions of the newest command and the time, so
//! the fail-safe rules are unit-tested without sockets.
//!
//! Rule: the robot moves only on a command that is not a hold, not past its `valid_until_ns`, not
//! older than the command timeout (by `t_computed_ns`, the same `CLOCK_MONOTONIC` of this machine)
//! and entirely finite. Anything else, including "no command yet", is zero velocity.

use obqac_ipc::{VelocityCommand, age_ns};

use super::config::{BODY_HEIGHT_DELTA_RANGE, BridgeConfig, HoldBehaviour, VelocityLimits};
use crate::codec::{Header, HighCmd, WireCrc, mode};

/// Why the bridge sends zero velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroReason {
    /// No command received since start-up.
    NoCommand,
    /// The controller asked for hold.
    Hold,
    /// The command's `valid_until_ns` has passed.
    Expired,
    /// The command is older than the command timeout (or unstamped, or stamped far in the future).
    Stale,
    /// The command contains NaN or infinite velocities.
    NotFinite,
    /// The bridge is shutting down.
    Shutdown,
}

impl ZeroReason {
    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        match self {
            ZeroReason::NoCommand => "no command yet",
            ZeroReason::Hold => "hold",
            ZeroReason::Expired => "expired",
            ZeroReason::Stale => "stale",
            ZeroReason::NotFinite => "not finite",
            ZeroReason::Shutdown => "shutdown",
        }
    }
}

/// What to send this time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Walk at `u = (omega_z, v_x, v_y, v_z)` (before clamping) with this absolute body height (NaN =
    /// default).
    Walk {
        /// The command's velocity.
        u: [f64; 4],
        /// The command's absolute body height, m.
        body_height_m: f64,
    },
    /// Do not move.
    Zero(ZeroReason),
}

/// The watchdog: decides from the newest command received (if any) at `now_ns`.
pub fn decide(newest: Option<&VelocityCommand>, now_ns: u64, timeout_ns: u64) -> Decision {
    let Some(c) = newest else { return Decision::Zero(ZeroReason::NoCommand) };
    if c.hold != 0 {
        Decision::Zero(ZeroReason::Hold)
    } else if now_ns > c.valid_until_ns {
        Decision::Zero(ZeroReason::Expired)
    } else if age_ns(c.t_computed_ns, now_ns) > timeout_ns {
        Decision::Zero(ZeroReason::Stale)
    } else if !c.u.iter().all(|v| v.is_finite()) {
        Decision::Zero(ZeroReason::NotFinite)
    } else {
        Decision::Walk { u: c.u, body_height_m: c.body_height_m }
    }
}

/// Builds HighCmd datagrams for the configured robot.
#[derive(Debug, Clone, Copy)]
pub struct CmdBuilder {
    level_flag: u8,
    crc: WireCrc,
    gait: u8,
    limits: VelocityLimits,
    default_body_height_m: f64,
    foot_raise_height_m: f32,
    hold: HoldBehaviour,
}

impl CmdBuilder {
    /// From a validated `[bridge]` section.
    pub fn new(cfg: &BridgeConfig) -> Self {
        Self {
            level_flag: cfg.level_flag.clamp(0, 255) as u8,
            crc: if cfg.encrypt_crc { WireCrc::Encrypted } else { WireCrc::Plain },
            gait: cfg.gait.byte(),
            limits: cfg.limits(),
            default_body_height_m: cfg.default_body_height_m,
            foot_raise_height_m: cfg.foot_raise_height_m as f32,
            hold: cfg.hold_behaviour,
        }
    }

    /// The HighCmd for a decision. `bms.off` is always 0 (0xA5 would switch the battery off).
    ///
    /// Mapping (REP-103 body frame and Unitree's agree): `velocity[0] = v_x` (forward),
    /// `velocity[1] = v_y` (left), `yawSpeed = omega_z` (CCW); `v_z` has no Go1 equivalent and is
    /// ignored, height comes from `body_height_m`.
    pub fn high_cmd(&self, d: &Decision) -> HighCmd {
        let base = HighCmd {
            header: Header { level_flag: self.level_flag, ..Header::default() },
            gait_type: self.gait,
            foot_raise_height: self.foot_raise_height_m,
            ..HighCmd::default()
        };
        match *d {
            Decision::Walk { u, body_height_m } => {
                let l = &self.limits;
                let delta =
                    if body_height_m.is_nan() { 0.0 } else { body_height_m - self.default_body_height_m };
                let (lo, hi) = BODY_HEIGHT_DELTA_RANGE;
                HighCmd {
                    mode: mode::WALK,
                    velocity: [
                        u[1].clamp(-l.backward, l.forward) as f32,
                        u[2].clamp(-l.lateral, l.lateral) as f32,
                    ],
                    yaw_speed: u[0].clamp(-l.yaw, l.yaw) as f32,
                    body_height: delta.clamp(lo, hi) as f32,
                    ..base
                }
            }
            Decision::Zero(_) => match self.hold {
                HoldBehaviour::ZeroVelocity => HighCmd { mode: mode::WALK, ..base },
                HoldBehaviour::Stand => HighCmd { mode: mode::FORCE_STAND, ..base },
            },
        }
    }

    /// The CRC form the datagrams carry.
    pub fn crc(&self) -> WireCrc {
        self.crc
    }

    /// Encodes a decision into a datagram with the configured CRC form.
    pub fn encode(&self, d: &Decision, out: &mut [u8; crate::codec::HIGH_CMD_LEN]) {
        self.high_cmd(d).encode_into(out, self.crc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::config::Gait;
    use crate::codec::high_cmd::field;
    use obqac_ipc::ControllerState;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;
    const T: u64 = 100 * MS;

    fn go(now: u64, u: [f64; 4]) -> VelocityCommand {
        VelocityCommand {
            seq: 1,
            t_computed_ns: now,
            valid_until_ns: now + 200 * MS,
            u,
            body_height_m: f64::NAN,
            ..VelocityCommand::default()
        }
    }

    #[test]
    fn zero_until_the_first_command() {
        assert_eq!(decide(None, 5, T), Decision::Zero(ZeroReason::NoCommand));
    }

    #[test]
    fn fresh_command_walks_and_every_unsafe_case_is_zero() {
        let now = 1_000 * MS;
        let c = go(now, [0.1, 0.5, 0.0, 0.0]);
        assert!(matches!(decide(Some(&c), now + 50 * MS, T), Decision::Walk { .. }));
        assert_eq!(decide(Some(&c), now + T + 1, T), Decision::Zero(ZeroReason::Stale));
        let short = VelocityCommand { valid_until_ns: now + 10 * MS, ..c };
        assert_eq!(decide(Some(&short), now + 11 * MS, T), Decision::Zero(ZeroReason::Expired));
        let hold = VelocityCommand::hold(2, now, 200 * MS, ControllerState::Hold);
        assert_eq!(decide(Some(&hold), now, T), Decision::Zero(ZeroReason::Hold));
        let nan = go(now, [0.0, f64::NAN, 0.0, 0.0]);
        assert_eq!(decide(Some(&nan), now, T), Decision::Zero(ZeroReason::NotFinite));
        // stamped by the controller's core just after our clock read: fresh
        let soon = go(now + 5 * MS, [0.0, 0.3, 0.0, 0.0]);
        assert!(matches!(decide(Some(&soon), now, T), Decision::Walk { .. }), "stamped a moment later");
        let future = go(now + 2_000 * MS, [0.0, 0.3, 0.0, 0.0]);
        assert_eq!(
            decide(Some(&future), now, T),
            Decision::Zero(ZeroReason::Stale),
            "stamped far in the future"
        );
        let unstamped = VelocityCommand { t_computed_ns: 0, ..c };
        assert_eq!(decide(Some(&unstamped), now, T), Decision::Zero(ZeroReason::Stale));
    }

    #[test]
    fn walk_maps_flu_to_highcmd_and_clamps_to_the_limits() {
        let b = CmdBuilder::new(&BridgeConfig::default());
        let c = b.high_cmd(&Decision::Walk { u: [0.3, 0.5, -0.2, 9.0], body_height_m: 0.25 });
        assert_eq!((c.mode, c.gait_type, c.header.level_flag), (2, 1, 0xEE));
        assert_eq!(c.velocity, [0.5, -0.2]);
        assert_eq!(c.yaw_speed, 0.3);
        assert!((c.body_height - (-0.03)).abs() < 1e-6);
        let c = b.high_cmd(&Decision::Walk { u: [-9.0, 9.0, 9.0, 0.0], body_height_m: 0.0 });
        assert_eq!((c.velocity, c.yaw_speed, c.body_height), ([1.5, 1.0], -4.0, -0.13));
        let c = b.high_cmd(&Decision::Walk { u: [9.0, -9.0, -9.0, 0.0], body_height_m: 1.0 });
        assert_eq!((c.velocity, c.yaw_speed, c.body_height), ([-1.1, -1.0], 4.0, 0.03));
        let c = b.high_cmd(&Decision::Walk { u: [0.0; 4], body_height_m: f64::NAN });
        assert_eq!(c.body_height, 0.0, "NaN height = default height");
    }

    #[test]
    fn stair_gait_applies_its_own_smaller_limits() {
        let cfg = BridgeConfig { gait: Gait::ClimbStair, ..BridgeConfig::default() };
        let c = CmdBuilder::new(&cfg)
            .high_cmd(&Decision::Walk { u: [2.0, 1.0, 1.0, 0.0], body_height_m: f64::NAN });
        assert_eq!((c.gait_type, c.velocity, c.yaw_speed), (3, [0.25, 0.15], 0.7));
    }

    #[test]
    fn zero_is_mode_2_zero_velocity_or_mode_1_stand() {
        let z = Decision::Zero(ZeroReason::Stale);
        let c = CmdBuilder::new(&BridgeConfig::default()).high_cmd(&z);
        assert_eq!((c.mode, c.velocity, c.yaw_speed), (2, [0.0, 0.0], 0.0));
        let cfg = BridgeConfig { hold_behaviour: HoldBehaviour::Stand, ..BridgeConfig::default() };
        let c = CmdBuilder::new(&cfg).high_cmd(&z);
        assert_eq!((c.mode, c.velocity, c.yaw_speed, c.euler), (1, [0.0, 0.0], 0.0, [0.0; 3]));
    }

    #[test]
    fn encrypted_crc_and_non_edu_flag_reach_the_wire() {
        let cfg = BridgeConfig { level_flag: 0, encrypt_crc: true, ..BridgeConfig::default() };
        let mut buf = [0u8; crate::codec::HIGH_CMD_LEN];
        CmdBuilder::new(&cfg).encode(&Decision::Zero(ZeroReason::Hold), &mut buf);
        assert_eq!(buf[field::LEVEL_FLAG], 0);
        assert_eq!(crate::codec::HighCmd::decode(&buf).unwrap().crc, WireCrc::Encrypted);
    }

    proptest! {
        #[test]
        fn battery_off_byte_is_never_set_and_output_is_finite(
            u in proptest::array::uniform4(any::<f64>()), h in any::<f64>(), stand in any::<bool>(),
            now in 0u64..u64::MAX / 2, dt in 0u64..1_000_000_000, hold in any::<bool>(),
        ) {
            let cfg = BridgeConfig {
                hold_behaviour: if stand { HoldBehaviour::Stand } else { HoldBehaviour::ZeroVelocity },
                ..BridgeConfig::default()
            };
            let b = CmdBuilder::new(&cfg);
            let c = VelocityCommand { hold: hold as u8, body_height_m: h, ..go(now, u) };
            let d = decide(Some(&c), now + dt, T);
            let mut buf = [0u8; crate::codec::HIGH_CMD_LEN];
            b.encode(&d, &mut buf);
            prop_assert_eq!(&buf[field::BMS_OFF..69], &[0u8; 4]);
            let cmd = crate::codec::HighCmd::decode(&buf).unwrap().packet;
            prop_assert!(cmd.velocity.iter().chain([&cmd.yaw_speed, &cmd.body_height]).all(|v| v.is_finite()));
            prop_assert!(cmd.velocity[0] <= 1.5 && cmd.velocity[0] >= -1.1 && cmd.yaw_speed.abs() <= 4.0);
            if hold || dt > T {
                prop_assert_eq!((cmd.velocity, cmd.yaw_speed), ([0.0, 0.0], 0.0));
            }
        }
    }
}
