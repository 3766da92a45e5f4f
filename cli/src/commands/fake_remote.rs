//! `obqac fake-remote`: presses buttons and moves sticks on the fake Go1's simulated remote (the
//! HighState `wirelessRemote` block of `obqac-fake-go1`), for trying `[remote]` on the demo stack
//! and in the HIL tests. Holds the input for `--for` seconds, then releases (all zero) and exits.
//! Simulation only: a real robot's remote is in the operator's hand.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use obqac_ipc::{IpcConfig, RemoteInput, RemoteInputMode};

use super::{CliError, load_config};
use crate::stack::FakeRemote;

/// Arguments of `obqac fake-remote`.
#[derive(Args, Debug, Clone)]
pub struct FakeRemoteArgs {
    /// The stack's configuration file (its `[ipc] prefix` names the stack).
    #[arg(long)]
    pub config: PathBuf,
    /// Buttons to hold, joined by `+` (`L1+X`; names as in `[remote]`).
    #[arg(long, value_name = "COMBO")]
    pub press: Option<String>,
    /// Sticks `lx,rx,ry,ly`, each in -1..1 (one argument: `--sticks 0,0,0.6,0`).
    #[arg(long, value_name = "LX,RX,RY,LY", value_delimiter = ',', allow_hyphen_values = true)]
    pub sticks: Option<Vec<f32>>,
    /// Send random bytes in every HighState instead (a garbled block).
    #[arg(long, conflicts_with_all = ["press", "sticks"])]
    pub garbage: bool,
    /// How long to hold the input before releasing it, s.
    #[arg(long = "for", value_name = "S", default_value_t = 0.5)]
    pub hold_s: f64,
}

/// The button bits of `text` (any names of `joystick.h`: Unitree's own combinations may be sent too,
/// this is a simulated remote).
fn buttons(text: &str) -> Result<u16, CliError> {
    let mut bits = 0;
    for word in text.split('+').map(str::trim) {
        let (_, bit) = obqac_ipc::remote::Buttons::NAMES
            .iter()
            .find(|(n, _)| *n == word)
            .ok_or_else(|| CliError::Usage(format!("--press: `{word}` is not a button name")))?;
        bits |= bit;
    }
    Ok(bits)
}

/// Runs `obqac fake-remote`.
pub fn run(args: &FakeRemoteArgs) -> Result<(), CliError> {
    if !(args.hold_s.is_finite() && (0.0..=3600.0).contains(&args.hold_s)) {
        return Err(CliError::Usage(format!("--for {}: must be in [0, 3600] s", args.hold_s)));
    }
    let file = load_config(Some(&args.config))?;
    let ipc: IpcConfig = file.section("ipc").map_err(CliError::usage)?;
    let mut input = RemoteInput::default();
    if let Some(p) = &args.press {
        input.buttons = buttons(p)?;
    }
    if let Some(s) = &args.sticks {
        input.sticks = <[f32; 4]>::try_from(s.as_slice()).map_err(|_| {
            CliError::Usage(format!("--sticks: 4 values lx,rx,ry,ly expected, {} given", s.len()))
        })?;
    }
    if args.garbage {
        input.mode = RemoteInputMode::Random as u8;
    }
    let mut remote = FakeRemote::new(&ipc)?;
    remote.send(input)?;
    std::thread::sleep(Duration::from_secs_f64(args.hold_s));
    remote.send(RemoteInput::default())?;
    // give the fake robot a few replies to take the release before the publisher goes
    std::thread::sleep(Duration::from_millis(100));
    Ok(())
}
