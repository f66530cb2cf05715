//! Bags: replay of the recorded (third-party-written) bags through the node's pipeline, the
//! output bag read back by rosbags and by the MCAP reference reader, damaged inputs, `play` into
//! the live node, and bags built from image folders.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{
    assert_quiet_log, cargo_bin, run_python, run_python_in_netns, scratch_dir, shared_dir, untrained_model,
};

/// Ignition of the rm scene (stamp of offset 0).
const IGNITION: f64 = 1532815326.0;

fn smoke_seg(args: &[&str]) -> Result<std::process::Output> {
    let bin = cargo_bin("smoke_seg")?;
    Command::new(bin).args(args).output().context("running smoke_seg")
}

fn check_bag(bag: &std::path::Path) -> Result<Value> {
    let out = run_python("check_bag.py", &[bag.as_os_str()])?;
    Ok(serde_json::from_str(out.lines().last().unwrap_or_default())?)
}

/// `smoke_seg replay INPUT --out OUT --timeline TIMELINE --quiet EXTRA...`
fn replay(input: &Path, out_bag: &Path, timeline: &Path, extra: &[&str]) -> Result<std::process::Output> {
    let mut args = vec!["replay", input.to_str().context("path")?, "--out", out_bag.to_str().context("path")?];
    args.extend(["--timeline", timeline.to_str().context("path")?, "--quiet"]);
    args.extend_from_slice(extra);
    smoke_seg(&args)
}

#[test]
fn replay_of_the_recorded_compressed_bag_gives_one_mask_per_frame_readable_by_other_tools() -> Result<()> {
    let Some(shared) = shared_dir("replay") else { return Ok(()) };
    let model = untrained_model()?;
    let dir = scratch_dir("replay_rm")?;
    let sheet = dir.join("contact_sheet.png");
    let out_bag = dir.join("out");
    let timeline = dir.join("timeline.json");
    let frames = dir.join("frames");
    let input = shared.join("bags/figlib_rm_compressed");
    let out = replay(
        &input,
        &out_bag,
        &timeline,
        &[
            "--model",
            model.to_str().context("path")?,
            "--frames",
            frames.to_str().context("path")?,
            "--overlay",
            "--contact-sheet",
            sheet.to_str().context("path")?,
            "--ignition-stamp",
            &IGNITION.to_string(),
        ],
    )?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("replayed 81 frames"), "{stdout}");
    let sheet = image::open(&sheet).context("the contact sheet decodes")?;
    assert!(
        sheet.width() >= 4 * 320 && sheet.height() >= 4 * 180,
        "contact sheet {}x{}",
        sheet.width(),
        sheet.height()
    );

    let report = check_bag(&out_bag)?;
    for reader in ["rosbags", "mcap_ros2"] {
        for topic in [
            "/camera/image_raw/compressed",
            "/smoke_seg_node/mask",
            "/smoke_seg_node/detections",
            "/smoke_seg_node/smoke_detections",
            "/smoke_seg_node/alert",
            "/smoke_seg_node/overlay/compressed",
        ] {
            assert_eq!(report[reader][topic], 81, "{reader} decodes every {topic} message: {report}");
        }
    }
    let masks = report["masks"].as_array().expect("masks");
    let inputs = report["inputs"].as_array().expect("inputs");
    assert_eq!(masks.len(), inputs.len());
    for (m, i) in masks.iter().zip(inputs) {
        assert_eq!((&m[0], &m[1]), (&i[0], &i[1]), "mask stamp = input stamp");
        assert_eq!((m[2].as_u64(), m[3].as_u64(), m[4].as_str()), (Some(1920), Some(1080), Some("mono8")));
    }

    // Temporal behaviour on the real sequence, from the timeline. The untrained model's output
    // sits near 0.5, so whether it finds anything is chance; what must hold is the filter's rule
    // (3 of 5, the default): an alert is raised only on a frame with a region, after at least 3
    // of the last 5 frames had one, and it holds on a frame without one only within
    // alert_clear_after (300 s, the default) of the last region. (The shipped model's own
    // temporal test is below.)
    let tl: Vec<Value> = serde_json::from_slice(&std::fs::read(&timeline)?)?;
    assert_eq!(tl.len(), 81);
    let before = tl.iter().filter(|r| r["stamp"].as_f64().unwrap_or(0.0) < IGNITION).count();
    assert!(before >= 30, "the bag holds the smokeless frames before ignition: {before}");
    let seen: Vec<bool> = tl.iter().map(|r| !r["detections"].as_array().map(Vec::is_empty).unwrap_or(true)).collect();
    let stamp = |r: &Value| r["stamp"].as_f64().unwrap_or(f64::NAN);
    let mut last_seen = f64::NEG_INFINITY;
    for (i, r) in tl.iter().enumerate() {
        if seen[i] {
            last_seen = stamp(r);
        }
        let raised = r["alert"] == true && (i == 0 || tl[i - 1]["alert"] != true);
        if raised {
            let recent = seen[i.saturating_sub(4)..=i].iter().filter(|&&x| x).count();
            assert!(
                seen[i] && recent >= 3,
                "alert raised at frame {i} with {recent} of the last 5 frames holding a region"
            );
        }
        if r["alert"] == true {
            assert!(
                stamp(r) - last_seen <= 300.0,
                "alert at frame {i}, {} s after the last region",
                stamp(r) - last_seen
            );
        }
    }
    let with_detections = seen.iter().filter(|&&x| x).count();
    let pngs = std::fs::read_dir(&frames)?.count();
    assert_eq!(pngs, with_detections, "an overlay PNG per frame with detections");
    Ok(())
}

