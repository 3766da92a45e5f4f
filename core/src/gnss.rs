//! The GNSS fix-quality facts every quality gate of the stack shares (the GPS driver's and the
//! controller's pose check).

/// Rank of a GGA quality code: 0 none, dead reckoning (6), manual (7), simulator (8) and unknown
/// codes; 1 GPS; 2 DGPS (2), PPS (3) and SBAS/WAAS (9); 3 RTK float (5); 4 RTK fixed (4). Float
/// ranks below fixed although its code is higher. A gate with minimum code `m` passes code `q`
/// when [`passes`]`(q, m)`.
pub const fn quality_rank(quality: u8) -> u8 {
    match quality {
        1 => 1,
        2 | 3 | 9 => 2,
        5 => 3,
        4 => 4,
        _ => 0,
    }
}

/// True when a fix of quality code `quality` passes a gate whose minimum is the code `min`.
pub const fn passes(quality: u8, min: u8) -> bool {
    quality_rank(quality) > 0 && quality_rank(quality) >= quality_rank(min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rtk_float_ranks_below_fixed_and_sbas_with_dgps() {
        assert!(passes(4, 5) && !passes(5, 4));
        assert!(passes(9, 2) && passes(2, 9) && !passes(9, 5));
        for q in [0, 6, 7, 8, 10, 255] {
            assert!(!passes(q, 1), "code {q}");
        }
    }
}
