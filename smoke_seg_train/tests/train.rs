//! `train` on tiny real subsets of the AI For Mankind set: it learns (overfits 16 images),
//! a run killed within an epoch resumes to the same numbers as an unbroken one, box supervision trains a
//! boxsup teacher that writes a mask (and a probability map) for every image, soft targets
//! train from those maps.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use smoke_seg_tests::{scratch_dir, shared_dir};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_smoke_seg_train"))
}

fn ok(o: std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Box-teacher masks for the whole set (fast: filled boxes).
fn box_masks(shared: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("box_masks");
    let afm = shared.join("data/afm");
    ok(bin()
        .args([
            "teach",
            "--teacher",
            "box",
            "--boxes",
            s(&afm.join("boxes")),
            "--images",
            s(&afm.join("images")),
            "--out",
            s(&out),
        ])
        .output()
        .expect("teach"));
    out
}

/// What the Lite0 tests start from: their scratch folder, the box masks of the whole set, the AI
/// For Mankind folder and the ImageNet Lite0 encoder weights `make setup` converts (`None`, with
/// the SKIPPED line, without the shared data).
fn lite0_fixture(test: &str, scratch: &str) -> Option<(PathBuf, PathBuf, PathBuf, PathBuf)> {
    let shared = shared_dir(test)?;
    let dir = scratch_dir(scratch).expect("scratch");
    let masks = box_masks(&shared, &dir);
    let w = smoke_seg_tests::repo_root().join(".cache/pretrained/efficientnet-lite0.safetensors");
    assert!(w.is_file(), "{} is missing: run `make setup`", w.display());
    Some((dir, masks, shared.join("data/afm"), w))
}

/// `train` with `args` fails, and its error says `why`.
fn assert_refused(args: &[String], why: &str) {
    let o = bin().args(args).output().expect("train");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(why), "{args:?}: {err}");
}

/// metrics.csv as rows of numbers (empty cells as NaN).
fn metrics(run: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).expect("metrics.csv");
    text.lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect()).collect()
}

fn column(run: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).expect("metrics.csv");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    metrics(run).iter().map(|r| r[i]).collect()
}

/// The overfit test's 16 frames (the first 16 box masks by name) and their masks at 256x320,
/// a quarter of their pixels (frames resampled, masks by nearest neighbour): on whole 480x640
/// frames a PIDNet-S epoch of them took 12 s in fp32 and 105 s in (emulated) bf16 here, which
/// made this the slowest test of `make test`. Returns the images' and the masks' folders.
fn sixteen_small_frames(shared: &Path, dir: &Path, masks: &Path) -> (PathBuf, PathBuf) {
    let (images, small_masks) = (dir.join("small_images"), dir.join("small_masks"));
    std::fs::create_dir_all(&images).expect("dir");
    std::fs::create_dir_all(&small_masks).expect("dir");
    let mut names: Vec<PathBuf> = std::fs::read_dir(masks)
        .expect("masks")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    names.sort();
    for m in names.iter().take(16) {
        let stem = m.file_stem().and_then(|n| n.to_str()).expect("a mask name");
        let frame = image::open(shared.join("data/afm/images").join(format!("{stem}.jpg"))).expect("frame");
        let frame = frame.resize_exact(320, 256, image::imageops::FilterType::Triangle);
        frame.save(images.join(format!("{stem}.png"))).expect("save the frame");
        let mask = image::open(m).expect("mask").to_luma8();
        let mask = image::imageops::resize(&mask, 320, 256, image::imageops::FilterType::Nearest);
        mask.save(small_masks.join(format!("{stem}.png"))).expect("save the mask");
    }
    (images, small_masks)
}

