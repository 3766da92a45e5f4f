//! `obqac`, the tool of the obqac stack: every subcommand (sim, compare, reach, report, replay,
//! demo, ctl, config check), the figures, parallel Monte Carlo trials and the process launcher
//! that the demo and the hardware-in-the-loop tests use. The controllers and the simulator are
//! [`obqac_core`]'s; the real-time daemon is [`obqac_daemon`]'s.

pub mod args;
pub mod commands;
pub mod plots;
pub mod stack;
pub mod train;
pub mod trials;
