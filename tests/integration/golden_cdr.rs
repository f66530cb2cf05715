//! Bytes written by the Rust message types equal bytes written by `rosbags` (ROS 2 Jazzy type
//! store, project and vision_msgs types registered from the project's `.msg` files), and each
//! side decodes the other's bytes to the same values.

use std::path::Path;

use anyhow::{ensure, Context, Result};
use rand::{Rng, SeedableRng};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use smoke_seg_msgs::geometry_msgs::{
    Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, QuaternionStamped, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3,
};
use smoke_seg_msgs::nav_msgs::Odometry;
use smoke_seg_msgs::rosgraph_msgs::Clock;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image, Imu, NavSatFix, NavSatStatus, RegionOfInterest};
use smoke_seg_msgs::smoke_seg_msgs::{
    SmokeAlert, SmokeBearing, SmokeBearingArray, SmokeDetection, SmokeDetectionArray, SmokeLocation, SmokeLocationArray,
};
use smoke_seg_msgs::std_msgs::{Bool, Header};
use smoke_seg_msgs::tf2_msgs::TFMessage;
use smoke_seg_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, LabelInfo, ObjectHypothesis, ObjectHypothesisWithPose, Point2D,
    Pose2D, VisionClass,
};
use smoke_seg_msgs::RosMessage;
use smoke_seg_tests::{run_python, scratch_dir};

type Check = Box<dyn Fn(&Path) -> Result<()>>;

/// Writes the case for the Python side and returns the check to run once Python has answered.
fn case<T>(dir: &Path, name: &str, value: T) -> Result<Check>
where
    T: RosMessage + PartialEq + std::fmt::Debug + 'static,
{
    let spec = serde_json::json!({ "type": T::type_name(), "value": &value });
    std::fs::write(dir.join(format!("{name}.json")), serde_json::to_vec(&spec)?)?;
    let ours = smoke_seg_msgs::encode(&value)?;
    std::fs::write(dir.join(format!("{name}.rust.cdr")), &ours)?;
    let name = name.to_string();
    Ok(Box::new(move |dir: &Path| {
        let theirs = std::fs::read(dir.join(format!("{name}.py.cdr"))).with_context(|| name.clone())?;
        ensure!(
            theirs == ours,
            "{name} ({}): rosbags wrote {} bytes, Rust {} bytes; first difference at byte {:?}",
            T::type_name(),
            theirs.len(),
            ours.len(),
            theirs.iter().zip(&ours).position(|(a, b)| a != b)
        );
        let decoded: T = smoke_seg_msgs::decode(&theirs).with_context(|| format!("Rust decoding rosbags' {name}"))?;
        ensure!(decoded == value, "{name}: Rust decoded rosbags' bytes to another value");
        let back: T = serde_json::from_slice(&std::fs::read(dir.join(format!("{name}.back.json")))?)
            .with_context(|| format!("{name}: rosbags' decoding of the Rust bytes"))?;
        ensure!(back == value, "{name}: rosbags decoded the Rust bytes to another value: {back:?}");
        Ok(())
    }))
}

fn location(track_id: u32) -> SmokeLocation {
    SmokeLocation {
        header: header(1532815926, 500_000_000, "wgs84"),
        track_id,
        latitude: 34.2,
        longitude: -117.1 + f64::from(track_id) * 0.01,
        altitude: 640.0,
        position_covariance: [400.0, 12.5, 0.0, 12.5, 900.0, 0.0, 0.0, 0.0, 25.0],
        triangulated: track_id % 2 == 1,
        bearing_count: 10 * track_id,
        rejected_count: 1,
        baseline: 512.5,
        rms_miss: 0.0008,
        range: 5012.25,
    }
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header { stamp: Time { sec, nanosec }, frame_id: frame_id.into() }
}

// 0.7071 is a test value sent over the wire as written, not an approximation of 1/√2.
#[allow(clippy::approx_constant)]
fn detection(rng: &mut rand::rngs::StdRng, n_results: usize) -> Detection2D {
    let results = (0..n_results)
        .map(|i| {
            let mut covariance = [0.0; 36];
            covariance.iter_mut().for_each(|c| *c = rng.random_range(-1.0..1.0));
            ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: format!("smoke{i}"), score: rng.random() },
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point { x: rng.random(), y: 2.5, z: -1.0 },
                        orientation: Quaternion { x: 0.0, y: 0.0, z: 0.7071, w: 0.7071 },
                    },
                    covariance,
                },
            }
        })
        .collect();
    Detection2D {
        header: header(1532815326, 7, "camera_optical_frame"),
        results,
        bbox: BoundingBox2D {
            center: Pose2D { position: Point2D { x: rng.random_range(0.0..1920.0), y: 540.25 }, theta: 0.0 },
            size_x: 31.0,
            size_y: 17.5,
        },
        id: if n_results == 0 { String::new() } else { format!("track-{n_results}") },
    }
}

