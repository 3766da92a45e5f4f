//! From NMEA sentences to [`GnssFix`] epochs: the quality gate, the GST and RMC merge, the date,
//! and the ENU conversion. One GGA is one epoch and is published as soon as it is decoded (GST
//! and RMC of an epoch may come before or after it; a GST is attached when its time is within
//! `gps.gst_max_age_s` of the GGA's, since NavCom sends GST at 1 Hz only).

use obqac_ipc::GnssFix;

use crate::config::GpsConfig;
use crate::framing::{Reject, RejectCounts, RxBuffer, Step};
use crate::geodesy::Datum;
use crate::nmea::{self, Gga, Gst, Sentence, frame};
use crate::plausibility::{self, Implausible};
use crate::ratelog::RateLimit;

/// The stack's one GNSS quality rank (shared with the controller's pose check).
pub use obqac_ipc::gnss_quality_rank as quality_rank;

use obqac_core::gnss::passes;

/// The GGA code of a plain GPS fix: as a gate minimum, any fix at all.
const GPS: u8 = 1;
/// The GGA code of a DGPS fix: as a gate minimum, any differential fix.
const DGPS: u8 = 2;

/// The gate's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Lowest acceptable quality (GGA code; compared by [`quality_rank`]).
    pub min_quality: u8,
    /// Largest correction age, s.
    pub max_correction_age_s: f64,
    /// Differential fixes must report an age.
    pub require_correction_age: bool,
}

impl Gate {
    /// The gate of a `[gps]` section.
    pub fn from_config(c: &GpsConfig) -> Self {
        Self {
            min_quality: c.min_quality,
            max_correction_age_s: c.max_correction_age_s,
            require_correction_age: c.require_correction_age,
        }
    }

    /// True when a fix of `quality` with `correction_age` may be used for control. Never for
    /// quality 0: NavCom repeats the last position with quality 0 when the fix is lost.
    pub fn accepts(&self, quality: u8, correction_age_s: Option<f64>) -> bool {
        if !passes(quality, self.min_quality) {
            return false;
        }
        match correction_age_s {
            Some(age) => age <= self.max_correction_age_s,
            // a differential fix (DGPS or better) must say how old its corrections are
            None => !(self.require_correction_age && passes(quality, DGPS)),
        }
    }
}

/// Days since 1970-01-01 of a `yyyymmdd` date (proleptic Gregorian).
pub fn days_from_date(yyyymmdd: u32) -> i64 {
    obqac_core::time::days_from_civil((yyyymmdd / 10000) as i64, (yyyymmdd / 100) % 100, yyyymmdd % 100)
}

/// `yyyymmdd` of days since 1970-01-01.
pub fn date_from_days(days: i64) -> u32 {
    let (y, m, d) = obqac_core::time::civil_from_days(days);
    (y * 10000 + i64::from(m) * 100 + i64::from(d)) as u32
}

/// Epoch assembly state: what earlier sentences said that a GGA needs.
#[derive(Debug, Clone, Default)]
pub struct EpochState {
    last_rmc: Option<(f64, u32)>,
    last_gst: Option<Gst>,
    last_velocity_time: Option<f64>,
}

impl EpochState {
    /// Date of a GGA at `utc_s` from the last RMC, across midnight in either direction.
    fn date_for(&self, utc_s: f64) -> u32 {
        let Some((rmc_s, date)) = self.last_rmc else { return 0 };
        let shift = if utc_s + 43200.0 < rmc_s {
            1
        } else if utc_s > rmc_s + 43200.0 {
            -1
        } else {
            0
        };
        if shift == 0 { date } else { date_from_days(days_from_date(date) + shift) }
    }

    fn gst_for(&self, utc_s: Option<f64>, max_age_s: f64) -> Option<Gst> {
        let g = self.last_gst?;
        let (Some(t), Some(tg)) = (utc_s, g.utc_s) else { return None };
        let mut dt = t - tg;
        if dt < -43200.0 {
            dt += 86400.0;
        }
        (-max_age_s..=max_age_s).contains(&dt).then_some(g)
    }
}

