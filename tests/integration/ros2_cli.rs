//! The node as an ament package and through the real ROS 2 Jazzy command line (`ros2 run`,
//! `ros2 launch`, `ros2 topic`, `ros2 param`, `ros2 pkg`; installed from ../shared/peers by
//! scripts/setup.sh): colcon builds `smoke_seg_node/` (package.xml, CMakeLists.txt) over the
//! binaries `make test-build` made, then the tools find and run it inside a loopback-only network
//! namespace.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use anyhow::{ensure, Context, Result};
use serde_json::Value;
use smoke_seg_tests::{
    assert_quiet_log, cargo_bin, python, repo_root, run_python_in_netns_with, scratch_dir, shared_dir, untrained_model,
};

/// The colcon-built interface packages (smoke_seg_msgs, tf2_msgs, composition_interfaces, ...).
fn interfaces_install() -> PathBuf {
    repo_root().join(".cache/colcon/install")
}

/// The ros2 command line's venv, or `None` (SKIPPED; a failure under CI=true) without ../shared.
fn ros2_venv(what: &str) -> Option<PathBuf> {
    shared_dir(what)?;
    let venv = python().parent().and_then(Path::parent).map(Path::to_path_buf).unwrap_or_default();
    assert!(
        venv.join("bin/ros2").exists() && interfaces_install().join("composition_interfaces").exists(),
        "the ros2 command line is not installed in {}: run `make setup` (scripts/setup.sh installs it from ../shared/peers)",
        venv.display()
    );
    Some(venv)
}

