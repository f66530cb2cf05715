//! Where the smoke is: the vehicle's pose at each image's stamp, matched from the pose
//! topics ([`PoseBuffer`]), the plume bases' rays in the world, and each confirmed track's
//! location ([`Locator`]): one view on flat ground, or the track's bearings from different
//! positions intersected. Pure (no DDS): the node and bag replay feed it the same messages
//! through [`crate::frame::FrameProcessor`]. The geometry is `smoke_seg_geo`'s.

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use smoke_seg_geo::{
    locate_on_ground, triangulate, Bearing, EnuFrame, Geodetic, Mount, Pose, TriangulateConfig, Uncertainty,
};
use smoke_seg_msgs::geometry_msgs::{PoseStamped, Quaternion};
use smoke_seg_msgs::nav_msgs::Odometry;
use smoke_seg_msgs::sensor_msgs::{Imu, NavSatFix, NavSatStatus};
use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeLocation};
use smoke_seg_msgs::std_msgs::Header;

use crate::params::{NodeConfig, PoseSource, Tunables};

/// Samples kept per pose stream (at 100 Hz, five seconds).
const KEEP: usize = 512;

/// Why a pose message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseRejected {
    #[error("NavSatFix without a fix (status {0})")]
    NoFix(i8),
    #[error("position not finite or out of range (latitude {lat}, longitude {lon}, altitude {alt})")]
    BadPosition { lat: f64, lon: f64, alt: f64 },
    #[error("orientation missing (orientation_covariance[0] = -1)")]
    NoOrientation,
    #[error("orientation quaternion not of unit norm (norm {0:.4})")]
    BadQuaternion(f64),
    #[error("zero stamp")]
    NoStamp,
    #[error("frame {0:?} is NED/FRD (REP-105's _ned/_frd suffix); the node takes ENU poses of an FLU body (REP-103, REP-145): publish them in ENU (mavros converts PX4's)")]
    NedFrame(String),
    #[error("a transform refused: {0}")]
    Transform(#[from] crate::tf::TfRefused),
}

/// Refuses a pose message whose frame is NED or FRD by REP-105's naming (`odom_ned`,
/// `base_link_frd`): read as ENU, it would be silently wrong.
fn enu_frame(frame_id: &str) -> Result<(), PoseRejected> {
    let f = frame_id.to_ascii_lowercase();
    let ned = ["ned", "frd"].iter().any(|s| f == *s || f.ends_with(&format!("_{s}")));
    if ned {
        return Err(PoseRejected::NedFrame(frame_id.to_string()));
    }
    Ok(())
}

/// Why an image has no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseMissing {
    #[error("no {0} received yet")]
    Never(&'static str),
    #[error("the nearest {what} is {age_s:.3} s from the image (pose_tolerance {tolerance_s} s)")]
    Stale { what: &'static str, age_s: f64, tolerance_s: f64 },
}

/// The vehicle at one instant: WGS84 position, attitude (body FLU to ENU at that position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehiclePose {
    pub position: Geodetic,
    pub attitude: UnitQuaternion<f64>,
}

fn quaternion(q: &Quaternion) -> Result<UnitQuaternion<f64>, PoseRejected> {
    let v = nalgebra::Quaternion::new(q.w, q.x, q.y, q.z);
    let n = v.norm();
    if !n.is_finite() || (n - 1.0).abs() > 0.01 {
        return Err(PoseRejected::BadQuaternion(n));
    }
    Ok(UnitQuaternion::from_quaternion(v))
}

fn stamp(h: &Header) -> Result<i64, PoseRejected> {
    let t = h.stamp.as_nanos();
    if t == 0 {
        return Err(PoseRejected::NoStamp);
    }
    Ok(t)
}

fn geodetic(lat: f64, lon: f64, alt: f64) -> Result<Geodetic, PoseRejected> {
    let ok = lat.is_finite() && lon.is_finite() && alt.is_finite() && lat.abs() <= 90.0 && lon.abs() <= 180.0;
    if !ok || alt.abs() > 1e5 {
        return Err(PoseRejected::BadPosition { lat, lon, alt });
    }
    Ok(Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt })
}

/// A sample and its stamp (ns).
type Stamped<T> = (i64, T);

