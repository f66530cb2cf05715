//! The node against real ROS 2 peers over DDS, inside a private loopback-only network
//! namespace: rclpy on Fast DDS (the Jazzy default) and Cyclone DDS.

use std::time::Duration;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{cargo_bin, run_python_in_netns, scratch_dir, shared_dir, untrained_model};

/// Runs the rclpy peer against the node and returns its JSON report.
fn rclpy_session(name: &str, bag: &str, max_frames: usize, malformed: bool, node_args: &str) -> Result<Option<Value>> {
    let Some(shared) = shared_dir(name) else { return Ok(None) };
    let node = cargo_bin("smoke_seg_node", "smoke_seg_node")?;
    let model = untrained_model()?;
    let dir = scratch_dir(name)?;
    let log = dir.join("node.log");
    let bag = shared.join("bags").join(bag);
    let node_args = format!(
        "-p model_path:={} -p image_topics:=[/camera/image_raw] -p compressed_topics:=[/camera/image_raw/compressed] {node_args}",
        model.display()
    );
    let max = max_frames.to_string();
    let mut args = vec![
        "--node",
        node.to_str().context("node path")?,
        "--node-args",
        &node_args,
        "--bag",
        bag.to_str().context("bag path")?,
        "--max-frames",
        &max,
        "--log",
        log.to_str().context("log path")?,
    ];
    if malformed {
        args.push("--malformed");
    }
    let out = run_python_in_netns("rclpy_peer.py", &args, Duration::from_secs(300))
        .with_context(|| format!("node log:\n{}", std::fs::read_to_string(&log).unwrap_or_default()))?;
    let report: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")?;
    Ok(Some(report))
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
    let Some(report) = rclpy_session("dds_rclpy_raw", "figlib_rm_raw_bgr8", 8, false, "")? else { return Ok(()) };
    assert_eq!(report["sent"].as_array().map(Vec::len), Some(8));
    assert_one_mask_per_frame(&report, 960, 540);
    let d = &report["diagnostics"];
    assert_eq!(d["frames_processed"], "8", "{d}");
    Ok(())
}

#[test]
fn rclpy_fastdds_malformed_messages_are_counted_and_good_ones_answered() -> Result<()> {
    let Some(report) = rclpy_session("dds_rclpy_malformed", "figlib_rm_raw_bgr8", 5, true, "")? else { return Ok(()) };
    assert_one_mask_per_frame(&report, 960, 540);
    let d = &report["diagnostics"];
    for kind in ["bad_layout", "unknown_encoding", "zero_size", "corrupt_compressed"] {
        assert_eq!(report["bad_sent"][kind], 1, "{report}");
        assert_eq!(d[format!("bad_{kind}")], "1", "diagnostics count {kind}: {d}");
    }
    assert_eq!(d["bad_inputs"], "4");
    Ok(())
}

#[test]
fn rclpy_fastdds_compressed_1080p_frames_each_get_a_mask() -> Result<()> {
    let Some(report) = rclpy_session("dds_rclpy_compressed", "figlib_rm_compressed", 4, false, "")? else { return Ok(()) };
    assert_one_mask_per_frame(&report, 1920, 1080);
    Ok(())
}
