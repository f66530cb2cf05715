//! Fusing the world bearings of several vehicles (`smoke_seg_fuse`): each source's
//! confirmed tracks are located from their own bearings, tracks whose locations lie within the
//! gate of each other are one fire, and each fire's bearings from every source are intersected
//! together (robust least squares with the ground prior, `smoke_seg_geo::triangulate`). Pure: the
//! node in `smoke_seg_node::fuse_node` feeds it the messages DDS delivers.

use std::collections::{BTreeMap, VecDeque};

use nalgebra::Vector3;
use smoke_seg_geo::{Bearing, EnuFrame, Geodetic, Ray};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeBearingArray, SmokeLocationArray};
use smoke_seg_msgs::std_msgs::Header;

use crate::locate::{locate_track, Estimate};

/// The fuser's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuseConfig {
    /// The terrain's altitude (WGS84 ellipsoid) and its standard deviation, metres.
    pub ground_altitude: f64,
    pub ground_sigma: f64,
    /// Bearings older than this (s, by stamps, behind the newest) are forgotten.
    pub window_s: f64,
    /// Two tracks whose locations are closer than this (m, horizontally) are one fire.
    pub gate_m: f64,
    /// Bearings kept per track (the newest).
    pub max_bearings: usize,
}

impl Default for FuseConfig {
    fn default() -> Self {
        FuseConfig { ground_altitude: 0.0, ground_sigma: 20.0, window_s: 600.0, gate_m: 500.0, max_bearings: 200 }
    }
}

/// A bearing and its stamp (ns).
type Timed = (i64, Bearing);

/// One track of one source: its bearings as rays in the fuser's frame, with their stamps.
struct Track {
    rays: VecDeque<(i64, Bearing)>,
}

/// The fuser: every source's tracks, one ENU frame (at the first bearing's camera), and the
/// fires' numbers (kept while a fire stays within the gate of where it was).
#[derive(Default)]
pub struct Fuser {
    frame: Option<EnuFrame>,
    tracks: BTreeMap<(usize, u32), Track>,
    newest_ns: i64,
    fires: Vec<(u32, Vector3<f64>)>,
    next_fire: u32,
}

/// The ray of a bearing message in `frame`: its camera's position, its direction from ENU at
/// the camera turned into the frame's ENU.
pub fn ray_of(b: &SmokeBearing, frame: &EnuFrame) -> Ray {
    let at = Geodetic { lat_deg: b.latitude, lon_deg: b.longitude, alt_m: b.altitude };
    let local =
        Vector3::new(b.azimuth.sin() * b.elevation.cos(), b.azimuth.cos() * b.elevation.cos(), b.elevation.sin());
    let dir = frame.rotation() * (EnuFrame::new(at).rotation().transpose() * local);
    Ray { origin: frame.to_enu(at), dir: dir.normalize() }
}

/// A bearing the fuser can use: finite, on the Earth, the camera below 100 km, the angles and
/// the standard deviation in range.
fn plausible(b: &SmokeBearing) -> bool {
    let finite = [b.latitude, b.longitude, b.altitude, b.azimuth, b.elevation, b.sigma].iter().all(|v| v.is_finite());
    finite
        && b.latitude.abs() <= 90.0
        && b.longitude.abs() <= 180.0
        && b.altitude.abs() <= 1e5
        && b.azimuth.abs() <= 4.0 * std::f64::consts::PI
        && b.elevation.abs() <= std::f64::consts::FRAC_PI_2
        && b.sigma > 1e-9
        && b.sigma <= std::f64::consts::PI
}

impl Fuser {
    /// Takes one bearings message of source `source`; returns how many of its confirmed bearings
    /// were refused (not finite, out of range).
    pub fn add(&mut self, source: usize, m: &SmokeBearingArray, cfg: &FuseConfig) -> usize {
        let t = m.header.stamp.as_nanos();
        let mut refused = 0;
        for b in m.bearings.iter().filter(|b| b.confirmed) {
            if !plausible(b) {
                refused += 1;
                continue;
            }
            let frame = *self.frame.get_or_insert_with(|| {
                EnuFrame::new(Geodetic { lat_deg: b.latitude, lon_deg: b.longitude, alt_m: cfg.ground_altitude })
            });
            let track = self.tracks.entry((source, b.track_id)).or_insert_with(|| Track { rays: VecDeque::new() });
            track.rays.push_back((t, Bearing { ray: ray_of(b, &frame), sigma_rad: b.sigma }));
            while track.rays.len() > cfg.max_bearings.max(1) {
                track.rays.pop_front();
            }
        }
        self.newest_ns = self.newest_ns.max(t);
        refused
    }

