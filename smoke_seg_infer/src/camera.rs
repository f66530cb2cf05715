//! A camera's model for bearings: the pixel to a ray in the camera's optical frame (x right, y
//! down, z forward), as `image_geometry`'s pinhole model and OpenCV's `undistortPoints` compute
//! it. From a `sensor_msgs/CameraInfo`:
//!
//! * a raw image: K, then the inverse of its distortion (`plumb_bob` k1 k2 p1 p2 k3,
//!   `rational_polynomial` k1 k2 p1 p2 k3 k4 k5 k6: OpenCV's fixed-point iteration, as
//!   `undistortPointsIter` runs it; `equidistant` k1..k4: Newton on the fisheye angle, as
//!   `fisheye::undistortPoints`);
//! * a rectified image (`image_proc`'s `image_rect`): P's focal length and centre, no
//!   distortion, and R's rotation from the rectified frame back to the camera's own.
//!
//! Pixel coordinates are OpenCV's (the centre of the top-left pixel is (0, 0)). A calibration
//! made at another size (binning, region of interest, a resized stream) is carried to the image's
//! size; the distortion coefficients, in normalised coordinates, stay as they are.

use smoke_seg_msgs::sensor_msgs::CameraInfo;

/// Pinhole intrinsics in the image's pixel units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// Lens distortion, as CameraInfo's `distortion_model` and `d` give it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Distortion {
    None,
    /// OpenCV's radial-tangential model: k1 k2 k3 k4 k5 k6 (k4..k6: the rational denominator,
    /// zero for plumb_bob) and p1 p2.
    RadialTangential {
        k: [f64; 6],
        p: [f64; 2],
    },
    /// The fisheye model: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
    Equidistant([f64; 4]),
}

/// Why a CameraInfo gives no camera model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("camera_info has no focal length (K and P are zero)")]
    NoFocalLength,
    #[error("camera_info's distortion model {0:?} is not known (known: plumb_bob, rational_polynomial, equidistant)")]
    UnknownModel(String),
    #[error("camera_info's {model} distortion needs {need} coefficients, D has {got}")]
    Coefficients { model: String, need: &'static str, got: usize },
    #[error("camera_info's R is not a rotation")]
    Rotation,
}

/// The camera model of one image: intrinsics at the image's size, distortion, and the rotation
/// from the image's frame to the camera's optical frame (R transposed; identity for a raw image).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
    pub to_camera: [[f64; 3]; 3],
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

impl CameraModel {
    /// A distortion-free camera with horizontal field of view `hfov` (radians), square pixels,
    /// its principal point at the image's centre.
    pub fn nominal(width: usize, height: usize, hfov: f64) -> Self {
        let fx = (width as f64 / 2.0) / (hfov / 2.0).tan();
        let intrinsics = Intrinsics { fx, fy: fx, cx: (width as f64 - 1.0) / 2.0, cy: (height as f64 - 1.0) / 2.0 };
        CameraModel { intrinsics, distortion: Distortion::None, to_camera: IDENTITY }
    }

    /// From a CameraInfo, for an image of `width` x `height`, raw (K, D) or `rectified` (P, R).
    /// A raw image whose K is zero takes P, without distortion, as image_geometry does.
    pub fn from_camera_info(
        info: &CameraInfo,
        width: usize,
        height: usize,
        rectified: bool,
    ) -> Result<Self, CameraError> {
        let k_set = info.k[0] > 0.0 && info.k[4] > 0.0;
        let p_set = info.p[0] > 0.0 && info.p[5] > 0.0;
        let (fx, fy, cx, cy, use_k) = if k_set && !rectified {
            (info.k[0], info.k[4], info.k[2], info.k[5], true)
        } else if p_set {
            (info.p[0], info.p[5], info.p[2], info.p[6], false)
        } else if k_set {
            (info.k[0], info.k[4], info.k[2], info.k[5], true)
        } else {
            return Err(CameraError::NoFocalLength);
        };
        let distortion = if use_k && !rectified { distortion_of(info)? } else { Distortion::None };
        let to_camera = if rectified { rotation_transposed(&info.r)? } else { IDENTITY };
        let intrinsics = at_image_size(info, Intrinsics { fx, fy, cx, cy }, width, height);
        Ok(CameraModel { intrinsics, distortion, to_camera })
    }

    /// The unit ray of pixel (u, v) in the camera's optical frame.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let k = &self.intrinsics;
        let (xd, yd) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let (x, y) = undistort(self.distortion, xd, yd);
        let m = &self.to_camera;
        let r = [0, 1, 2].map(|i| m[i][0] * x + m[i][1] * y + m[i][2]);
        let n = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        r.map(|c| c / n)
    }

    /// Azimuth (positive right, +x) and elevation (positive up, -y) of pixel (u, v), radians.
    pub fn bearing(&self, u: f64, v: f64) -> (f64, f64) {
        let [x, y, z] = self.ray(u, v);
        (x.atan2(z), (-y).atan2(x.hypot(z)))
    }
}

