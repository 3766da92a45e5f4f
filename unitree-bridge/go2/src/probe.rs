//! `obqac-go2-bridge --probe SECONDS`: listens to the robot without commanding it (no writer is
//! created, so nothing can move it) and says what arrived: the answer of `obqac doctor` on a Go2,
//! which keeps the tool itself free of a DDS stack.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::config::Go2Config;
use crate::dds::{DdsError, Endpoints, participant, take_all};
use crate::sport::{go1_mode, walk_capable};
use crate::wire::*;

/// What a probe heard, printed as one JSON line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ProbeReport {
    /// `SportModeState_` samples received (any means the robot's participant was discovered on
    /// the interface and its sport state matched).
    pub sport_states: u64,
    /// `LowState_` samples received.
    pub low_states: u64,
    /// Time to the first sport state, ms.
    pub first_after_ms: Option<u64>,
    /// The newest sport mode (the Go2's number).
    pub mode: Option<u8>,
    /// The same mode as the stack reads it (the Go1's number).
    pub go1_mode: Option<u8>,
    /// The robot can walk on `Move` in that mode.
    pub walk_capable: Option<bool>,
    /// Battery state of charge, percent.
    pub soc: Option<u8>,
    /// Battery voltage, V.
    pub power_v: Option<f32>,
}

/// Listens on `[go2]`'s domain and interface until both state topics arrived (and 0.2 s more to
/// count), or `timeout` passes.
pub fn probe(cfg: &Go2Config, timeout: Duration) -> Result<ProbeReport, DdsError> {
    let e = Endpoints::new(participant(cfg.domain(), &cfg.network_interface)?)?;
    let mut sport = e.reader::<SportModeState>(TOPIC_SPORT_MODE_STATE, TYPE_SPORT_MODE_STATE, 1)?;
    let mut low = e.reader::<LowState>(TOPIC_LOW_STATE, TYPE_LOW_STATE, 1)?;
    let t0 = Instant::now();
    let mut until = t0 + timeout;
    let mut r = ProbeReport::default();
    while Instant::now() < until {
        let mut newest = None;
        r.sport_states += take_all(&mut sport, |s| newest = Some(s)).samples;
        if let Some(s) = newest {
            r.first_after_ms.get_or_insert(t0.elapsed().as_millis() as u64);
            r.mode = Some(s.mode);
            r.go1_mode = Some(go1_mode(s.mode));
            r.walk_capable = Some(walk_capable(s.mode));
        }
        r.low_states += take_all(&mut low, |l| {
            r.soc = Some(l.bms_state.soc);
            r.power_v = Some(l.power_v);
        })
        .samples;
        if r.sport_states > 0 && r.low_states > 0 {
            until = until.min(Instant::now() + Duration::from_millis(200));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(r)
}
