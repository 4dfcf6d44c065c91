//! UTM on WGS84 (EPSG 32601–32660 north, 32701–32760 south) to and from longitude/latitude:
//! the transverse Mercator by Krüger's series to the third order in the third flattening
//! (better than a millimetre within a zone), so that an orthoimage georeferenced in UTM — as
//! photogrammetry software exports them — gives a flower map in WGS84.

/// A UTM zone of WGS84.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtmZone {
    /// Zone number, 1–60.
    pub zone: u8,
    /// Northern hemisphere (false: southern, false northing 10 000 km).
    pub north: bool,
}

const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;
const K0: f64 = 0.9996;
const E0: f64 = 500_000.0;

/// The series' constants: the rectifying radius, α (forward), β and δ (inverse).
fn series() -> (f64, [f64; 3], [f64; 3], [f64; 4]) {
    let n = F / (2.0 - F);
    let (n2, n3) = (n * n, n * n * n);
    let big_a = A / (1.0 + n) * (1.0 + n2 / 4.0 + n2 * n2 / 64.0);
    let alpha = [
        n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0,
        13.0 * n2 / 48.0 - 3.0 * n3 / 5.0,
        61.0 * n3 / 240.0,
    ];
    let beta = [
        n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0,
        n2 / 48.0 + n3 / 15.0,
        17.0 * n3 / 480.0,
    ];
    // Conformal to geodetic latitude, to the fourth order (the third leaves 0.6 mm).
    let n4 = n2 * n2;
    let delta = [
        2.0 * n - 2.0 * n2 / 3.0 - 2.0 * n3 + 116.0 * n4 / 45.0,
        7.0 * n2 / 3.0 - 8.0 * n3 / 5.0 - 227.0 * n4 / 45.0,
        56.0 * n3 / 15.0 - 136.0 * n4 / 35.0,
        4279.0 * n4 / 630.0,
    ];
    (big_a, alpha, beta, delta)
}

impl UtmZone {
    /// The zone of an EPSG code (32601–32660, 32701–32760), if it is one.
    pub fn from_epsg(code: u16) -> Option<Self> {
        match code {
            32601..=32660 => Some(Self {
                zone: (code - 32600) as u8,
                north: true,
            }),
            32701..=32760 => Some(Self {
                zone: (code - 32700) as u8,
                north: false,
            }),
            _ => None,
        }
    }

    /// Longitude of the central meridian (degrees).
    pub fn central_meridian(&self) -> f64 {
        f64::from(self.zone) * 6.0 - 183.0
    }

    fn false_northing(&self) -> f64 {
        if self.north { 0.0 } else { 10_000_000.0 }
    }

