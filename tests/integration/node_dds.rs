//! The node against real ROS 2 peers over DDS, inside a private loopback-only network
//! namespace: rclpy on Fast DDS (the Jazzy default) and Cyclone DDS.

use std::time::Duration;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{
    all_smoke_model, assert_quiet_log, cargo_bin, colcon_env, run_python_in_netns, run_python_in_netns_with,
    scratch_dir, shared_dir, untrained_model, NO_NOVELTY_RULE,
};

/// Runs `tests/py/<script>` against the node (`--node`, `--node-args`, `--bag BAG` of
/// `../shared/bags`, `--log`, then `extra`) with `env`; its JSON report, after checking that the
/// node's log is quiet. `None` when `../shared` is absent (SKIPPED).
fn node_peer(
    script: &str,
    name: &str,
    bag: &str,
    node_args: &str,
    extra: &[&str],
    env: &[(String, String)],
) -> Result<Option<Value>> {
    let Some(shared) = shared_dir(name) else { return Ok(None) };
    let node = cargo_bin("smoke_seg_node")?;
    let log = scratch_dir(name)?.join("node.log");
    let bag = shared.join("bags").join(bag);
    let mut args = vec![
        "--node",
        node.to_str().context("node path")?,
        "--node-args",
        node_args,
        "--bag",
        bag.to_str().context("bag path")?,
        "--log",
        log.to_str().context("log path")?,
    ];
    args.extend_from_slice(extra);
    let out = run_python_in_netns_with(script, &args, Duration::from_secs(300), env)
        .with_context(|| format!("node log:\n{}", std::fs::read_to_string(&log).unwrap_or_default()))?;
    let report: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")?;
    assert_quiet_log(&std::fs::read_to_string(&log).context("node log")?);
    Ok(Some(report))
}

/// Runs the rclpy peer against the node (an untrained model) and returns its JSON report. The
/// peer sends raw frames to one camera and compressed ones to another; the two inputs' masks and
/// overlays (`~/camera/mask`, `~/camera2/mask`) are remapped onto the one topic it reads.
fn rclpy_session(name: &str, bag: &str, max_frames: usize, flags: &[&str], node_args: &str) -> Result<Option<Value>> {
    let model = untrained_model()?;
    let node_args = format!(
        "-p model_path:={} -p image_topics:=[/camera/image_raw] -p compressed_topics:=[/camera2/image_raw/compressed] \
         -r ~/camera/mask:=~/mask -r ~/camera2/mask:=~/mask -r ~/camera/overlay:=~/overlay -r ~/camera2/overlay:=~/overlay {node_args}",
        model.display()
    );
    let max = max_frames.to_string();
    let mut extra = vec!["--max-frames", &max];
    extra.extend_from_slice(flags);
    node_peer("rclpy_peer.py", name, bag, &node_args, &extra, &[])
}

/// Every sent frame got exactly one mono8 0/255 mask of its size and stamp.
fn assert_one_mask_per_frame(report: &Value, width: u64, height: u64) {
    let sent = report["sent"].as_array().expect("sent");
    let masks = report["masks"].as_array().expect("masks");
    assert!(!sent.is_empty());
    assert_eq!(masks.len(), sent.len(), "one mask per frame: {report}");
    for s in sent {
        let m = masks.iter().find(|m| m["stamp"] == s["stamp"]).unwrap_or_else(|| panic!("no mask for {s}"));
        assert_eq!(m["encoding"], "mono8");
        assert_eq!((m["width"].as_u64(), m["height"].as_u64()), (Some(width), Some(height)));
        assert_eq!(m["step"].as_u64(), Some(width));
        assert_eq!(m["len"].as_u64(), Some(width * height));
        assert_eq!(m["frame_id"], "camera_optical_frame");
        assert!(m["values"].as_array().expect("values").iter().all(|v| v == 0 || v == 255), "0/255 only: {m}");
    }
    assert_eq!(report["node_exit"], 0, "the node stops cleanly on SIGINT");
}

