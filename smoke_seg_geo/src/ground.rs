//! One view: a bearing's ray intersected with flat ground, and that point's covariance.

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::pose::{Mount, Pose};

/// Standard deviations of what a one-view fix depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uncertainty {
    /// The bearing itself, radians, each axis (pixel noise over the focal length, and the mask's
    /// plume-base jitter).
    pub bearing_rad: f64,
    /// Roll and pitch of the vehicle's attitude, radians.
    pub tilt_rad: f64,
    /// Heading (yaw) of the vehicle's attitude, radians.
    pub heading_rad: f64,
    /// Horizontal and vertical position of the vehicle, metres.
    pub horizontal_m: f64,
    pub vertical_m: f64,
    /// The ground's altitude, metres.
    pub ground_m: f64,
}

/// A point on the ground from one view: ENU position, its covariance, the slant range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundEstimate {
    pub point: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    pub range_m: f64,
}

/// The point where the ray of bearing (`az`, `el`) meets the plane `z = ground_z`; `None` when
/// the ray does not descend to it.
fn intersect(pose: &Pose, mount: &Mount, az: f64, el: f64, ground_z: f64) -> Option<Vector3<f64>> {
    let ray = pose.ray(mount, az, el);
    if ray.dir.z >= -1e-9 {
        return None;
    }
    let t = (ground_z - ray.origin.z) / ray.dir.z;
    (t > 0.0).then(|| ray.origin + ray.dir * t)
}

/// Number of perturbed inputs: az, el, roll, pitch, yaw (small rotations of the attitude about
/// ENU east, north, up), east, north, up of the position, the ground altitude.
const N: usize = 9;

/// The inputs perturbed by `delta`.
fn perturbed(pose: &Pose, az: f64, el: f64, ground_z: f64, delta: &SVector<f64, N>) -> (Pose, f64, f64, f64) {
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(delta[2], delta[3], delta[4]));
    let pose =
        Pose { position: pose.position + Vector3::new(delta[5], delta[6], delta[7]), attitude: turn * pose.attitude };
    (pose, az + delta[0], el + delta[1], ground_z + delta[8])
}

/// The bearing's point on flat ground at ENU altitude `ground_z`, with its covariance
/// propagated from `u` through the intersection's Jacobian (central differences). `None` when
/// the ray never reaches the ground (at or above the horizon).
pub fn locate_on_ground(
    pose: &Pose,
    mount: &Mount,
    az: f64,
    el: f64,
    ground_z: f64,
    u: &Uncertainty,
) -> Option<GroundEstimate> {
    let point = intersect(pose, mount, az, el, ground_z)?;
    let sigma = SVector::<f64, N>::from_column_slice(&[
        u.bearing_rad,
        u.bearing_rad,
        u.tilt_rad,
        u.tilt_rad,
        u.heading_rad,
        u.horizontal_m,
        u.horizontal_m,
        u.vertical_m,
        u.ground_m,
    ]);
    let mut jacobian = SMatrix::<f64, 3, N>::zeros();
    for i in 0..N {
        // a step small against each input's spread, so the linearisation holds where it matters
        let h = (sigma[i] * 1e-3).max(1e-9);
        let mut d = SVector::<f64, N>::zeros();
        d[i] = h;
        let at = |d: &SVector<f64, N>| {
            let (p, a, e, g) = perturbed(pose, az, el, ground_z, d);
            intersect(&p, mount, a, e, g)
        };
        let (Some(plus), Some(minus)) = (at(&d), at(&-d)) else { return None };
        jacobian.set_column(i, &((plus - minus) / (2.0 * h)));
    }
    let inputs = SMatrix::<f64, N, N>::from_diagonal(&sigma.component_mul(&sigma));
    let covariance = jacobian * inputs * jacobian.transpose();
    Some(GroundEstimate { point, covariance, range_m: (point - pose.ray(mount, az, el).origin).norm() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_down_meets_the_ground_and_one_at_the_horizon_does_not() {
        let pose = Pose { position: Vector3::new(0.0, 0.0, 500.0), attitude: UnitQuaternion::identity() };
        let down = Mount { pitch: 45f64.to_radians(), ..Mount::default() };
        let u = Uncertainty {
            bearing_rad: 1e-3,
            tilt_rad: 1e-3,
            heading_rad: 1e-3,
            horizontal_m: 1.0,
            vertical_m: 1.0,
            ground_m: 1.0,
        };
        let g = locate_on_ground(&pose, &down, 0.0, 0.0, 0.0, &u).expect("on the ground");
        assert!((g.point - Vector3::new(500.0, 0.0, 0.0)).norm() < 1e-9, "{}", g.point);
        // at 45 degrees down from 500 m (x = h cot(theta)), along the heading: 1 m from the
        // vehicle's height, 1 m from the ground's, 1 m from the horizontal position, and
        // h / sin^2(theta) = 1000 m/rad times 1 mrad from the elevation and from the pitch
        let along = g.covariance[(0, 0)].sqrt();
        let expected = 5f64.sqrt();
        assert!((along - expected).abs() < 0.05 * expected, "along-track sigma {along}, expected {expected}");
        assert!(locate_on_ground(&pose, &Mount::default(), 0.0, 0.1, 0.0, &u).is_none(), "above the horizon");
    }
}