/// Builds the published fix of one GGA.
pub fn fix_from_gga(
    gga: &Gga,
    state: &EpochState,
    gate: &Gate,
    datum: &Datum,
    gst_max_age_s: f64,
) -> GnssFix {
    fix_from_gga_checked(gga, state, gate, datum, gst_max_age_s).0
}

/// [`fix_from_gga`], also saying why a position was withheld as physically implausible (see
/// [`crate::plausibility`]): such a fix carries no position (lat/lon/altitude/ENU are NaN, like
/// quality 0) and is never valid, but keeps its quality, time and the other fields.
pub fn fix_from_gga_checked(
    gga: &Gga,
    state: &EpochState,
    gate: &Gate,
    datum: &Datum,
    gst_max_age_s: f64,
) -> (GnssFix, Option<Implausible>) {
    let quality = gga.quality.unwrap_or(0);
    let mut fix = GnssFix {
        utc_time_s: gga.utc_s.unwrap_or(f64::NAN),
        utc_date: gga.utc_s.map(|t| state.date_for(t)).unwrap_or(0),
        quality,
        sats: gga.sats.unwrap_or(0),
        hdop: gga.hdop.unwrap_or(f64::NAN),
        correction_age_s: gga.correction_age_s.unwrap_or(f64::NAN),
        station_id: gga.station_id.unwrap_or(0),
        ..GnssFix::default()
    };
    let mut implausible = None;
    // Never a position from quality 0 (or an unknown quality): receivers repeat stale ones.
    if let (true, Some(lat), Some(lon)) = (passes(quality, GPS), gga.lat_deg, gga.lon_deg) {
        let h = gga.alt_msl_m.map(|a| a + gga.geoid_sep_m.unwrap_or(0.0));
        let checked = plausibility::check_gga(gga).and_then(|()| {
            let enu = datum.to_enu(lat, lon, h.unwrap_or(datum.height_m));
            let mut with_enu = fix;
            with_enu.enu = [enu[0], enu[1], if h.is_some() { enu[2] } else { f64::NAN }];
            plausibility::check_enu(&with_enu, h.is_some()).map(|()| with_enu.enu)
        });
        match checked {
            Ok(enu) => {
                fix.lat_deg = lat;
                fix.lon_deg = lon;
                fix.alt_msl_m = gga.alt_msl_m.unwrap_or(f64::NAN);
                fix.geoid_sep_m = gga.geoid_sep_m.unwrap_or(f64::NAN);
                fix.enu = enu;
                if gate.accepts(quality, gga.correction_age_s) {
                    fix.flags |= GnssFix::FLAG_POSITION_VALID;
                }
            }
            Err(why) => implausible = Some(why),
        }
    }
    if let Some(g) = state.gst_for(gga.utc_s, gst_max_age_s) {
        fix.sigma_enu = [
            g.sigma_lon_m.unwrap_or(f64::NAN),
            g.sigma_lat_m.unwrap_or(f64::NAN),
            g.sigma_alt_m.unwrap_or(f64::NAN),
        ];
        fix.flags |= GnssFix::FLAG_HAS_GST;
    }
    if state.last_velocity_time.is_some() && state.last_velocity_time == gga.utc_s {
        fix.flags |= GnssFix::FLAG_HAS_VELOCITY;
    }
    (fix, implausible)
}

/// What a decoded frame was, for callers that want more than fixes (tests, the corpus check).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GpsEvent<'a> {
    /// A GGA produced this fix.
    Fix(&'a GnssFix, &'a [u8]),
    /// Another accepted sentence.
    Sentence(&'a Sentence, &'a [u8]),
    /// A rejected frame (the bytes, for logs).
    Rejected(Reject, &'a [u8]),
}

/// Streaming GPS decoder: bytes in, fixes out. Never panics and never stops on bad input.
#[derive(Debug)]
pub struct GpsDecoder {
    rx: RxBuffer,
    /// Accepted and rejected frame counts.
    pub counts: RejectCounts,
    state: EpochState,
    gate: Gate,
    datum: Datum,
    gst_max_age_s: f64,
    seq: u64,
    log_limit: RateLimit,
    implausible_log: RateLimit,
}