/// A stream of stamped samples, in stamp order, the newest `KEEP`.
#[derive(Debug, Default)]
struct Stream<T> {
    samples: VecDeque<(i64, T)>,
}

impl<T: Copy> Stream<T> {
    fn push(&mut self, t: i64, v: T) {
        let at = self.samples.partition_point(|(s, _)| *s <= t);
        self.samples.insert(at, (t, v));
        if self.samples.len() > KEEP {
            self.samples.pop_front();
        }
    }

    /// The samples either side of `t` (or the nearest one twice), each within `tol` ns.
    fn around(&self, t: i64, tol: i64, what: &'static str) -> Result<(Stamped<T>, Stamped<T>), PoseMissing> {
        let i = self.samples.partition_point(|(s, _)| *s <= t);
        let before = i.checked_sub(1).and_then(|k| self.samples.get(k)).copied();
        let after = self.samples.get(i).copied();
        let near = |s: &Option<(i64, T)>| s.filter(|(ts, _)| ts.abs_diff(t) <= tol.unsigned_abs());
        match (near(&before), near(&after)) {
            (Some(b), Some(a)) => Ok((b, a)),
            (Some(x), None) | (None, Some(x)) => Ok((x, x)),
            (None, None) => {
                let age = [before, after].iter().flatten().map(|(s, _)| s.abs_diff(t)).min();
                match age {
                    None => Err(PoseMissing::Never(what)),
                    Some(age) => {
                        Err(PoseMissing::Stale { what, age_s: age as f64 * 1e-9, tolerance_s: tol as f64 * 1e-9 })
                    }
                }
            }
        }
    }
}

fn fraction(t0: i64, t1: i64, t: i64) -> f64 {
    if t1 == t0 {
        0.0
    } else {
        ((i128::from(t) - i128::from(t0)) as f64 / (i128::from(t1) - i128::from(t0)) as f64).clamp(0.0, 1.0)
    }
}

/// The poses received, by stamp: positions (WGS84) and attitudes, from whichever topics the
/// node has (`NavSatFix` + `Imu`/`QuaternionStamped`, or `Odometry`/`PoseStamped` in a local ENU
/// frame at `datum`). An image's pose is interpolated between the samples either side of its
/// stamp (or the nearest one), each within the tolerance; never extrapolated beyond it.
#[derive(Debug, Default)]
pub struct PoseBuffer {
    positions: Stream<Vector3<f64>>,
    attitudes: Stream<UnitQuaternion<f64>>,
    /// The local frame positions are interpolated in (the first position's, or the datum).
    frame: Option<EnuFrame>,
}

impl PoseBuffer {
    fn push_position(&mut self, t: i64, g: Geodetic) {
        let frame = *self.frame.get_or_insert_with(|| EnuFrame::new(g));
        self.positions.push(t, frame.to_enu(g));
    }

    pub fn push_navsat(&mut self, m: &NavSatFix) -> Result<(), PoseRejected> {
        if m.status.status <= NavSatStatus::STATUS_NO_FIX {
            return Err(PoseRejected::NoFix(m.status.status));
        }
        let g = geodetic(m.latitude, m.longitude, m.altitude)?;
        self.push_position(stamp(&m.header)?, g);
        Ok(())
    }

    /// An IMU's orientation (REP-145: of the IMU's frame, taken as the vehicle body, in ENU).
    pub fn push_imu(&mut self, m: &Imu) -> Result<(), PoseRejected> {
        if m.orientation_covariance[0] == -1.0 {
            return Err(PoseRejected::NoOrientation);
        }
        enu_frame(&m.header.frame_id)?;
        let q = quaternion(&m.orientation)?;
        self.attitudes.push(stamp(&m.header)?, q);
        Ok(())
    }

    pub fn push_attitude(&mut self, h: &Header, q: &Quaternion) -> Result<(), PoseRejected> {
        enu_frame(&h.frame_id)?;
        let q = quaternion(q)?;
        self.attitudes.push(stamp(h)?, q);
        Ok(())
    }

