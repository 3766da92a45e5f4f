//! End to end with real processes, real pseudo-terminals and real iceoryx2: `obqac-fake-sensors`
//! writes NMEA and VectorNav bytes into ptys, `obqac-gps` and `obqac-imu` open them as serial
//! ports and publish; the test subscribes and checks the samples against the scripted truth
//! within the injected noise, and checks the faults (quality script, garbage, vanishing ports,
//! device configuration) have the documented effects.
//!
//! Each test's `Stack` (tests/common) guards its iceoryx2 prefix: after reaping the processes it
//! removes what they left in `/dev/shm` and `/tmp/iceoryx2` and fails the test if anything stays.
//! The `Collector` (the test's own node) is declared after the stack, so it drops first, and is
//! created before the drivers start, so it sees their samples from the first one.
//!
//! The tests run on a loaded 2-core machine: they wait for conditions (with generous deadlines,
//! which cost nothing when the condition comes), never for fixed times, and they do not count a
//! sample iceoryx2 dropped from the test's full subscriber buffer (a `LATEST` topic keeps the
//! newest few, by design) as a driver's fault; see [`assert_lost_only_to_overflow`].

use std::ops::Range;
use std::time::Duration;

use crate::common::{Stack, ang_diff, poll_until};
use obqac_ipc::services::{GNSS_FIX, GNSS_STATUS, IMU_SAMPLE, IMU_STATUS};
use obqac_ipc::{DriverStatus, GnssFix, ImuSample, IpcConfig, NEVER, TopicSubscriber, create_node};
use obqac_sensors::fake::trajectory::antenna_position;

const FAKE: &str = env!("CARGO_BIN_EXE_obqac-fake-sensors");
const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");

/// Everything the drivers published, in order of arrival, and which samples each drain of the
/// subscribers returned.
struct Collector {
    _node: iceoryx2::node::Node<obqac_ipc::services::Svc>,
    fix_sub: TopicSubscriber<GnssFix>,
    imu_sub: TopicSubscriber<ImuSample>,
    gps_status_sub: TopicSubscriber<DriverStatus>,
    imu_status_sub: TopicSubscriber<DriverStatus>,
    fixes: Vec<GnssFix>,
    imu: Vec<ImuSample>,
    gps_status: Vec<DriverStatus>,
    imu_status: Vec<DriverStatus>,
    fix_drains: Vec<Range<usize>>,
    imu_drains: Vec<Range<usize>>,
}

impl Collector {
    fn new(prefix: &str) -> Self {
        let node = create_node(&IpcConfig { prefix: prefix.into() }, "sensor_test").unwrap();
        Self {
            fix_sub: TopicSubscriber::new(&node, GNSS_FIX).unwrap(),
            imu_sub: TopicSubscriber::new(&node, IMU_SAMPLE).unwrap(),
            gps_status_sub: TopicSubscriber::new(&node, GNSS_STATUS).unwrap(),
            imu_status_sub: TopicSubscriber::new(&node, IMU_STATUS).unwrap(),
            _node: node,
            fixes: vec![],
            imu: vec![],
            gps_status: vec![],
            imu_status: vec![],
            fix_drains: vec![],
            imu_drains: vec![],
        }
    }

    fn pump(&mut self) {
        self.imu_sub.wait(Duration::from_millis(2));
        drain_into(&self.fix_sub, &mut self.fixes, &mut self.fix_drains);
        drain_into(&self.imu_sub, &mut self.imu, &mut self.imu_drains);
        self.gps_status_sub.drain(|s| self.gps_status.push(s)).unwrap();
        self.imu_status_sub.drain(|s| self.imu_status.push(s)).unwrap();
    }
}

/// Takes every buffered sample into `out` and notes which ones this drain returned.
fn drain_into<T: Copy + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &TopicSubscriber<T>,
    out: &mut Vec<T>,
    drains: &mut Vec<Range<usize>>,
) {
    let start = out.len();
    sub.drain(|s| out.push(s)).unwrap();
    if out.len() > start {
        drains.push(start..out.len());
    }
}

