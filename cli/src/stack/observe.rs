//! Watching a running stack from outside: the controller's per-cycle status paired with the fake
//! robot's ground truth, turned into the same step records and metrics as `obqac sim`, plus
//! operator commands.

use std::collections::VecDeque;
use std::time::Duration;

use obqac_ipc::services::{CONTROLLER_STATUS, GNSS_FIX, GROUND_TRUTH, ROBOT_STATE};
use obqac_ipc::{
    ControllerState, ControllerStatus, CtlClient, CtlCommand, CtlReply, GnssFix, GroundTruth, IpcConfig,
    RobotState, TopicSubscriber, create_node,
};

use obqac_core::analysis::metrics::StepRecord;

/// Ground-truth samples kept for matching a status to the truth at its cycle time.
const TRUTH_HISTORY: usize = 256;
/// Robot states and GNSS fixes kept (4 s of robot states at 500 Hz): enough to find the sample
/// that brought a fault after the hold it caused is seen.
const INPUT_HISTORY: usize = 2048;

/// Subscribes to the stack's status, ground truth, robot state and GNSS fixes, and talks to its
/// daemon.
pub struct Observer {
    _node: iceoryx2::node::Node<obqac_ipc::services::Svc>,
    status: TopicSubscriber<ControllerStatus>,
    truth: TopicSubscriber<GroundTruth>,
    robot: TopicSubscriber<RobotState>,
    gnss: TopicSubscriber<GnssFix>,
    ctl: CtlClient,
    truth_history: VecDeque<GroundTruth>,
    /// Every status seen, newest last (bounded by the run length).
    pub statuses: Vec<ControllerStatus>,
    /// Step records of the cycles spent tracking: truth at the cycle vs the cycle's reference;
    /// `fallback` marks a cycle that published hold instead (a missed deadline).
    pub records: Vec<StepRecord>,
    /// Newest robot state.
    pub robot_state: Option<RobotState>,
    /// The robot states seen, newest last (the newest `INPUT_HISTORY`).
    pub robot_history: VecDeque<RobotState>,
    /// The GNSS fixes seen, newest last (the newest `INPUT_HISTORY`).
    pub fixes: VecDeque<GnssFix>,
}

impl Observer {
    /// Connects to the stack of prefix `prefix`.
    pub fn new(prefix: &str) -> anyhow::Result<Self> {
        let ipc = IpcConfig { prefix: prefix.to_string() };
        let node = create_node(&ipc, &format!("observer_{}", std::process::id()))?;
        let status = TopicSubscriber::new(&node, CONTROLLER_STATUS)?;
        let truth = TopicSubscriber::new(&node, GROUND_TRUTH)?;
        let robot = TopicSubscriber::new(&node, ROBOT_STATE)?;
        let gnss = TopicSubscriber::new(&node, GNSS_FIX)?;
        let ctl = CtlClient::new(&node, &ipc).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Self {
            _node: node,
            status,
            truth,
            robot,
            gnss,
            ctl,
            truth_history: VecDeque::with_capacity(TRUTH_HISTORY),
            statuses: Vec::new(),
            records: Vec::new(),
            robot_state: None,
            robot_history: VecDeque::with_capacity(INPUT_HISTORY),
            fixes: VecDeque::with_capacity(INPUT_HISTORY),
        })
    }

    /// Takes every pending sample. Call at least every few milliseconds while the stack runs.
    pub fn poll(&mut self) -> anyhow::Result<()> {
        self.truth.drain(|t| push_bounded(&mut self.truth_history, t, TRUTH_HISTORY))?;
        self.robot.drain(|r| push_bounded(&mut self.robot_history, r, INPUT_HISTORY))?;
        self.robot_state = self.robot_history.back().copied().or(self.robot_state);
        self.gnss.drain(|f| push_bounded(&mut self.fixes, f, INPUT_HISTORY))?;
        let mut fresh = Vec::new();
        self.status.drain(|s| fresh.push(s))?;
        for s in fresh {
            if ControllerState::from_u8(s.state) == ControllerState::Tracking
                && let Some(truth) = self.truth_at(s.t_ns)
            {
                self.records.push(StepRecord {
                    k: self.records.len(),
                    q: truth.q,
                    p: s.reference,
                    u: s.u,
                    slack: [0.0; 4],
                    compute_ns: s.compute_ns,
                    // a tracking cycle that published hold (missed deadline): the command was zero
                    fallback: s.hold_causes != 0,
                });
            }
            self.statuses.push(s);
        }
        Ok(())
    }

    /// Polls for `d`, every 2 ms.
    pub fn poll_for(&mut self, d: Duration) -> anyhow::Result<()> {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < d {
            self.poll()?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    /// The ground-truth sample nearest in time to `t_ns`.
    pub fn truth_at(&self, t_ns: u64) -> Option<GroundTruth> {
        self.truth_history.iter().min_by_key(|t| t.t_ns.abs_diff(t_ns)).copied()
    }

    /// The ground-truth samples kept (the newest `TRUTH_HISTORY`), oldest first.
    pub fn truths(&self) -> impl Iterator<Item = &GroundTruth> {
        self.truth_history.iter()
    }

    /// The newest ground truth.
    pub fn truth(&self) -> Option<GroundTruth> {
        self.truth_history.back().copied()
    }

    /// The newest status.
    pub fn last_status(&self) -> Option<&ControllerStatus> {
        self.statuses.last()
    }

    /// Sends an operator command and returns the daemon's reply.
    pub fn ctl(&mut self, command: CtlCommand) -> anyhow::Result<CtlReply> {
        self.ctl.call(command, Duration::from_secs(2)).map_err(|e| anyhow::anyhow!("{e}"))
    }
}

/// Appends `x`, dropping the oldest entry when `q` holds `cap`.
fn push_bounded<T>(q: &mut VecDeque<T>, x: T, cap: usize) {
    if q.len() == cap {
        q.pop_front();
    }
    q.push_back(x);
}
