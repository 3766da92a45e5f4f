//! WGS-84 geodetic coordinates to local ENU metres about the configured datum, via `map_3d`
//! (checked against reference values to well below 1 mm in the tests).

use map_3d::Ellipsoid;

/// Origin of the local ENU frame: latitude, longitude (degrees) and ellipsoidal height (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
}

impl Datum {
    /// ENU metres of a geodetic point (ellipsoidal height).
    pub fn to_enu(&self, lat_deg: f64, lon_deg: f64, height_m: f64) -> [f64; 3] {
        let (e, n, u) = map_3d::geodetic2enu(
            lat_deg.to_radians(),
            lon_deg.to_radians(),
            height_m,
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.height_m,
            Ellipsoid::WGS84,
        );
        [e, n, u]
    }

    /// Geodetic point (lat deg, lon deg, ellipsoidal height m) of ENU metres (the simulator's way).
    pub fn to_geodetic(&self, enu: [f64; 3]) -> (f64, f64, f64) {
        let (lat, lon, h) = map_3d::enu2geodetic(
            enu[0],
            enu[1],
            enu[2],
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.height_m,
            Ellipsoid::WGS84,
        );
        (lat.to_degrees(), lon.to_degrees(), h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values computed independently with pymap3d 3.x (`geodetic2enu`, WGS-84).
    const REFERENCE: [([f64; 6], [f64; 3]); 5] = [
        ([41.574965910, -93.750571901, 246.719, 41.575, -93.75, 250.0], [-47.698276, -3.786196, -3.281179]),
        ([41.58, -93.74, 260.0, 41.575, -93.75, 250.0], [833.967258, 555.396417, 9.921325]),
        ([-33.8688, 151.2093, 10.0, -33.8700, 151.2000, 0.0], [860.498513, 133.065324, 9.940621]),
        ([0.0, 0.001, 0.0, 0.0, 0.0, 0.0], [111.319491, 0.0, -0.000971]),
        ([48.149988333, 11.584663333, 506.2, 48.15, 11.58, 500.0], [347.020438, -1.286875, 6.190578]),
    ];

    #[test]
    fn enu_matches_reference_values_to_a_millimetre() {
        for (p, want) in REFERENCE {
            let d = Datum { lat_deg: p[3], lon_deg: p[4], height_m: p[5] };
            let got = d.to_enu(p[0], p[1], p[2]);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-3, "{p:?}: {got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn closed_form_cases() {
        // On the equator, 0.001 deg east: e = a sin(dlon), u = a (cos(dlon) - 1).
        let a = 6_378_137.0;
        let d = Datum { lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0 };
        let dl = 0.001f64.to_radians();
        let got = d.to_enu(0.0, 0.001, 0.0);
        assert!((got[0] - a * dl.sin()).abs() < 1e-6 && got[1].abs() < 1e-6);
        assert!((got[2] - a * (dl.cos() - 1.0)).abs() < 1e-6);
        // Straight above the datum: pure up.
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let got = d.to_enu(47.3, 8.5, 412.5);
        assert!(got[0].abs() < 1e-6 && got[1].abs() < 1e-6 && (got[2] - 12.5).abs() < 1e-6);
    }

    #[test]
    fn round_trip_through_geodetic() {
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let (lat, lon, h) = d.to_geodetic([12.345, -67.89, 1.5]);
        let back = d.to_enu(lat, lon, h);
        assert!(
            (back[0] - 12.345).abs() < 1e-6 && (back[1] + 67.89).abs() < 1e-6 && (back[2] - 1.5).abs() < 1e-6
        );
    }
}
