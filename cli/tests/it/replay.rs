//! Recording -> MCAP -> replay: the loop's engine drives a kinematic robot (pose follows the
//! published command), the recorder writes every cycle, and `obqac replay` reproduces every recorded
//! command bit for bit, across a pause/resume and a reload; another controller does not.

use obqac::commands::replay::replay;
use obqac::commands::report::{loop_stats, run_metrics};
use obqac_core::model::{Control, State, step};
use obqac_daemon::engine::Engine;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::recorder::{self, Recorder, RecorderConfig};
use obqac_daemon::telemetry::{Shared, flags};
use obqac_ipc::{ConfigFile, CtlCommand, CtlRequest, RobotState};

const TS_NS: u64 = 50_000_000;

fn prepared(text: &str, generation: u64) -> Box<Prepared> {
    let mut p = Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap();
    p.generation = generation;
    Box::new(p)
}

fn record_a_run(dir: &std::path::Path) -> std::path::PathBuf {
    let text1 = "[controller]\npose_source = \"odometry\"\nhealthy_before_resume_s = 0.0\n\
                 [path]\nkind = \"circle\"\nanchor = \"start_pose\"\n";
    let text2 = text1.replace("[path]", "[obqac]\nk = 0.95\nl1 = 0.5\n[path]");
    let p1 = prepared(text1, 1);
    let mut rec =
        Recorder::create(&RecorderConfig { dir: dir.to_path_buf(), ..Default::default() }, "t", 1, &p1.toml)
            .unwrap();
    let p2 = prepared(&text2, 2);
    let toml2 = p2.toml.clone();
    let mut next = Some(p2);
    let mut engine = Engine::new(p1);
    let shared = Shared::default();
    let mut q = State::new(0.3, 1.0, -2.0, 0.3);
    let t0 = 1_000_000_000;
    for i in 0..600u64 {
        let now = t0 + i * TS_NS;
        if i == 300 {
            let _old = engine.swap_prepared(next.take().unwrap());
            rec.config(2, &toml2).unwrap();
        }
        engine.inputs.robot = Some(RobotState {
            t_rx_ns: now - 1_000_000,
            seq: i,
            odom_position: [q[1], q[2], 0.0],
            imu_rpy: [0.0, 0.0, q[0]],
            body_height: q[3],
            ..RobotState::default()
        });
        engine.begin_cycle(now);
        let cmd = match i {
            5 => Some(CtlCommand::Start),
            150 => Some(CtlCommand::Pause),
            170 => Some(CtlCommand::Resume),
            _ => None,
        };
        if let Some(c) = cmd {
            let r =
                engine.handle_request(&CtlRequest { seq: i, command: c as u8, _pad: [0; 7] }, now, &shared);
            assert_eq!(r.outcome, 0, "{c:?}");
        }
        let fake_clock = std::cell::Cell::new(now + 100_000);
        let out = engine.end_cycle(now, now + 50_000, || {
            fake_clock.set(fake_clock.get() + 10_000);
            fake_clock.get()
        });
        let mut r = out.record;
        r.t_pub_ns = now + 200_000;
        rec.cycle(&r).unwrap();
        // the robot follows the published command (with a little slip so errors stay non-zero)
        q = step(&q, &(Control::from(out.command.u) * 0.97), 0.05);
    }
    rec.close().unwrap();
    rec.files()[0].clone()
}

#[test]
fn replay_reproduces_the_recorded_commands_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("obqac_replay_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = record_a_run(&dir);
    let rec = recorder::read(&path).unwrap();
    assert_eq!(rec.cycles.len(), 600);
    let stepped = rec.cycles.iter().filter(|c| c.has(flags::STEPPED)).count();
    assert!(stepped > 500, "{stepped} steps");
    assert!(
        rec.cycles.iter().any(|c| c.has(flags::RESUME)) && rec.cycles.iter().any(|c| c.has(flags::RELOADED))
    );
    assert!(
        rec.cycles.iter().filter(|c| c.has(flags::STEPPED)).any(|c| c.u_ctrl[1] > 0.1),
        "the robot moved"
    );

    let r = replay(&rec, None).unwrap();
    assert_eq!(r.steps, stepped);
    assert_eq!(r.identical, r.steps, "first difference at {:?}", r.first_difference_cycle);
    assert_eq!(r.max_abs_diff, [0.0; 4]);

    // a different recorded gain changes the commands: the comparison can fail
    let mut altered = rec.clone();
    for (_, text) in altered.configs.iter_mut() {
        *text = text.replace("[obqac]\n", "[obqac]\nk2 = 0.5\n");
        if !text.contains("k2 = 0.5") {
            text.push_str("\n[obqac]\nk2 = 0.5\n");
        }
    }
    let r2 = replay(&altered, None).unwrap();
    assert!(r2.identical < r2.steps / 2, "{r2:?}");
    assert!(r2.max_abs_diff.iter().any(|d| *d > 1e-6));

    // the report of the same file
    let (m, log, _) = run_metrics(&rec).unwrap();
    assert_eq!(m.k, log.len());
    assert!(m.k > 500 && m.rms_pos_err_m.is_finite());
    let stats = loop_stats(&rec.cycles);
    assert_eq!(stats.cycles, 600);
    assert_eq!(stats.gaps, 0);
    assert_eq!(stats.lateness_ns.max, 50_000);
    assert_eq!(stats.wake_to_publish_ns.p50, 150_000);
    assert_eq!(stats.generations, [1, 2]);

    // the bounded-error criterion of the recorded run, as `obqac report` prints it
    assert!(m.bounded && m.tail_pos_err_m <= m.tail_max_pos_err_m, "{m:?}");
    let report = |extra: &[&str]| -> serde_json::Value {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_obqac"))
            .args(["report", path.to_str().unwrap(), "--json"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let doc = report(&[]);
    assert_eq!(
        (doc["metrics"]["bounded"].as_bool(), doc["metrics"]["bounded_within_m"].as_f64()),
        (Some(true), Some(0.5))
    );
    assert_eq!(doc["metrics"]["tail_pos_err_m"].as_f64(), Some(m.tail_pos_err_m));
    let half = format!("{}", m.tail_max_pos_err_m / 2.0);
    assert_eq!(report(&["--bounded-within", &half])["metrics"]["bounded"], false, "a tighter bound fails");
    std::fs::remove_dir_all(&dir).unwrap();
}
