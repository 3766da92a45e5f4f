//! The integration tests of this crate, as one test binary: real processes, real DDS traffic on
//! loopback (`lo`, a DDS domain id of its own per test), a private iceoryx2 prefix per test.

mod bridge_with_fake_go2;
mod common;
mod cyclone_interop;
#[path = "../../../../tests/interop/peer.rs"]
mod peer;
