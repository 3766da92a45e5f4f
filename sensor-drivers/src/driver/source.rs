//! Where a driver's bytes come from: the serial port (reopened with back-off) or a recording,
//! and the pacing of a `--realtime` replay.

use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::config::Backoff;
use crate::serial::{ReadOutcome, SerialLink};

/// Where the bytes come from.
pub enum Source {
    /// A serial device (or pseudo-terminal), reopened on failure.
    Serial(SerialLink),
    /// A recorded byte stream.
    Replay(Replay),
}

/// A recorded byte stream, read in chunks; paced to real time when asked.
pub struct Replay {
    file: File,
    chunk: usize,
    /// Replay pacing, if `--realtime`.
    pub pacer: Option<Pacer>,
    done: bool,
}

impl Replay {
    /// Opens a recording; `realtime` paces it at `baud` or by the samples' sensor time.
    pub fn open(path: &Path, realtime: bool, baud: u32) -> std::io::Result<Self> {
        Ok(Self {
            file: File::open(path)?,
            chunk: if realtime { 64 } else { 1 << 16 },
            pacer: realtime.then(|| Pacer::new(baud)),
            done: false,
        })
    }
}

impl Source {
    /// A serial link.
    pub fn serial(device: &Path, baud: u32, backoff: Backoff) -> Self {
        Source::Serial(SerialLink::new(device, baud, backoff))
    }

    /// Reads the next bytes.
    pub fn read(&mut self, buf: &mut [u8]) -> ReadOutcome {
        match self {
            Source::Serial(s) => s.read(buf),
            Source::Replay(r) => {
                if r.done {
                    return ReadOutcome::Closed;
                }
                let n = r.chunk.min(buf.len());
                match r.file.read(&mut buf[..n]) {
                    Ok(0) | Err(_) => {
                        r.done = true;
                        ReadOutcome::Closed
                    }
                    Ok(n) => {
                        if let Some(p) = r.pacer.as_mut() {
                            p.bytes(n);
                        }
                        ReadOutcome::Data(n)
                    }
                }
            }
        }
    }

    /// True for a live serial port (not a replay).
    pub fn is_live(&self) -> bool {
        matches!(self, Source::Serial(_))
    }

    /// True for a replay that reached its end.
    pub fn finished(&self) -> bool {
        matches!(self, Source::Replay(r) if r.done)
    }

    /// True while bytes can arrive.
    pub fn is_open(&self) -> bool {
        match self {
            Source::Serial(s) => s.is_open(),
            Source::Replay(r) => !r.done,
        }
    }

    /// Times the port was opened.
    pub fn open_count(&self) -> u64 {
        match self {
            Source::Serial(s) => s.open_count,
            Source::Replay(_) => 1,
        }
    }

    /// The replay pacer, if any.
    pub fn pacer(&mut self) -> Option<&mut Pacer> {
        match self {
            Source::Replay(r) => r.pacer.as_mut(),
            Source::Serial(_) => None,
        }
    }
}

/// Paces a replay: by the samples' own clock when they have one, else by the line rate.
#[derive(Debug)]
pub struct Pacer {
    start: Instant,
    /// The clock pacing follows (the first one seen) and its reading at `start`.
    origin: Option<(u8, f64)>,
    last_offset: f64,
    bytes: u64,
    baud: u32,
}

impl Pacer {
    /// A pacer starting now.
    pub fn new(baud: u32) -> Self {
        Self { start: Instant::now(), origin: None, last_offset: 0.0, bytes: 0, baud }
    }

    fn bytes(&mut self, n: usize) {
        self.bytes += n as u64;
        if self.origin.is_none() {
            // 10 bits per byte on an 8N1 line.
            let due = Duration::from_secs_f64(self.bytes as f64 * 10.0 / self.baud as f64);
            sleep_until(self.start + due);
        }
    }

    /// Waits until a sample stamped `t_s` on clock `clock` (an id: a stream may carry several,
    /// e.g. VectorNav TimeStartup and GPS time of week; only the first one seen paces) is due.
    /// A jump back or a gap of more than a minute (midnight, a new recording) restarts the pacing.
    pub fn sample(&mut self, clock: u8, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        let (c, first) = *self.origin.get_or_insert((clock, t_s));
        if c != clock {
            return;
        }
        let mut offset = t_s - first;
        if offset < self.last_offset - 1e-6 || offset > self.last_offset + 60.0 {
            self.origin = Some((clock, t_s));
            self.start = Instant::now();
            offset = 0.0;
        }
        self.last_offset = offset;
        sleep_until(self.start + Duration::from_secs_f64(offset));
    }
}

fn sleep_until(t: Instant) {
    let now = Instant::now();
    if t > now {
        std::thread::sleep(t - now);
    }
}
