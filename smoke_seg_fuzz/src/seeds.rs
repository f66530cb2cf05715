//! Seed inputs of each target: small valid inputs of every kind it reads, made here (no image
//! from `../shared`), so that fuzzing starts inside the decoders rather than at their first
//! check. `make fuzz` writes them into each target's corpus folder first.

use smoke_seg_infer::encodings::ENCODINGS;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};

/// The seeds of target `name` (empty for an unknown name).
pub fn seeds(name: &str) -> Vec<Vec<u8>> {
    match name {
        "image_cdr" => images().iter().filter_map(|m| smoke_seg_msgs::encode(m).ok()).collect(),
        "compressed_cdr" => compressed().iter().filter_map(|m| smoke_seg_msgs::encode(m).ok()).collect(),
        "camera_info_cdr" => camera_infos().iter().filter_map(|m| smoke_seg_msgs::encode(m).ok()).collect(),
        "raw_image" => raw_images(),
        "compressed_bytes" => compressed().into_iter().enumerate().map(|(i, m)| prefixed(i as u8, &m.data)).collect(),
        "params_yaml" => params(),
        "bag" => bags(),
        "service_requests_cdr" => service_requests(),
        "pose_cdr" => poses(),
        _ => Vec::new(),
    }
}

fn prefixed(head: u8, rest: &[u8]) -> Vec<u8> {
    let mut v = vec![head];
    v.extend_from_slice(rest);
    v
}

/// A 10x6 frame in every encoding, rows padded by 3 bytes.
fn images() -> Vec<Image> {
    let (w, h) = (10usize, 6usize);
    ENCODINGS
        .iter()
        .map(|&(e, layout)| {
            let step = layout.min_step(w) + 3;
            let data = (0..layout.data_len(step, h)).map(|i| (i * 37 % 251) as u8).collect();
            Image {
                width: w as u32,
                height: h as u32,
                encoding: e.into(),
                step: step as u32,
                data,
                ..Default::default()
            }
        })
        .collect()
}

fn encoded(format: image::ImageFormat, grey: bool) -> Vec<u8> {
    let rgb = image::RgbImage::from_fn(40, 24, |x, y| image::Rgb([(x * 6) as u8, (y * 10) as u8, 90]));
    let img = if grey {
        image::DynamicImage::ImageLuma8(image::DynamicImage::ImageRgb8(rgb).into_luma8())
    } else {
        image::DynamicImage::ImageRgb8(rgb)
    };
    let mut out = Vec::new();
    let _ = img.write_to(&mut std::io::Cursor::new(&mut out), format);
    out
}

fn compressed() -> Vec<CompressedImage> {
    use image::ImageFormat::{Jpeg, Png};
    [("jpeg", Jpeg, false), ("png", Png, false), ("bgr8; jpeg compressed bgr8", Jpeg, true), ("png", Png, true)]
        .into_iter()
        .enumerate()
        .map(|(i, (format, f, grey))| {
            let mut m = CompressedImage { format: format.into(), data: encoded(f, grey), ..Default::default() };
            m.header.stamp.sec = i as i32;
            m
        })
        .collect()
}

fn camera_infos() -> Vec<CameraInfo> {
    let base = CameraInfo {
        width: 640,
        height: 480,
        k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..Default::default()
    };
    [
        ("plumb_bob", vec![-0.3, 0.1, 0.001, -0.001, -0.02]),
        ("rational_polynomial", vec![-0.3, 0.1, 0.001, -0.001, -0.02, 0.01, 0.0, 0.0]),
        ("equidistant", vec![0.05, -0.01, 0.002, 0.0]),
        ("", vec![]),
    ]
    .into_iter()
    .map(|(model, d)| CameraInfo { distortion_model: model.into(), d, ..base.clone() })
    .collect()
}

/// `raw_image` headers for each encoding at a few sizes, with a few pixels behind them.
fn raw_images() -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for (i, _) in ENCODINGS.iter().enumerate() {
        for (w, h) in [(7u16, 5u16), (64, 2), (1, 1)] {
            let mut v = Vec::new();
            v.extend_from_slice(&w.to_le_bytes());
            v.extend_from_slice(&h.to_le_bytes());
            v.extend_from_slice(&[(i % 3) as u8, i as u8, (i & 1) as u8, 0]);
            v.extend((0..64).map(|k| (k * 29 + i) as u8));
            out.push(v);
        }
    }
    out
}

fn params() -> Vec<Vec<u8>> {
    let full = include_str!("../../launch_yaml/smoke_seg_node.params.yaml");
    let named = "/uav1/smoke_seg_node:\n  ros__parameters:\n    confirm_k: 2\n    input_width: 640\n    input_topics: [/a/image_raw, /b/image_raw/compressed]\n";
    let wrong = "/**:\n  ros__parameters:\n    threshold: 7\n    input_qos: fast\n";
    [full, named, wrong].map(|s| s.as_bytes().to_vec()).into()
}