    /// Longitude and latitude (degrees) of easting `e`, northing `n` (m).
    pub fn to_geographic(&self, e: f64, n: f64) -> (f64, f64) {
        let (big_a, _, beta, delta) = series();
        let xi = (n - self.false_northing()) / (K0 * big_a);
        let eta = (e - E0) / (K0 * big_a);
        let (mut xi1, mut eta1) = (xi, eta);
        for (j, b) in beta.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            xi1 -= b * (k * xi).sin() * (k * eta).cosh();
            eta1 -= b * (k * xi).cos() * (k * eta).sinh();
        }
        let chi = (xi1.sin() / eta1.cosh()).asin();
        let mut phi = chi;
        for (j, d) in delta.iter().enumerate() {
            phi += d * (2.0 * (j + 1) as f64 * chi).sin();
        }
        let lon = self.central_meridian() + eta1.sinh().atan2(xi1.cos()).to_degrees();
        (lon, phi.to_degrees())
    }

    /// Easting and northing (m) of longitude `lon`, latitude `lat` (degrees).
    pub fn to_utm(&self, lon: f64, lat: f64) -> (f64, f64) {
        let (big_a, alpha, _, _) = series();
        let n = F / (2.0 - F);
        let phi = lat.to_radians();
        let dl = (lon - self.central_meridian()).to_radians();
        let c = 2.0 * n.sqrt() / (1.0 + n);
        let t = (phi.sin().atanh() - c * (c * phi.sin()).atanh()).sinh();
        let xi1 = t.atan2(dl.cos());
        let eta1 = (dl.sin() / (1.0 + t * t).sqrt()).atanh();
        let (mut x, mut y) = (eta1, xi1);
        for (j, a) in alpha.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            x += a * (k * xi1).cos() * (k * eta1).sinh();
            y += a * (k * xi1).sin() * (k * eta1).cosh();
        }
        (E0 + K0 * big_a * x, self.false_northing() + K0 * big_a * y)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The meridian arc from the equator to `lat` (degrees), by Simpson's rule over the
    /// meridian's radius of curvature: an independent reckoning of the northing on the
    /// central meridian (k0 times the arc).
    fn meridian_arc(lat: f64) -> f64 {
        let e2 = F * (2.0 - F);
        let m = |p: f64| A * (1.0 - e2) / (1.0 - e2 * p.sin().powi(2)).powf(1.5);
        let (n, b) = (20_000, lat.to_radians());
        let h = b / f64::from(n);
        let mut s = m(0.0) + m(b);
        for i in 1..n {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * m(f64::from(i) * h);
        }
        s * h / 3.0
    }

    #[test]
    fn the_central_meridian_is_k0_times_the_meridian_arc() {
        let z = UtmZone::from_epsg(32633).unwrap();
        assert_eq!(z.central_meridian(), 15.0);
        for lat in [0.0, 10.0, 37.5, 52.0, 70.0] {
            let northing = K0 * meridian_arc(lat);
            let (e, n) = z.to_utm(15.0, lat);
            assert!(
                (e - E0).abs() < 1e-6 && (n - northing).abs() < 1e-3,
                "{lat}: {n} vs {northing}"
            );
            let (lon, back) = z.to_geographic(E0, northing);
            assert!(
                (lon - 15.0).abs() < 1e-12 && (back - lat).abs() < 1e-9,
                "{lat}: {back}"
            );
        }
    }

    #[test]
    fn round_trips_within_a_zone_and_both_hemispheres() {
        for code in [32610u16, 32633, 32755] {
            let z = UtmZone::from_epsg(code).unwrap();
            let cm = z.central_meridian();
            let lats: &[f64] = if z.north {
                &[1.0, 36.0, 60.0]
            } else {
                &[-1.0, -34.0, -55.0]
            };
            for &lat in lats {
                for dl in [-3.0, -1.2, 0.0, 2.5, 3.0] {
                    let (e, n) = z.to_utm(cm + dl, lat);
                    let (lon, back) = z.to_geographic(e, n);
                    assert!(
                        (lon - cm - dl).abs() < 1e-9 && (back - lat).abs() < 1e-9,
                        "{code} {lat} {dl}: {lon} {back}"
                    );
                }
            }
        }
        assert_eq!(UtmZone::from_epsg(4326), None);
        assert_eq!(UtmZone::from_epsg(32661), None);
    }

    #[test]
    fn small_steps_agree_with_the_local_tangent_plane() {
        // 10 m east and north of a point 200 km off the central meridian: the grid distance
        // over the point scale factor is the ground distance the tangent plane gives.
        use crate::flowers::GeoOrigin;
        let z = UtmZone::from_epsg(32632).unwrap();
        let (e, n) = (700_000.0, 5_300_000.0);
        let (lon0, lat0) = z.to_geographic(e, n);
        let o = GeoOrigin {
            lat: lat0,
            lon: lon0,
        };
        // Point scale factor from the forward map (numerical derivative along the parallel
        // direction is the same in every direction: the map is conformal).
        let (lon1, lat1) = z.to_geographic(e + 10.0, n + 10.0);
        let (x, y) = o.to_local(lon1, lat1);
        let ground = x.hypot(y);
        let grid = 10.0f64.hypot(10.0);
        let k = grid / ground;
        // k = k0 (1 + x²/2R²) to first order, x = 200 km, R ≈ 6381 km.
        let want = K0 * (1.0 + (200_000.0f64 / 6_381_000.0).powi(2) / 2.0);
        assert!((k - want).abs() < 2e-5, "{k} vs {want}");
    }
}
