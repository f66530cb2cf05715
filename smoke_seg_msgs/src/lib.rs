//! ROS 2 message types spoken by smoke_seg, and their CDR encoding.
//!
//! Every struct mirrors its ROS 2 Jazzy `.msg` definition field for field, in order, with the
//! ROS field names, so serde's CDR serializer produces the bytes rclcpp, rclpy and `rosbags`
//! produce. `uint8[]` fields go through `serde_bytes`: one bulk copy with the u32 length prefix,
//! never element by element.
//!
//! * [`cdr`]: encode/decode with the 4-byte encapsulation header, errors instead of panics.
//! * [`RosMessage`]: the ROS type name of each type (`sensor_msgs/msg/Image`), for DDS and bags.
//! * With the `ros2` feature, every type implements `ros2_client::Message`.

pub mod builtin_interfaces;
pub mod cdr;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod lifecycle_msgs;
pub mod nav_msgs;
pub mod rosgraph_msgs;
pub mod schema;
pub mod sensor_msgs;
pub mod smoke_seg_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod vision_msgs;

pub use cdr::{decode, encode, CdrError};

/// A ROS 2 message type: its package and name (`sensor_msgs`, `Image`).
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned {
    /// ROS package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Message name within the package, e.g. `Image`.
    const NAME: &'static str;

    /// The full ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// Whether `name` (as a bag or the graph writes it, `sensor_msgs/msg/Image`) is this type.
    fn has_type_name(name: &str) -> bool {
        name.strip_prefix(Self::PACKAGE).and_then(|r| r.strip_prefix("/msg/")) == Some(Self::NAME)
    }

    /// A guess of the encoded size, so encoding allocates once. Types holding large byte arrays
    /// override it.
    fn encoded_size_hint(&self) -> usize {
        256
    }
}

/// Implements [`RosMessage`] (and `ros2_client::Message` with the `ros2` feature).
macro_rules! ros_message {
    ($ty:ty, $pkg:literal, $name:literal) => {
        ros_message!($ty, $pkg, $name, |_m| 256);
    };
    ($ty:ty, $pkg:literal, $name:literal, |$m:ident| $hint:expr) => {
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            fn encoded_size_hint(&self) -> usize {
                let $m = self;
                $hint
            }
        }
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $ty {}
    };
}
pub(crate) use ros_message;

/// The `.msg` definitions of the project's own messages (`smoke_seg_msgs/msg/...`), as shipped in
/// `smoke_seg_msgs/msg/`, keyed by the type.
pub const PROJECT_MSG_DEFINITIONS: &[schema::MsgDefinition] = &[
    (schema::ty!(smoke_seg_msgs::SmokeDetection), include_str!("../msg/SmokeDetection.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeDetectionArray), include_str!("../msg/SmokeDetectionArray.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeBearing), include_str!("../msg/SmokeBearing.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeBearingArray), include_str!("../msg/SmokeBearingArray.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeLocation), include_str!("../msg/SmokeLocation.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeLocationArray), include_str!("../msg/SmokeLocationArray.msg")),
    (schema::ty!(smoke_seg_msgs::SmokeAlert), include_str!("../msg/SmokeAlert.msg")),
];

/// The vision_msgs 4.x definitions the project speaks (see `interfaces/vision_msgs/README.md`).
pub const VISION_MSG_DEFINITIONS: &[schema::MsgDefinition] = &[
    (schema::ty!(vision_msgs::Point2D), include_str!("../interfaces/vision_msgs/msg/Point2D.msg")),
    (schema::ty!(vision_msgs::Pose2D), include_str!("../interfaces/vision_msgs/msg/Pose2D.msg")),
    (schema::ty!(vision_msgs::BoundingBox2D), include_str!("../interfaces/vision_msgs/msg/BoundingBox2D.msg")),
    (schema::ty!(vision_msgs::ObjectHypothesis), include_str!("../interfaces/vision_msgs/msg/ObjectHypothesis.msg")),
    (
        schema::ty!(vision_msgs::ObjectHypothesisWithPose),
        include_str!("../interfaces/vision_msgs/msg/ObjectHypothesisWithPose.msg"),
    ),
    (schema::ty!(vision_msgs::Detection2D), include_str!("../interfaces/vision_msgs/msg/Detection2D.msg")),
    (schema::ty!(vision_msgs::Detection2DArray), include_str!("../interfaces/vision_msgs/msg/Detection2DArray.msg")),
    (schema::ty!(vision_msgs::VisionClass), include_str!("../interfaces/vision_msgs/msg/VisionClass.msg")),
    (schema::ty!(vision_msgs::LabelInfo), include_str!("../interfaces/vision_msgs/msg/LabelInfo.msg")),
];