    /// A pose in a local ENU frame whose origin is `datum`.
    pub fn push_local(
        &mut self,
        h: &Header,
        p: &smoke_seg_msgs::geometry_msgs::Pose,
        datum: Geodetic,
    ) -> Result<(), PoseRejected> {
        let t = stamp(h)?;
        enu_frame(&h.frame_id)?;
        let q = quaternion(&p.orientation)?;
        let enu = Vector3::new(p.position.x, p.position.y, p.position.z);
        if !enu.iter().all(|v| v.is_finite() && v.abs() < 1e7) {
            return Err(PoseRejected::BadPosition { lat: enu.x, lon: enu.y, alt: enu.z });
        }
        let local = EnuFrame::new(datum);
        let g = local.to_geodetic(enu);
        self.push_position(t, g);
        // the attitude is in the datum's ENU; at the vehicle's position ENU turns with the Earth
        let turn = UnitQuaternion::from_matrix(&(EnuFrame::new(g).rotation() * local.rotation().transpose()));
        self.attitudes.push(t, turn * q);
        Ok(())
    }

    pub fn push_odometry(&mut self, m: &Odometry, datum: Geodetic) -> Result<(), PoseRejected> {
        enu_frame(&m.child_frame_id)?;
        self.push_local(&m.header, &m.pose.pose, datum)
    }

    pub fn push_pose_stamped(&mut self, m: &PoseStamped, datum: Geodetic) -> Result<(), PoseRejected> {
        self.push_local(&m.header, &m.pose, datum)
    }

    /// The vehicle's pose at `t` (ns), from samples within `tolerance_s` of it.
    pub fn at(&self, t: i64, tolerance_s: f64) -> Result<VehiclePose, PoseMissing> {
        let tol = (tolerance_s * 1e9) as i64;
        let ((t0, p0), (t1, p1)) = self.positions.around(t, tol, "position")?;
        let ((s0, q0), (s1, q1)) = self.attitudes.around(t, tol, "orientation")?;
        let frame = self.frame.ok_or(PoseMissing::Never("position"))?;
        let p = p0.lerp(&p1, fraction(t0, t1, t));
        let q = q0.try_slerp(&q1, fraction(s0, s1, t), 1e-9).unwrap_or(q0);
        Ok(VehiclePose { position: frame.to_geodetic(p), attitude: q })
    }
}

/// The message type of one pose topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseKind {
    NavSatFix,
    Imu,
    QuaternionStamped,
    Odometry,
    PoseStamped,
}

impl PoseKind {
    /// The ROS type name (`sensor_msgs/msg/NavSatFix`).
    pub fn type_name(self) -> String {
        use smoke_seg_msgs::RosMessage;
        match self {
            PoseKind::NavSatFix => NavSatFix::type_name(),
            PoseKind::Imu => Imu::type_name(),
            PoseKind::QuaternionStamped => smoke_seg_msgs::geometry_msgs::QuaternionStamped::type_name(),
            PoseKind::Odometry => Odometry::type_name(),
            PoseKind::PoseStamped => PoseStamped::type_name(),
        }
    }
}

/// The pose topics (resolved) of the node's `pose_source`, each with its type.
pub fn pose_topics(cfg: &NodeConfig) -> Vec<(String, PoseKind)> {
    let s = &cfg.startup;
    let (nav, orient, local) =
        (cfg.topic(&s.navsat_topic), cfg.topic(&s.orientation_topic), cfg.topic(&s.local_pose_topic));
    match s.pose_source {
        PoseSource::None => vec![],
        PoseSource::NavsatImu => vec![(nav, PoseKind::NavSatFix), (orient, PoseKind::Imu)],
        PoseSource::NavsatQuaternion => vec![(nav, PoseKind::NavSatFix), (orient, PoseKind::QuaternionStamped)],
        PoseSource::Odometry => vec![(local, PoseKind::Odometry)],
        PoseSource::PoseStamped => vec![(local, PoseKind::PoseStamped)],
    }
}

/// The datum of local poses (`datum_*` parameters).
pub fn datum(cfg: &NodeConfig) -> Geodetic {
    let s = &cfg.startup;
    Geodetic { lat_deg: s.datum_latitude, lon_deg: s.datum_longitude, alt_m: s.datum_altitude }
}

/// A pose message the buffer could not take: undecodable, or refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("undecodable {0}")]
    Cdr(String),
    #[error(transparent)]
    Rejected(#[from] PoseRejected),
}