/// Every sample the driver published arrived, in order, unless iceoryx2 dropped it from the test's
/// subscriber buffer. A `LATEST` topic keeps the newest `buffer` samples and drops the oldest when
/// a new one finds the buffer full: after the test process stalled, or when a driver that stalled
/// reads its backlog and publishes it at once (also while the test is preempted in the middle of
/// a drain). Right after such a drop the buffer holds `buffer` samples, and a drain takes samples
/// until the buffer is empty, so the sample after the gap is followed by at least `buffer - 1`
/// more in the same drain. A gap without that, a repeated or a decreasing number is the driver's.
fn assert_lost_only_to_overflow(what: &str, seqs: &[u64], drains: &[Range<usize>], buffer: usize) {
    for i in 1..seqs.len() {
        let (prev, seq) = (seqs[i - 1], seqs[i]);
        assert!(seq > prev, "{what} seq {seq} after {prev} (sample {i})");
        if seq != prev + 1 {
            let drain = drains.iter().find(|d| d.contains(&i)).expect("every sample came in a drain");
            assert!(
                drain.end - i >= buffer,
                "{what} seq gap {prev} -> {seq} at sample {i} with {} samples from there to the end of \
                 its drain {drain:?}: not a full subscriber buffer ({buffer})",
                drain.end - i
            );
        }
    }
}

/// Starts both drivers before their ports exist and waits until each has reported its port
/// closed (it tried to open it, found nothing, and retries with back-off), still running. Then the
/// simulator's clock (its scripts, vanish windows) starts with the drivers already polling, however
/// slowly a loaded machine starts processes.
fn start_drivers_without_ports(st: &mut Stack, c: &mut Collector) {
    st.spawn("gps", GPS, &[]);
    st.spawn("imu", IMU, &[]);
    let waiting = poll_until(Duration::from_secs(20), || {
        c.pump();
        st.assert_alive();
        c.gps_status.iter().any(|s| s.port_open == 0) && c.imu_status.iter().any(|s| s.port_open == 0)
    });
    assert!(waiting, "no driver status with the port closed\n{}", st.logs());
    for name in ["gps.log", "imu.log"] {
        let log = std::fs::read_to_string(st.path(name)).unwrap();
        assert!(log.contains("cannot open serial port"), "{name}: {log}");
    }
    st.assert_alive();
}

fn config(dir_links: &str, fake_extra: &str, imu_extra: &str) -> String {
    format!(
        "[gps]\ndevice = \"{dir_links}/gps\"\ndatum_lat_deg = 47.3\ndatum_lon_deg = 8.5\ndatum_height_m = 400.0\n\
         antenna_lever_arm_m = [0.5, 0.2, 0.3]\nreopen_min_s = 0.05\nreopen_max_s = 0.2\n\
         [imu]\ndevice = \"{dir_links}/imu\"\nmount_yaw_offset_rad = 0.3\nreopen_min_s = 0.05\nreopen_max_s = 0.2\n{imu_extra}\n\
         [fake_sensors]\ngps_link = \"{dir_links}/gps\"\nimu_link = \"{dir_links}/imu\"\nuse_ground_truth = false\n{fake_extra}\n"
    )
}

#[test]
fn static_truth_arrives_through_ptys_within_the_noise() {
    let mut st = Stack::new(
        "static",
        &config(
            "@DIR@",
            "trajectory = \"static\"\nstart_pose = [1.0, 3.0, -2.0, 0.1]\ngps_noise_m = [0.01, 0.01, 0.02]\n\
             heading_noise_rad = 0.002\ngyro_noise_rad_s = 0.002\nseed = 7\n",
            "",
        ),
    );
    let mut c = Collector::new(&st.prefix);
    // Drivers first: they must wait for the ports to appear (retry with back-off).
    start_drivers_without_ports(&mut st, &mut c);
    st.spawn("fake", FAKE, &[]);
    let ok = poll_until(Duration::from_secs(20), || {
        c.pump();
        c.fixes.len() >= 15 && c.imu.len() >= 150
    });
    st.assert_alive();
    assert!(ok, "got {} fixes, {} IMU samples\n{}", c.fixes.len(), c.imu.len(), st.logs());

    let truth = antenna_position([1.0, 3.0, -2.0, 0.1], [0.5, 0.2, 0.3]);
    let sigma = [0.01, 0.01, 0.02];
    let mut mean = [0.0; 3];
    for (i, f) in c.fixes.iter().enumerate() {
        assert!(f.position_valid(), "fix {i} {f:?}");
        assert_eq!((f.quality, f.sats, f.station_id), (4, 18, 1));
        assert_eq!(f.correction_age_s, 1.0);
        for k in 0..3 {
            assert!(
                (f.enu[k] - truth[k]).abs() < 5.0 * sigma[k],
                "fix {i} axis {k}: {:?} vs {truth:?}",
                f.enu
            );
            mean[k] += f.enu[k] / c.fixes.len() as f64;
        }
        if i > 0 {
            assert!(f.flags & GnssFix::FLAG_HAS_GST != 0, "GST sigmas from the 2nd epoch on");
            assert_eq!(f.sigma_enu, sigma);
            assert!(f.utc_date > 20200101);
        }
    }
    let seqs: Vec<u64> = c.fixes.iter().map(|f| f.seq).collect();
    assert_lost_only_to_overflow("GNSS", &seqs, &c.fix_drains, GNSS_FIX.qos.buffer);
    let n = c.fixes.len() as f64;
    for k in 0..3 {
        assert!((mean[k] - truth[k]).abs() < 4.0 * sigma[k] / n.sqrt() + 1e-4, "mean {mean:?} vs {truth:?}");
    }

    for (i, s) in c.imu.iter().enumerate() {
        assert!(
            ang_diff(s.heading_enu_rad, 1.0).abs() < 5.0 * 0.002,
            "IMU {i}: heading {}",
            s.heading_enu_rad
        );
        assert!(s.roll_rad.abs() < 0.006 && s.pitch_rad.abs() < 0.006);
        assert!(s.gyro_flu[2].abs() < 5.0 * 0.002 && (s.accel_flu[2] - 9.80665).abs() < 0.15);
        assert_eq!((s.ins_mode, s.ins_status), (2, 0x0006));
        assert_ne!(s.sensor_time_ns, NEVER);
        if i > 0 {
            assert!(s.sensor_time_ns > c.imu[i - 1].sensor_time_ns);
        }
    }
    let seqs: Vec<u64> = c.imu.iter().map(|s| s.seq).collect();
    assert_lost_only_to_overflow("IMU", &seqs, &c.imu_drains, IMU_SAMPLE.qos.buffer);
    // The drivers' health as published.
    assert!(poll_until(Duration::from_secs(10), || {
        c.pump();
        c.gps_status
            .last()
            .is_some_and(|s| s.port_open == 1 && s.frames_ok > 20 && s.last_valid_age_ns < 500_000_000)
            && c.imu_status
                .last()
                .is_some_and(|s| s.port_open == 1 && s.frames_ok > 100 && s.bytes_per_s > 1000.0)
    }));
    assert_eq!(c.imu_status.last().unwrap().frames_bad, 0);
    assert_eq!(c.gps_status.last().unwrap().frames_bad, 0);
}

