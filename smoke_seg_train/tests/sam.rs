//! The sam teacher end to end on small ONNX models with SAM's export signature, which the test
//! writes itself (tests/py/make_sam_models.py): its decoder answers a box prompt with the box
//! grown by half its size on each side, so the teacher's clipping, union and prompt mapping have
//! exact expected masks.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::path::Path;
use std::process::Command;

use smoke_seg_tests::{py_script, python, scratch_dir};
use smoke_seg_train::data::masks::read_mask;

fn train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smoke_seg_train")).args(args).output().expect("run smoke_seg_train")
}

fn voc(name: &str, w: u32, h: u32, boxes: &[(u32, u32, u32, u32)]) -> String {
    let objects: String = boxes
        .iter()
        .map(|(x0, y0, x1, y1)| {
            // VOC maxima are inclusive pixels: the box covers x0..=x1-1.
            format!("<object><name>smoke</name><bndbox><xmin>{x0}</xmin><ymin>{y0}</ymin><xmax>{}</xmax><ymax>{}</ymax></bndbox></object>", x1 - 1, y1 - 1)
        })
        .collect();
    format!("<annotation><filename>{name}.png</filename><size><width>{w}</width><height>{h}</height><depth>3</depth></size>{objects}</annotation>")
}

/// The rectangle a box's mask is clipped to with margin 0.1 (floor / ceil, inside the image).
fn clip_rect((x0, y0, x1, y1): (u32, u32, u32, u32), w: u32, h: u32) -> (u32, u32, u32, u32) {
    let (mx, my) = (0.1 * (x1 - x0) as f32, 0.1 * (y1 - y0) as f32);
    (
        ((x0 as f32 - mx).floor().max(0.0)) as u32,
        ((y0 as f32 - my).floor().max(0.0)) as u32,
        ((x1 as f32 + mx).ceil() as u32).min(w),
        ((y1 as f32 + my).ceil() as u32).min(h),
    )
}

fn expected(w: u32, h: u32, boxes: &[(u32, u32, u32, u32)]) -> Vec<u8> {
    let mut m = vec![0u8; (w * h) as usize];
    for &b in boxes {
        let (x0, y0, x1, y1) = clip_rect(b, w, h);
        for y in y0..y1 {
            for x in x0..x1 {
                m[(y * w + x) as usize] = 1;
            }
        }
    }
    m
}

#[test]
fn sam_teacher_prompts_every_box_clips_and_unites_and_refuses_other_signatures() {
    let dir = scratch_dir("sam_teacher").expect("scratch");
    let models = dir.join("models");
    let o = Command::new(python()).arg(py_script("make_sam_models.py")).arg(&models).output().expect("python");
    assert!(o.status.success(), "make_sam_models.py: {}", String::from_utf8_lossy(&o.stderr));
    let (images, boxes) = (dir.join("images"), dir.join("boxes"));
    std::fs::create_dir_all(&images).expect("dir");
    std::fs::create_dir_all(&boxes).expect("dir");
    // A landscape image with one box, a portrait one with two (one at the edge).
    type Case = (&'static str, u32, u32, Vec<(u32, u32, u32, u32)>);
    let cases: [Case; 2] =
        [("wide", 200, 120, vec![(40, 30, 80, 70)]), ("tall", 96, 160, vec![(10, 20, 40, 60), (60, 120, 96, 160)])];
    for (name, w, h, b) in &cases {
        image::RgbImage::from_fn(*w, *h, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, 128]))
            .save(images.join(format!("{name}.png")))
            .expect("png");
        std::fs::write(boxes.join(format!("{name}.xml")), voc(name, *w, *h, b)).expect("xml");
    }
    let p = |p: &Path| p.to_str().expect("utf-8 path").to_string();
    let teach = |out: &Path, encoder: &Path, extra: &[&str]| {
        let mut args = vec![
            "teach".to_string(),
            "--teacher".into(),
            "sam".into(),
            "--boxes".into(),
            p(&boxes),
            "--images".into(),
            p(&images),
            "--out".into(),
            p(out),
        ];
        args.extend(["--sam-encoder".into(), p(encoder), "--sam-decoder".into(), p(&models.join("decoder.onnx"))]);
        args.extend(extra.iter().map(|s| s.to_string()));
        train(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };

    let out = dir.join("masks");
    let o = teach(&out, &models.join("encoder.onnx"), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 masks written"), "{}", String::from_utf8_lossy(&o.stdout));
    for (name, w, h, b) in &cases {
        let m = read_mask(&out.join(format!("{name}.png"))).expect("mask");
        assert_eq!((m.width, m.height), (*w, *h), "{name}: mask at the image's size");
        let want = expected(*w, *h, b);
        let wrong = m.data.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert_eq!(wrong, 0, "{name}: {wrong} pixels differ from the boxes' clipped union");
    }

    // Jittered prompts with a majority vote: the fake decoder's grown boxes still cover every
    // clip rectangle, so the masks are the same; and the same seed gives the same masks.
    let jittered = dir.join("masks_jitter");
    let o = teach(&jittered, &models.join("encoder.onnx"), &["--prompts", "5", "--jitter", "0.05"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (name, ..) in &cases {
        assert_eq!(
            read_mask(&jittered.join(format!("{name}.png"))).expect("mask"),
            read_mask(&out.join(format!("{name}.png"))).expect("mask"),
            "{name}"
        );
    }

    // Another signature: a clear error naming the file and the layout.
    let o = teach(&dir.join("masks_wrong"), &models.join("wrong_encoder.onnx"), &[]);
    assert!(!o.status.success(), "a wrong encoder must fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("wrong_encoder.onnx")
            && err.contains("is not a SAM image encoder")
            && err.contains("image_embeddings"),
        "{err}"
    );
}