/// Builds the node's ament package with colcon into `<scratch>/install` (symlinks to the built
/// binaries and the launch files: `--symlink-install`), as an operator's workspace would.
fn colcon_build_node_package(dir: &Path) -> Result<PathBuf> {
    let bin_dir = cargo_bin("smoke_seg_node")?.parent().context("bin dir")?.to_path_buf();
    let venv = repo_root().join(".cache/colcon-venv");
    let path = format!("{}:{}", venv.join("bin").display(), std::env::var("PATH").unwrap_or_default());
    let out = Command::new(venv.join("bin/colcon"))
        .current_dir(dir)
        .args(["--log-base", "log", "build", "--symlink-install", "--build-base", "build", "--install-base", "install"])
        .arg("--paths")
        .arg(repo_root().join("smoke_seg_node"))
        .arg("--cmake-args")
        .arg(format!("-DSMOKE_SEG_BIN_DIR={}", bin_dir.display()))
        .arg("-DBUILD_TESTING=OFF")
        .env("AMENT_PREFIX_PATH", &venv)
        .env("CMAKE_PREFIX_PATH", &venv)
        .env("PATH", path)
        .env_remove("PYTHONPATH")
        .output()
        .context("running colcon")?;
    ensure!(
        out.status.success(),
        "colcon build of smoke_seg_node failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(dir.join("install"))
}

/// The environment of a shell in which the venv's ros2 runs (the installs are sourced by the
/// peer).
fn ros2_env(venv: &Path) -> Vec<(String, String)> {
    let path = format!("{}:{}", venv.join("bin").display(), std::env::var("PATH").unwrap_or_default());
    // ROS_DISTRO as a Jazzy install's setup.bash sets it (ros2-client warns without it)
    vec![
        ("AMENT_PREFIX_PATH".into(), venv.display().to_string()),
        ("PATH".into(), path),
        ("ROS_DISTRO".into(), "jazzy".into()),
    ]
}

/// Runs `tests/py/ros2_cli_peer.py` in `mode` with the installs sourced; its report.
fn cli_peer(name: &str, venv: &Path, mode: &str, install: &Path, extra: &[&str]) -> Result<Value> {
    cli_peer_with(name, &ros2_env(venv), mode, install, extra)
}

/// [`cli_peer`] with the environment `env`.
fn cli_peer_with(name: &str, env: &[(String, String)], mode: &str, install: &Path, extra: &[&str]) -> Result<Value> {
    let shared = repo_root().join("../shared");
    let bag = shared.join("bags/figlib_rm_raw_bgr8");
    let model = untrained_model()?;
    let log = scratch_dir(&format!("{name}_log"))?.join("node.log");
    let (ifaces, install) = (interfaces_install(), install.to_path_buf());
    let mut args: Vec<&str> = vec!["--mode", mode, "--source"];
    let strs = [ifaces.display().to_string(), install.display().to_string(), model.display().to_string()];
    let (bag_s, log_s) = (bag.display().to_string(), log.display().to_string());
    args.extend([strs[0].as_str(), "--source", strs[1].as_str(), "--model", strs[2].as_str()]);
    args.extend(["--bag", bag_s.as_str(), "--log", log_s.as_str()]);
    args.extend_from_slice(extra);
    let out = run_python_in_netns_with("ros2_cli_peer.py", &args, Duration::from_secs(240), env)?;
    serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")
}

#[test]
fn colcon_installs_the_node_where_ros2_run_and_ros2_launch_look() -> Result<()> {
    let Some(venv) = ros2_venv("ament package") else { return Ok(()) };
    let dir = scratch_dir("ament_package")?;
    let install = colcon_build_node_package(&dir)?;
    let prefix = install.join("smoke_seg_node");
    assert!(prefix.join("share/ament_index/resource_index/packages/smoke_seg_node").exists(), "in the ament index");
    for exe in ["smoke_seg_node", "smoke_seg_fuse", "smoke_seg"] {
        assert!(prefix.join("lib/smoke_seg_node").join(exe).exists(), "lib/smoke_seg_node/{exe}");
        assert!(prefix.join("bin").join(exe).exists(), "bin/{exe} (PATH, for the launch file)");
    }
    for f in ["smoke_seg_node.launch.yaml", "smoke_seg_node.params.yaml", "fastdds_profile.xml"] {
        assert!(prefix.join("share/smoke_seg_node/launch").join(f).exists(), "share/smoke_seg_node/launch/{f}");
    }
    // what `ros2 run` lists, and the installed executable run once (its parameter table)
    let script = format!(
        "source {}/setup.bash && source {}/setup.bash && ros2 pkg executables smoke_seg_node && ros2 run smoke_seg_node smoke_seg_node --help",
        interfaces_install().display(),
        install.display()
    );
    let out = Command::new("bash").args(["-c", &script]).envs(ros2_env(&venv)).output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    for exe in ["smoke_seg_node smoke_seg_node", "smoke_seg_node smoke_seg_fuse", "smoke_seg_node smoke_seg"] {
        assert!(text.contains(exe), "`ros2 pkg executables` lists {exe}:\n{text}");
    }
    assert!(text.contains("use_sim_time") && text.contains("image_topics"), "the node's help:\n{text}");
    Ok(())
}

#[test]
fn ros2_launch_of_the_package_starts_the_node_under_a_namespace() -> Result<()> {
    let Some(venv) = ros2_venv("ros2 launch") else { return Ok(()) };
    let install = colcon_build_node_package(&scratch_dir("ament_launch")?)?;
    let r = cli_peer("ros2_launch", &venv, "launch", &install, &[])?;
    let log = r["log"].as_str().unwrap_or_default();
    assert_eq!(r["subscribed"], true, "the node subscribed to /uav1/image_raw:\n{log}");
    assert!(log.contains("running node=/uav1/smoke_seg_node"), "{log}");
    // `ros2 topic echo --once` of the alert
    let echo = r["echo"].as_str().unwrap_or_default();
    assert_eq!(r["echo_exit"], 0, "ros2 topic echo --once: {echo}");
    assert!(echo.contains("active:") && echo.contains("novelty:"), "{echo}");
    // `ros2 topic info -v`: the node's publisher; ros2-client announces no type hash (docs/ros2.md)
    let info = r["info"][1].as_str().unwrap_or_default();
    assert!(info.contains("Type: smoke_seg_msgs/msg/SmokeAlert"), "{info}");
    assert!(info.contains("Node name: smoke_seg_node") && info.contains("Node namespace: /uav1"), "{info}");
    assert!(info.contains("Topic type hash: INVALID"), "a type hash is announced now: update docs/ros2.md\n{info}");
    let param = r["param"][1].as_str().unwrap_or_default();
    assert!(param.contains("Boolean value is: False"), "ros2 param get use_sim_time: {param}");
    assert!(r["nodes"][1].as_str().unwrap_or_default().contains("/uav1/smoke_seg_node"), "{r}");
    assert_eq!(r["exit"], 0, "ros2 launch stops cleanly on SIGINT:\n{log}");
    assert_quiet_log(log);
    Ok(())
}

#[test]
fn ros2_launch_of_the_source_trees_launch_file_starts_the_node_under_a_namespace() -> Result<()> {
    let Some(venv) = ros2_venv("ros2 launch FILE") else { return Ok(()) };
    // the node binary on PATH, as the launch file's comment says (no colcon install)
    let bin_dir = cargo_bin("smoke_seg_node")?.parent().context("bin dir")?.display().to_string();
    let mut env = ros2_env(&venv);
    for (k, v) in &mut env {
        if k == "PATH" {
            *v = format!("{bin_dir}:{v}");
        }
    }
    let file = repo_root().join("launch_yaml/smoke_seg_node.launch.yaml");
    let extra = ["--launch-file", file.to_str().context("p")?];
    let r = cli_peer_with("ros2_launch_file", &env, "launch", &interfaces_install(), &extra)?;
    let log = r["log"].as_str().unwrap_or_default();
    assert_eq!(r["subscribed"], true, "{log}");
    assert!(log.contains("running node=/uav1/smoke_seg_node") && log.contains("input topic=/uav1/image_raw"), "{log}");
    assert_eq!(r["echo_exit"], 0, "{r}");
    assert_eq!(r["exit"], 0, "ros2 launch stops cleanly on SIGINT:\n{log}");
    assert_quiet_log(log);
    Ok(())
}

/// One `/diagnostics` message: its stamp (seconds) and its statuses (name, level, message).
type Diagnostics = (f64, Vec<(String, u64, String)>);

/// The diagnostics messages of one phase.
fn phase(r: &Value, name: &str) -> Vec<Diagnostics> {
    let statuses = r["phases"][name]["statuses"].as_array().cloned().unwrap_or_default();
    statuses
        .iter()
        .map(|d| {
            let list = d[1].as_array().cloned().unwrap_or_default();
            let list = list
                .iter()
                .map(|s| {
                    (
                        s[0].as_str().unwrap_or_default().to_string(),
                        s[1].as_u64().unwrap_or(99),
                        s[2].as_str().unwrap_or_default().to_string(),
                    )
                })
                .collect();
            (d[0].as_f64().unwrap_or_default(), list)
        })
        .collect()
}

/// The level of the node's input status in the last message of a phase.
fn last_input_level(p: &[Diagnostics]) -> Option<u64> {
    p.last()?.1.iter().find(|(n, _, _)| n.ends_with(": input /uav2/image_raw")).map(|(_, l, _)| *l)
}

#[test]
fn ros2_run_follows_sim_time_and_diagnostics_go_stale_and_back() -> Result<()> {
    let Some(venv) = ros2_venv("ros2 run") else { return Ok(()) };
    let install = colcon_build_node_package(&scratch_dir("ament_run")?)?;
    let r = cli_peer("ros2_run", &venv, "run", &install, &[])?;
    let log = r["log"].as_str().unwrap_or_default();
    assert_eq!(r["subscribed"], true, "{log}");
    assert!(r["param"][1].as_str().unwrap_or_default().contains("Boolean value is: True"), "{r}");
    let (on, off, again) = (phase(&r, "on"), phase(&r, "off"), phase(&r, "again"));
    assert!(on.len() >= 4 && off.len() >= 4 && again.len() >= 4, "diagnostics every 0.5 s: {r}");
    // stamps are the simulated clock's (from 1e6 s, at 10x), zero before the node's /clock reader
    // matched the publisher (as rclcpp's), never the system clock's
    let stamps: Vec<f64> = on.iter().chain(&off).chain(&again).map(|d| d.0).collect();
    let first_sim = stamps.iter().position(|s| *s != 0.0).context("no stamp from /clock")?;
    assert!(stamps[..first_sim].iter().all(|s| *s == 0.0) && first_sim < on.len(), "{stamps:?}");
    assert!(stamps[first_sim..].iter().all(|s| (1.0e6..2.0e6).contains(s)), "a stamp off /clock: {stamps:?}");
    let span = stamps.last().copied().unwrap_or_default() - stamps[first_sim];
    assert!(span > 50.0, "the clock ran at 10x over at least 10 s: {span} s of sim time");
    // OK while frames come, STALE after stale_after (2 s) without, OK when they come again
    assert_eq!(last_input_level(&on), Some(0), "on: {on:?}");
    assert_eq!(last_input_level(&off), Some(3), "off: {off:?}");
    assert_eq!(last_input_level(&again), Some(0), "again: {again:?}");
    assert_eq!(r["exit"], 0, "ros2 run and the node stop cleanly on SIGINT:\n{log}");
    assert_quiet_log(log);
    Ok(())
}
