//! The launch file starts the node: expanded as `ros2 launch` would (its defaults, then each
//! argument), the command it describes runs until SIGINT, inside a loopback-only namespace.

use std::time::Duration;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{cargo_bin, repo_root, run_python_in_netns, scratch_dir, untrained_model};

/// Expands `launch_yaml/smoke_seg_node.launch.yaml` with `args` and runs it; the peer's report.
fn launch(name: &str, args: &[String]) -> Result<Value> {
    let node = cargo_bin("smoke_seg_node")?;
    let bin_dir = node.parent().context("node folder")?.to_str().context("path")?.to_string();
    let launch = repo_root().join("launch_yaml/smoke_seg_node.launch.yaml");
    let log = scratch_dir(name)?.join("node.log");
    let mut a = vec![
        "--launch".to_string(),
        launch.to_str().context("path")?.into(),
        "--bin-dir".into(),
        bin_dir,
        "--log".into(),
        log.to_str().context("path")?.into(),
    ];
    for arg in args {
        a.extend(["--arg".to_string(), arg.clone()]);
    }
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let out = run_python_in_netns("launch_peer.py", &a, Duration::from_secs(120))?;
    serde_json::from_str(out.lines().last().unwrap_or_default()).context("launch report")
}

fn assert_started(r: &Value, says: &[&str]) {
    let log = r["log"].as_str().unwrap_or_default();
    assert_eq!(r["running"], true, "the node did not start: {r}");
    assert_eq!(r["exit"], 0, "a clean stop on SIGINT: {r}");
    for s in says {
        assert!(log.contains(s), "the log does not say {s:?}:\n{log}");
    }
}

#[test]
fn the_launch_file_starts_the_node_with_its_defaults() -> Result<()> {
    let r = launch("launch_defaults", &[])?;
    assert_started(&r, &["running node=/smoke_seg_node", "input topic=/image_raw", "model=lite0_fpn_smoke"]);
    assert!(r["env"]["FASTRTPS_DEFAULT_PROFILES_FILE"].as_str().is_some_and(|p| p.ends_with("fastdds_profile.xml")));
    Ok(())
}

#[test]
fn the_launch_file_passes_each_argument() -> Result<()> {
    let dir = scratch_dir("launch_args_files")?;
    let params = dir.join("params.yaml");
    std::fs::write(&params, "/**:\n  ros__parameters:\n    threshold: 0.7\n")?;
    let model = untrained_model()?;
    let args = [
        "namespace:=uav1".to_string(),
        "camera:=/cam0/image".into(),
        format!("model_path:={}", model.display()),
        format!("params_file:={}", params.display()),
    ];
    let r = launch("launch_args", &args)?;
    assert_started(
        &r,
        &["running node=/uav1/smoke_seg_node", "input topic=/cam0/image", "model=pidnet_s_untrained", "threshold=0.7"],
    );
    // a namespace given with its leading slash is the same namespace; the other embedded network
    let r = launch("launch_args_slash", &["namespace:=/uav2".to_string(), "model:=pidnet_s".into()])?;
    assert_started(&r, &["running node=/uav2/smoke_seg_node", "model=pidnet_s_smoke.onnx"]);
    Ok(())
}
