//! Cameras as they publish: every raw encoding converted as OpenCV's `cvtColor` converts it,
//! bearings through real calibrations as OpenCV's `undistortPoints` gives them, and one real
//! frame in every encoding replayed through the node's pipeline (tests/py/opencv_check.py).

use std::path::Path;
use std::process::Command;

use anyhow::{ensure, Context, Result};
use serde_json::Value;
use smoke_seg_infer::camera::CameraModel;
use smoke_seg_infer::decode::{pixels_from_image, InputLimits};
use smoke_seg_msgs::sensor_msgs::{CameraInfo, Image};
use smoke_seg_tests::{cargo_bin, run_python, scratch_dir, shared_dir};

fn json_file(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

#[test]
fn every_raw_encoding_converts_as_opencv_cvtcolor_does() -> Result<()> {
    let dir = scratch_dir("encodings_opencv")?;
    run_python("opencv_check.py", &["encodings".as_ref(), dir.as_os_str()])?;
    let manifest = json_file(&dir.join("manifest.json"))?;
    let cases = manifest.as_array().context("manifest")?;
    let mut checked = 0;
    for c in cases {
        let name = c["name"].as_str().context("name")?;
        let encoding = c["encoding"].as_str().context("encoding")?;
        let msg = Image {
            width: c["width"].as_u64().context("width")? as u32,
            height: c["height"].as_u64().context("height")? as u32,
            encoding: encoding.into(),
            is_bigendian: u8::from(c["big_endian"].as_bool().unwrap_or(false)),
            step: c["step"].as_u64().context("step")? as u32,
            data: std::fs::read(dir.join(format!("{name}.in")))?,
            ..Default::default()
        };
        let want = std::fs::read(dir.join(format!("{name}.want")))?;
        let px = pixels_from_image(&msg, &InputLimits::default()).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        let got = px.to_rgb8();
        ensure!(got.len() == want.len(), "{name}: {} bytes, OpenCV {}", got.len(), want.len());
        let diffs: Vec<u8> = got.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).collect();
        let worst = diffs.iter().copied().max().unwrap_or(0);
        let off = diffs.iter().filter(|&&d| d > 0).count();
        // YUV: OpenCV's vectorised rows round some pixels one level apart; the rest agree exactly
        let allowed =
            if encoding.starts_with("yuv") || encoding.starts_with("uy") || encoding.starts_with("nv") { 1 } else { 0 };
        ensure!(worst <= allowed, "{name}: {off} of {} bytes differ from OpenCV's, by up to {worst}", got.len());
        checked += 1;
    }
    ensure!(checked >= 60, "only {checked} cases");
    Ok(())
}

fn camera_info(width: u32, height: u32, model: &str, cam: &Value) -> Result<CameraInfo> {
    let k: Vec<f64> = cam["k"].as_array().context("k")?.iter().map(num).collect();
    let d: Vec<f64> = cam["d"].as_array().context("d")?.iter().map(num).collect();
    let mut info = CameraInfo { width, height, distortion_model: model.into(), d, ..Default::default() };
    info.k.copy_from_slice(&k);
    if let (Some(r), Some(p)) = (cam["r"].as_array(), cam["p"].as_array()) {
        info.r.copy_from_slice(&r.iter().map(num).collect::<Vec<_>>());
        info.p.copy_from_slice(&p.iter().map(num).collect::<Vec<_>>());
    }
    Ok(info)
}

/// OpenCV's bearing: the azimuth and elevation of its undistorted normalised point.
fn bearing_of_normalised(p: &Value) -> (f64, f64) {
    let (x, y) = (num(&p[0]), num(&p[1]));
    (x.atan(), (-y).atan2(x.hypot(1.0)))
}

fn degrees_apart(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).abs().max((a.1 - b.1).abs()).to_degrees()
}