impl PoseBuffer {
    /// One pose message of kind `kind` as CDR bytes (a bag's), `datum` for local poses.
    pub fn push_cdr(&mut self, kind: PoseKind, data: &[u8], datum: Geodetic) -> Result<(), PoseError> {
        let cdr = |e: smoke_seg_msgs::CdrError| PoseError::Cdr(format!("{}: {e}", kind.type_name()));
        match kind {
            PoseKind::NavSatFix => self.push_navsat(&smoke_seg_msgs::decode(data).map_err(cdr)?)?,
            PoseKind::Imu => self.push_imu(&smoke_seg_msgs::decode(data).map_err(cdr)?)?,
            PoseKind::QuaternionStamped => {
                let m: smoke_seg_msgs::geometry_msgs::QuaternionStamped = smoke_seg_msgs::decode(data).map_err(cdr)?;
                self.push_attitude(&m.header, &m.quaternion)?
            }
            PoseKind::Odometry => self.push_odometry(&smoke_seg_msgs::decode(data).map_err(cdr)?, datum)?,
            PoseKind::PoseStamped => self.push_pose_stamped(&smoke_seg_msgs::decode(data).map_err(cdr)?, datum)?,
        }
        Ok(())
    }
}

/// The location settings among the run-time parameters.
pub fn locate_config(t: &Tunables) -> LocateConfig {
    LocateConfig {
        mount: Mount {
            roll: t.mount_roll_deg.to_radians(),
            pitch: t.mount_pitch_deg.to_radians(),
            yaw: t.mount_yaw_deg.to_radians(),
            offset: Vector3::new(t.mount_x, t.mount_y, t.mount_z),
        },
        pixel_sigma: t.pixel_sigma,
        uncertainty: Uncertainty {
            bearing_rad: 0.0,
            tilt_rad: t.tilt_sigma_deg.to_radians(),
            heading_rad: t.heading_sigma_deg.to_radians(),
            horizontal_m: t.position_sigma_horizontal,
            vertical_m: t.position_sigma_vertical,
            ground_m: t.ground_sigma,
        },
        ground_altitude: t.ground_altitude,
        max_bearings: t.location_max_bearings,
        forget_after_s: t.alert_clear_after,
        pose_tolerance_s: t.pose_tolerance,
    }
}

/// What a location depends on besides the bearings: the camera's mounting, the uncertainties
/// (the bearing's comes from `pixel_sigma` through the camera model), the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateConfig {
    pub mount: Mount,
    pub pixel_sigma: f64,
    pub uncertainty: Uncertainty,
    /// The terrain's altitude (WGS84 ellipsoid, m).
    pub ground_altitude: f64,
    /// Bearings kept per track (the newest).
    pub max_bearings: usize,
    /// A track's bearings are forgotten this long (s) after it was last seen.
    pub forget_after_s: f64,
    /// Largest gap (s) between an image's stamp and the pose samples it is interpolated from.
    pub pose_tolerance_s: f64,
}

/// One detection's ray in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBearing {
    pub track_id: u32,
    pub confirmed: bool,
    pub pose: VehiclePose,
    /// The bearing in the camera's optical frame and its standard deviation from the pixel's.
    pub az: f64,
    pub el: f64,
    pub pixel_sigma_rad: f64,
}

struct TrackRays {
    bearings: VecDeque<Bearing>,
    last_ns: i64,
    /// The newest location.
    latest: Option<SmokeLocation>,
}

/// Each confirmed track's bearings in one local ENU frame, and its location.
#[derive(Default)]
pub struct Locator {
    frame: Option<EnuFrame>,
    tracks: BTreeMap<u32, TrackRays>,
}

/// ENU covariance at `from`'s origin rotated to ENU at `to`'s.
fn rotate_covariance(c: &Matrix3<f64>, from: &EnuFrame, to: &EnuFrame) -> Matrix3<f64> {
    let r = to.rotation() * from.rotation().transpose();
    r * c * r.transpose()
}