/// The alert issue's acceptance with the models the node embeds, the int8 one and the fp32 one it
/// runs by default, through `smoke_seg alert-eval`: on the rm scene, no alert before ignition,
/// the first alert at most 10 minutes after it, and one alert interval from there to the end.
#[test]
fn the_embedded_models_alert_within_ten_minutes_of_ignition_once_and_not_before() -> Result<()> {
    let Some(shared) = shared_dir("alert-eval with the embedded model") else { return Ok(()) };
    for (args, file) in [(&["--precision", "int8"][..], "lite0_fpn_smoke.int8.onnx"), (&[][..], "lite0_fpn_smoke.onnx")]
    {
        embedded_model_alerts_after_ignition(&shared, args, file)?;
    }
    Ok(())
}

fn embedded_model_alerts_after_ignition(shared: &Path, args: &[&str], file: &str) -> Result<()> {
    let dir = scratch_dir(&format!("alert_eval_embedded_{file}"))?;
    let json = dir.join("alerts.json");
    let bag = shared.join("bags/figlib_rm_compressed");
    let mut all = vec!["alert-eval", bag.to_str().context("path")?, "--ignition", "1532815326"];
    all.extend(["--json", json.to_str().context("path")?]);
    all.extend_from_slice(args);
    let out = smoke_seg(&all)?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("embedded {file}: {stdout}");
    let all: Value = serde_json::from_slice(&std::fs::read(&json)?)?;
    let (scene, r) = (&all["scenes"][0], &all["scenes"][0]["report"]);
    assert_eq!(scene["model"].as_str(), Some(format!("{file} (EfficientNet-Lite0+FPN)").as_str()), "{args:?}");
    assert!(r["frames_before_ignition"].as_u64() >= Some(30), "the smokeless frames before ignition are there: {r}");
    assert_eq!(r["false_alerts"].as_u64(), Some(0), "no alert before ignition: {stdout}");
    let first = r["minutes_to_first_alert"].as_f64();
    assert!(
        first.is_some_and(|m| (0.0..=10.0).contains(&m)),
        "the first alert within 10 minutes of ignition: {stdout}"
    );
    assert_eq!(r["one_alert_to_the_end"].as_bool(), Some(true), "one alert interval to the end of the bag: {stdout}");
    Ok(())
}

