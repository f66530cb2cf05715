//! The box teacher over the AI For Mankind set, and its report against the human masks.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::process::Command;

use smoke_seg_tests::{scratch_dir, shared_dir};

fn train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smoke_seg_train")).args(args).output().expect("run smoke_seg_train")
}

#[test]
fn box_teacher_writes_a_mask_per_image_resumably_and_skips_corrupt_labels() {
    let Some(shared) = shared_dir("box teacher") else { return };
    let dir = scratch_dir("teach_box").expect("scratch");
    let (boxes, images) = (shared.join("data/afm/boxes"), shared.join("data/afm/images"));
    let out = dir.join("masks");
    let run = |boxes: &std::path::Path, out: &std::path::Path| {
        let o = train(&[
            "teach",
            "--teacher",
            "box",
            "--boxes",
            boxes.to_str().expect("p"),
            "--images",
            images.to_str().expect("p"),
            "--out",
            out.to_str().expect("p"),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (stdout, _) = run(&boxes, &out);
    assert!(stdout.contains("1876 masks written, 0 already there"), "{stdout}");
    assert_eq!(std::fs::read_dir(&out).expect("masks").count(), 1876, "a mask for every image");
    let (stdout, _) = run(&boxes, &out);
    assert!(stdout.contains("0 masks written, 1876 already there"), "resumed: {stdout}");

    // a corrupt label file is reported by name and skipped
    let few = dir.join("few_boxes");
    std::fs::create_dir_all(&few).expect("dir");
    for entry in std::fs::read_dir(&boxes).expect("boxes").take(3) {
        let p = entry.expect("entry").path();
        std::fs::copy(&p, few.join(p.file_name().expect("name"))).expect("copy");
    }
    std::fs::write(few.join("broken.xml"), "<annotation><filename>x.jpg").expect("write");
    let (stdout, stderr) = run(&few, &dir.join("few_masks"));
    assert!(stdout.contains("3 masks written") && stdout.contains("1 label files"), "{stdout}");
    assert!(stderr.contains("broken.xml"), "{stderr}");

    // the report against the human masks
    let o = train(&[
        "teacher-report",
        "--masks-dir",
        out.to_str().expect("p"),
        "--human",
        shared.join("data/masks").to_str().expect("p"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let afm = &r["per_source"]["afm"];
    assert_eq!(afm["n_images"], 1063);
    let miou = afm["miou"].as_f64().expect("miou");
    println!("box teacher vs human masks (afm): mIoU {miou:.3}, F1 {:.3}", afm["f1"].as_f64().unwrap_or_default());
    assert!(miou > 0.0 && miou < 1.0);
}
