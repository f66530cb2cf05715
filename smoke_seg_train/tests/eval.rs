//! `eval` on a hand-made set with known answers: constant models (every pixel smoke, or none)
//! on 16x16 images whose masks have known pixel counts, including an empty label, an empty
//! prediction and smokeless images. The expected figures are computed by hand below.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::path::{Path, PathBuf};
use std::process::Command;

use smoke_seg_tests::scratch_dir;

fn train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smoke_seg_train")).args(args).output().expect("run smoke_seg_train")
}

fn ok(o: std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn constant_model(dir: &Path, bias: &str) -> PathBuf {
    let ck = dir.join(format!("const_{bias}.safetensors"));
    let model = dir.join(format!("const_{bias}.onnx"));
    ok(train(&["init", "--variant", "s", "--no-aux", "--output-bias", bias, "--out", ck.to_str().expect("p")]));
    ok(train(&["export", "--checkpoint", ck.to_str().expect("p"), "--out", model.to_str().expect("p")]));
    model
}

fn mask_png(path: &Path, pixels: usize) {
    // The first `pixels` pixels in row-major order are smoke.
    let img =
        image::GrayImage::from_fn(16, 16, |x, y| image::Luma([if ((y * 16 + x) as usize) < pixels { 255 } else { 0 }]));
    img.save(path).expect("mask");
}

fn close(a: &serde_json::Value, b: f64) -> bool {
    a.as_f64().is_some_and(|a| (a - b).abs() < 1e-9)
}

#[test]
fn eval_reports_hand_computed_metrics() {
    let dir = scratch_dir("eval_known").expect("scratch");
    let (images, masks, smokeless) = (dir.join("images"), dir.join("masks"), dir.join("smokeless"));
    for d in [&images, &masks, &smokeless] {
        std::fs::create_dir_all(d).expect("dir");
    }
    // a: 64 smoke pixels, b: none (empty label), c: 128; sources x, x, y. Two smokeless images.
    for (name, n) in [("a", 64), ("b", 0), ("c", 128)] {
        image::RgbImage::from_pixel(16, 16, image::Rgb([90, 100, 110]))
            .save(images.join(format!("{name}.png")))
            .expect("png");
        mask_png(&masks.join(format!("{name}.png")), n);
    }
    for name in ["s1", "s2"] {
        image::RgbImage::from_pixel(16, 16, image::Rgb([20, 30, 40]))
            .save(smokeless.join(format!("{name}.jpg")))
            .expect("jpg");
    }
    std::fs::write(dir.join("index.csv"), "image,source,view\na,x,1\nb,x,2\nc,y,3\n").expect("index");
    let p = |p: &Path| p.to_str().expect("p").to_string();
    let eval = |model: &Path| -> serde_json::Value {
        let json = dir.join("eval.json");
        ok(train(&[
            "eval",
            "--model",
            &p(model),
            "--images",
            &p(&images),
            "--masks",
            &p(&masks),
            "--index",
            &p(&dir.join("index.csv")),
            "--smokeless",
            &p(&smokeless),
            "--size",
            "16x16",
            "--json",
            &p(&json),
            "--gallery",
            &p(&dir.join("gallery.png")),
        ]));
        assert!(dir.join("gallery.png").is_file());
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("valid json")
    };

    // Every pixel smoke (256 a image). IoU: a 64/256, b 0/256 (empty label), c 128/256.
    // Totals: tp 192, fp 192 + 256 + 128 = 576, fn 0, tn 0.
    let r = eval(&constant_model(&dir, "4"));
    assert_eq!(r["n_images"], 3);
    assert!(close(&r["miou"], 0.75 / 3.0), "{r}");
    assert!(close(&r["accuracy"], 192.0 / 768.0), "{r}");
    assert!(close(&r["precision"], 192.0 / 768.0), "{r}");
    assert!(close(&r["recall"], 1.0), "{r}");
    assert!(close(&r["f1"], 384.0 / 960.0), "{r}");
    assert!(close(&r["fp_rate"], 1.0), "both smokeless images are false positives: {r}");
    assert!(close(&r["per_source"]["x"]["miou"], 0.125) && close(&r["per_source"]["y"]["miou"], 0.5), "{r}");

    // No pixel smoke (empty predictions). IoU: a 0, b 1 (both empty), c 0.
    // Totals: tp 0, fp 0, fn 192, tn 192 + 256 + 128 = 576.
    let r = eval(&constant_model(&dir, "-4"));
    assert!(close(&r["miou"], 1.0 / 3.0), "{r}");
    assert!(close(&r["accuracy"], 576.0 / 768.0), "{r}");
    assert!(close(&r["precision"], 0.0) && close(&r["recall"], 0.0) && close(&r["f1"], 0.0), "{r}");
    assert!(close(&r["fp_rate"], 0.0), "{r}");
    assert!(close(&r["per_source"]["x"]["miou"], 0.5), "{r}");

    // A run's split (train --holdout-views): --split scores its selection views, --holdout the
    // views it held back. Every pixel smoke: view 1 is a (IoU 0.25), view 3 is c (IoU 0.5).
    let split = dir.join("split.json");
    std::fs::write(&split, r#"{"val_views": ["1"], "holdout_views": ["3"]}"#).expect("split");
    let model = constant_model(&dir, "4");
    let scored = |holdout: bool| -> serde_json::Value {
        let mut args = vec![
            "eval".to_string(),
            "--model".into(),
            p(&model),
            "--images".into(),
            p(&images),
            "--masks".into(),
            p(&masks),
            "--split".into(),
            p(&split),
            "--views".into(),
            p(&dir.join("index.csv")),
            "--size".into(),
            "16x16".into(),
        ];
        if holdout {
            args.push("--holdout".into());
        }
        serde_json::from_str(&ok(train(&args.iter().map(String::as_str).collect::<Vec<_>>()))).expect("json")
    };
    let (selection, held) = (scored(false), scored(true));
    assert_eq!((selection["n_images"].as_u64(), held["n_images"].as_u64()), (Some(1), Some(1)), "{selection} {held}");
    assert!(close(&selection["miou"], 0.25) && close(&held["miou"], 0.5), "{selection} {held}");
}