#[test]
fn damaged_bags_are_reported_and_what_precedes_the_damage_is_kept() -> Result<()> {
    let Some(shared) = shared_dir("bad bags") else { return Ok(()) };
    let model = untrained_model()?;
    let dir = scratch_dir("replay_bad")?;
    let model = model.to_str().context("path")?.to_string();
    let src = shared.join("bags/figlib_rm_raw_bgr8/figlib_rm_raw_bgr8.mcap");
    let bytes = std::fs::read(&src)?;

    // 1. a truncated .mcap: the frames before the cut are replayed, the output bag is valid
    let cut = dir.join("truncated.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10])?;
    let out_bag = dir.join("out_truncated");
    let out = smoke_seg(&[
        "replay",
        cut.to_str().context("p")?,
        "--out",
        out_bag.to_str().context("p")?,
        "--model",
        &model,
        "--quiet",
    ])?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout} {}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("WARNING") && stdout.contains("truncated.mcap") && stdout.contains("damaged"), "{stdout}");
    let report = check_bag(&out_bag)?;
    let n = report["rosbags"]["/smoke_seg_node/mask"].as_u64().unwrap_or(0);
    assert!(n > 0 && n < 8, "some but not all frames: {n}");
    assert_eq!(report["mcap_ros2"]["/smoke_seg_node/mask"].as_u64(), Some(n));
    assert_eq!(report["rosbags"]["/camera/image_raw"].as_u64(), Some(n), "inputs copied as far as they were read");

    // 2. metadata.yaml naming a missing file
    let bag = dir.join("missing_file_bag");
    std::fs::create_dir_all(&bag)?;
    let meta = std::fs::read_to_string(shared.join("bags/figlib_rm_raw_bgr8/metadata.yaml"))?;
    std::fs::write(bag.join("metadata.yaml"), meta.replace("- figlib_rm_raw_bgr8.mcap", "- gone_0.mcap"))?;
    let out = smoke_seg(&[
        "replay",
        bag.to_str().context("p")?,
        "--out",
        dir.join("o2").to_str().context("p")?,
        "--model",
        &model,
        "--quiet",
    ])?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("gone_0.mcap"), "names the missing file: {stderr}");
    // with a second, present file the missing one is a warning and the rest is replayed
    std::fs::copy(&src, bag.join("present.mcap"))?;
    std::fs::write(
        bag.join("metadata.yaml"),
        meta.replace("- figlib_rm_raw_bgr8.mcap", "- gone_0.mcap\n  - present.mcap"),
    )?;
    let out = smoke_seg(&[
        "replay",
        bag.to_str().context("p")?,
        "--out",
        dir.join("o3").to_str().context("p")?,
        "--model",
        &model,
        "--quiet",
    ])?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("gone_0.mcap") && stdout.contains("replayed 8 frames"), "{stdout}");

    // 3. a topic of an unsupported type
    let mixed = dir.join("mixed");
    run_python(
        "make_bag_with_string_topic.py",
        &[shared.join("bags/figlib_rm_compressed").as_os_str(), mixed.as_os_str()],
    )?;
    let out = smoke_seg(&[
        "replay",
        mixed.to_str().context("p")?,
        "--out",
        dir.join("o4").to_str().context("p")?,
        "--model",
        &model,
        "--topics",
        "/chatter,/camera/image_raw/compressed",
        "--quiet",
    ])?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout} {}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout.contains("/chatter (std_msgs/msg/String: unsupported type)") && stdout.contains("replayed 2 frames"),
        "{stdout}"
    );

    // a path that is not a bag
    let out =
        smoke_seg(&["replay", "/nonexistent/bag", "--out", dir.join("o5").to_str().context("p")?, "--model", &model])?;
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("/nonexistent/bag"));
    Ok(())
}

/// `smoke_seg play` of `../shared/bags/<bag>` at `rate` into the live node (`node_args`), counted
/// by an rclpy subscriber in a loopback-only namespace: the peer's report and the node's log.
fn play_session(name: &str, bag: &str, node_args: &str, rate: &str, extra: &[&str]) -> Result<Option<(Value, String)>> {
    let Some(shared) = shared_dir(name) else { return Ok(None) };
    let node = cargo_bin("smoke_seg_node")?;
    let play = cargo_bin("smoke_seg")?;
    let log = scratch_dir(name)?.join("node.log");
    let bag = shared.join("bags").join(bag);
    let mut args = vec![
        "--node",
        node.to_str().context("p")?,
        "--node-args",
        node_args,
        "--play",
        play.to_str().context("p")?,
        "--bag",
        bag.to_str().context("p")?,
        "--rate",
        rate,
        "--log",
        log.to_str().context("p")?,
    ];
    args.extend_from_slice(extra);
    let out = run_python_in_netns("play_peer.py", &args, Duration::from_secs(240))?;
    let report: Value = serde_json::from_str(out.lines().last().unwrap_or_default())?;
    Ok(Some((report, std::fs::read_to_string(&log).context("node log")?)))
}