    fn forget_old(&mut self, cfg: &FuseConfig) {
        let oldest = self.newest_ns - (cfg.window_s * 1e9) as i64;
        for track in self.tracks.values_mut() {
            track.rays.retain(|(t, _)| *t >= oldest);
        }
        self.tracks.retain(|_, t| !t.rays.is_empty());
    }

    /// Bearings intersected: triangulated from two or more, else the newest ray on the ground.
    fn locate(&self, rays: &[Bearing], cfg: &FuseConfig) -> Option<Estimate> {
        let frame = self.frame?;
        let last = rays.last()?;
        locate_track(&frame, rays, cfg.ground_altitude, cfg.ground_sigma, |ground_z| {
            let ray = last.ray;
            if ray.dir.z >= -1e-9 || ray.origin.z <= ground_z {
                return None;
            }
            let t = (ground_z - ray.origin.z) / ray.dir.z;
            // along the line of sight the angular error stretches by 1 / sin(depression)
            let (across, along) = (last.sigma_rad * t, last.sigma_rad * t / ray.dir.z.abs());
            let d = ray.dir.xy().normalize();
            let (a, c) = (along * along, across * across);
            let covariance = nalgebra::Matrix3::new(
                a * d.x * d.x + c * d.y * d.y,
                (a - c) * d.x * d.y,
                0.0,
                (a - c) * d.x * d.y,
                a * d.y * d.y + c * d.x * d.x,
                0.0,
                0.0,
                0.0,
                cfg.ground_sigma.powi(2),
            );
            Some((ray.origin + ray.dir * t, covariance))
        })
    }

    /// Every fire now: the tracks located one by one, grouped by the gate (single linkage),
    /// each group's bearings intersected together.
    pub fn fires(&mut self, cfg: &FuseConfig) -> SmokeLocationArray {
        self.forget_old(cfg);
        let keys: Vec<(usize, u32)> = self.tracks.keys().copied().collect();
        let rays_of = |k: &(usize, u32)| -> Vec<Bearing> {
            self.tracks.get(k).map(|t| t.rays.iter().map(|(_, b)| *b).collect()).unwrap_or_default()
        };
        let own: Vec<Option<Vector3<f64>>> =
            keys.iter().map(|k| self.locate(&rays_of(k), cfg).map(|l| l.point)).collect();
        // single-linkage groups of the located tracks
        let mut group: Vec<usize> = (0..keys.len()).collect();
        fn root(g: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while g[r] != r {
                r = g[r];
            }
            g[i] = r;
            r
        }
        for i in 0..keys.len() {
            for j in 0..i {
                if let (Some(a), Some(b)) = (own[i], own[j]) {
                    if (a - b).xy().norm() < cfg.gate_m {
                        let (ri, rj) = (root(&mut group, i), root(&mut group, j));
                        group[ri] = rj;
                    }
                }
            }
        }
        let mut members: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for i in (0..keys.len()).filter(|i| own[*i].is_some()) {
            let r = root(&mut group, i);
            members.entry(r).or_default().push(i);
        }
        // each fire's rays in stamp order, and its newest
        let groups: Vec<(Vec<Bearing>, Option<Timed>)> = members
            .values()
            .map(|idx| {
                let mut timed: Vec<(i64, Bearing)> = idx
                    .iter()
                    .filter_map(|i| self.tracks.get(&keys[*i]))
                    .flat_map(|t| t.rays.iter().copied())
                    .collect();
                timed.sort_by_key(|(t, _)| *t);
                (timed.iter().map(|(_, b)| *b).collect(), timed.last().copied())
            })
            .collect();
        let mut locations = Vec::new();
        let mut fires = Vec::new();
        for (rays, newest) in groups {
            let (Some(l), Some((stamp, last))) = (self.locate(&rays, cfg), newest) else { continue };
            let id = self.fire_id(&l.point, cfg);
            fires.push((id, l.point));
            let Some(frame) = self.frame else { continue };
            let header = Header { stamp: Time::from_nanos(stamp), frame_id: String::new() };
            locations.push(l.message(&header, id, &frame, &last.ray.origin));
        }
        self.fires = fires;
        SmokeLocationArray {
            header: Header { stamp: Time::from_nanos(self.newest_ns), frame_id: "wgs84".into() },
            locations,
        }
    }

