//! Field-level parsing shared by the NMEA sentences and the VectorNav ASCII messages: strict
//! number syntax (no `inf`, no `nan`, no hex), empty fields as `None`, and no allocation.

/// Most fields any supported sentence has; more is a syntax error.
pub const MAX_FIELDS: usize = 24;

/// The comma-separated fields of a sentence body, tag first.
pub struct Fields<'a> {
    items: [&'a [u8]; MAX_FIELDS],
    len: usize,
}

impl<'a> Fields<'a> {
    /// Splits `body` at commas; `None` when there are more than [`MAX_FIELDS`].
    #[inline]
    pub fn split(body: &'a [u8]) -> Option<Self> {
        let mut items: [&[u8]; MAX_FIELDS] = [&[]; MAX_FIELDS];
        let mut len = 0;
        for part in body.split(|&b| b == b',') {
            if len == MAX_FIELDS {
                return None;
            }
            items[len] = part;
            len += 1;
        }
        Some(Self { items, len })
    }

    /// Number of fields including the tag.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is not even a tag.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Field `i` (0 is the tag), empty when absent.
    #[inline]
    pub fn get(&self, i: usize) -> &'a [u8] {
        if i < self.len { self.items[i] } else { &[] }
    }
}

/// Syntax error marker: the caller turns it into [`crate::framing::Reject::Syntax`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bad;

/// A decimal number (`[+-]digits[.digits]`), `None` when empty.
#[inline]
pub fn opt_f64(f: &[u8]) -> Result<Option<f64>, Bad> {
    if f.is_empty() {
        return Ok(None);
    }
    let digits = match f[0] {
        b'+' | b'-' => &f[1..],
        _ => f,
    };
    let mut dots = 0;
    let mut any_digit = false;
    for &b in digits {
        match b {
            b'0'..=b'9' => any_digit = true,
            b'.' => dots += 1,
            _ => return Err(Bad),
        }
    }
    if !any_digit || dots > 1 {
        return Err(Bad);
    }
    // SAFETY-free: all bytes checked to be ASCII above.
    let s = core::str::from_utf8(f).map_err(|_| Bad)?;
    s.parse::<f64>().map(Some).map_err(|_| Bad)
}

/// A non-negative decimal integer, `None` when empty.
#[inline]
pub fn opt_u32(f: &[u8]) -> Result<Option<u32>, Bad> {
    if f.is_empty() {
        return Ok(None);
    }
    if f.len() > 9 {
        return Err(Bad);
    }
    let mut v: u32 = 0;
    for &b in f {
        if !b.is_ascii_digit() {
            return Err(Bad);
        }
        v = v * 10 + (b - b'0') as u32;
    }
    Ok(Some(v))
}

/// A single character field, `None` when empty.
#[inline]
pub fn opt_char(f: &[u8]) -> Result<Option<u8>, Bad> {
    match f {
        [] => Ok(None),
        [c] => Ok(Some(*c)),
        _ => Err(Bad),
    }
}

/// `hhmmss[.sss]` UTC time of day, in seconds; `None` when empty.
#[inline]
pub fn opt_time(f: &[u8]) -> Result<Option<f64>, Bad> {
    if f.is_empty() {
        return Ok(None);
    }
    if f.len() < 6 || !f[..6].iter().all(u8::is_ascii_digit) {
        return Err(Bad);
    }
    let h = ((f[0] - b'0') * 10 + (f[1] - b'0')) as f64;
    let m = ((f[2] - b'0') * 10 + (f[3] - b'0')) as f64;
    let s = opt_f64(&f[4..])?.ok_or(Bad)?;
    if h >= 24.0 || m >= 60.0 || !(0.0..61.0).contains(&s) {
        return Err(Bad);
    }
    Ok(Some(h * 3600.0 + m * 60.0 + s))
}

