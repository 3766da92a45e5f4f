//! The GPS driver's quality gate and the controller's pose check rank GGA quality codes the same
//! way: a fix the driver passes is one the controller accepts, and the other way round, for every
//! quality code and every minimum both accept in their configuration.

use obqac_core::setup::{ControllerConfig, PoseSource};
use obqac_daemon::pose::{Inputs, PoseConfig, assemble};
use obqac_ipc::{GnssFix, ImuSample, RobotState};
use obqac_sensors::gps::Gate;

const NOW: u64 = 10_000_000_000;

fn inputs(quality: u8) -> Inputs {
    Inputs {
        gnss: Some(GnssFix {
            t_rx_ns: NOW,
            quality,
            flags: GnssFix::FLAG_POSITION_VALID,
            enu: [0.0; 3],
            ..GnssFix::default()
        }),
        imu: Some(ImuSample {
            t_rx_ns: NOW,
            heading_enu_rad: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            flags: ImuSample::FLAG_HAS_ATTITUDE,
            ..ImuSample::default()
        }),
        robot: Some(RobotState { t_rx_ns: NOW, body_height: 0.3, ..RobotState::default() }),
    }
}

#[test]
fn the_driver_and_the_controller_agree_on_every_quality_code() {
    for min in [1u8, 2, 3, 4, 5] {
        let gate = Gate { min_quality: min, max_correction_age_s: 10.0, require_correction_age: false };
        let c = ControllerConfig {
            pose_source: PoseSource::GnssImu,
            min_gnss_quality: min,
            ..Default::default()
        };
        let pose_cfg = PoseConfig::new(&c, [0.0; 3]);
        for q in 0..=u8::MAX {
            let driver = gate.accepts(q, None);
            let causes = assemble(&pose_cfg, &inputs(q), NOW).causes;
            let controller = causes & obqac_ipc::ControllerStatus::HOLD_GNSS_QUALITY == 0;
            assert_eq!(causes & !obqac_ipc::ControllerStatus::HOLD_GNSS_QUALITY, 0, "other hold causes");
            assert_eq!(
                driver, controller,
                "minimum {min}, quality {q}: driver {driver}, controller {controller}"
            );
        }
    }
}