    /// The number of the fire at `point`: the previous fire's within the gate, or a new one.
    fn fire_id(&mut self, point: &Vector3<f64>, cfg: &FuseConfig) -> u32 {
        let near = self
            .fires
            .iter()
            .map(|(id, p)| (*id, (p - point).xy().norm()))
            .filter(|(_, d)| *d < cfg.gate_m)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match near {
            Some((id, _)) => id,
            None => {
                self.next_fire += 1;
                self.next_fire
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smoke_seg_msgs::smoke_seg_msgs::SmokeLocation;

    /// A noiseless bearing from camera `cam` (ENU in `frame`) to `target`.
    fn bearing(frame: &EnuFrame, cam: Vector3<f64>, target: Vector3<f64>, track_id: u32) -> SmokeBearing {
        let g = frame.to_geodetic(cam);
        let dir = EnuFrame::new(g).rotation() * frame.rotation().transpose() * (target - cam).normalize();
        SmokeBearing {
            track_id,
            confirmed: true,
            latitude: g.lat_deg,
            longitude: g.lon_deg,
            altitude: g.alt_m,
            azimuth: dir.x.atan2(dir.y),
            elevation: dir.z.asin(),
            sigma: 1e-3,
        }
    }

    fn msg(t: i64, bearings: Vec<SmokeBearing>) -> SmokeBearingArray {
        SmokeBearingArray { header: Header { stamp: Time::from_nanos(t), frame_id: String::new() }, bearings }
    }

    #[test]
    fn two_sources_seeing_two_fires_give_two_fires_each_from_both() {
        let frame = EnuFrame::new(Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 0.0 });
        let on_ground =
            |x: f64, y: f64| frame.to_enu(Geodetic { alt_m: 0.0, ..frame.to_geodetic(Vector3::new(x, y, 0.0)) });
        let (a, b) = (on_ground(0.0, 5000.0), on_ground(8000.0, 5000.0));
        let cfg = FuseConfig::default();
        let mut f = Fuser::default();
        for i in 0..5 {
            let x = i as f64 * 100.0;
            let t = i64::from(i) * 1_000_000_000 + 1;
            f.add(0, &msg(t, vec![bearing(&frame, Vector3::new(x, 0.0, 400.0), a, 1)]), &cfg);
            f.add(0, &msg(t, vec![bearing(&frame, Vector3::new(x, 0.0, 400.0), b, 2)]), &cfg);
            f.add(1, &msg(t, vec![bearing(&frame, Vector3::new(9000.0, x, 500.0), a, 7)]), &cfg);
        }
        // a bearing of nonsense is refused, an unconfirmed one ignored
        let mut bad = bearing(&frame, Vector3::new(0.0, 0.0, 400.0), a, 1);
        bad.latitude = f64::NAN;
        let unconfirmed = SmokeBearing { confirmed: false, ..bearing(&frame, Vector3::new(0.0, 0.0, 400.0), a, 1) };
        assert_eq!(f.add(0, &msg(6_000_000_000, vec![bad, unconfirmed]), &cfg), 1);
        let fires = f.fires(&cfg);
        assert_eq!(fires.locations.len(), 2, "{fires:?}");
        let err = |l: &SmokeLocation, p: Vector3<f64>| {
            (frame.to_enu(Geodetic { lat_deg: l.latitude, lon_deg: l.longitude, alt_m: l.altitude }) - p).norm()
        };
        let (la, lb) = if err(&fires.locations[0], a) < err(&fires.locations[1], a) {
            (&fires.locations[0], &fires.locations[1])
        } else {
            (&fires.locations[1], &fires.locations[0])
        };
        assert_eq!((la.bearing_count, lb.bearing_count), (10, 5), "fire a from both sources");
        assert!(err(la, a) < 0.5 && err(lb, b) < 0.5, "{} {}", err(la, a), err(lb, b));
        assert!(la.baseline > 9000.0, "{}", la.baseline);
        // the fires keep their numbers, and old bearings are forgotten
        let again = f.fires(&cfg);
        let ids: Vec<u32> = again.locations.iter().map(|l| l.track_id).collect();
        let before: Vec<u32> = fires.locations.iter().map(|l| l.track_id).collect();
        assert_eq!(ids, before);
        f.add(1, &msg(10_000_000_000_000, vec![bearing(&frame, Vector3::new(9000.0, 0.0, 500.0), a, 7)]), &cfg);
        assert_eq!(f.fires(&cfg).locations.len(), 1, "only the newest bearing is in the window");
    }
}
