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

/// `../shared`, the read-only data beside the checkout, or `None` where it is absent: then the
/// test says SKIPPED (visible in `cargo test` output), and under CI
/// (`CI=true`) it fails instead, since there a skipped test must not look green.
pub fn shared_dir(what: &str) -> Option<PathBuf> {
    let dir = repo_root().join("../shared");
    if dir.join("README.md").exists() {
        return Some(dir);
    }
    let why = format!("SKIPPED {what}: ../shared is absent (see README: 'Data')");
    assert!(std::env::var("CI").map_or(true, |v| v != "true"), "{why}; CI=true requires it");
    // Written to the stderr handle itself: the test harness captures only the print macros,
    // so this line shows in `cargo test` output even for a passing test.
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{why}");
    None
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
    stdout_of(script, out)
}

/// The stdout of a finished script, or an error with everything it printed.
fn stdout_of(script: &str, out: std::process::Output) -> Result<String> {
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

/// The command that builds every binary the tests run, with the feature set `cargo test
/// --workspace` uses (the dev-dependencies' features too), so that the dependencies are compiled
/// once for both, and the DDS-Security twins; with the Makefile's linting compiler, which
/// `cargo test` must have too (`make test` runs both).
pub const BUILD_BINS: &str = "make test-build";

/// `target/debug/<bin>`, built beforehand by [`BUILD_BINS`] (the tests build
/// nothing themselves: a nested `cargo build -p package` unifies features differently from the
/// workspace build and recompiled dependencies down to libtorch's). Fails with the command when
/// the binary is missing or older than a source it is built from.
pub fn cargo_bin(bin: &str) -> Result<PathBuf> {
    built_bin(bin)
}

/// The DDS-Security twin `<bin>_secured` of `smoke_seg_node` (`--features security`), built
/// beforehand by [`BUILD_BINS`] into the workspace's target directory.
pub fn secured_bin(bin: &str) -> Result<PathBuf> {
    built_bin(&format!("{bin}_secured"))
}

fn built_bin(bin: &str) -> Result<PathBuf> {
    let path = repo_root().join("target/debug").join(bin);
    let built = std::fs::metadata(&path).and_then(|m| m.modified()).map_err(|_| {
        anyhow::anyhow!(
            "{} is missing: build the test binaries first with `{BUILD_BINS}` (make test does)",
            path.display()
        )
    })?;
    if let Some(newer) = newer_source(&path, built) {
        bail!("{} is older than {}: rebuild it with `{BUILD_BINS}` (make test does)", path.display(), newer.display());
    }
    Ok(path)
}

/// A source the binary at `path` is built from (cargo's dep-info file beside it,
/// `target/debug/<bin>.d`, lists them all) that changed after `built`.
fn newer_source(path: &Path, built: std::time::SystemTime) -> Option<PathBuf> {
    let dep_info = std::fs::read_to_string(path.with_extension("d")).ok()?;
    let (_, deps) = dep_info.split_once(": ")?;
    // paths are separated by spaces; a space inside a path is written `\ `
    let deps = deps.replace("\\ ", "\u{0}");
    deps.split_whitespace()
        .map(|d| PathBuf::from(d.replace('\u{0}', " ")))
        .find(|d| std::fs::metadata(d).and_then(|m| m.modified()).is_ok_and(|m| m > built))
}

/// An exported, untrained PIDNet-S (random initialisation, calibrated BatchNorm statistics),
/// made once per test process with `smoke_seg_train init` and `export`.
pub fn untrained_model() -> Result<PathBuf> {
    static MODEL: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);
    model_once(&MODEL, "pidnet_s_untrained", &[])
}

/// Node parameters that turn the alert's novelty rule off (no scenery memory, no growth test).
/// The all-smoke model's one region is the whole frame: it never grows and is the view's
/// scenery from its first frames, so under the default rule it raises no alert. The tests of the
/// plumbing that expect its alert (and the locations that follow it) pass these; the rule has its
/// own tests (`smoke_seg_infer/src/temporal.rs`, the recorded fires in `integration/bags.rs`).
pub const NO_NOVELTY_RULE: &str = "-p scenery_window:=0.0 -p alert_min_growth:=0";

/// An exported PIDNet-S whose every pixel has smoke probability sigmoid(4) = 0.982: a known
/// answer (one region, the whole image) for pipeline tests.
pub fn all_smoke_model() -> Result<PathBuf> {
    static MODEL: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);
    model_once(&MODEL, "pidnet_s_all_smoke", &["--output-bias", "4"])
}

