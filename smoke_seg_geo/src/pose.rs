//! The vehicle's pose, the camera's mounting on it, and a bearing's ray in ENU.
//!
//! Frames as ROS has them (REP-103, REP-105): the vehicle body is FLU (x forward, y left, z up),
//! its pose is given in a local ENU frame; the camera's optical frame is x right, y down, z
//! forward. A camera with a zero mounting looks along the body's x axis; the mounting rotates it
//! by yaw (about body z, positive to the left), pitch (about body y, positive looks down) and
//! roll (about the optical axis' body direction x), in that order (z-y-x), and offsets it by
//! `offset` (body metres).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Position (ENU, m) and attitude (body FLU to ENU) of the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
}

/// The camera's mounting on the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mount {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub offset: Vector3<f64>,
}

impl Default for Mount {
    fn default() -> Self {
        Mount { roll: 0.0, pitch: 0.0, yaw: 0.0, offset: Vector3::zeros() }
    }
}

/// A ray in ENU: its origin and unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vector3<f64>,
    pub dir: Vector3<f64>,
}

/// The optical frame's axes in a zero-mounted camera body: x right = -y, y down = -z, z = x.
fn optical_in_body() -> Matrix3<f64> {
    Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0)
}

impl Mount {
    /// The rotation from the camera's optical frame to the vehicle body.
    pub fn optical_to_body(&self) -> Matrix3<f64> {
        let m = Rotation3::from_euler_angles(self.roll, self.pitch, self.yaw);
        m.matrix() * optical_in_body()
    }

    /// The mounting whose optical frame has rotation `optical_to_body` and origin `offset` in the
    /// body frame (a `/tf_static` transform from the body to the optical frame, as
    /// `camera_optical_frame` is usually published).
    pub fn from_optical_to_body(optical_to_body: Matrix3<f64>, offset: Vector3<f64>) -> Self {
        let m = Rotation3::from_matrix(&(optical_to_body * optical_in_body().transpose()));
        let (roll, pitch, yaw) = m.euler_angles();
        Mount { roll, pitch, yaw, offset }
    }
}

/// The unit direction in the optical frame of azimuth `az` (positive right) and elevation `el`
/// (positive up), as `smoke_seg_infer::camera::CameraModel::bearing` gives them.
pub fn optical_direction(az: f64, el: f64) -> Vector3<f64> {
    Vector3::new(az.sin() * el.cos(), -el.sin(), az.cos() * el.cos())
}

/// Azimuth and elevation of an optical-frame direction (the inverse of [`optical_direction`]).
pub fn bearing_of(dir: &Vector3<f64>) -> (f64, f64) {
    (dir.x.atan2(dir.z), (-dir.y).atan2(dir.x.hypot(dir.z)))
}

impl Pose {
    /// The ray in ENU of bearing (`az`, `el`) of a camera mounted by `mount`.
    pub fn ray(&self, mount: &Mount, az: f64, el: f64) -> Ray {
        let body = mount.optical_to_body() * optical_direction(az, el);
        Ray { origin: self.position + self.attitude * mount.offset, dir: (self.attitude * body).normalize() }
    }

    /// The bearing (az, el) at which a camera mounted by `mount` sees the ENU point `target`.
    pub fn bearing_to(&self, mount: &Mount, target: &Vector3<f64>) -> (f64, f64) {
        let origin = self.position + self.attitude * mount.offset;
        let body = self.attitude.inverse() * (target - origin);
        bearing_of(&(mount.optical_to_body().transpose() * body))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_level_camera_facing_north_sees_north_and_a_pitched_one_looks_down() {
        // heading north: body x along ENU y, a yaw of 90 degrees from east
        let pose = Pose {
            position: Vector3::new(0.0, 0.0, 100.0),
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        };
        let ray = pose.ray(&Mount::default(), 0.0, 0.0);
        assert!((ray.dir - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12, "{}", ray.dir);
        let right = pose.ray(&Mount::default(), 0.3, 0.0);
        assert!(right.dir.x > 0.0, "positive azimuth is to the right: east when facing north");
        let down = Mount { pitch: 10f64.to_radians(), ..Mount::default() };
        let r = pose.ray(&down, 0.0, 0.0);
        assert!((r.dir.z + 10f64.to_radians().sin()).abs() < 1e-12, "{}", r.dir);
        let target = Vector3::new(120.0, 900.0, -40.0);
        let (az, el) = pose.bearing_to(&down, &target);
        let back = pose.ray(&down, az, el);
        assert!((back.dir - (target - back.origin).normalize()).norm() < 1e-12);
        let m = Mount { roll: 0.1, pitch: 0.2, yaw: -0.3, offset: Vector3::new(0.1, 0.0, -0.05) };
        let again = Mount::from_optical_to_body(m.optical_to_body(), m.offset);
        assert!((again.roll - m.roll).abs() < 1e-12 && (again.yaw - m.yaw).abs() < 1e-12, "{again:?}");
    }
}