fn smoke_detection(i: u32) -> SmokeDetection {
    SmokeDetection {
        track_id: i,
        score: 0.25 + i as f32 * 0.125,
        peak: 0.5 + i as f32 * 0.0625,
        bbox: RegionOfInterest { x_offset: 100 * i, y_offset: 50, height: 40, width: 60 + i, do_rectify: false },
        area_pixels: 1234 + i,
        area_fraction: 0.003,
        centroid_x: 130.5,
        centroid_y: 70.25,
        base_x: 128.0,
        base_y: 89.0,
        base_azimuth: -0.4,
        base_elevation: 0.0125,
        bearing_from_intrinsics: i.is_multiple_of(2),
        frames_seen: 3 * i,
        first_seen: Time { sec: 1532815000, nanosec: 999_999_999 },
        confirmed: i > 1,
    }
}

#[test]
fn rust_bytes_equal_rosbags_bytes_both_ways() -> Result<()> {
    let dir = scratch_dir("golden_cdr")?;
    let d = dir.as_path();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let big: Vec<u8> = (0..1920 * 1080 * 3).map(|_| rng.random()).collect();
    assert!(big.len() > 6_000_000);

    let checks: Vec<Check> = vec![
        case(d, "time", Time { sec: -5, nanosec: 999_999_999 })?,
        case(d, "header_empty", header(0, 0, ""))?,
        case(d, "header_non_ascii", header(1532815326, 1, "caméra_光学_frame 🔥"))?,
        case(d, "bool_true", Bool { data: true })?,
        case(d, "bool_false", Bool { data: false })?,
        case(d, "clock", Clock { clock: Time { sec: 1532815326, nanosec: 500_000_001 } })?,
        case(d, "tf_empty", TFMessage::default())?,
        case(
            d,
            "tf_static",
            TFMessage {
                transforms: vec![
                    TransformStamped {
                        header: header(1532815326, 7, "base_link"),
                        child_frame_id: "camera_link".into(),
                        transform: Transform {
                            translation: Vector3 { x: 0.2, y: -0.05, z: -0.1 },
                            rotation: Quaternion { x: 0.0, y: 0.0871557, z: 0.0, w: 0.9961947 },
                        },
                    },
                    TransformStamped {
                        header: header(0, 0, "camera_link"),
                        child_frame_id: "camera_optical_frame".into(),
                        transform: Transform {
                            translation: Vector3::default(),
                            rotation: Quaternion { x: -0.5, y: 0.5, z: -0.5, w: 0.5 },
                        },
                    },
                ],
            },
        )?,
        case(d, "image_empty", Image { header: header(1, 2, ""), encoding: "rgb8".into(), ..Default::default() })?,
        case(
            d,
            "image_mono8_odd",
            Image {
                header: header(1, 2, "cam"),
                height: 1,
                width: 3,
                encoding: "mono8".into(),
                is_bigendian: 0,
                step: 3,
                data: vec![0, 255, 7],
            },
        )?,
        case(
            d,
            "image_6mb",
            Image {
                header: header(1532815326, 123_456_789, "camera_optical_frame"),
                height: 1080,
                width: 1920,
                encoding: "rgb8".into(),
                is_bigendian: 0,
                step: 1920 * 3,
                data: big.clone(),
            },
        )?,
        case(
            d,
            "compressed_6mb",
            CompressedImage { header: header(3, 4, "c"), format: "bgr8; jpeg compressed bgr8".into(), data: big },
        )?,
        case(d, "compressed_empty", CompressedImage { header: header(3, 4, ""), format: String::new(), data: vec![] })?,
        case(
            d,
            "camera_info",
            CameraInfo {
                header: header(9, 9, "camera_optical_frame"),
                height: 1080,
                width: 1920,
                distortion_model: "plumb_bob".into(),
                d: vec![-0.1, 0.01, 0.0, 0.001, 0.0],
                k: [1400.0, 0.0, 960.0, 0.0, 1400.0, 540.0, 0.0, 0.0, 1.0],
                r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: [1400.0, 0.0, 960.0, 0.0, 0.0, 1400.0, 540.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                binning_x: 1,
                binning_y: 2,
                roi: RegionOfInterest { x_offset: 1, y_offset: 2, height: 3, width: 4, do_rectify: true },
            },
        )?,
        case(d, "camera_info_default", CameraInfo::default())?,
        case(d, "detections_empty", Detection2DArray { header: header(0, 0, ""), detections: vec![] })?,
        case(
            d,
            "detections_nested",
            Detection2DArray {
                header: header(1532815326, 5, "camera_optical_frame"),
                detections: vec![detection(&mut rng, 0), detection(&mut rng, 1), detection(&mut rng, 2)],
            },
        )?,
        case(
            d,
            "label_info",
            LabelInfo {
                header: header(1, 0, "camera_optical_frame"),
                class_map: vec![
                    VisionClass { class_id: 0, class_name: "background".into() },
                    VisionClass { class_id: 255, class_name: "smoke".into() },
                ],
                threshold: 0.5,
            },
        )?,
        case(
            d,
            "diagnostics",
            DiagnosticArray {
                header: header(10, 20, ""),
                status: vec![
                    DiagnosticStatus {
                        level: DiagnosticStatus::WARN,
                        name: "smoke_seg_node: pipeline".into(),
                        message: "dropped frames — ça va".into(),
                        hardware_id: String::new(),
                        values: vec![
                            KeyValue { key: "input_rate_hz".into(), value: "29.97".into() },
                            KeyValue { key: "".into(), value: "".into() },
                        ],
                    },
                    DiagnosticStatus::default(),
                ],
            },
        )?,
        case(d, "smoke_detection", smoke_detection(1))?,
        case(
            d,
            "smoke_detection_array_empty",
            SmokeDetectionArray {
                header: header(1, 1, ""),
                image_width: 0,
                image_height: 0,
                model: "".into(),
                detections: vec![],
            },
        )?,
        case(
            d,
            "smoke_detection_array",
            SmokeDetectionArray {
                header: header(1532815326, 0, "camera_optical_frame"),
                image_width: 1920,
                image_height: 1080,
                model: "pidnet_s_smoke.onnx (PIDNet-S)".into(),
                detections: (0..3).map(smoke_detection).collect(),
            },
        )?,
        case(
            d,
            "smoke_alert",
            SmokeAlert {
                header: header(1532815926, 0, "camera_optical_frame"),
                active: true,
                confirmed_count: 2,
                max_area_fraction: 0.0125,
                seconds_since_first_confirmed: 120.5,
                since: Time { sec: 1532815805, nanosec: 500_000_000 },
                confidence: 0.875,
                novelty: 0.625,
                track_id: 7,
                area_fraction: 0.0125,
                start_area_fraction: 0.0003,
                location: vec![location(3)],
            },
        )?,
        case(d, "smoke_alert_idle", SmokeAlert::default())?,
        case(
            d,
            "smoke_bearing_array",
            SmokeBearingArray {
                header: header(1532815926, 250_000_000, "camera_optical_frame"),
                bearings: (0..2)
                    .map(|i| SmokeBearing {
                        track_id: i + 1,
                        confirmed: i == 0,
                        latitude: 34.123_456_789,
                        longitude: -117.2,
                        altitude: 812.5,
                        azimuth: 1.25 - f64::from(i),
                        elevation: -0.125,
                        sigma: 0.0011,
                    })
                    .collect(),
            },
        )?,
        case(d, "smoke_location", location(5))?,
        case(
            d,
            "smoke_location_array",
            SmokeLocationArray { header: header(1532815926, 0, "wgs84"), locations: vec![location(1), location(2)] },
        )?,
        case(
            d,
            "navsat_fix",
            NavSatFix {
                header: header(1532815926, 0, "gps"),
                status: NavSatStatus { status: 2, service: 5 },
                latitude: 38.5,
                longitude: -121.25,
                altitude: 1234.5,
                position_covariance: [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0],
                position_covariance_type: 2,
            },
        )?,
        case(
            d,
            "imu",
            Imu {
                header: header(1532815926, 5_000_000, "base_link"),
                orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 },
                orientation_covariance: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.04],
                angular_velocity: Vector3 { x: 0.1, y: -0.2, z: 0.3 },
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration: Vector3 { x: 0.0, y: 0.0, z: 9.81 },
                linear_acceleration_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
        )?,
        case(
            d,
            "odometry",
            Odometry {
                header: header(1532815926, 0, "map"),
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point { x: 100.0, y: -50.0, z: 400.0 },
                        orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 },
                    },
                    covariance: std::array::from_fn(|i| i as f64),
                },
                twist: TwistWithCovariance {
                    twist: Twist { linear: Vector3 { x: 12.0, y: 0.0, z: 0.0 }, angular: Vector3::default() },
                    covariance: [0.5; 36],
                },
            },
        )?,
        case(
            d,
            "pose_stamped",
            PoseStamped {
                header: header(7, 1, "map"),
                pose: Pose { position: Point { x: 1.0, y: 2.0, z: 3.0 }, orientation: Quaternion::default() },
            },
        )?,
        case(
            d,
            "quaternion_stamped",
            QuaternionStamped {
                header: header(7, 2, "base_link"),
                quaternion: Quaternion { x: 0.0, y: 0.6, z: 0.0, w: 0.8 },
            },
        )?,
    ];

    let answered: usize = run_python("golden_cdr.py", &[dir.as_os_str()])?.trim().parse()?;
    assert_eq!(answered, checks.len(), "rosbags handled every case");
    for check in &checks {
        check(d)?;
    }
    Ok(())
}
