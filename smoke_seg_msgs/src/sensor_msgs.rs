//! `sensor_msgs`: camera images and calibration, satellite fixes and IMU orientation.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Quaternion, Vector3};
use crate::ros_message;
use crate::std_msgs::Header;

/// `sensor_msgs/msg/Image`. `data` is `step * height` bytes, rows top to bottom.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
ros_message!(Image, "sensor_msgs", "Image", |m| 128 + m.encoding.len() + m.header.frame_id.len() + m.data.len());

/// `sensor_msgs/msg/CompressedImage`. `format` is e.g. `jpeg`, `png` or
/// `bgr8; jpeg compressed bgr8`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
ros_message!(CompressedImage, "sensor_msgs", "CompressedImage", |m| 64
    + m.format.len()
    + m.header.frame_id.len()
    + m.data.len());

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}
ros_message!(RegionOfInterest, "sensor_msgs", "RegionOfInterest");

/// `sensor_msgs/msg/CameraInfo`: intrinsics `k` (3x3), rectification `r` (3x3) and projection
/// `p` (3x4), all row-major.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}
ros_message!(CameraInfo, "sensor_msgs", "CameraInfo");

/// `sensor_msgs/msg/NavSatStatus`: `status` -2 unknown, -1 no fix, 0 fix, 1 SBAS, 2 GBAS.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}
ros_message!(NavSatStatus, "sensor_msgs", "NavSatStatus");

impl NavSatStatus {
    /// `STATUS_NO_FIX`.
    pub const STATUS_NO_FIX: i8 = -1;
    /// `STATUS_FIX`.
    pub const STATUS_FIX: i8 = 0;
}

impl NavSatFix {
    /// `COVARIANCE_TYPE_KNOWN`: the full covariance is given.
    pub const COVARIANCE_TYPE_KNOWN: u8 = 3;
}

/// `sensor_msgs/msg/NavSatFix`: WGS84 degrees, metres above the ellipsoid; the position
/// covariance in ENU m², row-major; `position_covariance_type` 0 unknown, 1 approximated,
/// 2 diagonal known, 3 known.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatFix {
    pub header: Header,
    pub status: NavSatStatus,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}
ros_message!(NavSatFix, "sensor_msgs", "NavSatFix");

/// `sensor_msgs/msg/Imu`: the orientation of the IMU's frame; covariances row-major 3x3
/// (`orientation_covariance[0] = -1`: no orientation).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion,
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: [f64; 9],
}
ros_message!(Imu, "sensor_msgs", "Imu");