impl Locator {
    /// The vehicle pose in this locator's frame (its attitude turned from ENU at the vehicle).
    fn local_pose(&mut self, v: &VehiclePose) -> (EnuFrame, Pose) {
        let frame = *self.frame.get_or_insert_with(|| EnuFrame::new(v.position));
        let here = EnuFrame::new(v.position);
        let turn = UnitQuaternion::from_matrix(&(frame.rotation() * here.rotation().transpose()));
        (frame, Pose { position: frame.to_enu(v.position), attitude: turn * v.attitude })
    }

    /// The message of bearing `b` (direction in ENU at the camera).
    pub fn bearing_message(&self, b: &WorldBearing, cfg: &LocateConfig) -> SmokeBearing {
        let pose = Pose { position: Vector3::zeros(), attitude: b.pose.attitude };
        let ray = pose.ray(&cfg.mount, b.az, b.el);
        let at = EnuFrame::new(b.pose.position).to_geodetic(ray.origin);
        SmokeBearing {
            track_id: b.track_id,
            confirmed: b.confirmed,
            latitude: at.lat_deg,
            longitude: at.lon_deg,
            altitude: at.alt_m,
            azimuth: ray.dir.x.atan2(ray.dir.y),
            elevation: ray.dir.z.clamp(-1.0, 1.0).asin(),
            sigma: direction_sigma(b.pixel_sigma_rad, &cfg.uncertainty),
        }
    }

    /// The newest location of track `track_id`, while it is remembered.
    pub fn location_of(&self, track_id: u32) -> Option<&SmokeLocation> {
        self.tracks.get(&track_id).and_then(|t| t.latest.as_ref())
    }

    /// Adds the confirmed bearings of one frame (stamp `t`) and returns the location of each of
    /// their tracks; tracks unseen for `forget_after_s` are dropped.
    pub fn update(&mut self, header: &Header, bearings: &[WorldBearing], cfg: &LocateConfig) -> Vec<SmokeLocation> {
        let t = header.stamp.as_nanos();
        self.tracks.retain(|_, r| (t - r.last_ns) as f64 * 1e-9 <= cfg.forget_after_s);
        let mut out = Vec::new();
        for b in bearings.iter().filter(|b| b.confirmed) {
            let (frame, pose) = self.local_pose(&b.pose);
            let ray = pose.ray(&cfg.mount, b.az, b.el);
            let sigma_rad = direction_sigma(b.pixel_sigma_rad, &cfg.uncertainty);
            let track = self.tracks.entry(b.track_id).or_insert_with(|| TrackRays {
                bearings: VecDeque::new(),
                last_ns: t,
                latest: None,
            });
            track.last_ns = t;
            track.bearings.push_back(Bearing { ray, sigma_rad });
            while track.bearings.len() > cfg.max_bearings.max(1) {
                track.bearings.pop_front();
            }
            let rays: Vec<Bearing> = track.bearings.iter().copied().collect();
            let u = Uncertainty { bearing_rad: b.pixel_sigma_rad, ..cfg.uncertainty };
            let located = locate_track(&frame, &rays, cfg.ground_altitude, cfg.uncertainty.ground_m, |ground_z| {
                locate_on_ground(&pose, &cfg.mount, b.az, b.el, ground_z, &u).map(|g| (g.point, g.covariance))
            });
            if let Some(e) = located {
                let m = e.message(header, b.track_id, &frame, &ray.origin);
                track.latest = Some(m.clone());
                out.push(m);
            }
        }
        out
    }
}

/// The ENU height in `frame` of the ground (altitude `alt` above the ellipsoid) under `p`: the
/// Earth curves away from a flat frame (2 m at 5 km, 80 m at 32 km).
pub(crate) fn ground_z_at(frame: &EnuFrame, p: &Vector3<f64>, alt: f64) -> f64 {
    let g = frame.to_geodetic(*p);
    frame.to_enu(Geodetic { alt_m: alt, ..g }).z
}

