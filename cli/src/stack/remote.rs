//! The fake Go1's simulated remote in the operator's (or a test's) hand: publishes
//! [`RemoteInput`] on `sim/remote`, which `obqac-fake-go1` writes into the `wirelessRemote` block
//! of every HighState it sends. Simulation only: a real Go1's block comes from its real remote.

use obqac_ipc::services::{REMOTE_INPUT, Svc};
use obqac_ipc::{IpcConfig, RemoteInput, TopicPublisher, create_node};

/// A publisher of the simulated remote's input (kept while the input should last).
pub struct FakeRemote {
    _node: iceoryx2::node::Node<Svc>,
    publisher: TopicPublisher<RemoteInput>,
    seq: u64,
}

impl FakeRemote {
    /// Connects to the stack of `ipc`.
    pub fn new(ipc: &IpcConfig) -> anyhow::Result<Self> {
        let node = create_node(ipc, &format!("fake_remote_{}", std::process::id()))?;
        let publisher = TopicPublisher::new(&node, REMOTE_INPUT)?;
        Ok(Self { _node: node, publisher, seq: 0 })
    }

    /// Publishes `input` (its `seq` is set here).
    pub fn send(&mut self, mut input: RemoteInput) -> anyhow::Result<()> {
        self.seq += 1;
        input.seq = self.seq;
        self.publisher.publish(input)?;
        Ok(())
    }

    /// Holds `buttons`, sticks at rest.
    pub fn buttons(&mut self, buttons: u16) -> anyhow::Result<()> {
        self.send(RemoteInput { buttons, ..RemoteInput::default() })
    }

    /// Moves the sticks `(lx, rx, ry, ly)`, no button.
    pub fn sticks(&mut self, sticks: [f32; 4]) -> anyhow::Result<()> {
        self.send(RemoteInput { sticks, ..RemoteInput::default() })
    }
}