#[test]
fn rclpy_fastdds_raw_bgr8_frames_each_get_a_mask() -> Result<()> {
    let Some(report) = rclpy_session("dds_rclpy_raw", "figlib_rm_raw_bgr8", 8, &["--overlay"], "")? else {
        return Ok(());
    };
    assert_eq!(report["sent"].as_array().map(Vec::len), Some(8));
    assert_one_mask_per_frame(&report, 960, 540);
    let d = &report["diagnostics"];
    assert_eq!(d["frames_processed"], "8", "{d}");
    for stage in smoke_seg_core::pipeline::STAGES {
        assert!(d[format!("stage_{stage}_p50_ms")].as_str().is_some(), "stage time of {stage}: {d}");
    }
    // a subscriber to ~/overlay gets an rgb8 picture of every frame
    let overlays = report["overlays"].as_array().expect("overlays");
    assert_eq!(overlays.len(), 8, "{report}");
    assert_eq!(d["overlays_published"], "8", "computed only for the subscriber's frames: {d}");
    for o in overlays {
        assert_eq!(
            (o["encoding"].as_str(), o["width"].as_u64(), o["len"].as_u64()),
            (Some("rgb8"), Some(960), Some(960 * 540 * 3))
        );
    }
    Ok(())
}

#[test]
fn rclpy_fastdds_malformed_messages_are_counted_and_good_ones_answered() -> Result<()> {
    let Some(report) = rclpy_session("dds_rclpy_malformed", "figlib_rm_raw_bgr8", 5, &["--malformed"], "")? else {
        return Ok(());
    };
    assert_one_mask_per_frame(&report, 960, 540);
    let d = &report["diagnostics"];
    for kind in ["bad_layout", "unknown_encoding", "zero_size", "corrupt_compressed", "too_large"] {
        assert_eq!(report["bad_sent"][kind], 1, "{report}");
        assert_eq!(d[format!("bad_{kind}")], "1", "diagnostics count {kind}: {d}");
    }
    assert_eq!(d["bad_inputs"], "5");
    assert_eq!(d["unknown_encodings"], "yuv411", "the refused encoding is named: {d}");
    // the node's own records also go to /rosout (rcl_interfaces/msg/Log): WARN is 30
    let rosout = report["rosout"].as_array().expect("rosout");
    assert!(
        rosout.iter().any(|r| r[0] == 30 && r[1].as_str().is_some_and(|m| m.contains("dropped a bad input"))),
        "/rosout: {rosout:?}"
    );
    // publish_overlay is on by default, but with no subscriber no overlay is ever computed
    assert_eq!(d["overlays_published"], "0", "{d}");
    Ok(())
}

#[test]
fn rclpy_fastdds_compressed_1080p_frames_each_get_a_mask() -> Result<()> {
    let Some(report) = rclpy_session("dds_rclpy_compressed", "figlib_rm_compressed", 4, &[], "")? else {
        return Ok(());
    };
    assert_one_mask_per_frame(&report, 1920, 1080);
    Ok(())
}

