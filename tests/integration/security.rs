//! DDS-Security: the node and `smoke_seg play` built with `--features security`, secured with a
//! keystore made by `scripts/make_keystore.sh`, in a private loopback-only network namespace.

use std::time::Duration;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{
    cargo_bin, colcon_env, repo_root, run_python_in_netns_with, scratch_dir, secured_bin, shared_dir,
};

fn make_keystore(dir: &std::path::Path) -> Result<()> {
    let out = std::process::Command::new("bash")
        .arg(repo_root().join("scripts/make_keystore.sh"))
        .arg(dir)
        .args([
            "--enclave",
            "/smoke_seg_node",
            "--publish",
            "rt/smoke_seg_node/*,rt/diagnostics",
            "--subscribe",
            "rt/camera/*",
        ])
        .args(["--enclave", "/smoke_seg_play", "--publish", "rt/camera/*"])
        .args(["--enclave", "/intruder", "--publish", "rt/other/*"])
        .output()
        .context("running scripts/make_keystore.sh")?;
    anyhow::ensure!(out.status.success(), "make_keystore.sh: {}", String::from_utf8_lossy(&out.stderr));
    for enclave in ["smoke_seg_node", "smoke_seg_play", "intruder"] {
        for f in smoke_seg_node::security::ENCLAVE_FILES {
            let p = dir.join("enclaves").join(enclave).join(f);
            anyhow::ensure!(p.is_file(), "{} is missing", p.display());
        }
    }
    Ok(())
}

#[test]
fn a_secured_node_takes_frames_only_from_permitted_participants_and_hides_its_outputs() -> Result<()> {
    let Some(shared) = shared_dir("DDS-Security") else { return Ok(()) };
    let dir = scratch_dir("security")?;
    let keystore = dir.join("keystore");
    let _ = std::fs::remove_dir_all(&keystore);
    make_keystore(&keystore)?;
    let bins = [
        secured_bin("smoke_seg_node")?,
        secured_bin("smoke_seg")?,
        cargo_bin("smoke_seg_node")?,
        cargo_bin("smoke_seg")?,
    ];
    let bag = shared.join("bags/figlib_rm_compressed");
    let s = |p: &std::path::Path| p.to_str().map(String::from).context("path");
    let args = [
        "--node".to_string(),
        s(&bins[0])?,
        "--play".into(),
        s(&bins[1])?,
        "--plain-node".into(),
        s(&bins[2])?,
        "--plain-play".into(),
        s(&bins[3])?,
        "--keystore".into(),
        s(&keystore)?,
        "--bag".into(),
        s(&bag)?,
        "--log-dir".into(),
        s(&dir)?,
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = run_python_in_netns_with("security_peer.py", &args, Duration::from_secs(400), &colcon_env()?)?;
    let r: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).with_context(|| out.clone())?;
    eprintln!("{}", serde_json::to_string_pretty(&r)?);
    let n = |v: &Value| v.as_i64().unwrap_or(-1);

    // a permitted, secured publisher: every frame of the bag is received and processed
    let ok = &r["secured_play"];
    assert!(ok["security_line"].as_str().is_some_and(|l| l.contains("enclave /smoke_seg_node")), "{ok}");
    assert_eq!(ok["play"]["exit"], 0, "{ok}");
    assert_eq!((n(&ok["received"]), n(&ok["processed"])), (81, 81), "every frame processed: {ok}");
    // ... while an unauthenticated subscriber gets neither masks nor alerts
    assert_eq!(ok["rclpy_saw"], serde_json::json!({"mask": 0, "alert": 0}), "{ok}");

    // participants without credentials cannot inject a frame
    let bad = &r["unsecured_injection"];
    assert_eq!(bad["plain_play"]["exit"], 0, "the unsecured play runs (and is ignored): {bad}");
    assert!(n(&bad["rclpy_sent"]) >= 30, "{bad}");
    assert_eq!(n(&bad["received"]), 0, "no frame from an unauthenticated participant: {bad}");
    assert!(n(&bad["log_lines"]) < 300, "refusals do not flood the node's log: {bad}");

    // a secured participant whose permissions lack the camera topic cannot publish it
    let forbidden = &r["forbidden_publisher"];
    assert_ne!(forbidden["play"]["exit"], 0, "{forbidden}");
    assert!(forbidden["play"]["output"].to_string().contains("not allowed by security"), "{forbidden}");
    assert_eq!(n(&forbidden["received"]), 0, "{forbidden}");

    // the same injection with security off gets in: the test above can fail
    let control = &r["control_unsecured_node"];
    assert!(control["security_line"].is_null(), "{control}");
    assert!(n(&control["received"]) > 0, "an unsecured node takes the injected frames: {control}");
    Ok(())
}
