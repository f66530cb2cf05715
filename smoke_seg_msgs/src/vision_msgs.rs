//! `vision_msgs` 4.x (ROS 2 Jazzy): 2-D detections and label metadata.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::PoseWithCovariance;
use crate::ros_message;
use crate::std_msgs::Header;

/// `vision_msgs/msg/Point2D`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point2D {
    pub x: f64,
    pub y: f64,
}
ros_message!(Point2D, "vision_msgs", "Point2D");

/// `vision_msgs/msg/Pose2D`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2D {
    pub position: Point2D,
    pub theta: f64,
}
ros_message!(Pose2D, "vision_msgs", "Pose2D");

/// `vision_msgs/msg/BoundingBox2D`: centre and size, in pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundingBox2D {
    pub center: Pose2D,
    pub size_x: f64,
    pub size_y: f64,
}
ros_message!(BoundingBox2D, "vision_msgs", "BoundingBox2D");

/// `vision_msgs/msg/ObjectHypothesis`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesis {
    pub class_id: String,
    pub score: f64,
}
ros_message!(ObjectHypothesis, "vision_msgs", "ObjectHypothesis");

/// `vision_msgs/msg/ObjectHypothesisWithPose`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesisWithPose {
    pub hypothesis: ObjectHypothesis,
    pub pose: PoseWithCovariance,
}
ros_message!(ObjectHypothesisWithPose, "vision_msgs", "ObjectHypothesisWithPose");

/// `vision_msgs/msg/Detection2D`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection2D {
    pub header: Header,
    pub results: Vec<ObjectHypothesisWithPose>,
    pub bbox: BoundingBox2D,
    pub id: String,
}
ros_message!(Detection2D, "vision_msgs", "Detection2D");

/// `vision_msgs/msg/Detection2DArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection2DArray {
    pub header: Header,
    pub detections: Vec<Detection2D>,
}
ros_message!(Detection2DArray, "vision_msgs", "Detection2DArray", |m| 64 + m.detections.len() * 400);

/// `vision_msgs/msg/VisionClass`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct VisionClass {
    pub class_id: u16,
    pub class_name: String,
}
ros_message!(VisionClass, "vision_msgs", "VisionClass");

/// `vision_msgs/msg/LabelInfo`: the class map of a segmentation mask, published once with
/// transient-local durability.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelInfo {
    pub header: Header,
    pub class_map: Vec<VisionClass>,
    pub threshold: f32,
}
ros_message!(LabelInfo, "vision_msgs", "LabelInfo");