impl GpsDecoder {
    /// A decoder with the `[gps]` gate and datum.
    pub fn new(cfg: &GpsConfig) -> Self {
        Self::with(Gate::from_config(cfg), cfg.datum(), cfg.gst_max_age_s)
    }

    /// A decoder with an explicit gate and datum.
    pub fn with(gate: Gate, datum: Datum, gst_max_age_s: f64) -> Self {
        Self {
            rx: RxBuffer::new(frame::MAX_SENTENCE * 4),
            counts: RejectCounts::default(),
            state: EpochState::default(),
            gate,
            datum,
            gst_max_age_s,
            seq: 0,
            log_limit: RateLimit::new(1_000_000_000),
            implausible_log: RateLimit::new(1_000_000_000),
        }
    }

    /// Forgets partial input and epoch state (after a reopen).
    pub fn reset(&mut self) {
        self.rx.clear();
        self.state = EpochState::default();
    }

    /// Feeds one read's bytes received at `t_ns`; calls `on_fix` for every GGA epoch.
    pub fn push(&mut self, bytes: &[u8], t_ns: u64, mut on_fix: impl FnMut(&GnssFix)) {
        self.push_events(bytes, t_ns, |ev| {
            if let GpsEvent::Fix(f, _) = ev {
                on_fix(f)
            }
        });
    }

