//! `--device`: every command that takes it refuses `cuda` where there is no GPU (or no CUDA
//! libtorch, or no CUDA provider for eval), exits non-zero with the fix and writes nothing;
//! `--device cpu` runs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use smoke_seg_tests::scratch_dir;
use smoke_seg_train::device::{LIBTORCH_DIR, LIBTORCH_HAS_CUDA};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_smoke_seg_train"))
}

/// The stderr of a run that must fail.
fn refused(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "{args:?} ran: {err}");
    assert!(err.contains("--device cuda") && err.contains("--device cpu"), "{args:?}: {err}");
    err
}

#[test]
fn cuda_is_refused_with_the_fix_where_there_is_none_and_cpu_runs() {
    let dir = scratch_dir("device_flag").unwrap();
    let out = dir.join("run");
    let missing = dir.join("missing");
    let m = missing.to_str().unwrap();
    let o = out.to_str().unwrap();
    if tch::Cuda::is_available() {
        eprintln!("this machine has a CUDA GPU: the refusals are not checked here");
    } else {
        let tch_commands: [&[&str]; 3] = [
            &["train", "--images", m, "--boxes", m, "--views", m, "--out", o, "--device", "cuda"],
            &[
                "teach",
                "--teacher",
                "boxsup",
                "--checkpoint",
                m,
                "--boxes",
                m,
                "--images",
                m,
                "--out",
                o,
                "--device",
                "cuda",
            ],
            &["bench-train", "--sizes", "64x64", "--batch", "1", "--device", "cuda"],
        ];
        for args in tch_commands {
            let err = refused(args);
            if LIBTORCH_HAS_CUDA {
                assert!(err.contains("nvidia-smi"), "{err}");
            } else {
                assert!(err.contains("SMOKE_SEG_CUDA=1 scripts/setup.sh") && err.contains(LIBTORCH_DIR), "{err}");
            }
        }
        assert!(!out.exists(), "a refused command wrote {}", out.display());
    }
    if !cfg!(feature = "cuda") {
        let err = refused(&["eval", "--model", m, "--images", m, "--masks", m, "--device", "cuda"]);
        assert!(err.contains("--features cuda") && err.contains("onnxruntime-gpu"), "{err}");
    }
    let o = bin()
        .args(["bench-train", "--sizes", "64x64", "--batch", "1", "--iterations", "1", "--precision", "fp32"])
        .args(["--device", "cpu", "--threads", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("on cpu") && text.contains("images/s"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