#[test]
fn cyclone_peer_gets_every_output_and_rosbags_decodes_them() -> Result<()> {
    let Some(shared) = shared_dir("dds_cyclone") else { return Ok(()) };
    let node = cargo_bin("smoke_seg_node")?;
    let model = all_smoke_model()?;
    let dir = scratch_dir("dds_cyclone")?;
    let log = dir.join("node.log");
    let bag = shared.join("bags/figlib_rm_raw_bgr8");
    // The all-smoke model: every frame is one region, the whole image, so the detection arrays
    // are not empty and known; k=2 of n=3 confirms it on the second frame.
    let node_args = format!(
        "-p model_path:={} -r image_raw:=/camera/image_raw -p confirm_k:=2 -p confirm_n:=3 {NO_NOVELTY_RULE}",
        model.display()
    );
    let out = run_python_in_netns(
        "cyclone_peer.py",
        &[
            "--node",
            node.to_str().context("node")?,
            "--node-args",
            &node_args,
            "--bag",
            bag.to_str().context("bag")?,
            "--max-frames",
            "4",
            "--log",
            log.to_str().context("log")?,
        ],
        Duration::from_secs(300),
    )
    .with_context(|| format!("node log:\n{}", std::fs::read_to_string(&log).unwrap_or_default()))?;
    std::fs::write(dir.join("report.json"), &out)?;
    let report: Value = serde_json::from_str(out.lines().last().unwrap_or_default())?;
    let sent = report["sent"].as_array().expect("sent").clone();
    assert_eq!(sent.len(), 4);
    for kind in ["mask", "detections", "smoke_detections", "alert"] {
        let got = report["received"][kind].as_array().unwrap_or_else(|| panic!("{kind}: {report}"));
        assert_eq!(got.len(), sent.len(), "{kind}: one per frame");
        for s in &sent {
            assert!(got.iter().any(|g| &g[0] == s), "{kind} for stamp {s}");
        }
    }
    for m in report["received"]["mask"].as_array().expect("masks") {
        assert_eq!(
            (m[1]["width"].as_u64(), m[1]["height"].as_u64(), m[1]["encoding"].as_str()),
            (Some(960), Some(540), Some("mono8"))
        );
    }
    // detections and smoke detections describe the same regions
    let dets = report["received"]["detections"].as_array().expect("dets");
    let smoke = report["received"]["smoke_detections"].as_array().expect("smoke");
    let mut regions = 0;
    for d in dets {
        let s = smoke.iter().find(|s| s[0] == d[0]).expect("matching smoke detections");
        let (dd, sd) = (d[1]["detections"].as_array().expect("d"), s[1]["detections"].as_array().expect("s"));
        assert_eq!(dd.len(), sd.len());
        assert_eq!(s[1]["image_width"], 960);
        assert!(!dd.is_empty(), "regions in every frame");
        for (a, b) in dd.iter().zip(sd) {
            assert_eq!(a["results"][0]["hypothesis"]["class_id"], "smoke");
            assert_eq!(a["bbox"]["size_x"].as_f64(), b["bbox"]["width"].as_f64());
            assert_eq!(a["id"].as_str().map(String::from), b["track_id"].as_u64().map(|t| t.to_string()));
            regions += 1;
        }
    }
    assert_eq!(regions, 4, "one whole-image region per frame: {report}");
    for s in smoke {
        let d = &s[1]["detections"][0];
        assert_eq!(
            (d["bbox"]["width"].as_u64(), d["bbox"]["height"].as_u64(), d["area_pixels"].as_u64()),
            (Some(960), Some(540), Some(960 * 540))
        );
        // scores are means of probabilities quantised to 1/255
        assert!((d["score"].as_f64().unwrap_or_default() - 0.982).abs() < 3e-3, "score is sigmoid(4): {d}");
        assert_eq!(d["bearing_from_intrinsics"], false, "no camera_info in this bag");
    }
    let alerts = report["received"]["alert"].as_array().expect("alerts");
    let active: Vec<bool> = sent
        .iter()
        .map(|s| alerts.iter().find(|a| &a[0] == s).map(|a| a[1]["active"] == true).unwrap_or(false))
        .collect();
    assert_eq!(active, vec![false, true, true, true], "confirmed from the second frame (k=2 of n=3)");
    assert_eq!(report["node_exit"], 0);
    Ok(())
}

