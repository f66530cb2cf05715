//! Helpers shared by the integration tests: where the Python peers, the shared data and the
//! project's own files are, and how to run a Python peer script.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The Python interpreter of the virtual environment `scripts/setup.sh` makes, which holds the
/// pinned ROS 2 peers (rclpy, cyclonedds, rosbags, mcap). Panics with the fix when it is missing:
/// these tests must not pass by skipping.
pub fn python() -> PathBuf {
    let path = std::env::var_os("SMOKE_SEG_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".cache/venv/bin/python"));
    assert!(
        path.exists(),
        "the Python peers are not installed ({} is missing): run `make setup` (scripts/setup.sh)",
        path.display()
    );
    path
}

/// `../shared`, the read-only data beside the checkout, or `None` (with a message saying what is
/// skipped) where it is absent.
pub fn shared_dir(what: &str) -> Option<PathBuf> {
    let dir = repo_root().join("../shared");
    if dir.join("README.md").exists() {
        Some(dir)
    } else {
        eprintln!("SKIPPED {what}: ../shared is absent (see README: 'Data')");
        None
    }
}

/// A script under `tests/py/`.
pub fn py_script(name: &str) -> PathBuf {
    repo_root().join("tests/py").join(name)
}

/// Runs `tests/py/<script>` with `args` in the peers' Python and returns its stdout; fails with
/// its stderr when it exits non-zero.
pub fn run_python(script: &str, args: &[&std::ffi::OsStr]) -> Result<String> {
    let out = Command::new(python())
        .arg(py_script(script))
        .args(args)
        .output()
        .with_context(|| format!("starting {script}"))?;
    if !out.status.success() {
        bail!(
            "{script} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// A fresh, empty scratch directory under `target/test-scratch/<name>`.
pub fn scratch_dir(name: &str) -> Result<PathBuf> {
    let dir = repo_root().join("target/test-scratch").join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}