#[test]
fn bearings_through_strong_distortion_agree_with_opencv_undistort_points() -> Result<()> {
    let dir = scratch_dir("bearings_opencv")?;
    let file = dir.join("undistort.json");
    run_python("opencv_check.py", &["undistort".as_ref(), file.as_os_str()])?;
    let v = json_file(&file)?;
    let (w, h) = (v["width"].as_u64().context("width")?, v["height"].as_u64().context("height")?);
    for cam in v["cameras"].as_array().context("cameras")? {
        let pixels = cam["pixels"].as_array().context("pixels")?;
        let model = cam["model"].as_str().context("model")?;
        let info = camera_info(w as u32, h as u32, model, cam)?;
        let m = CameraModel::from_camera_info(&info, w as usize, h as usize, false)?;
        let mut worst = 0f64;
        let (mut left, mut right) = (f64::MAX, 0f64);
        for (px, norm) in pixels.iter().zip(cam["norm"].as_array().context("norm")?) {
            let ours = m.bearing(num(&px[0]), num(&px[1]));
            worst = worst.max(degrees_apart(ours, bearing_of_normalised(norm)));
            (left, right) = (left.min(num(&px[0])), right.max(num(&px[0])));
        }
        eprintln!("{model} {}: {} pixels, bearings within {worst:.2e} degrees of OpenCV's", cam["d"], pixels.len());
        ensure!(worst < 0.05, "{model} {:?}: bearings up to {worst:.4} degrees from OpenCV's", cam["d"]);
        ensure!(right - left > 0.8 * w as f64, "{model}: the pixels span only {left:.0}..{right:.0} of {w}");
        ensure!(pixels.len() > 200, "{model}: {} pixels", pixels.len());
    }
    // A rectified image: OpenCV moves raw pixels into it (R, P); there, the rectified model
    // must give the raw pixels' rays.
    let r = &v["rectified"];
    let info = camera_info(w as u32, h as u32, "plumb_bob", r)?;
    let raw = CameraModel::from_camera_info(&info, w as usize, h as usize, false)?;
    let rect = CameraModel::from_camera_info(&info, w as usize, h as usize, true)?;
    let triples = r["raw_pixels"].as_array().context("raw")?.iter().zip(r["rect_pixels"].as_array().context("rect")?);
    let mut worst = 0f64;
    for ((p, q), norm) in triples.zip(r["raw_norm"].as_array().context("norm")?) {
        let from_raw = raw.bearing(num(&p[0]), num(&p[1]));
        worst = worst.max(degrees_apart(from_raw, bearing_of_normalised(norm)));
        worst = worst.max(degrees_apart(rect.bearing(num(&q[0]), num(&q[1])), from_raw));
    }
    eprintln!("rectified: bearings within {worst:.2e} degrees of the raw pixels' (and OpenCV's)");
    ensure!(worst < 0.05, "rectified bearings up to {worst:.4} degrees from the raw ones");
    Ok(())
}

/// Each encoding's frame gets the mask of the rgb8 (grey: mono8) frame of the same pixels as
/// OpenCV decodes them: the node's conversion, end to end through the model. (What the lossy
/// encodings themselves cost against the original frame, `iou_with_original`, is printed and in
/// docs/cameras.md: chroma subsampling and mosaics change the picture.)
#[test]
fn a_real_frame_in_every_encoding_replays_to_the_rgb8_frames_mask() -> Result<()> {
    let Some(shared) = shared_dir("encodings bag") else { return Ok(()) };
    let dir = scratch_dir("encodings_bag")?;
    let (bag, out_bag) = (dir.join("in"), dir.join("out"));
    let jpeg = shared.join("data/figlib/20180728_FIRE_rm-w-mobo-c/1532816826_+01200.jpg");
    let manifest = run_python("opencv_check.py", &["frame-bag".as_ref(), jpeg.as_os_str(), bag.as_os_str()])?;
    let manifest_file = dir.join("manifest.json");
    std::fs::write(&manifest_file, manifest.lines().last().unwrap_or_default())?;
    let out = Command::new(cargo_bin("smoke_seg")?)
        .args(["replay".as_ref(), bag.as_os_str(), "--out".as_ref(), out_bag.as_os_str(), "--quiet".as_ref()])
        .output()?;
    ensure!(out.status.success(), "replay failed: {}", String::from_utf8_lossy(&out.stderr));
    let ious = run_python("opencv_check.py", &["mask-ious".as_ref(), out_bag.as_os_str(), manifest_file.as_os_str()])?;
    let ious: Value = serde_json::from_str(ious.lines().last().unwrap_or_default())?;
    let ious = ious.as_object().context("ious")?;
    ensure!(ious.len() >= 22, "{} encodings in the bag", ious.len());
    for (encoding, r) in ious {
        eprintln!(
            "{encoding}: IoU {:.4} with its twin, {:.4} with the original frame",
            num(&r["iou"]),
            num(&r["iou_with_original"])
        );
    }
    for (encoding, r) in ious {
        ensure!(r["mask"] == true, "{encoding}: no mask published");
        ensure!(r["smoke_pixels"].as_u64().unwrap_or(0) > 500, "{encoding}: the plume was not found: {r}");
        ensure!(
            num(&r["iou"]) >= 0.99,
            "{encoding}: mask IoU {} with its OpenCV-decoded {} twin's",
            r["iou"],
            r["reference"]
        );
    }
    Ok(())
}
