//! Watching a running stack from outside: the controller's per-cycle status paired with the fake
//! robot's ground truth, turned into the same step records and metrics as `obqac sim`, plus
//! operator commands.

use std::collections::VecDeque;
use std::time::Duration;

use obqac_ipc::services::{CONTROLLER_STATUS, GROUND_TRUTH, ROBOT_STATE};
use obqac_ipc::{
    ControllerState, ControllerStatus, CtlClient, CtlCommand, CtlReply, GroundTruth, IpcConfig, RobotState,
    TopicSubscriber, create_node,
};

use obqac_core::analysis::metrics::StepRecord;

/// Ground-truth samples kept for matching a status to the truth at its cycle time.
const TRUTH_HISTORY: usize = 256;

/// Subscribes to the stack's status, ground truth and robot state, and talks to its daemon.
pub struct Observer {
    _node: iceoryx2::node::Node<obqac_ipc::services::Svc>,
    status: TopicSubscriber<ControllerStatus>,
    truth: TopicSubscriber<GroundTruth>,
    robot: TopicSubscriber<RobotState>,
    ctl: CtlClient,
    truth_history: VecDeque<GroundTruth>,
    /// Every status seen, newest last (bounded by the run length).
    pub statuses: Vec<ControllerStatus>,
    /// Step records of the cycles spent tracking: truth at the cycle vs the cycle's reference;
    /// `fallback` marks a cycle that published hold instead (a missed deadline).
    pub records: Vec<StepRecord>,
    /// Newest robot state.
    pub robot_state: Option<RobotState>,
}

impl Observer {
    /// Connects to the stack of prefix `prefix`.
    pub fn new(prefix: &str) -> anyhow::Result<Self> {
        let ipc = IpcConfig { prefix: prefix.to_string() };
        let node = create_node(&ipc, &format!("observer_{}", std::process::id()))?;
        let status = TopicSubscriber::new(&node, CONTROLLER_STATUS)?;
        let truth = TopicSubscriber::new(&node, GROUND_TRUTH)?;
        let robot = TopicSubscriber::new(&node, ROBOT_STATE)?;
        let ctl = CtlClient::new(&node, &ipc).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Self {
            _node: node,
            status,
            truth,
            robot,
            ctl,
            truth_history: VecDeque::with_capacity(TRUTH_HISTORY),
            statuses: Vec::new(),
            records: Vec::new(),
            robot_state: None,
        })
    }

    /// Takes every pending sample. Call at least every few milliseconds while the stack runs.
    pub fn poll(&mut self) -> anyhow::Result<()> {
        let hist = &mut self.truth_history;
        self.truth.drain(|t| {
            if hist.len() == TRUTH_HISTORY {
                hist.pop_front();
            }
            hist.push_back(t);
        })?;
        if let Some(r) = self.robot.latest()? {
            self.robot_state = Some(r);
        }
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