#[test]
fn circle_with_garbage_and_a_quality_script() {
    let mut st = Stack::new(
        "circle",
        &config(
            "@DIR@",
            "trajectory = \"circle\"\nstart_pose = [0.0, 0.0, 0.0, 0.0]\ncircle_radius_m = 3.0\nspeed_mps = 0.6\n\
             gps_rate_hz = 20.0\ngps_garbage_prob = 0.3\nimu_garbage_prob = 0.2\ngarbage_burst_len = 40\n\
             gps_quality_script = [[0, 4], [1.0, 5], [2.0, 0], [3.0, 4]]\nseed = 3\n",
            "",
        ),
    );
    // The circle's centre is 3 m to the left of the start pose; the lever arm is [0.5, 0.2, 0.3]
    // in the body, so the antenna runs on a circle of radius |(0.5, 3.0 - 0.2)| about it.
    let r_ant = (0.5f64).hypot(2.8);
    let mut c = Collector::new(&st.prefix);
    st.spawn("fake", FAKE, &[]);
    st.spawn("gps", GPS, &[]);
    st.spawn("imu", IMU, &[]);
    // Script 4 -> 5 -> 0 -> 4, timed from the simulator's start: a driver slow to start (a loaded
    // machine) may miss the first step, so the wait is for the end of the script, 5 -> 0 -> 4
    // with the last five fixes at 4, and for enough IMU samples.
    let done = poll_until(Duration::from_secs(20), || {
        c.pump();
        let mut q: Vec<u8> = c.fixes.iter().map(|f| f.quality).collect();
        let settled = q.len() >= 5 && q.iter().rev().take(5).all(|&x| x == 4);
        q.dedup();
        settled && q.ends_with(&[5, 0, 4]) && c.imu.len() > 200
    });
    st.assert_alive();
    let mut seq_q: Vec<u8> = c.fixes.iter().map(|f| f.quality).collect();
    seq_q.dedup();
    assert!(done, "quality sequence {seq_q:?}, {} IMU samples\n{}", c.imu.len(), st.logs());
    assert!(seq_q.ends_with(&[5, 0, 4]), "quality sequence {seq_q:?}");
    for f in &c.fixes {
        match f.quality {
            4 => {
                assert!(f.position_valid());
                let d = f.enu[0].hypot(f.enu[1] - 3.0);
                assert!((d - r_ant).abs() < 0.06, "antenna {:?} off the circle by {}", f.enu, d - r_ant);
            }
            5 => assert!(!f.position_valid() && f.lat_deg.is_finite(), "float is gated at min_quality 4"),
            0 => assert!(!f.position_valid() && f.lat_deg.is_nan(), "never a position from quality 0"),
            q => panic!("unexpected quality {q}"),
        }
    }
    // Garbage was injected and rejected, samples kept flowing, heading turns at v/R.
    assert!(
        poll_until(Duration::from_secs(10), || {
            c.pump();
            c.gps_status.last().is_some_and(|s| s.frames_bad > 0)
                && c.imu_status.last().is_some_and(|s| s.frames_bad > 0)
        }),
        "no rejected frames reported: {:?} {:?}",
        c.gps_status.last(),
        c.imu_status.last()
    );
    assert!(c.imu.len() > 200, "{} IMU samples", c.imu.len());
    let mean_rate = c.imu.iter().map(|s| s.gyro_flu[2]).sum::<f64>() / c.imu.len() as f64;
    assert!((mean_rate - 0.2).abs() < 0.002, "mean yaw rate {mean_rate}");
    let (first, last) = (c.imu.first().unwrap(), c.imu.last().unwrap());
    let dt = (last.sensor_time_ns - first.sensor_time_ns) as f64 * 1e-9;
    let turned = ang_diff(last.heading_enu_rad, first.heading_enu_rad);
    let expect = obqac_sensors::frames::wrap_pi(0.2 * dt);
    assert!(ang_diff(turned, expect).abs() < 0.02, "turned {turned} in {dt} s, expected {expect}");
}