/// The node is latest-wins (a frame that arrives while the previous one waits replaces it), so
/// the bag is played at a pace the node keeps on a loaded CI machine: its 8 frames, a minute
/// apart, 3 s apart at rate 20. At rate 60 (1 s apart), a CI run with a neighbouring test busy
/// on both cores answered 6 of 8 (the node was still on the frame before).
#[test]
fn play_into_the_live_node_gives_a_mask_per_frame_played() -> Result<()> {
    let model = untrained_model()?;
    // a node on simulated time, and `play --clock` its clock: the bag's time
    let node_args = format!(
        "-p model_path:={} -r image_raw:=/camera/image_raw -p input_qos:=reliable -p input_depth:=10 -p use_sim_time:=true",
        model.display()
    );
    let Some((report, log)) = play_session("play_live", "figlib_rm_raw_bgr8", &node_args, "20", &["--clock"])? else {
        return Ok(());
    };
    assert_eq!(report["play_exit"], 0, "{report}");
    assert!(report["play_output"].as_str().unwrap_or_default().contains("published 8 messages"), "{report}");
    let masks = report["masks"].as_array().context("masks")?;
    assert_eq!(masks.len(), 8, "the node answered every played frame: {report}\nnode log:\n{log}");
    let secs = |v: &Value| v[0].as_f64().unwrap_or_default() + v[1].as_f64().unwrap_or_default() * 1e-9;
    let (first, last) = (secs(&masks[0]), secs(&masks[7]));
    let clock: Vec<f64> = report["clock"].as_array().context("clock")?.iter().filter_map(Value::as_f64).collect();
    assert!(clock.len() > 50, "/clock ticks at 20 Hz for the play's 21 s: {}", clock.len());
    assert!(clock.windows(2).all(|w| w[0] <= w[1]), "/clock never goes back within one play");
    assert!(clock.iter().all(|t| (first - 1.0..=last).contains(t)), "/clock within the bag's time: {clock:?}");
    // the node's own stamps follow that clock (zero before its reader matched)
    let diag: Vec<f64> =
        report["diagnostics"].as_array().context("diagnostics")?.iter().filter_map(Value::as_f64).collect();
    let on_clock = diag.iter().filter(|t| **t != 0.0).count();
    assert!(on_clock >= 5, "diagnostics stamped from /clock: {diag:?}");
    assert!(diag.iter().all(|t| *t == 0.0 || (first - 1.0..=last).contains(t)), "{diag:?}");
    Ok(())
}

#[test]
fn a_full_replay_through_dds_leaves_a_quiet_log() -> Result<()> {
    // the operator's set-up: the embedded model, the bag's compressed topic
    let node_args = "-p image_topics:=[] -p compressed_topics:=[/camera/image_raw/compressed]";
    let Some((report, log)) = play_session("play_full", "figlib_rm_compressed", node_args, "300", &[])? else {
        return Ok(());
    };
    assert_eq!(report["play_exit"], 0, "{report}");
    let played = report["play_output"].as_str().unwrap_or_default();
    assert!(played.contains("published 81 messages"), "{report}");
    // quiet but for ros2-client's note that ROS_DISTRO is unset (a ROS shell sets it)
    let noisy = |l: &&str| (l.contains(" WARN ") || l.contains(" ERROR ")) && !l.contains("ROS_DISTRO is not set");
    assert!(!played.lines().any(|l| noisy(&l)), "smoke_seg play is quiet: {played}");
    assert!(!report["masks"].as_array().expect("masks").is_empty(), "{report}");
    assert_eq!(report["node_exit"], 0);
    assert_quiet_log(&log);
    Ok(())
}