/// The distortion of a CameraInfo: none when D is empty or zero, whatever the model's name.
fn distortion_of(info: &CameraInfo) -> Result<Distortion, CameraError> {
    let d = &info.d;
    if d.iter().all(|&c| c == 0.0) {
        return Ok(Distortion::None);
    }
    let model = info.distortion_model.as_str();
    let wrong = |need| CameraError::Coefficients { model: model.to_string(), need, got: d.len() };
    match model {
        "plumb_bob" | "rational_polynomial" => {
            let (min, max, need) = if model == "plumb_bob" { (4, 5, "4 or 5") } else { (8, 8, "8") };
            if d.len() < min || d.len() > max {
                return Err(wrong(need));
            }
            let at = |i: usize| d.get(i).copied().unwrap_or(0.0);
            Ok(Distortion::RadialTangential { k: [at(0), at(1), at(4), at(5), at(6), at(7)], p: [at(2), at(3)] })
        }
        "equidistant" | "fisheye" => match d.as_slice() {
            [k1, k2, k3, k4] => Ok(Distortion::Equidistant([*k1, *k2, *k3, *k4])),
            _ => Err(wrong("4")),
        },
        other => Err(CameraError::UnknownModel(other.to_string())),
    }
}

/// R transposed (rectified frame to camera frame), once R is checked to be a rotation; a zero R
/// (unset) is the identity.
fn rotation_transposed(r: &[f64; 9]) -> Result<[[f64; 3]; 3], CameraError> {
    if r.iter().all(|&c| c == 0.0) {
        return Ok(IDENTITY);
    }
    let m = [[r[0], r[3], r[6]], [r[1], r[4], r[7]], [r[2], r[5], r[8]]];
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|c| m[i][c] * m[j][c]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if !close(dot, want) {
                return Err(CameraError::Rotation);
            }
        }
    }
    Ok(m)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// The calibration's intrinsics carried to the image: the region of interest's offset, the
/// binning, then any remaining resize (pixel centres kept: c' = (c + 0.5) s - 0.5).
fn at_image_size(info: &CameraInfo, k: Intrinsics, width: usize, height: usize) -> Intrinsics {
    let bx = f64::from(info.binning_x.max(1));
    let by = f64::from(info.binning_y.max(1));
    let roi = &info.roi;
    let full_w = if roi.width > 0 { roi.width } else { info.width };
    let full_h = if roi.height > 0 { roi.height } else { info.height };
    let (cal_w, cal_h) = (f64::from(full_w) / bx, f64::from(full_h) / by);
    let sx = if cal_w > 0.0 { width as f64 / cal_w } else { 1.0 } / bx;
    let sy = if cal_h > 0.0 { height as f64 / cal_h } else { 1.0 } / by;
    let (ox, oy) = (f64::from(roi.x_offset), f64::from(roi.y_offset));
    Intrinsics { fx: k.fx * sx, fy: k.fy * sy, cx: (k.cx - ox + 0.5) * sx - 0.5, cy: (k.cy - oy + 0.5) * sy - 0.5 }
}

/// Iterations and tolerance (normalised units) of the inversions.
const MAX_ITERATIONS: usize = 100;
const TOLERANCE: f64 = 1e-14;

/// Distorted normalised coordinates to undistorted ones.
fn undistort(distortion: Distortion, xd: f64, yd: f64) -> (f64, f64) {
    match distortion {
        Distortion::None => (xd, yd),
        Distortion::RadialTangential { k, p } => undistort_radial_tangential(k, p, xd, yd),
        Distortion::Equidistant(k) => undistort_equidistant(k, xd, yd),
    }
}

/// OpenCV's iteration: x = (x_d - tangential(x)) / radial(x), from x = x_d, until it settles.
fn undistort_radial_tangential(k: [f64; 6], p: [f64; 2], xd: f64, yd: f64) -> (f64, f64) {
    let (mut x, mut y) = (xd, yd);
    for _ in 0..MAX_ITERATIONS {
        let r2 = x * x + y * y;
        let icdist = (1.0 + ((k[5] * r2 + k[4]) * r2 + k[3]) * r2) / (1.0 + ((k[2] * r2 + k[1]) * r2 + k[0]) * r2);
        if icdist.is_nan() || icdist <= 0.0 {
            return (xd, yd); // outside the model's valid region: OpenCV keeps the point
        }
        let dx = 2.0 * p[0] * x * y + p[1] * (r2 + 2.0 * x * x);
        let dy = p[0] * (r2 + 2.0 * y * y) + 2.0 * p[1] * x * y;
        let (nx, ny) = ((xd - dx) * icdist, (yd - dy) * icdist);
        let step = (nx - x).abs().max((ny - y).abs());
        (x, y) = (nx, ny);
        if step < TOLERANCE {
            break;
        }
    }
    (x, y)
}