/// One track's (or fire's) rays located in `frame`: triangulated with the ground (altitude
/// `ground_alt`, standard deviation `ground_sigma`) as the height's prior when two or more agree,
/// else `one_view` at the ground's height; three times, each with the ground's height under the
/// last answer (the error shrinks by the ground's slope against the flat frame times the
/// rays' cotangent of depression each time).
pub(crate) fn locate_track(
    frame: &EnuFrame,
    rays: &[Bearing],
    ground_alt: f64,
    ground_sigma: f64,
    one_view: impl Fn(f64) -> Option<(Vector3<f64>, Matrix3<f64>)>,
) -> Option<Estimate> {
    let mut ground_z = ground_alt - frame.datum.alt_m;
    let mut estimate = None;
    for _ in 0..3 {
        let tri = TriangulateConfig { ground: Some((ground_z, ground_sigma)), ..Default::default() };
        estimate = match triangulate(rays, &tri) {
            Ok(fix) => Some(Estimate {
                point: fix.point,
                covariance: fix.covariance,
                triangulated: true,
                used: fix.used.len(),
                rejected: fix.rejected.len(),
                baseline: fix.baseline_m,
                rms_miss: fix.rms_miss_rad,
            }),
            Err(_) => one_view(ground_z).map(|(point, covariance)| Estimate {
                point,
                covariance,
                triangulated: false,
                used: 1,
                rejected: 0,
                baseline: 0.0,
                rms_miss: 0.0,
            }),
        };
        let Some(e) = &estimate else { return None };
        ground_z = ground_z_at(frame, &e.point, ground_alt);
    }
    estimate
}

/// A located point in a local ENU frame (a locator's or the fuser's).
pub(crate) struct Estimate {
    pub point: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    pub triangulated: bool,
    pub used: usize,
    pub rejected: usize,
    pub baseline: f64,
    pub rms_miss: f64,
}

impl Estimate {
    /// The location message: WGS84, the covariance turned into ENU at the fire, the range from
    /// `camera` (the newest bearing's, in the same frame).
    pub fn message(&self, header: &Header, track_id: u32, frame: &EnuFrame, camera: &Vector3<f64>) -> SmokeLocation {
        let g = frame.to_geodetic(self.point);
        let c = rotate_covariance(&self.covariance, frame, &EnuFrame::new(g));
        let mut cov = [0.0; 9];
        for (i, v) in cov.iter_mut().enumerate() {
            *v = c[(i / 3, i % 3)];
        }
        SmokeLocation {
            header: Header { stamp: header.stamp, frame_id: "wgs84".into() },
            track_id,
            latitude: g.lat_deg,
            longitude: g.lon_deg,
            altitude: g.alt_m,
            position_covariance: cov,
            triangulated: self.triangulated,
            bearing_count: self.used as u32,
            rejected_count: self.rejected as u32,
            baseline: self.baseline,
            rms_miss: self.rms_miss,
            range: (self.point - camera).norm(),
        }
    }
}