/// Distillation on the 16 small frames with convolutions in `precision`, under a 20-epoch
/// schedule, stopped after `epochs` of them; returns the run directory and the log.
fn overfit_sixteen(
    shared: &Path,
    dir: &Path,
    (images, masks): (&Path, &Path),
    precision: &str,
    epochs: usize,
) -> (PathBuf, String) {
    let afm = shared.join("data/afm");
    let run = dir.join(format!("run_{precision}"));
    let log = ok(bin()
        .args([
            "train",
            "--images",
            s(images),
            "--masks",
            s(masks),
            "--views",
            s(&afm.join("views.csv")),
            "--out",
            s(&run),
        ])
        .args([
            "--max-train",
            "16",
            "--val-fraction",
            "0",
            "--epochs",
            "20",
            "--batch-size",
            "8",
            "--lr",
            "2e-3",
            "--crop",
            "full",
        ])
        .args(["--no-augment", "--precise-bn", "2", "--seed", "1", "--precision", precision])
        .args(if epochs < 20 { vec!["--stop-after".to_string(), epochs.to_string()] } else { vec![] })
        .output()
        .expect("train"));
    (run, log)
}

/// The 16 images (at 256x320) are overfitted in fp32 over 20 epochs; bf16 convolutions follow
/// the same run over its first two epochs: training loss within 3 % an epoch, and its
/// validation (in bf16 too) finds smoke after the second epoch (mIoU above 0.1). Not mIoU
/// within a margin of fp32's: after two epochs the model is in the middle of its jump from no
/// smoke to smoke, and with losses 0.5 % apart the two mIoUs were 0.22 and 0.47. Two bf16
/// epochs: where the CPU has no native bf16 (AVX-512 BF16, AMX) libtorch emulates it about
/// eight times slower than fp32 (twenty whole-frame epochs took 35 minutes on such a CPU).
#[test]
fn distillation_overfits_sixteen_images_and_bf16_follows_fp32_and_the_run_writes_its_reports() {
    let Some(shared) = shared_dir("training overfit test") else { return };
    let dir = scratch_dir("train_overfit").expect("scratch");
    let masks = box_masks(&shared, &dir);
    let (images, masks) = sixteen_small_frames(&shared, &dir, &masks);
    let (run, log) = overfit_sixteen(&shared, &dir, (&images, &masks), "fp32", 20);
    let (run_bf16, _) = overfit_sixteen(&shared, &dir, (&images, &masks), "bf16", 2);
    let loss = column(&run, "train_loss");
    let miou = column(&run, "val_miou_teacher");
    println!(
        "overfit (fp32): train loss {:.3} -> {:.3}, mIoU vs the teacher masks {:.3} -> {:.3} (best {:.3})",
        loss[0],
        loss[loss.len() - 1],
        miou[0],
        miou[miou.len() - 1],
        miou.iter().cloned().fold(0.0, f64::max)
    );
    assert_eq!(loss.len(), 20, "a row per epoch");
    assert!(loss[loss.len() - 1] < 0.5 * loss[0], "training loss must fall: {loss:?}");
    assert!(miou[miou.len() - 1] > 0.8, "the 16 images are not overfitted: mIoU {miou:?}\n{log}");
    let (loss_bf16, miou_bf16) = (column(&run_bf16, "train_loss"), column(&run_bf16, "val_miou_teacher"));
    println!(
        "first two epochs: loss fp32 {:?} bf16 {loss_bf16:?}, mIoU fp32 {:?} bf16 {miou_bf16:?}",
        &loss[..2],
        &miou[..2]
    );
    assert_eq!(loss_bf16.len(), 2, "--stop-after 2");
    for e in 0..2 {
        assert!(
            (loss_bf16[e] - loss[e]).abs() <= 0.03 * loss[e],
            "epoch {}: bf16 loss {:.4} and fp32 {:.4} differ by more than 3 %",
            e + 1,
            loss_bf16[e],
            loss[e]
        );
    }
    assert!(miou_bf16[1] > 0.1, "bf16 validation finds no smoke after two epochs: mIoU {miou_bf16:?} (fp32 {miou:?})");
    for f in
        ["best.safetensors", "state.safetensors", "curves.png", "split.json", "config.json", "timing.csv", "model.onnx"]
    {
        assert!(run.join(f).is_file(), "{f} missing from the run directory");
    }
    let curves = image::open(run.join("curves.png")).expect("curves.png decodes");
    assert_eq!((curves.width(), curves.height()), (640, 600));
}

