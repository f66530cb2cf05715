//! The project's own messages (`smoke_seg_msgs/msg/*.msg`): what the node found and whether it
//! alerts. Field meanings are documented in the `.msg` files.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;
use crate::sensor_msgs::RegionOfInterest;
use crate::std_msgs::Header;

/// `smoke_seg_msgs/msg/SmokeDetection`: one connected smoke region.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeDetection {
    pub track_id: u32,
    pub score: f32,
    pub peak: f32,
    pub bbox: RegionOfInterest,
    pub area_pixels: u32,
    pub area_fraction: f32,
    pub centroid_x: f32,
    pub centroid_y: f32,
    pub base_x: f32,
    pub base_y: f32,
    pub base_azimuth: f64,
    pub base_elevation: f64,
    pub bearing_from_intrinsics: bool,
    pub frames_seen: u32,
    pub first_seen: Time,
    pub confirmed: bool,
}
ros_message!(SmokeDetection, "smoke_seg_msgs", "SmokeDetection");

/// `smoke_seg_msgs/msg/SmokeDetectionArray`: all regions of one image.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeDetectionArray {
    pub header: Header,
    pub image_width: u32,
    pub image_height: u32,
    pub model: String,
    pub detections: Vec<SmokeDetection>,
}
ros_message!(SmokeDetectionArray, "smoke_seg_msgs", "SmokeDetectionArray", |m| 64
    + m.model.len()
    + m.detections.len() * 96);

/// `smoke_seg_msgs/msg/SmokeAlert`: the temporally filtered alert state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeAlert {
    pub header: Header,
    pub active: bool,
    pub confirmed_count: u32,
    pub max_area_fraction: f32,
    pub seconds_since_first_confirmed: f64,
    pub since: Time,
    pub confidence: f32,
    pub novelty: f32,
    pub track_id: u32,
    pub area_fraction: f32,
    pub start_area_fraction: f32,
    /// `SmokeLocation[<=1]`: the alerting track's fire once located, else empty.
    pub location: Vec<SmokeLocation>,
}
ros_message!(SmokeAlert, "smoke_seg_msgs", "SmokeAlert");

/// `smoke_seg_msgs/msg/SmokeBearing`: one plume base's ray in the world.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeBearing {
    pub track_id: u32,
    pub confirmed: bool,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub azimuth: f64,
    pub elevation: f64,
    pub sigma: f64,
}
ros_message!(SmokeBearing, "smoke_seg_msgs", "SmokeBearing");

/// `smoke_seg_msgs/msg/SmokeBearingArray`: the world bearings of one image's regions.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeBearingArray {
    pub header: Header,
    pub bearings: Vec<SmokeBearing>,
}
ros_message!(SmokeBearingArray, "smoke_seg_msgs", "SmokeBearingArray", |m| 64 + m.bearings.len() * 64);

/// `smoke_seg_msgs/msg/SmokeLocation`: one fire's estimated position.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeLocation {
    pub header: Header,
    pub track_id: u32,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub triangulated: bool,
    pub bearing_count: u32,
    pub rejected_count: u32,
    pub baseline: f64,
    pub rms_miss: f64,
    pub range: f64,
}
ros_message!(SmokeLocation, "smoke_seg_msgs", "SmokeLocation");

/// `smoke_seg_msgs/msg/SmokeLocationArray`: every fire located.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SmokeLocationArray {
    pub header: Header,
    pub locations: Vec<SmokeLocation>,
}
ros_message!(SmokeLocationArray, "smoke_seg_msgs", "SmokeLocationArray", |m| 64 + m.locations.len() * 160);
