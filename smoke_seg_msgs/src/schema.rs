//! Message definitions as MCAP `ros2msg` schemas: a type's `.msg` text, then for each type it
//! depends on (depth first, once each) a line of 80 `=`, `MSG: pkg/Name`, and that type's text —
//! what rosbag2 writes and what `rosbags` and `mcap-ros2-support` read.

/// A type (its package and name, from the type itself) and its `.msg` text.
pub type MsgDefinition = ((&'static str, &'static str), &'static str);

/// The `(package, name)` of a message type, from its [`crate::RosMessage`] impl.
macro_rules! ty {
    ($($path:ident)::+) => {
        (<crate::$($path)::+ as crate::RosMessage>::PACKAGE, <crate::$($path)::+ as crate::RosMessage>::NAME)
    };
}
pub(crate) use ty;

/// Field-only definitions of the standard types the project speaks (ROS 2 Jazzy layouts).
const STANDARD: &[MsgDefinition] = &[
    (ty!(builtin_interfaces::Time), "int32 sec\nuint32 nanosec\n"),
    (ty!(std_msgs::Header), "builtin_interfaces/Time stamp\nstring frame_id\n"),
    (ty!(std_msgs::Bool), "bool data\n"),
    (ty!(rosgraph_msgs::Clock), "builtin_interfaces/Time clock\n"),
    (ty!(sensor_msgs::Image), "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"),
    (ty!(sensor_msgs::CompressedImage), "std_msgs/Header header\nstring format\nuint8[] data\n"),
    (ty!(sensor_msgs::RegionOfInterest), "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"),
    (
        ty!(sensor_msgs::CameraInfo),
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    ),
    (ty!(geometry_msgs::Point), "float64 x\nfloat64 y\nfloat64 z\n"),
    (ty!(geometry_msgs::Quaternion), "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
    (ty!(geometry_msgs::Pose), "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"),
    (ty!(geometry_msgs::PoseWithCovariance), "geometry_msgs/Pose pose\nfloat64[36] covariance\n"),
    (ty!(geometry_msgs::Vector3), "float64 x\nfloat64 y\nfloat64 z\n"),
    (ty!(geometry_msgs::PoseStamped), "std_msgs/Header header\ngeometry_msgs/Pose pose\n"),
    (ty!(geometry_msgs::QuaternionStamped), "std_msgs/Header header\ngeometry_msgs/Quaternion quaternion\n"),
    (ty!(geometry_msgs::Twist), "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"),
    (ty!(geometry_msgs::Transform), "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"),
    (
        ty!(geometry_msgs::TransformStamped),
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    ),
    (ty!(tf2_msgs::TFMessage), "geometry_msgs/TransformStamped[] transforms\n"),
    (ty!(geometry_msgs::TwistWithCovariance), "geometry_msgs/Twist twist\nfloat64[36] covariance\n"),
    (
        ty!(nav_msgs::Odometry),
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    ),
    (ty!(sensor_msgs::NavSatStatus), "int8 status\nuint16 service\n"),
    (
        ty!(sensor_msgs::NavSatFix),
        "std_msgs/Header header\nsensor_msgs/NavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type\n",
    ),
    (
        ty!(sensor_msgs::Imu),
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    ),
    (ty!(diagnostic_msgs::KeyValue), "string key\nstring value\n"),
    (ty!(diagnostic_msgs::DiagnosticStatus), "byte level\nstring name\nstring message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values\n"),
    (ty!(diagnostic_msgs::DiagnosticArray), "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status\n"),
];

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
    "float64", "string", "wstring",
];

/// `pkg/msg/Name` or `pkg/Name` to `pkg/Name`.
fn short_name(type_name: &str) -> String {
    type_name.replace("/msg/", "/")
}

/// The `.msg` text of a type (`sensor_msgs/msg/Image` or `sensor_msgs/Image`).
pub fn definition(type_name: &str) -> Option<&'static str> {
    let short = short_name(type_name);
    STANDARD
        .iter()
        .chain(crate::VISION_MSG_DEFINITIONS)
        .chain(crate::PROJECT_MSG_DEFINITIONS)
        .find(|((package, name), _)| short.split_once('/') == Some((*package, *name)))
        .map(|(_, text)| *text)
}