/// A bearing's direction standard deviation: the pixel's and the attitude's (tilt and heading,
/// the larger) together.
fn direction_sigma(pixel_sigma_rad: f64, u: &Uncertainty) -> f64 {
    pixel_sigma_rad.hypot(u.tilt_rad.max(u.heading_rad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use smoke_seg_msgs::builtin_interfaces::Time;

    fn header(ns: i64) -> Header {
        Header { stamp: Time::from_nanos(ns), frame_id: String::new() }
    }

    fn fix(ns: i64, lat: f64) -> NavSatFix {
        NavSatFix { header: header(ns), latitude: lat, longitude: -120.0, altitude: 500.0, ..Default::default() }
    }

    fn imu(ns: i64, yaw: f64) -> Imu {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        Imu { header: header(ns), orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }, ..Default::default() }
    }

    #[test]
    fn poses_are_interpolated_within_the_tolerance_and_never_guessed_beyond_it() {
        let mut b = PoseBuffer::default();
        assert_eq!(b.at(1_000, 0.1), Err(PoseMissing::Never("position")));
        b.push_navsat(&fix(1_000_000_000, 38.0)).unwrap();
        b.push_navsat(&fix(1_100_000_000, 38.001)).unwrap();
        assert!(matches!(b.at(1_050_000_000, 0.1), Err(PoseMissing::Never("orientation"))));
        b.push_imu(&imu(1_000_000_000, 0.0)).unwrap();
        b.push_imu(&imu(1_100_000_000, 0.2)).unwrap();
        let p = b.at(1_050_000_000, 0.1).unwrap();
        assert!((p.position.lat_deg - 38.0005).abs() < 1e-7, "{:?}", p.position);
        assert!((p.attitude.euler_angles().2 - 0.1).abs() < 1e-9);
        // nearest only, within the tolerance
        assert!(b.at(1_150_000_000, 0.1).is_ok());
        let stale = b.at(1_500_000_000, 0.1);
        assert!(matches!(stale, Err(PoseMissing::Stale { age_s, .. }) if (age_s - 0.4).abs() < 1e-6), "{stale:?}");
        assert_eq!(
            b.push_navsat(&NavSatFix { status: NavSatStatus { status: -1, service: 1 }, ..fix(5, 1.0) }),
            Err(PoseRejected::NoFix(-1))
        );
        assert!(matches!(b.push_navsat(&fix(5, f64::NAN)), Err(PoseRejected::BadPosition { .. })));
        let mut bad = imu(5, 0.0);
        bad.orientation.w = 3.0;
        assert!(matches!(b.push_imu(&bad), Err(PoseRejected::BadQuaternion(_))));
        bad.orientation_covariance[0] = -1.0;
        assert_eq!(b.push_imu(&bad), Err(PoseRejected::NoOrientation));
        assert_eq!(b.push_imu(&imu(0, 0.0)), Err(PoseRejected::NoStamp));
        // NED / FRD frames (REP-105's suffixes) are refused, ENU ones taken
        let mut ned = imu(6, 0.0);
        ned.header.frame_id = "base_link_frd".into();
        assert_eq!(b.push_imu(&ned), Err(PoseRejected::NedFrame("base_link_frd".into())));
        let h = |f: &str| Header { stamp: Time::from_nanos(7), frame_id: f.into() };
        assert!(matches!(b.push_attitude(&h("odom_NED"), &Quaternion::default()), Err(PoseRejected::NedFrame(_))));
        assert!(b.push_attitude(&h("imu_link"), &Quaternion::default()).is_ok(), "a frame named otherwise");
        assert!(b.push_attitude(&h("planed"), &Quaternion::default()).is_ok(), "a suffix, not any ending");
    }

    #[test]
    fn an_attitude_turns_from_the_vehicles_enu_into_the_locators_by_the_earths_curve() {
        // 100 km north-east of the locator's origin, the vehicle's up and north are not the origin's
        let origin = Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 0.0 };
        let mut loc = Locator::default();
        let level = UnitQuaternion::identity();
        loc.local_pose(&VehiclePose { position: origin, attitude: level });
        let far = Geodetic { lat_deg: 38.7, lon_deg: -119.1, alt_m: 500.0 };
        let (frame, pose) = loc.local_pose(&VehiclePose { position: far, attitude: level });
        let above = Geodetic { alt_m: 1500.0, ..far };
        let up = (frame.to_enu(above) - frame.to_enu(far)).normalize();
        assert!((pose.attitude * Vector3::z() - up).norm() < 1e-9, "{} vs {up}", pose.attitude * Vector3::z());
        let north = Geodetic { lat_deg: far.lat_deg + 1e-4, ..far };
        let n = (frame.to_enu(north) - frame.to_enu(far)).normalize();
        assert!((pose.attitude * Vector3::y() - n).norm() < 1e-6, "{} vs {n}", pose.attitude * Vector3::y());
    }

    #[test]
    fn a_local_pose_and_its_geodetic_twin_agree() {
        let datum = Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 100.0 };
        let mut b = PoseBuffer::default();
        let p = smoke_seg_msgs::geometry_msgs::Pose {
            position: smoke_seg_msgs::geometry_msgs::Point { x: 1000.0, y: 2000.0, z: 400.0 },
            orientation: Quaternion::default(),
        };
        b.push_pose_stamped(&PoseStamped { header: header(7), pose: p }, datum).unwrap();
        let v = b.at(7, 0.01).unwrap();
        let back = EnuFrame::new(datum).to_enu(v.position);
        assert!((back - Vector3::new(1000.0, 2000.0, 400.0)).norm() < 1e-6, "{back}");
        // 100 km east, a body level in the datum's frame is tilted in the vehicle's own: its up
        // is the datum's up seen from there
        let far = smoke_seg_msgs::geometry_msgs::Pose {
            position: smoke_seg_msgs::geometry_msgs::Point { x: 100_000.0, y: 0.0, z: 0.0 },
            orientation: Quaternion::default(),
        };
        b.push_pose_stamped(&PoseStamped { header: header(9), pose: far }, datum).unwrap();
        let v = b.at(9, 0.001).unwrap();
        let here = EnuFrame::new(v.position);
        let datum_up =
            (here.to_enu(Geodetic { alt_m: datum.alt_m + 1000.0, ..datum }) - here.to_enu(datum)).normalize();
        let body_up = v.attitude * Vector3::z();
        assert!((body_up - datum_up).norm() < 1e-9, "{body_up} vs {datum_up}");
        assert!(datum_up.x < -0.01, "tilted west by the Earth's curve: {datum_up}");
    }

    #[test]
    fn a_track_seen_from_two_places_is_triangulated_and_one_view_meets_the_ground() {
        // the fire 5 km north of the datum at ground altitude 0, the vehicle at 400 m
        let datum = Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 0.0 };
        let enu = EnuFrame::new(datum);
        // on the ellipsoid, 2 m below the flat frame 5 km out
        let fire = enu.to_enu(Geodetic { alt_m: 0.0, ..enu.to_geodetic(Vector3::new(0.0, 5000.0, 0.0)) });
        assert!((fire.z + 1.96).abs() < 0.05, "{fire}");
        let cfg = LocateConfig {
            mount: Mount { pitch: 5f64.to_radians(), ..Mount::default() },
            pixel_sigma: 1.0,
            uncertainty: Uncertainty {
                bearing_rad: 1e-3,
                tilt_rad: 1e-3,
                heading_rad: 1e-3,
                horizontal_m: 1.0,
                vertical_m: 2.0,
                ground_m: 2.0,
            },
            ground_altitude: 0.0,
            max_bearings: 50,
            forget_after_s: 60.0,
            pose_tolerance_s: 0.1,
        };
        let mut loc = Locator::default();
        let north = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let view = |x: f64| {
            let position = enu.to_geodetic(Vector3::new(x, 0.0, 400.0));
            // heading north where the vehicle is: in the datum's frame, turned by the meridians'
            // convergence (6e-5 rad at 500 m east, 3 m of range at 5 km if ignored)
            let turn = UnitQuaternion::from_matrix(&(enu.rotation() * EnuFrame::new(position).rotation().transpose()));
            let pose = Pose { position: Vector3::new(x, 0.0, 400.0), attitude: turn * north };
            let (az, el) = pose.bearing_to(&cfg.mount, &fire);
            WorldBearing {
                track_id: 3,
                confirmed: true,
                pose: VehiclePose { position, attitude: north },
                az,
                el,
                pixel_sigma_rad: 1e-3,
            }
        };
        let one = loc.update(&header(1), &[view(0.0)], &cfg);
        assert_eq!(one.len(), 1);
        assert!(!one[0].triangulated);
        let err = |l: &SmokeLocation| {
            (enu.to_enu(Geodetic { lat_deg: l.latitude, lon_deg: l.longitude, alt_m: l.altitude }) - fire).norm()
        };
        // the ground's height under the first answer: the curved Earth, not a flat frame
        assert!(err(&one[0]) < 0.05, "{}", err(&one[0]));
        let two = loc.update(&header(2), &[view(500.0)], &cfg);
        assert!(two[0].triangulated && two[0].bearing_count == 2, "{:?}", two[0]);
        assert!((two[0].baseline - 500.0).abs() < 1e-6);
        assert!(err(&two[0]) < 0.05, "{}", err(&two[0]));
        let msg = loc.bearing_message(&view(0.0), &cfg);
        assert!(msg.azimuth.abs() < 1e-9, "due north: {}", msg.azimuth);
        assert!(msg.elevation < 0.0);
        // unconfirmed bearings are not located; a track unseen for longer than forget_after_s is dropped
        assert!(loc.update(&header(3), &[WorldBearing { confirmed: false, ..view(0.0) }], &cfg).is_empty());
        let late = loc.update(&header(120_000_000_000), &[view(0.0)], &cfg);
        assert!(!late[0].triangulated, "the old bearings were forgotten");
    }
}