#[test]
fn bags_built_from_image_folders_hold_every_image_with_its_stamp() -> Result<()> {
    let Some(shared) = shared_dir("from-images") else { return Ok(()) };
    let dir = scratch_dir("from_images")?;
    let scene = shared.join("data/figlib/20190925_FIRE_wc-s-mobo-c");
    let bag = dir.join("wc");
    let out = smoke_seg(&[
        "bag",
        "from-images",
        scene.to_str().context("p")?,
        "--out",
        bag.to_str().context("p")?,
        "--compressed",
        "--stamps-from-names",
    ])?;
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = check_bag(&bag)?;
    assert_eq!(report["rosbags"]["/camera/image_raw/compressed"], 41);
    assert_eq!(report["mcap_ros2"]["/camera/image_raw/compressed"], 41);
    let first = &report["inputs"][0];
    assert_eq!(first[0], 1569441202u64, "stamp from the first file name");
    // and the bag replays
    let model = untrained_model()?;
    let out = smoke_seg(&[
        "replay",
        bag.to_str().context("p")?,
        "--out",
        dir.join("replayed").to_str().context("p")?,
        "--model",
        model.to_str().context("p")?,
        "--quiet",
    ])?;
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("replayed 41 frames"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // an empty folder is an error naming it
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty)?;
    let out = smoke_seg(&[
        "bag",
        "from-images",
        empty.to_str().context("p")?,
        "--out",
        dir.join("e").to_str().context("p")?,
        "--fps",
        "1",
    ])?;
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("holds no"));
    Ok(())
}

/// The first CompressedImage of a bag, decoded to grey.
fn first_frame_grey(bag: &Path) -> Result<(i64, image::GrayImage)> {
    let mut first = None;
    smoke_seg_core::bag::BagSource::open(bag)?.for_each(|m| {
        if first.is_none() && m.topic == "/camera/image_raw/compressed" {
            let c: smoke_seg_msgs::sensor_msgs::CompressedImage =
                smoke_seg_msgs::decode(&m.data).map_err(|e| anyhow::anyhow!("{e}"))?;
            first = Some((c.header.stamp.as_nanos(), image::load_from_memory(&c.data)?.to_luma8()));
        }
        Ok::<(), anyhow::Error>(())
    })??;
    first.context("no compressed frame")
}

#[test]
fn the_rm_frames_cropped_by_from_images_give_the_recorded_bag() -> Result<()> {
    let Some(shared) = shared_dir("from-images --crop") else { return Ok(()) };
    let dir = scratch_dir("from_images_crop")?;
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames)?;
    let scene = shared.join("data/figlib/20180728_FIRE_rm-w-mobo-c");
    let mut names: Vec<_> = std::fs::read_dir(&scene)?.filter_map(|e| e.ok().map(|e| e.file_name())).collect();
    names.sort();
    for n in names.iter().take(2) {
        std::fs::copy(scene.join(n), frames.join(n))?;
    }
    let bag = dir.join("rm");
    let out = smoke_seg(&[
        "bag",
        "from-images",
        frames.to_str().context("p")?,
        "--out",
        bag.to_str().context("p")?,
        "--compressed",
        "--stamps-from-names",
        "--crop",
        "1920x1080",
    ])?;
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (stamp, built) = first_frame_grey(&bag)?;
    let (recorded_stamp, recorded) = first_frame_grey(&shared.join("bags/figlib_rm_compressed"))?;
    assert_eq!(stamp, recorded_stamp, "the recorded bag's stamps");
    assert_eq!(built.dimensions(), recorded.dimensions(), "the recorded bag's frame size");
    let diff: f64 = built.pixels().zip(recorded.pixels()).map(|(a, b)| f64::from(a.0[0].abs_diff(b.0[0]))).sum::<f64>()
        / f64::from(built.width() * built.height());
    assert!(diff < 3.0, "the same picture (the frame's centre) up to JPEG re-encoding: mean |difference| {diff:.2}");
    // a crop larger than the frame is an error naming the file
    let out = smoke_seg(&[
        "bag",
        "from-images",
        frames.to_str().context("p")?,
        "--out",
        dir.join("too_big").to_str().context("p")?,
        "--compressed",
        "--stamps-from-names",
        "--crop",
        "4000x1080",
    ])?;
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("smaller than --crop 4000x1080") && err.contains(".jpg"), "{err}");
    Ok(())
}