#[test]
fn a_killed_run_resumes_to_the_same_metrics_as_an_unbroken_one() {
    let Some(shared) = shared_dir("training resume test") else { return };
    let dir = scratch_dir("train_resume").expect("scratch");
    let masks = box_masks(&shared, &dir);
    let afm = shared.join("data/afm");
    let human = shared.join("data/masks");
    let args = |run: &Path| -> Vec<String> {
        let mut a: Vec<String> = [
            "train",
            "--images",
            s(&afm.join("images")),
            "--masks",
            s(&masks),
            "--views",
            s(&afm.join("views.csv")),
            "--human-masks",
            s(&human),
            "--out",
            s(run),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        a.extend(
            [
                "--max-train",
                "16",
                "--max-val",
                "4",
                "--epochs",
                "3",
                "--batch-size",
                "8",
                "--lr",
                "1e-3",
                "--crop",
                "160x160",
                "--precise-bn",
                "1",
                "--seed",
                "7",
                "--threads",
                "2",
                "--no-export",
            ]
            .iter()
            .map(|x| x.to_string()),
        );
        a
    };
    let unbroken = dir.join("unbroken");
    ok(bin().args(args(&unbroken)).output().expect("train"));

    // Killed within an epoch after the first (two batches an epoch; a checkpoint after every
    // batch), as a session's end kills a run: it resumes after the last batch saved.
    let broken = dir.join("broken");
    let mut a_broken = args(&broken);
    a_broken.extend(["--checkpoint-minutes".into(), "0.00001".into()]);
    let mut child = bin()
        .args(&a_broken)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let t0 = Instant::now();
    let (epoch, batches) = loop {
        if let Some(p) = epoch_in_progress(&broken).filter(|p| p.0 >= 2) {
            break p;
        }
        assert!(t0.elapsed() < Duration::from_secs(600), "no checkpoint within epoch 2 or later after 10 minutes");
        assert!(child.try_wait().expect("wait").is_none(), "the run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(5));
    };
    child.kill().expect("kill");
    let _ = child.wait();
    assert!(epoch < 4 && batches == 1, "epoch {epoch}, batch {batches}: two batches an epoch, three epochs");
    let mut resume = args(&broken);
    resume.push("--resume".into());
    let log = ok(bin().args(&resume).output().expect("resume"));
    let expected = format!("resuming {} in epoch {epoch} after batch 1", broken.display());
    assert!(log.contains(&expected), "{log}");
    assert_eq!(epoch_in_progress(&broken), None, "the finished run's state is an epoch end's");

    let (a, b) = (metrics(&unbroken), metrics(&broken));
    assert_eq!(a.len(), 3);
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b) {
        for (x, y) in ra.iter().zip(rb) {
            assert!((x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-6, "unbroken {ra:?}\nresumed  {rb:?}");
        }
    }

    // Validated against the human masks, the whole prediction is also scored at each swept
    // threshold: thresholds.csv holds the sweep, its 0.5 the selection's figure, and metrics.csv
    // its best (never below the 0.5 figure) and that threshold.
    let sweep = std::fs::read_to_string(unbroken.join("thresholds.csv")).expect("thresholds.csv");
    let at_half: Vec<f64> = sweep
        .lines()
        .filter(|l| l.split(',').nth(1) == Some("0.5"))
        .map(|l| l.rsplit(',').next().expect("miou").parse().expect("number"))
        .collect();
    assert_eq!(sweep.lines().count(), 1 + 3 * 5, "{sweep}");
    let (human_miou, best) = (column(&unbroken, "val_miou_human"), column(&unbroken, "val_miou_whole_best"));
    for e in 0..3 {
        assert!(
            (at_half[e] - human_miou[e]).abs() <= 1e-6,
            "epoch {}: sweep at 0.5 {} against {}",
            e + 1,
            at_half[e],
            human_miou[e]
        );
        assert!(
            best[e] >= human_miou[e] - 1e-9,
            "epoch {}: best {} below the 0.5 figure {}",
            e + 1,
            best[e],
            human_miou[e]
        );
    }
    let thresholds = column(&unbroken, "val_threshold_whole_best");
    assert!(thresholds.iter().all(|t| [0.1, 0.2, 0.3, 0.4, 0.5].contains(t)), "{thresholds:?}");

    // A rerun of the first epoch alone (the schedule still spans 3 epochs) reproduces its row,
    // also when it is started with --resume on an empty folder (a fresh start all the same).
    let first = dir.join("first_epoch");
    let mut a1 = args(&first);
    // Prepared by a prefetch thread here, in turn in the unbroken run: the same numbers.
    a1.extend(["--stop-after".into(), "1".into(), "--resume".into(), "--prefetch".into(), "2".into()]);
    ok(bin().args(&a1).output().expect("train"));
    let f = metrics(&first);
    assert_eq!(f.len(), 1, "--stop-after 1 trains one epoch");
    for (x, y) in f[0].iter().zip(&a[0]) {
        assert!(
            (x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-6,
            "first epoch rerun {:?}\nunbroken          {:?}",
            f[0],
            a[0]
        );
    }

    // The resolution schedule: whole frames from epoch 2 on; epoch 1 is the unbroken run's,
    // epoch 2 is not.
    let scheduled = dir.join("scheduled");
    let mut a3 = args(&scheduled);
    // Validated in batches of 3 here, one by one there: the same figures (the loss to rounding).
    a3.extend(["--stop-after".into(), "2".into(), "--crop-schedule".into(), "2:full".into()]);
    a3.extend(["--val-batch".into(), "3".into()]);
    let log = ok(bin().args(&a3).output().expect("train"));
    let m = metrics(&scheduled);
    assert_eq!(m.len(), 2, "{log}");
    let close = |x: f64, y: f64, tol: f64| (x.is_nan() && y.is_nan()) || (x - y).abs() <= tol;
    assert!(m[0].iter().zip(&a[0]).all(|(&x, &y)| close(x, y, 1e-4)), "scheduled {:?}\nunbroken  {:?}", m[0], a[0]);
    assert!((m[1][1] - a[1][1]).abs() > 1e-6, "whole frames in epoch 2, the crops' loss");

    // The same flags with another seed give other numbers (the comparison above can fail).
    let other = dir.join("other_seed");
    let mut a2 = args(&other);
    let i = a2.iter().position(|x| x == "--seed").expect("seed flag") + 1;
    a2[i] = "8".into();
    let e = a2.iter().position(|x| x == "--epochs").expect("epochs flag") + 1;
    a2[e] = "1".into();
    ok(bin().args(&a2).output().expect("train"));
    assert!((metrics(&other)[0][1] - a[0][1]).abs() > 1e-6, "another seed, same first-epoch loss");

    // A resume with other settings is refused with the fix.
    let mut changed = args(&broken);
    let l = changed.iter().position(|x| x == "--lr").expect("lr flag") + 1;
    changed[l] = "5e-4".into();
    changed.push("--resume".into());
    let o = bin().args(&changed).output().expect("resume");
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("other settings"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // So is a checkpoint interval below 0 (before any work).
    let mut bad = args(&dir.join("bad_interval"));
    bad.push("--checkpoint-minutes=-1".into());
    assert_refused(&bad, "--checkpoint-minutes -1 must be 0 (at epoch ends only) or more");
    // And a selection by the threshold sweep without the human masks it scores against.
    let mut unswept = args(&dir.join("bad_best_by"));
    let h = unswept.iter().position(|x| x == "--human-masks").expect("human masks flag");
    unswept.drain(h..h + 2);
    unswept.extend(["--best-by".into(), "swept".into()]);
    assert_refused(&unswept, "--best-by swept scores the whole prediction against human masks: give --human-masks DIR");

    // The augmentation grid.
    let mut show = args(&dir.join("augment"));
    show.extend(["--show-augment".into(), "12".into()]);
    ok(bin().args(&show).output().expect("show"));
    let grid = image::open(dir.join("augment/augment.png")).expect("augment.png");
    assert!(grid.width() > 600 && grid.height() > 200);
}

/// The epoch in progress and its batches done recorded in a run's `state.safetensors` (a
/// checkpoint within an epoch), read from the file's header alone.
fn epoch_in_progress(run: &Path) -> Option<(usize, usize)> {
    use std::io::Read;
    let mut f = std::fs::File::open(run.join("state.safetensors")).ok()?;
    let mut len = [0u8; 8];
    f.read_exact(&mut len).ok()?;
    let mut header = vec![0u8; usize::try_from(u64::from_le_bytes(len)).ok()?];
    f.read_exact(&mut header).ok()?;
    let header: serde_json::Value = serde_json::from_slice(&header).ok()?;
    let partial: serde_json::Value =
        serde_json::from_str(header["__metadata__"]["smoke_seg.partial"].as_str()?).ok()?;
    Some((partial["epoch"].as_u64()? as usize, partial["batches_done"].as_u64()? as usize))
}

#[test]
fn a_box_supervised_teacher_writes_a_mask_and_probabilities_for_every_image() {
    let Some(shared) = shared_dir("boxsup teacher test") else { return };
    let dir = scratch_dir("boxsup_teacher").expect("scratch");
    let afm = shared.join("data/afm");
    let run = dir.join("boxsup");
    // A short run (PIDNet-S for the test's time; the shipped teacher is PIDNet-M).
    ok(bin()
        .args([
            "train",
            "--images",
            s(&afm.join("images")),
            "--boxes",
            s(&afm.join("boxes")),
            "--views",
            s(&afm.join("views.csv")),
            "--out",
            s(&run),
        ])
        .args([
            "--variant",
            "s",
            "--max-train",
            "32",
            "--max-val",
            "4",
            "--epochs",
            "2",
            "--batch-size",
            "16",
            "--lr",
            "1e-3",
            "--crop",
            "192x192",
            "--no-export",
        ])
        .output()
        .expect("train"));
    let pairwise = column(&run, "train_pairwise");
    assert!(pairwise.iter().all(|p| p.is_finite() && *p >= 0.0), "{pairwise:?}");
    // The teacher over every 19th label file of the set (its time is per image; the set's 1876
    // took most of this test's ten minutes): a mask and a map for each of them.
    let subset = dir.join("boxes_subset");
    std::fs::create_dir_all(&subset).expect("dir");
    let mut xmls: Vec<PathBuf> =
        std::fs::read_dir(afm.join("boxes")).expect("boxes").filter_map(|e| e.ok()).map(|e| e.path()).collect();
    xmls.sort();
    let picked: Vec<&PathBuf> = xmls.iter().step_by(19).collect();
    for x in &picked {
        std::fs::copy(x, subset.join(x.file_name().expect("name"))).expect("copy a label file");
    }
    let out = dir.join("masks");
    let log = ok(bin()
        .args(["teach", "--teacher", "boxsup", "--soft", "--checkpoint", s(&run.join("best.safetensors"))])
        .args(["--boxes", s(&subset), "--images", s(&afm.join("images")), "--out", s(&out)])
        .output()
        .expect("teach"));
    let boxes = smoke_seg_train::data::boxes::read_voc_dir(&subset, &afm.join("images"), "smoke").expect("boxes").0;
    assert!(boxes.len() >= 90, "{} labelled images in the subset", boxes.len());
    assert!(log.contains(&format!("{} masks written", boxes.len())), "{log}");
    // Every mask lies inside its image's boxes and is not empty where there are boxes; its
    // probability map is 0 outside the boxes and above the teacher's threshold (0.5) where the
    // mask is smoke, at most at it where the mask is not.
    use smoke_seg_train::data::masks::{read_mask, read_soft, soft_path};
    for l in &boxes {
        let m = read_mask(&out.join(format!("{}.png", l.name))).expect("mask");
        let inside = smoke_seg_train::teach::box_mask(l);
        assert!(m.data.iter().zip(&inside.data).all(|(p, b)| *p == 0 || *b == 1), "{}: mask outside its boxes", l.name);
        assert!(l.boxes.is_empty() || m.positives() > 0, "{}: empty mask", l.name);
        let soft = read_soft(&soft_path(&out, &l.name)).expect("probability map");
        for ((p, m), b) in soft.as_raw().iter().zip(&m.data).zip(&inside.data) {
            assert!(*b == 1 || *p == 0, "{}: probability outside its boxes", l.name);
            assert!(if *m == 1 { *p >= 128 } else { *p <= 128 }, "{}: probability {p} against mask {m}", l.name);
        }
    }
    soft_targets_distil_and_need_their_maps(&afm, &dir, &out);
}

/// `train --soft-targets` on the probability maps of `masks`: it trains; without the maps, or
/// from a teacher without probabilities, it is refused with the fix.
fn soft_targets_distil_and_need_their_maps(afm: &Path, dir: &Path, masks: &Path) {
    let train = |masks: &Path, run: &str| {
        let mut c = bin();
        c.args(["train", "--variant", "s", "--images", s(&afm.join("images")), "--masks", s(masks)])
            .args(["--views", s(&afm.join("views.csv")), "--out", s(&dir.join(run)), "--soft-targets", "0.5"])
            .args(["--max-train", "8", "--max-val", "2", "--epochs", "1", "--batch-size", "8", "--crop", "128x128"])
            .args(["--no-export"]);
        c.output().expect("train")
    };
    ok(train(masks, "soft"));
    let main = column(&dir.join("soft"), "train_l2_main");
    assert!(main.len() == 1 && main[0].is_finite() && main[0] > 0.0, "{main:?}");
    let config = std::fs::read_to_string(dir.join("soft/config.json")).expect("config.json");
    assert!(config.contains("\"soft\": 0.5"), "{config}");
    let hard_only = dir.join("hard_only");
    std::fs::create_dir_all(&hard_only).expect("dir");
    let name = std::fs::read_dir(masks).expect("masks").filter_map(|e| e.ok()).find(|e| e.path().is_file());
    let name = name.expect("a mask").file_name();
    std::fs::copy(masks.join(&name), hard_only.join(&name)).expect("copy a mask");
    let o = train(&hard_only, "refused");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("teach --teacher boxsup --soft"), "{err}");
    let o = bin()
        .args(["teach", "--teacher", "box", "--soft", "--boxes", s(&afm.join("boxes")), "--images"])
        .args([s(&afm.join("images")), "--out", s(&dir.join("box_soft"))])
        .output()
        .expect("teach");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("it takes --teacher boxsup"), "{err}");
}

/// `--mimic`: the first epochs train PIDNet's backbone towards the ImageNet Lite0 encoder's
/// feature maps (the mimic loss falls), the rest distil; the adapters stay out of the best
/// checkpoint, which loads into a plain PIDNet-S; the flag's misuses are refused with the fix.
#[test]
fn a_mimic_start_learns_the_encoders_features_then_distils() {
    let Some((dir, masks, afm, weights)) = lite0_fixture("mimic test", "train_mimic") else { return };
    let run = dir.join("mimic");
    let base = |run: &Path| -> Vec<String> {
        [
            "train",
            "--variant",
            "s",
            "--images",
            s(&afm.join("images")),
            "--masks",
            s(&masks),
            "--views",
            s(&afm.join("views.csv")),
            "--out",
            s(run),
            "--max-train",
            "16",
            "--max-val",
            "2",
            "--batch-size",
            "8",
            "--lr",
            "1e-3",
            "--crop",
            "128x128",
            "--threads",
            "2",
            "--no-export",
            "--epochs",
            "4",
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let mut a = base(&run);
    a.extend(["--mimic", "lite0", "--mimic-epochs", "3", "--pretrained", s(&weights)].map(String::from));
    // Two epochs, then resumed to the end: the stored rows hold the terms an epoch had not.
    let mut first = a.clone();
    first.extend(["--stop-after", "2"].map(String::from));
    let log = ok(bin().args(&first).output().expect("train"));
    assert!(log.contains("mimic teacher EfficientNet-lite0") && log.contains("288 loaded"), "{log}");
    a.push("--resume".into());
    ok(bin().args(&a).output().expect("resume"));
    let (m8, m16, main) = (column(&run, "train_mimic8"), column(&run, "train_mimic16"), column(&run, "train_l2_main"));
    assert_eq!(m8.len(), 4);
    assert!(m8[..3].iter().chain(&m16[..3]).all(|x| x.is_finite() && *x > 0.0 && *x < 2.0), "{m8:?} {m16:?}");
    assert!(m8[2] < m8[0] && m16[2] < m16[0], "the mimic loss falls: {m8:?} {m16:?}");
    assert!(m8[3].is_nan() && main[3].is_finite() && main[..3].iter().all(|x| x.is_nan()), "{main:?}");
    let best = smoke_seg_train::checkpoint::Checkpoint::read(&run.join("best.safetensors")).expect("best");
    assert!(best.tensors.keys().all(|k| !k.starts_with("mimic.")), "the adapters stay out of best.safetensors");
    let vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let _net = smoke_seg_train::net::Net::new(&vs.root(), "s".parse().expect("arch"), true);
    best.load_into(&vs, false).expect("best.safetensors is a plain PIDNet-S checkpoint");

    let refused = |variant: &str, extra: &[&str], why: &str| {
        let mut a = base(&dir.join("refused"));
        let v = a.iter().position(|x| x == "--variant").expect("variant flag") + 1;
        a[v] = variant.to_string();
        a.extend(extra.iter().map(|x| x.to_string()));
        assert_refused(&a, why);
    };
    refused("s", &["--mimic", "lite0"], "--mimic needs the encoder's ImageNet weights");
    let w = s(&weights);
    refused("s", &["--mimic", "lite0", "--mimic-epochs", "4", "--pretrained", w], "leaves none of --epochs 4");
    refused("lite0", &["--mimic", "lite0", "--pretrained", w], "has ImageNet weights of its own");
}

/// `--unfreeze-from`: before its epoch the frozen stem keeps its ImageNet weights while the last
/// block trains; from it on the stem trains too (the log says so, with the rate's share); the
/// flag's misuses, and a pairwise threshold out of range, are refused with the reason.
#[test]
fn an_unfrozen_encoder_trains_from_its_epoch_on() {
    let Some((dir, masks, afm, weights)) = lite0_fixture("unfreeze test", "train_unfreeze") else { return };
    let run = dir.join("unfreeze");
    let mut a: Vec<String> = [
        "train",
        "--variant",
        "lite0",
        "--pretrained",
        s(&weights),
        "--images",
        s(&afm.join("images")),
        "--masks",
        s(&masks),
        "--views",
        s(&afm.join("views.csv")),
        "--out",
        s(&run),
        "--max-train",
        "8",
        "--max-val",
        "2",
        "--batch-size",
        "4",
        "--crop",
        "128x128",
        "--threads",
        "2",
        "--no-export",
        "--epochs",
        "2",
        "--freeze-to-stride",
        "4",
        "--unfreeze-from",
        "2",
        "--encoder-lr-scale",
        "0.1",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    let imagenet = smoke_seg_train::checkpoint::Checkpoint::read(&weights).expect("weights");
    // The stem (stride 2, frozen to stride 4) and the last block (stride 32, always trained)
    // against their ImageNet weights after each epoch.
    let moved = |key: &str| -> bool {
        let state = smoke_seg_train::checkpoint::Checkpoint::read(&run.join("state.safetensors")).expect("state");
        let now = &state.tensors[&format!("encoder.{key}")];
        let diff = (now - &imagenet.tensors[key]).abs().max().double_value(&[]);
        diff > 0.0
    };
    let (stem, last) = ("_conv_stem.weight", "_blocks.15._project_conv.weight");
    let mut first = a.clone();
    first.extend(["--stop-after", "1"].map(String::from));
    ok(bin().args(&first).output().expect("train"));
    assert!(!moved(stem) && moved(last), "epoch 1: the stem frozen, the last block trained");
    a.push("--resume".into());
    let log = ok(bin().args(&a).output().expect("resume"));
    assert!(log.contains("epoch 2: the whole encoder trains from now on, at 0.1 x the learning rate"), "{log}");
    assert!(moved(stem), "epoch 2: the stem trains");

    let refused = |extra: &[&str], why: &str| {
        let mut b = a.clone();
        b.retain(|x| x != "--resume");
        let out = b.iter().position(|x| x == "--out").expect("out") + 1;
        b[out] = s(&dir.join("refused")).to_string();
        let (i, j) = (b.iter().position(|x| x == "--unfreeze-from").expect("flag"), b.len());
        b.drain(i..j);
        b.extend(extra.iter().map(|x| x.to_string()));
        assert_refused(&b, why);
    };
    refused(&["--encoder-lr-scale", "0.1"], "applies from --unfreeze-from on");
    refused(&["--unfreeze-from", "3"], "must be an epoch of the run (1 to --epochs 2)");
    refused(&["--unfreeze-from", "1", "--encoder-lr-scale", "2"], "must be in (0, 1]");
    refused(&["--pairwise-threshold", "1.5"], "--pairwise-threshold 1.5 must be in (0, 1)");
}