fn model_once(cell: &std::sync::Mutex<Option<PathBuf>>, stem: &str, extra: &[&str]) -> Result<PathBuf> {
    let mut m = cell.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = m.as_ref() {
        return Ok(p.clone());
    }
    let train = cargo_bin("smoke_seg_train")?;
    remove_models_of_ended_processes(stem);
    let dir = scratch_dir(&format!("models-{stem}-{}", std::process::id()))?;
    let ckpt = dir.join(format!("{stem}.safetensors"));
    let onnx = dir.join(format!("{stem}.onnx"));
    let mut init = vec!["init", "--variant", "s", "--random-bn", "--seed", "1", "--out", path_str(&ckpt)?];
    init.extend_from_slice(extra);
    for args in [init, vec!["export", "--checkpoint", path_str(&ckpt)?, "--out", path_str(&onnx)?]] {
        let out = Command::new(&train).args(&args).output()?;
        if !out.status.success() {
            bail!("smoke_seg_train {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
        }
    }
    *m = Some(onnx.clone());
    Ok(onnx)
}

/// Removes the `models-<stem>-<pid>` scratch folders of test processes that have ended (each
/// process makes its own, so that concurrent test binaries do not share one).
fn remove_models_of_ended_processes(stem: &str) {
    let Ok(entries) = std::fs::read_dir(repo_root().join("target/test-scratch")) else { return };
    let prefix = format!("models-{stem}-");
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name();
        let pid = name.to_str().and_then(|n| n.strip_prefix(&prefix)).and_then(|p| p.parse::<u32>().ok());
        if pid.is_some_and(|pid| !Path::new(&format!("/proc/{pid}")).exists()) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

fn path_str(p: &Path) -> Result<&str> {
    p.to_str().with_context(|| format!("{} is not UTF-8", p.display()))
}

/// Runs `tests/py/<script>` inside a private network namespace that has only loopback
/// (`unshare -n`; the script brings `lo` up with multicast), bounded by `timeout`. Returns
/// stdout.
pub fn run_python_in_netns(script: &str, args: &[&str], timeout: std::time::Duration) -> Result<String> {
    run_python_in_netns_with(script, args, timeout, &[])
}

/// The environment that makes the colcon-built interface packages (`smoke_seg_msgs`, the
/// test-only `vision_msgs` and `tf2_msgs`, built by `scripts/build_interfaces.sh`) importable by rclpy, as
/// sourcing `install/setup.bash` would.
pub fn colcon_env() -> Result<Vec<(String, String)>> {
    let install = repo_root().join(".cache/colcon/install");
    let mut py = Vec::new();
    let mut lib = Vec::new();
    for pkg in ["smoke_seg_msgs", "vision_msgs", "tf2_msgs"] {
        let dir = install.join(pkg);
        if pkg == "tf2_msgs" && !dir.exists() {
            // built from ../shared/peers' sources only: the tests that publish transforms need
            // ../shared, and say so
            continue;
        }
        anyhow::ensure!(
            dir.exists(),
            "{} is missing: run `make setup` (scripts/build_interfaces.sh colcon-builds it)",
            dir.display()
        );
        py.push(dir.join("lib/python3.11/site-packages").display().to_string());
        lib.push(dir.join("lib").display().to_string());
    }
    Ok(vec![("PYTHONPATH".into(), py.join(":")), ("LD_LIBRARY_PATH".into(), lib.join(":"))])
}

/// [`run_python_in_netns`] with extra environment variables.
pub fn run_python_in_netns_with(
    script: &str,
    args: &[&str],
    timeout: std::time::Duration,
    env: &[(String, String)],
) -> Result<String> {
    let out = Command::new("timeout")
        .arg("--signal=KILL")
        .arg(format!("{}", timeout.as_secs()))
        .arg("unshare")
        .arg("-n")
        .arg(python())
        .arg(py_script(script))
        .args(args)
        .env("PYTHONUNBUFFERED", "1")
        .envs(env.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .output()
        .with_context(|| format!("starting {script} in a network namespace"))?;
    stdout_of(script, out)
}

/// The node's log at the default level: no ERROR in normal operation, nothing from its
/// dependencies below WARN, a handful of lines.
pub fn assert_quiet_log(log: &str) {
    let lines: Vec<&str> = log.lines().collect();
    assert!(!lines.iter().any(|l| l.contains(" ERROR ")), "an ERROR in normal operation:\n{log}");
    let foreign_info = |l: &&&str| (l.contains(" INFO ") || l.contains(" DEBUG ")) && !l.contains(" smoke_seg");
    assert!(!lines.iter().any(|l| foreign_info(&l)), "a dependency's INFO at the default level:\n{log}");
    assert!(lines.len() <= 30, "{} log lines:\n{log}", lines.len());
}