#[test]
fn vanishing_ports_are_reopened_and_the_imu_is_configured_each_time() {
    let mut st = Stack::new(
        "vanish",
        &config(
            "@DIR@",
            "imu_format = \"vnymr\"\ngps_vanish = [[1.0, 1.8]]\nimu_vanish = [[1.0, 1.8]]\n",
            "configure_device = true\nbinary_rate_divisor = 16\nreply_timeout_s = 0.2\n",
        ),
    );
    let mut c = Collector::new(&st.prefix);
    // Drivers first, so that the first configuration is done long before the port vanishes.
    start_drivers_without_ports(&mut st, &mut c);
    st.spawn("fake", FAKE, &[]);
    // Open, then closed (the port vanished), then open again, and opened twice.
    let reopened = |s: &[DriverStatus]| {
        let opens: Vec<u8> = s.iter().map(|x| x.port_open).collect();
        let first_open = opens.iter().position(|&o| o == 1);
        let lost = first_open.and_then(|i| opens[i..].iter().position(|&o| o == 0).map(|j| i + j));
        lost.is_some_and(|i| opens[i..].contains(&1)) && s.last().is_some_and(|x| x.reopen_count >= 2)
    };
    let ok = poll_until(Duration::from_secs(20), || {
        c.pump();
        reopened(&c.gps_status)
            && reopened(&c.imu_status)
            && c.imu.iter().rev().take(20).filter(|s| s.sensor_time_ns != NEVER).count() == 20
            && c.fixes.iter().filter(|f| f.seq > 20).count() > 3
    });
    st.assert_alive();
    assert!(
        ok,
        "gps status {:?}\nimu status {:?}\n{} imu samples\n{}",
        c.gps_status.iter().map(|s| (s.port_open, s.reopen_count)).collect::<Vec<_>>(),
        c.imu_status.iter().map(|s| (s.port_open, s.reopen_count)).collect::<Vec<_>>(),
        c.imu.len(),
        st.logs()
    );
    // The fake sends $VNYMR (no sensor time) after each power-up; only the driver's $VNWRG writes,
    // repeated after the reopen, switch it to binary packets with TimeStartup at 800/16 = 50 Hz.
    // The period is the median step of the sensor time between samples with consecutive numbers
    // (none lost in between) among the last 20: a stalled simulator stretches a step or two, a
    // sample dropped from the test's full subscriber buffer takes its steps away.
    let w = &c.imu[c.imu.len() - 20..];
    assert!(w.iter().all(|s| s.sensor_time_ns != NEVER));
    let mut steps: Vec<f64> = w
        .windows(2)
        .filter(|p| p[1].seq == p[0].seq + 1)
        .map(|p| (p[1].sensor_time_ns - p[0].sensor_time_ns) as f64 * 1e-9)
        .collect();
    assert!(steps.len() >= 5, "only {} steps between consecutive samples", steps.len());
    steps.sort_by(f64::total_cmp);
    let period = steps[steps.len() / 2];
    assert!((period - 0.02).abs() < 0.003, "binary period {period} (steps {steps:?})");
    let log = std::fs::read_to_string(st.path("imu.log")).unwrap();
    // Both writes confirmed after each of the two opens.
    assert!(log.matches("device confirmed register write").count() >= 4, "{log}");
}
