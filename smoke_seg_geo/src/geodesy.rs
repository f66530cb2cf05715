//! WGS84 geodetic coordinates, Earth-centred Earth-fixed (ECEF) and a local east-north-up (ENU)
//! tangent frame at a datum: the frames `sensor_msgs/NavSatFix` (latitude, longitude, ellipsoid
//! altitude) and a local `nav_msgs/Odometry` (REP-105's `map`, ENU) are given in.

use nalgebra::{Matrix3, Vector3};

/// WGS84 semi-major axis (m) and flattening.
const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;

/// Latitude and longitude in degrees, altitude in metres above the WGS84 ellipsoid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

fn e2() -> f64 {
    F * (2.0 - F)
}

impl Geodetic {
    pub fn to_ecef(self) -> Vector3<f64> {
        let (lat, lon) = (self.lat_deg.to_radians(), self.lon_deg.to_radians());
        let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        Vector3::new(
            (n + self.alt_m) * lat.cos() * lon.cos(),
            (n + self.alt_m) * lat.cos() * lon.sin(),
            (n * (1.0 - e2()) + self.alt_m) * lat.sin(),
        )
    }

    /// ECEF to geodetic (Bowring's first guess, then fixed-point iterations to 1e-12 rad).
    pub fn from_ecef(p: Vector3<f64>) -> Self {
        let lon = p.y.atan2(p.x);
        let r = p.x.hypot(p.y);
        let mut lat = p.z.atan2(r * (1.0 - e2()));
        let mut alt = 0.0;
        for _ in 0..10 {
            let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
            alt = r / lat.cos() - n;
            let next = p.z.atan2(r * (1.0 - e2() * n / (n + alt)));
            let done = (next - lat).abs() < 1e-12;
            lat = next;
            if done {
                break;
            }
        }
        Geodetic { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees(), alt_m: alt }
    }
}

/// A local east-north-up frame whose origin is `datum`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnuFrame {
    pub datum: Geodetic,
    origin: Vector3<f64>,
    /// ECEF to ENU rotation (rows: east, north, up).
    rot: Matrix3<f64>,
}

impl EnuFrame {
    pub fn new(datum: Geodetic) -> Self {
        let (lat, lon) = (datum.lat_deg.to_radians(), datum.lon_deg.to_radians());
        let rot = Matrix3::new(
            -lon.sin(),
            lon.cos(),
            0.0,
            -lat.sin() * lon.cos(),
            -lat.sin() * lon.sin(),
            lat.cos(),
            lat.cos() * lon.cos(),
            lat.cos() * lon.sin(),
            lat.sin(),
        );
        EnuFrame { datum, origin: datum.to_ecef(), rot }
    }

    pub fn to_enu(&self, g: Geodetic) -> Vector3<f64> {
        self.rot * (g.to_ecef() - self.origin)
    }

    pub fn to_geodetic(&self, enu: Vector3<f64>) -> Geodetic {
        Geodetic::from_ecef(self.origin + self.rot.transpose() * enu)
    }

    /// The ECEF-to-ENU rotation (rows: east, north, up at the datum).
    pub fn rotation(&self) -> Matrix3<f64> {
        self.rot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geodetic_ecef_and_enu_round_trip() {
        let datum = Geodetic { lat_deg: 32.84, lon_deg: -116.80, alt_m: 1200.0 };
        let back = Geodetic::from_ecef(datum.to_ecef());
        assert!((back.lat_deg - datum.lat_deg).abs() < 1e-10 && (back.alt_m - datum.alt_m).abs() < 1e-6, "{back:?}");
        let enu = EnuFrame::new(datum);
        // 1 km north is about 0.009 degrees of latitude; 1 km east at 32.84 N, 0.0107 of longitude
        let north = enu.to_geodetic(Vector3::new(0.0, 1000.0, 0.0));
        assert!((north.lat_deg - datum.lat_deg - 0.009_018).abs() < 2e-5, "{north:?}");
        let east = enu.to_enu(Geodetic { lon_deg: datum.lon_deg + 0.0107, ..datum });
        assert!((east.x - 1000.0).abs() < 2.0 && east.y.abs() < 0.1 && east.z < 0.0, "{east}");
        let p = Vector3::new(4321.0, -1234.5, 87.0);
        assert!((enu.to_enu(enu.to_geodetic(p)) - p).norm() < 1e-6);
    }
}