/// The fisheye model's inverse: theta from theta_d by Newton, then x = x_d tan(theta) / theta_d.
fn undistort_equidistant(k: [f64; 4], xd: f64, yd: f64) -> (f64, f64) {
    let theta_d = xd.hypot(yd).min(std::f64::consts::FRAC_PI_2);
    if theta_d < 1e-12 {
        return (xd, yd);
    }
    let mut theta = theta_d;
    for _ in 0..MAX_ITERATIONS {
        let t2 = theta * theta;
        let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
        let dpoly = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
        let step = (theta * poly - theta_d) / dpoly;
        theta -= step;
        if step.abs() < TOLERANCE {
            break;
        }
    }
    let scale = theta.tan() / theta_d;
    (xd * scale, yd * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(model: &str, d: Vec<f64>) -> CameraInfo {
        CameraInfo {
            width: 1280,
            height: 800,
            distortion_model: model.into(),
            d,
            k: [700.0, 0.0, 640.0, 0.0, 700.0, 400.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn bearing_of_centre_is_zero_and_signs_follow_the_optical_frame() {
        let k = CameraModel::nominal(1920, 1080, 90f64.to_radians());
        let (az, el) = k.bearing(959.5, 539.5);
        assert!(az.abs() < 1e-9 && el.abs() < 1e-9);
        let (az, _) = k.bearing(1919.5, 539.5);
        assert!((az - 45f64.to_radians()).abs() < 1e-3, "right edge at half the field of view: {az}");
        let (_, el) = k.bearing(959.5, 0.0);
        assert!(el > 0.0, "above the centre is positive elevation");
    }

    /// OpenCV's forward plumb_bob model, to invert.
    fn distort(k: [f64; 6], p: [f64; 2], x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = (1.0 + ((k[2] * r2 + k[1]) * r2 + k[0]) * r2) / (1.0 + ((k[5] * r2 + k[4]) * r2 + k[3]) * r2);
        (
            x * radial + 2.0 * p[0] * x * y + p[1] * (r2 + 2.0 * x * x),
            y * radial + p[0] * (r2 + 2.0 * y * y) + 2.0 * p[1] * x * y,
        )
    }

    #[test]
    fn undistortion_inverts_the_distortion_models() {
        let (k, p) = ([-0.3, 0.09, -0.01, 0.0, 0.0, 0.0], [0.001, -0.0007]);
        for (x, y) in [(0.0, 0.0), (0.4, -0.3), (-0.7, 0.45), (0.9, 0.1)] {
            let (xd, yd) = distort(k, p, x, y);
            let (ux, uy) = undistort_radial_tangential(k, p, xd, yd);
            assert!((ux - x).abs() < 1e-9 && (uy - y).abs() < 1e-9, "({x}, {y}) came back as ({ux}, {uy})");
        }
        let kf = [0.05, -0.02, 0.004, -0.0005];
        for theta in [0.1f64, 0.6, 1.1, 1.4] {
            let t2 = theta * theta;
            let theta_d = theta * (1.0 + t2 * (kf[0] + t2 * (kf[1] + t2 * (kf[2] + t2 * kf[3]))));
            let (ux, uy) = undistort_equidistant(kf, theta_d * 0.6, theta_d * 0.8);
            let back = ux.hypot(uy).atan();
            assert!((back - theta).abs() < 1e-9, "{theta} came back as {back}");
        }
    }

    #[test]
    fn camera_info_gives_its_model_or_says_why_not() {
        let m = CameraModel::from_camera_info(&info("plumb_bob", vec![-0.2, 0.05, 0.0, 0.0, 0.0]), 1280, 800, false);
        assert!(matches!(m.map(|m| m.distortion), Ok(Distortion::RadialTangential { .. })));
        let zero = CameraModel::from_camera_info(&info("", vec![0.0; 5]), 1280, 800, false).expect("zero D");
        assert_eq!(zero.distortion, Distortion::None);
        let e = CameraModel::from_camera_info(&info("kannala", vec![0.1]), 1280, 800, false).err();
        assert_eq!(e, Some(CameraError::UnknownModel("kannala".into())));
        let e = CameraModel::from_camera_info(&info("equidistant", vec![0.1, 0.2]), 1280, 800, false).err();
        assert!(matches!(e, Some(CameraError::Coefficients { got: 2, .. })), "{e:?}");
        let mut none = info("plumb_bob", vec![]);
        none.k = [0.0; 9];
        assert_eq!(CameraModel::from_camera_info(&none, 1280, 800, false).err(), Some(CameraError::NoFocalLength));
        // a stream at half the calibration's size: focal lengths halve, pixel centres kept
        let half = CameraModel::from_camera_info(&info("plumb_bob", vec![]), 640, 400, false).expect("half");
        assert_eq!(half.intrinsics, Intrinsics { fx: 350.0, fy: 350.0, cx: 319.75, cy: 199.75 });
        // the same through binning 2x2
        let mut binned = info("plumb_bob", vec![]);
        (binned.binning_x, binned.binning_y) = (2, 2);
        let b = CameraModel::from_camera_info(&binned, 640, 400, false).expect("binned");
        assert_eq!(b.intrinsics, half.intrinsics);
        let mut bad_r = info("plumb_bob", vec![]);
        bad_r.r = [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        bad_r.p = [700.0, 0.0, 640.0, 0.0, 0.0, 700.0, 400.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        assert_eq!(CameraModel::from_camera_info(&bad_r, 1280, 800, true).err(), Some(CameraError::Rotation));
    }
}