#[test]
fn rclpy_parameter_client_lists_gets_and_sets_and_the_next_frame_uses_it() -> Result<()> {
    let model = all_smoke_model()?;
    let node_args = format!(
        "-p model_path:={} -p threshold:=0.6 -p image_topics:=[/camera/image_raw] -p diagnostics_period:=0.2 {NO_NOVELTY_RULE}",
        model.display()
    );
    let Some(r) = node_peer("param_peer.py", "dds_rclpy_params", "figlib_rm_raw_bgr8", &node_args, &[], &[])? else {
        return Ok(());
    };
    // every parameter is declared, with the value the command line gave
    let listed: Vec<&str> = r["list"].as_array().expect("list").iter().filter_map(Value::as_str).collect();
    for (p, _, _) in smoke_seg_core::params::parameter_table() {
        assert!(listed.contains(&p), "{p} not listed: {listed:?}");
    }
    assert_eq!(r["get"]["threshold"], 0.6, "as given, not its f32 rounding: {r}");
    assert_eq!(r["get"]["confirm_k"], 3);
    assert_eq!(r["get"]["image_topics"], serde_json::json!(["/camera/image_raw"]));
    // describe gives the table's description, type, range and whether it is read-only
    let d = &r["describe"];
    assert_eq!((d[0]["type"].as_u64(), d[0]["read_only"].as_bool()), (Some(3), Some(false)), "{d}");
    assert!(d[0]["description"].as_str().is_some_and(|t| t.contains("threshold")), "{d}");
    assert_eq!(d[0]["float_range"], serde_json::json!([[-1.0, 1.0]]), "{d}");
    assert_eq!((d[1]["type"].as_u64(), d[1]["read_only"].as_bool()), (Some(4), Some(true)), "{d}");
    assert_eq!(r["types"], serde_json::json!([2, 9]), "integer, string array: {r}");
    // confirm_k 3 of 5: one frame of smoke is no alert; set to 2, the next frame confirms it
    assert_eq!(r["frame0"]["alert_active"], "false", "{r}");
    assert_eq!(r["set_confirm_k"]["successful"], true, "{r}");
    assert_eq!(r["frame1"]["alert_active"], "true", "{r}");
    // refused with the reason, changing nothing
    for (set, word) in
        [("set_threshold_7", "out of range"), ("set_model_path", "read-only"), ("set_confirm_k_above_n", "confirm_k")]
    {
        assert_eq!(r[set]["successful"], false, "{set}: {r}");
        assert!(r[set]["reason"].as_str().unwrap_or_default().contains(word), "{set}: {r}");
    }
    // all or nothing: confirm_n 0 is out of range, so confirm_k stays 2
    assert_eq!(r["set_atomically_bad"]["successful"], false, "{r}");
    assert_eq!(r["get_after"]["confirm_k"], 2);
    assert_eq!(r["get_after"]["model_path"], model.display().to_string());
    // a threshold above every probability (0.982) empties the next mask
    assert_eq!(r["frame0"]["mask_values"], serde_json::json!([255]), "{r}");
    assert_eq!(r["frame2"]["mask_values"], serde_json::json!([0]), "{r}");
    let events: Vec<&str> = r["events"].as_array().expect("events").iter().filter_map(Value::as_str).collect();
    assert!(events.contains(&"confirm_k") && events.contains(&"threshold"), "/parameter_events: {events:?}");
    assert!(!events.contains(&"model_path"), "a refused set is no event: {events:?}");
    assert_eq!(r["node_exit"], 0);
    Ok(())
}

#[test]
fn rclpy_lifecycle_client_walks_the_managed_node_and_it_publishes_only_while_active() -> Result<()> {
    let model = all_smoke_model()?;
    let node_args = format!(
        "-p managed:=true -p model_path:={} -p image_topics:=[/camera/image_raw] {NO_NOVELTY_RULE}",
        model.display()
    );
    let Some(r) = node_peer("lifecycle_peer.py", "dds_rclpy_lifecycle", "figlib_rm_raw_bgr8", &node_args, &[], &[])?
    else {
        return Ok(());
    };
    assert_eq!(r["initial"], "unconfigured", "{r}");
    let states: Vec<&str> = r["steps"].as_array().expect("steps").iter().filter_map(|s| s["state"].as_str()).collect();
    assert_eq!(states, ["inactive", "active", "inactive", "active"], "{r}");
    assert!(r["steps"].as_array().expect("steps").iter().all(|s| s["success"] == true), "{r}");
    assert_eq!(r["steps"][0]["available"], serde_json::json!(["activate", "cleanup", "shutdown"]), "{r}");
    assert_eq!(r["steps"][1]["available"], serde_json::json!(["deactivate", "shutdown"]), "{r}");
    // publishing only while active
    assert_eq!(r["inactive_answered"], false, "{r}");
    assert_eq!(r["active_answered"], true, "{r}");
    assert_eq!(r["deactivated_answered"], false, "{r}");
    assert_eq!(r["reactivated_answered"], true, "{r}");
    assert_eq!(r["configure_while_active"], false, "not available from active: {r}");
    assert_eq!(r["shutdown"], true);
    assert_eq!(r["exit_after_shutdown"], 0, "the node ends after shutdown: {r}");
    // each transition passes through its transition state on ~/transition_event
    let events = r["events"].as_array().expect("events");
    assert_eq!(events.len(), 10, "{r}");
    assert_eq!(events[0], serde_json::json!([1, "unconfigured", "configuring"]));
    assert_eq!(events[1], serde_json::json!([10, "configuring", "inactive"]));
    assert_eq!(events[9], serde_json::json!([50, "shuttingdown", "finalized"]));
    Ok(())
}

