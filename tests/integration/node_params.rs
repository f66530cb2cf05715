//! Starting the node: parameters from files and `-p`, validated; bad values and bad model
//! files stop start-up with a message naming them.

use std::process::Command;

use anyhow::{Context, Result};
use serde_json::Value;
use smoke_seg_tests::{cargo_bin, repo_root, scratch_dir};

fn node(args: &[&str]) -> Result<std::process::Output> {
    let bin = cargo_bin("smoke_seg_node")?;
    Command::new(bin).args(args).output().context("running smoke_seg_node")
}

fn effective(args: &[&str]) -> Result<Value> {
    let mut a = vec!["--print-params"];
    a.extend_from_slice(args);
    let out = node(&a)?;
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    Ok(serde_json::from_slice(&out.stdout)?)
}

#[test]
fn params_file_and_overrides_give_the_effective_values() -> Result<()> {
    let dir = scratch_dir("node_params")?;
    let file = dir.join("p.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    threads: 3\n    threshold: 0.4\n    image_topics: [/a/image]\n    confirm_n: 7\n\
         /uav1/detector:\n  ros__parameters:\n    threads: 4\n    input_qos: reliable\n\
         other_node:\n  ros__parameters:\n    threads: 9\n",
    )?;
    let f = file.to_str().context("path")?;
    let v = effective(&[
        "--ros-args",
        "-r",
        "__node:=detector",
        "-r",
        "__ns:=/uav1",
        "--params-file",
        f,
        "-p",
        "confirm_k:=4",
        "-p",
        "threshold:=0.45",
    ])?;
    assert_eq!(v["node_name"], "detector");
    assert_eq!(v["namespace"], "/uav1");
    assert_eq!(v["threads"], 4, "the node's own entry wins over /**; other_node's is ignored");
    assert_eq!(v["input_qos"], "reliable");
    assert!((v["threshold"].as_f64().unwrap_or_default() - 0.45).abs() < 1e-6, "-p wins over files: {v}");
    assert_eq!(v["image_topics"], serde_json::json!(["/a/image"]));
    assert_eq!((v["confirm_k"].as_u64(), v["confirm_n"].as_u64()), (Some(4), Some(7)));
    assert_eq!(v["input_width"], 1024, "untouched parameters keep their defaults");
    Ok(())
}

#[test]
fn the_documented_params_file_lists_every_parameter_with_its_default() -> Result<()> {
    let file = repo_root().join("launch_yaml/smoke_seg_node.params.yaml");
    let with_file = effective(&["--ros-args", "--params-file", file.to_str().context("path")?])?;
    let defaults = effective(&[])?;
    assert_eq!(with_file, defaults, "the file's values are the defaults");
    let text = std::fs::read_to_string(&file)?;
    for (name, _, _) in smoke_seg_core::params::parameter_table() {
        assert!(text.contains(&format!("    {name}:")), "{name} is documented in {}", file.display());
    }
    Ok(())
}

#[test]
fn bad_values_stop_start_up_naming_the_parameter() -> Result<()> {
    for (args, needle) in [
        (vec!["--ros-args", "-p", "threads:=0"], "'threads'"),
        (vec!["--ros-args", "-p", "threshold:=high"], "'threshold'"),
        (vec!["--ros-args", "-p", "no_such_param:=1"], "unknown parameter 'no_such_param'"),
        (vec!["--ros-args", "-p", "input_height:=577"], "'input_height'"),
        (vec!["--ros-args", "-p", "precision:=int4"], "'precision'"),
        (vec!["--ros-args", "--params-file", "/nonexistent/p.yaml"], "/nonexistent/p.yaml"),
        (vec!["--threads", "2"], "--threads"),
    ] {
        let out = node(&args)?;
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    Ok(())
}

#[test]
fn a_missing_or_foreign_model_stops_start_up_naming_the_file() -> Result<()> {
    let dir = scratch_dir("node_bad_model")?;
    let missing = dir.join("missing.onnx");
    let junk = dir.join("junk.onnx");
    std::fs::write(&junk, b"not an onnx file")?;
    for path in [&missing, &junk] {
        let arg = format!("model_path:={}", path.display());
        let out = node(&["--ros-args", "-p", &arg])?;
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(err.contains(path.to_str().context("path")?), "names the file: {err}");
    }
    Ok(())
}

#[test]
fn the_readmes_parameter_list_is_the_generated_table() -> Result<()> {
    let readme = std::fs::read_to_string(repo_root().join("README.md"))?;
    let (begin, end) = ("<!-- parameters: smoke_seg_node --params-markdown -->\n", "<!-- end of parameters -->");
    let start = readme.find(begin).context("the README's parameter block")? + begin.len();
    let stop = readme[start..].find(end).context("the block's end")? + start;
    let out = node(&["--params-markdown"])?;
    assert!(out.status.success());
    let table = String::from_utf8(out.stdout)?;
    assert_eq!(
        &readme[start..stop],
        table,
        "README.md's parameter list differs from the table: regenerate it with scripts/readme_params.sh"
    );
    assert!(
        table.contains("| `use_sim_time` | `false` | running |") && table.contains("| `threads` | `2` | start-up |")
    );
    Ok(())
}