/// A bag of three frames (rgb8, yuyv, a JPEG) with a camera_info, as the project's writer makes
/// it: bare, and with its metadata.yaml.
fn bags() -> Vec<Vec<u8>> {
    let dir = std::env::temp_dir().join(format!("smoke_seg_fuzz_seed_bag_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let written = (|| -> Result<(), smoke_seg_core::bag::BagError> {
        let mut w = smoke_seg_core::bag::BagWriter::create(&dir)?;
        let imgs = images();
        for (t, img) in imgs.iter().filter(|m| m.encoding == "rgb8" || m.encoding == "yuyv").enumerate() {
            w.write_msg("/cam/image_raw", t as u64 + 1, img)?;
        }
        if let Some(jpeg) = compressed().first() {
            w.write_msg("/cam2/image_raw/compressed", 5, jpeg)?;
        }
        if let Some(info) = camera_infos().first() {
            w.write_msg("/cam/camera_info", 6, info)?;
        }
        w.finish().map(|_| ())
    })();
    let mut out = Vec::new();
    if written.is_ok() {
        let mcap = std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|x| x == "mcap"))
            .and_then(|p| std::fs::read(p).ok());
        let meta = std::fs::read(dir.join("metadata.yaml")).ok();
        if let Some(mcap) = mcap {
            out.push(prefixed(0, &mcap));
            if let Some(meta) = meta {
                let mut v = prefixed(1, &rewrite_file_name(&meta));
                v.push(0);
                v.extend_from_slice(&mcap);
                out.push(v);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    out
}

/// metadata.yaml naming the file the `bag` target writes (`fuzz_0.mcap`).
fn rewrite_file_name(meta: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(meta);
    text.lines()
        .map(|l| match l.trim_start().strip_prefix("- ") {
            Some(f) if f.ends_with(".mcap") => l.replace(f, "fuzz_0.mcap"),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
        .into_bytes()
}

/// CDR of a value with the little-endian encapsulation header.
fn cdr_of<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend(cdr_encoding::to_vec::<T, byteorder::LittleEndian>(v).unwrap_or_default());
    out
}

/// One request of each service kind `service_requests_cdr` reads (its first byte the kind).
fn service_requests() -> Vec<Vec<u8>> {
    use ros2_client::parameters::raw;
    use ros2_client::rcl_interfaces as rcl;
    let names = || vec!["threshold".to_string(), "confirm_k".to_string(), "nope".to_string()];
    let value = |ptype: u8, int_value: i64, double_value: f64, string_value: &str| raw::ParameterValue {
        ptype,
        boolean_value: false,
        int_value,
        double_value,
        string_value: string_value.into(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    };
    let set = rcl::SetParametersRequest {
        parameter: vec![
            raw::Parameter { name: "confirm_k".into(), value: value(2, 2, 0.0, "") },
            raw::Parameter { name: "threshold".into(), value: value(3, 0, 0.4, "") },
            raw::Parameter { name: "input_qos".into(), value: value(4, 0, 0.0, "reliable") },
        ],
    };
    let change = smoke_seg_msgs::lifecycle_msgs::ChangeStateRequest::default();
    vec![
        prefixed(0, &cdr_of(&rcl::GetParametersRequest { names: names() })),
        prefixed(1, &cdr_of(&rcl::GetParameterTypesRequest { names: names() })),
        prefixed(2, &cdr_of(&set)),
        prefixed(3, &cdr_of(&rcl::ListParametersRequest { prefixes: vec!["alert".into()], depth: 0 })),
        prefixed(4, &cdr_of(&rcl::DescribeParametersRequest { names: names() })),
        prefixed(5, &smoke_seg_msgs::encode(&change).unwrap_or_default()),
        prefixed(
            6,
            &smoke_seg_msgs::encode(&smoke_seg_msgs::lifecycle_msgs::EmptyRequest::default()).unwrap_or_default(),
        ),
    ]
}

/// One message of each pose kind (`pose_cdr`'s first byte), and a bearings message (byte 5).
fn poses() -> Vec<Vec<u8>> {
    use smoke_seg_msgs::builtin_interfaces::Time;
    use smoke_seg_msgs::geometry_msgs::{Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, QuaternionStamped};
    use smoke_seg_msgs::sensor_msgs::{Imu, NavSatFix};
    use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeBearingArray};
    use smoke_seg_msgs::std_msgs::Header;
    let header = Header { stamp: Time { sec: 1, nanosec: 0 }, frame_id: "base_link".into() };
    let q = Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 };
    let pose = Pose { position: Point { x: 10.0, y: -20.0, z: 400.0 }, orientation: q };
    let fix =
        NavSatFix { header: header.clone(), latitude: 38.0, longitude: -120.0, altitude: 500.0, ..Default::default() };
    let bearings = SmokeBearingArray {
        header: header.clone(),
        bearings: (0..3)
            .map(|i| SmokeBearing {
                track_id: i % 2,
                confirmed: true,
                latitude: 38.0 + f64::from(i) * 0.001,
                longitude: -120.0,
                altitude: 500.0,
                azimuth: 0.1 * f64::from(i),
                elevation: -0.1,
                sigma: 0.002,
            })
            .collect(),
    };
    let odometry = smoke_seg_msgs::nav_msgs::Odometry {
        header: header.clone(),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance { pose, ..Default::default() },
        ..Default::default()
    };
    [
        smoke_seg_msgs::encode(&fix).map(|b| prefixed(0, &b)),
        smoke_seg_msgs::encode(&Imu { header: header.clone(), orientation: q, ..Default::default() })
            .map(|b| prefixed(1, &b)),
        smoke_seg_msgs::encode(&QuaternionStamped { header: header.clone(), quaternion: q }).map(|b| prefixed(2, &b)),
        smoke_seg_msgs::encode(&odometry).map(|b| prefixed(3, &b)),
        smoke_seg_msgs::encode(&PoseStamped { header, pose }).map(|b| prefixed(4, &b)),
        smoke_seg_msgs::encode(&bearings).map(|b| prefixed(5, &b)),
    ]
    .into_iter()
    .filter_map(Result::ok)
    .collect()
}