#[test]
fn colcon_generated_classes_decode_every_project_and_vision_output_of_the_live_node() -> Result<()> {
    let model = all_smoke_model()?;
    let node_args =
        format!("-p model_path:={} -p image_topics:=[/camera/image_raw] {NO_NOVELTY_RULE}", model.display());
    let Some(r) =
        node_peer("generated_peer.py", "dds_rclpy_generated", "figlib_rm_raw_bgr8", &node_args, &[], &colcon_env()?)?
    else {
        return Ok(());
    };
    let sent = r["sent"].as_array().expect("sent");
    assert_eq!(sent.len(), 3, "{r}");
    // the all-smoke model: one region, the whole 960x540 frame, one track seen once per frame
    for (i, k) in sent.iter().filter_map(Value::as_str).enumerate() {
        let s = &r["smoke"][k];
        assert_eq!((s["width"].as_u64(), s["height"].as_u64()), (Some(960), Some(540)), "{k}: {r}");
        assert!(s["model"].as_str().is_some_and(|m| m.contains("pidnet_s_all_smoke")), "{s}");
        assert_eq!(s["frame_id"], "camera_optical_frame");
        let d = &s["detections"].as_array().expect("detections")[..];
        assert_eq!(d.len(), 1, "{s}");
        assert_eq!(d[0]["bbox"], serde_json::json!([0, 0, 960, 540]), "{s}");
        assert!((d[0]["area_fraction"].as_f64().expect("area") - 1.0).abs() < 1e-6, "{s}");
        assert_eq!((d[0]["track_id"].as_u64(), d[0]["frames_seen"].as_u64()), (Some(1), Some(i as u64 + 1)), "{s}");
        assert_eq!(d[0]["confirmed"], i >= 2, "confirmed in 3 of 5 frames: {s}");
        assert_eq!(r["alert"][k]["active"], i >= 2, "{r}");
        let v = &r["detections"][k].as_array().expect("vision detections")[..];
        assert_eq!(v.len(), 1, "{r}");
        assert_eq!(v[0]["center"], serde_json::json!([480.0, 270.0]), "{v:?}");
        assert_eq!(v[0]["size"], serde_json::json!([960.0, 540.0]), "{v:?}");
        assert_eq!(v[0]["class_id"], serde_json::json!(["smoke"]), "{v:?}");
    }
    assert_eq!(r["alert"][sent[2].as_str().expect("k")]["confirmed_count"], 1);
    assert_eq!(r["label_info"]["class_map"], serde_json::json!([[0, "background"], [255, "smoke"]]), "{r}");
    assert!((r["label_info"]["threshold"].as_f64().expect("threshold") - 0.5).abs() < 1e-6, "{r}");
    assert_eq!(r["node_exit"], 0);
    Ok(())
}

#[test]
fn two_cameras_have_their_own_alerts_which_an_rclpy_subscriber_tells_apart() -> Result<()> {
    let model = all_smoke_model()?;
    let node_args = format!(
        "-p model_path:={} -p image_topics:=[front/image_raw,rear/image_raw] -p diagnostics_period:=0.2 {NO_NOVELTY_RULE}",
        model.display()
    );
    let Some(r) =
        node_peer("cameras_peer.py", "dds_two_cameras", "figlib_rm_raw_bgr8", &node_args, &[], &colcon_env()?)?
    else {
        return Ok(());
    };
    // the front camera's plume (the whole frame) is confirmed in its third frame and alerts
    let front = r["alerts"]["front"].as_array().expect("front");
    assert_eq!(front.len(), 6, "one ~/front/alert per front frame: {r}");
    let active: Vec<bool> = front.iter().map(|a| a["active"] == true).collect();
    assert_eq!(active, [false, false, true, true, true, true], "{r}");
    // the rear camera's one frame: its own alert, its own track (the same id, on its own topic), off
    let rear = r["alerts"]["rear"].as_array().expect("rear");
    assert_eq!(rear.len(), 1, "{r}");
    assert_eq!(rear[0]["active"], false, "the front camera's alert does not leak into the rear's: {r}");
    assert_eq!(rear[0]["track_id"], front[0]["track_id"], "track ids are per input: {r}");
    // one diagnostics status per input, each with its own alert state
    assert_eq!(r["inputs"]["/front/image_raw"]["alert_active"], "true", "{r}");
    assert_eq!(r["inputs"]["/rear/image_raw"]["alert_active"], "false", "{r}");
    assert_eq!(r["node_exit"], 0);
    Ok(())
}