    /// Like [`Self::push`] but reports every frame.
    pub fn push_events(&mut self, bytes: &[u8], t_ns: u64, mut on_event: impl FnMut(GpsEvent<'_>)) {
        self.rx.push(bytes, t_ns);
        loop {
            let data = self.rx.data();
            if data.is_empty() {
                break;
            }
            match frame::extract(data) {
                Step::Frame { start, end, consumed } => {
                    let t = self.rx.stamp(start);
                    let line = &self.rx.data()[start..end];
                    Self::handle(
                        line,
                        t,
                        &mut self.state,
                        &mut self.counts,
                        &mut self.seq,
                        &self.gate,
                        &self.datum,
                        self.gst_max_age_s,
                        &mut self.log_limit,
                        &mut self.implausible_log,
                        &mut on_event,
                    );
                    self.rx.consume(consumed);
                }
                Step::Reject { start, consumed, why } => {
                    self.counts.reject(why);
                    let bad = &data[start..consumed.min(data.len())];
                    if let Some(n) = self.log_limit.allow(t_ns) {
                        tracing::debug!(
                            reason = why.name(),
                            suppressed = n,
                            "rejected NMEA frame {:?}",
                            printable(bad)
                        );
                    }
                    on_event(GpsEvent::Rejected(why, bad));
                    self.rx.consume(consumed);
                }
                Step::Skip { consumed, garbage } => {
                    self.counts.garbage_bytes += garbage as u64;
                    self.rx.consume(consumed);
                }
                Step::NeedMore { start } => {
                    self.rx.consume(start);
                    break;
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn handle(
        line: &[u8],
        t_ns: u64,
        state: &mut EpochState,
        counts: &mut RejectCounts,
        seq: &mut u64,
        gate: &Gate,
        datum: &Datum,
        gst_max_age_s: f64,
        log_limit: &mut RateLimit,
        implausible_log: &mut RateLimit,
        on_event: &mut impl FnMut(GpsEvent<'_>),
    ) {
        let Some((body, _)) = frame::split_sentence(line) else { return };
        let sentence = match nmea::parse(body) {
            Ok(s) => s,
            Err(_) => {
                counts.reject(Reject::Syntax);
                if let Some(n) = log_limit.allow(t_ns) {
                    tracing::debug!(suppressed = n, "NMEA sentence with bad fields {:?}", printable(line));
                }
                on_event(GpsEvent::Rejected(Reject::Syntax, line));
                return;
            }
        };
        match &sentence {
            Sentence::Gga(g) => {
                let (mut fix, implausible) = fix_from_gga_checked(g, state, gate, datum, gst_max_age_s);
                match implausible {
                    None => counts.ok += 1,
                    Some(why) => {
                        counts.reject(Reject::Implausible);
                        if let Some(n) = implausible_log.allow(t_ns) {
                            tracing::warn!(
                                suppressed = n,
                                "implausible GGA: {why}; position withheld (fix published as invalid): {:?}",
                                printable(line)
                            );
                        }
                    }
                }
                fix.t_rx_ns = t_ns;
                fix.seq = *seq;
                *seq += 1;
                on_event(GpsEvent::Fix(&fix, line));
                return;
            }
            Sentence::Rmc(r) => {
                if let (Some(t), Some(d)) = (r.utc_s, r.date) {
                    state.last_rmc = Some((t, d));
                }
                if r.sog_mps.is_some() && r.cog_deg.is_some() {
                    state.last_velocity_time = r.utc_s;
                }
            }
            Sentence::Vtg(v) if v.sog_mps.is_some() && v.cog_true_deg.is_some() => {
                // VTG has no time: it belongs to the epoch of the last RMC.
                state.last_velocity_time = state.last_rmc.map(|(t, _)| t);
            }
            Sentence::Gst(g) => state.last_gst = Some(*g),
            _ => {}
        }
        counts.ok += 1;
        on_event(GpsEvent::Sentence(&sentence, line));
    }
}

/// Bytes as text for logs, non-printable ones escaped, at most 100 of them.
pub fn printable(b: &[u8]) -> String {
    b.iter().take(100).flat_map(|&c| core::ascii::escape_default(c)).map(char::from).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoder(min_quality: u8) -> GpsDecoder {
        let gate = Gate { min_quality, max_correction_age_s: 6.0, require_correction_age: false };
        GpsDecoder::with(gate, Datum { lat_deg: 41.575, lon_deg: -93.75, height_m: 250.0 }, 1.5)
    }

    fn fixes(d: &mut GpsDecoder, text: &str) -> Vec<GnssFix> {
        let mut out = vec![];
        d.push(text.as_bytes(), 7, |f| out.push(*f));
        out
    }

    const RTK4: &str =
        "$GNGGA,133859.80,4134.50180205,N,09345.03586649,W,4,19,0.7,280.827,M,-31.442,M,5.8,0002*6D\r\n";

    #[test]
    fn quality_ranking_and_gate() {
        let g = Gate { min_quality: 4, max_correction_age_s: 5.0, require_correction_age: false };
        assert!(g.accepts(4, Some(1.0)));
        assert!(!g.accepts(5, Some(1.0)));
        assert!(!g.accepts(4, Some(6.0)));
        assert!(!g.accepts(0, None));
        let g = Gate { min_quality: 5, ..g };
        assert!(g.accepts(5, None) && g.accepts(4, None) && !g.accepts(2, None));
        let g = Gate { min_quality: 1, require_correction_age: true, ..g };
        assert!(g.accepts(1, None) && !g.accepts(2, None) && !g.accepts(6, None) && !g.accepts(8, None));
    }

    #[test]
    fn rtk_fixed_epoch_is_valid_with_enu_and_all_fields() {
        let mut d = decoder(4);
        let f = fixes(&mut d, RTK4);
        assert_eq!(f.len(), 1);
        let f = f[0];
        assert!(f.position_valid());
        assert_eq!((f.quality, f.sats, f.station_id, f.t_rx_ns, f.seq), (4, 19, 2, 7, 0));
        assert_eq!(f.correction_age_s, 5.8);
        assert!((f.lat_deg - (41.0 + 34.50180205 / 60.0)).abs() < 1e-12);
        let enu = Datum { lat_deg: 41.575, lon_deg: -93.75, height_m: 250.0 }.to_enu(
            f.lat_deg,
            f.lon_deg,
            280.827 - 31.442,
        );
        assert_eq!(f.enu, enu);
        assert!(f.sigma_enu[0].is_nan());
    }

    #[test]
    fn float_is_gated_unless_allowed_and_quality_zero_has_no_position() {
        let float =
            "$GNGGA,133859.80,4134.50180205,N,09345.03586649,W,5,19,0.7,280.827,M,-31.442,M,5.8,0002*6C\r\n";
        assert!(!fixes(&mut decoder(4), float)[0].position_valid());
        assert!(fixes(&mut decoder(5), float)[0].position_valid());
        let none =
            "$GNGGA,133859.80,4134.50180205,N,09345.03586649,W,0,19,0.7,280.827,M,-31.442,M,5.8,0002*69\r\n";
        let f = fixes(&mut decoder(1), none)[0];
        assert!(!f.position_valid() && f.lat_deg.is_nan() && f.enu[0].is_nan());
        assert_eq!(f.quality, 0);
    }

    fn sentence(body: &str) -> String {
        format!("${body}*{:02X}\r\n", frame::xor_checksum(body.as_bytes()))
    }

    #[test]
    fn implausible_heights_withhold_the_position_and_are_counted() {
        let base = "GNGGA,133859.80,4134.50180205,N,09345.03586649,W,4,19,0.7,";
        let mut d = decoder(4);
        for tail in [
            "280.827,M,-100000000000000000,M,5.8,0002",
            "100000000000000000,M,-31.442,M,5.8,0002",
            "-6400000,M,-31.442,M,5.8,0002",
            "280.827,M,-121.0,M,5.8,0002",
            "10000.5,M,0.0,M,5.8,0002",
        ] {
            let f = fixes(&mut d, &sentence(&format!("{base}{tail}")));
            assert_eq!(f.len(), 1, "{tail}: the fix is still published");
            let f = f[0];
            assert!(!f.position_valid(), "{tail}");
            assert!(f.lat_deg.is_nan() && f.alt_msl_m.is_nan() && f.enu.iter().all(|v| v.is_nan()), "{tail}");
            assert_eq!((f.quality, f.sats), (4, 19));
        }
        let hdop = sentence(
            "GNGGA,133859.80,4134.50180205,N,09345.03586649,W,4,19,150.0,280.827,M,-31.442,M,5.8,0002",
        );
        assert!(!fixes(&mut d, &hdop)[0].position_valid());
        assert_eq!((d.counts.get(Reject::Implausible), d.counts.ok), (6, 0));
        // The decoder goes on: the next plausible fix is valid.
        assert!(fixes(&mut d, RTK4)[0].position_valid());
        assert_eq!(d.counts.ok, 1);
    }

    #[test]
    fn stale_corrections_fail_the_gate() {
        let old = RTK4.replace(",5.8,0002*6D", ",9.8,0002*61");
        assert!(!fixes(&mut decoder(4), &old)[0].position_valid());
    }

    #[test]
    fn gst_and_rmc_date_merge_into_the_epoch() {
        let mut d = decoder(4);
        let rmc = "$GNRMC,133859.80,A,4134.50180205,N,09345.03586649,W,0.010,10.0,180320,,,R*42";
        let mut text = String::new();
        for s in [rmc, "$GNGST,133859.80,0.010,0.02,0.01,10.0,0.012,0.011,0.030*4A"] {
            let body = &s[1..s.find('*').unwrap()];
            text.push_str(&format!("${body}*{:02X}\r\n", frame::xor_checksum(body.as_bytes())));
        }
        text.push_str(RTK4);
        let f = fixes(&mut d, &text)[0];
        assert_eq!(f.utc_date, 20200318);
        assert_eq!(f.sigma_enu, [0.011, 0.012, 0.030]);
        assert!(f.flags & GnssFix::FLAG_HAS_GST != 0 && f.flags & GnssFix::FLAG_HAS_VELOCITY != 0);
        assert_eq!(d.counts.ok, 3);
    }

    #[test]
    fn dates_roll_over_midnight() {
        assert_eq!(date_from_days(days_from_date(20200228) + 1), 20200229);
        assert_eq!(date_from_days(days_from_date(20201231) + 1), 20210101);
        assert_eq!(days_from_date(19700101), 0);
        let s = EpochState { last_rmc: Some((86399.9, 20201231)), ..Default::default() };
        assert_eq!(s.date_for(0.1), 20210101);
        assert_eq!(s.date_for(86399.9), 20201231);
    }

    #[test]
    fn a_sentence_split_across_reads_keeps_the_first_read_time() {
        let mut d = decoder(4);
        let mut out = vec![];
        let (a, b) = RTK4.as_bytes().split_at(30);
        d.push(a, 100, |f| out.push(*f));
        d.push(b, 200, |f| out.push(*f));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].t_rx_ns, 100);
    }
}