/// `ddmmyy` date as `yyyymmdd` (years 80..99 are 19xx, the rest 20xx); `None` when empty.
#[inline]
pub fn opt_date(f: &[u8]) -> Result<Option<u32>, Bad> {
    if f.is_empty() {
        return Ok(None);
    }
    if f.len() != 6 || !f.iter().all(u8::is_ascii_digit) {
        return Err(Bad);
    }
    let two = |i: usize| ((f[i] - b'0') * 10 + (f[i + 1] - b'0')) as u32;
    let (d, m, y) = (two(0), two(2), two(4));
    if !(1..=31).contains(&d) || !(1..=12).contains(&m) {
        return Err(Bad);
    }
    let year = if y >= 80 { 1900 + y } else { 2000 + y };
    Ok(Some(year * 10000 + m * 100 + d))
}

/// Latitude (`ddmm.mmmm`, `N|S`) or longitude (`dddmm.mmmm`, `E|W`) in degrees; both fields
/// empty is `None`, one of them empty is a syntax error.
#[inline]
pub fn opt_angle(value: &[u8], hemi: &[u8], is_lat: bool) -> Result<Option<f64>, Bad> {
    if value.is_empty() && hemi.is_empty() {
        return Ok(None);
    }
    let sign = match (is_lat, hemi) {
        (true, b"N") | (false, b"E") => 1.0,
        (true, b"S") | (false, b"W") => -1.0,
        _ => return Err(Bad),
    };
    let dot = value.iter().position(|&b| b == b'.').unwrap_or(value.len());
    if dot < 2 {
        return Err(Bad);
    }
    let deg_digits = &value[..dot - 2];
    let max_deg_digits = if is_lat { 2 } else { 3 };
    if deg_digits.len() > max_deg_digits {
        return Err(Bad);
    }
    let deg = opt_u32(deg_digits)?.unwrap_or(0) as f64;
    let min = opt_f64(&value[dot - 2..])?.ok_or(Bad)?;
    if value[dot - 2..].first() == Some(&b'-') || value[dot - 2..].first() == Some(&b'+') {
        return Err(Bad);
    }
    let limit = if is_lat { 90.0 } else { 180.0 };
    let v = deg + min / 60.0;
    if min >= 60.0 || v > limit {
        return Err(Bad);
    }
    Ok(Some(sign * v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_strict() {
        assert_eq!(opt_f64(b"-31.442"), Ok(Some(-31.442)));
        assert_eq!(opt_f64(b"+000.023"), Ok(Some(0.023)));
        assert_eq!(opt_f64(b""), Ok(None));
        for bad in [&b"inf"[..], b"nan", b"1e5", b"1.2.3", b"-", b".", b"0x10", b" 1"] {
            assert_eq!(opt_f64(bad), Err(Bad), "{:?}", core::str::from_utf8(bad));
        }
    }

    #[test]
    fn angles_and_hemispheres() {
        let lat = opt_angle(b"4134.49795459", b"N", true).unwrap().unwrap();
        assert!((lat - (41.0 + 34.49795459 / 60.0)).abs() < 1e-12);
        let lon = opt_angle(b"09345.03431408", b"W", false).unwrap().unwrap();
        assert!((lon + (93.0 + 45.03431408 / 60.0)).abs() < 1e-12);
        assert_eq!(opt_angle(b"", b"", true), Ok(None));
        assert_eq!(opt_angle(b"4134.4", b"E", true), Err(Bad));
        assert_eq!(opt_angle(b"4134.4", b"", true), Err(Bad));
        assert_eq!(opt_angle(b"9100.0", b"N", true), Err(Bad));
        assert_eq!(opt_angle(b"4160.0", b"N", true), Err(Bad));
        assert_eq!(opt_angle(b"18100.0", b"E", false), Err(Bad));
        assert_eq!(opt_angle(b"0000.0000", b"N", true), Ok(Some(0.0)));
    }

    #[test]
    fn times_and_dates() {
        assert_eq!(opt_time(b"132819.60").unwrap().unwrap(), 13.0 * 3600.0 + 28.0 * 60.0 + 19.6);
        assert_eq!(opt_time(b"000000").unwrap(), Some(0.0));
        assert_eq!(opt_time(b"240000"), Err(Bad));
        assert_eq!(opt_time(b"12"), Err(Bad));
        assert_eq!(opt_date(b"180320"), Ok(Some(20200318)));
        assert_eq!(opt_date(b"080799"), Ok(Some(19990708)));
        assert_eq!(opt_date(b"320120"), Err(Bad));
    }
}