/// Types a definition refers to, as `pkg/Name`, in order of first use.
fn field_types(package: &str, text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or_default().trim();
        let Some(ty) = line.split_whitespace().next() else { continue };
        if line[ty.len()..].contains('=') {
            continue; // a constant (`uint8 NAME=1`); a bound (`T[<=1]`, `string<=8`) is in the type
        }
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let qualified = if base.contains('/') {
            short_name(base)
        } else if base == "Header" {
            "std_msgs/Header".into()
        } else {
            format!("{package}/{base}")
        };
        if !out.contains(&qualified) {
            out.push(qualified);
        }
    }
    out
}

/// The full MCAP `ros2msg` schema of `type_name`, or `None` for a type the project does not know.
pub fn mcap_schema(type_name: &str) -> Option<String> {
    let root = short_name(type_name);
    let mut text = definition(&root)?.to_string();
    let mut seen = vec![root.clone()];
    let mut stack: Vec<String> =
        field_types(root.split('/').next().unwrap_or_default(), &text).into_iter().rev().collect();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep) {
            continue;
        }
        let def = definition(&dep)?;
        text.push_str(&format!("{}\nMSG: {dep}\n{def}", "=".repeat(80)));
        seen.push(dep.clone());
        let pkg = dep.split('/').next().unwrap_or_default().to_string();
        stack.extend(field_types(&pkg, def).into_iter().rev());
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_schema_carries_its_dependencies_once() {
        let s = mcap_schema("sensor_msgs/msg/Image").expect("known");
        assert!(s.starts_with("std_msgs/Header header\n"));
        assert_eq!(s.matches("MSG: std_msgs/Header\n").count(), 1);
        assert_eq!(s.matches("MSG: builtin_interfaces/Time\n").count(), 1);
        assert!(s.contains(&format!("{}\nMSG: std_msgs/Header", "=".repeat(80))));
    }

    #[test]
    fn project_and_vision_schemas_resolve_every_type() {
        let s = mcap_schema("smoke_seg_msgs/msg/SmokeDetectionArray").expect("known");
        for dep in [
            "smoke_seg_msgs/SmokeDetection",
            "sensor_msgs/RegionOfInterest",
            "std_msgs/Header",
            "builtin_interfaces/Time",
        ] {
            assert!(s.contains(&format!("MSG: {dep}\n")), "{dep} in\n{s}");
        }
        let v = mcap_schema("vision_msgs/msg/Detection2DArray").expect("known");
        for dep in [
            "vision_msgs/Detection2D",
            "vision_msgs/ObjectHypothesisWithPose",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Quaternion",
            "vision_msgs/Point2D",
        ] {
            assert!(v.contains(&format!("MSG: {dep}\n")), "{dep}");
        }
        assert!(mcap_schema("std_msgs/msg/String").is_none());
        for (ty, deps) in [
            ("sensor_msgs/msg/NavSatFix", &["sensor_msgs/NavSatStatus", "std_msgs/Header"][..]),
            ("sensor_msgs/msg/Imu", &["geometry_msgs/Quaternion", "geometry_msgs/Vector3"][..]),
            (
                "nav_msgs/msg/Odometry",
                &["geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Pose"][..],
            ),
            // a bounded sequence (SmokeLocation[<=1]) is a dependency too
            ("smoke_seg_msgs/msg/SmokeAlert", &["smoke_seg_msgs/SmokeLocation", "builtin_interfaces/Time"][..]),
            ("tf2_msgs/msg/TFMessage", &["geometry_msgs/TransformStamped", "geometry_msgs/Transform"][..]),
            ("rosgraph_msgs/msg/Clock", &["builtin_interfaces/Time"][..]),
            ("smoke_seg_msgs/msg/SmokeBearingArray", &["smoke_seg_msgs/SmokeBearing"][..]),
        ] {
            let s = mcap_schema(ty).expect("known");
            for dep in deps {
                assert!(s.contains(&format!("MSG: {dep}\n")), "{dep} in {ty}");
            }
        }
    }
}
