//! The deterministic slice of the fuzz targets that `make test` runs: each target's seeds, then
//! `SMOKE_SEG_FUZZ_CASES` (default 3000) variations of them from a fixed seed, the same on
//! every machine; a panic anywhere fails the test with the case that caused it written to
//! `target/fuzz-slice/<target>-<case>.bin` (feed it to `cargo fuzz run <target> FILE`).
//! The crashes the long runs found stay here as regression cases (`regressions/<target>/`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use smoke_seg_fuzz::{seeds, Mutator, TARGETS};

fn cases() -> usize {
    std::env::var("SMOKE_SEG_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000)
}

fn regressions(target: &str) -> Vec<Vec<u8>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("regressions").join(target);
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(dir).into_iter().flatten().filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort();
    files.iter().filter_map(|p| std::fs::read(p).ok()).collect()
}

/// Runs `f` on `input`; a panic is reported with the input saved for cargo-fuzz.
fn run_case(name: &str, case: usize, f: fn(&[u8]), input: &[u8]) {
    let outcome = std::panic::catch_unwind(|| f(input));
    if outcome.is_err() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-slice");
        let _ = std::fs::create_dir_all(&dir);
        let file = dir.join(format!("{name}-{case}.bin"));
        let _ = std::fs::write(&file, input);
        panic!("fuzz target {name} panicked on case {case} ({} bytes), saved as {}", input.len(), file.display());
    }
}

fn slice(name: &str) {
    let (_, f) = TARGETS.iter().find(|(n, _)| *n == name).expect("target");
    let seeds = seeds(name);
    assert!(!seeds.is_empty(), "{name} has no seeds");
    let fixed = regressions(name);
    for (i, s) in seeds.iter().chain(&fixed).enumerate() {
        run_case(name, i, *f, s);
    }
    let mut m = Mutator::new(name.bytes().map(u64::from).sum());
    for case in 0..cases() {
        let a = &seeds[case % seeds.len()];
        let b = &seeds[(case / seeds.len() + 1) % seeds.len()];
        let input = m.mutate(a, b);
        run_case(name, seeds.len() + fixed.len() + case, *f, &input);
    }
}

#[test]
fn every_target_is_in_the_slice() {
    let names: Vec<&str> = TARGETS.iter().map(|(n, _)| *n).collect();
    let here = include_str!("slice.rs");
    for n in names {
        assert!(here.contains(&format!("fn {n}()")), "no slice test for target {n}");
        assert!(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fuzz/fuzz_targets/{n}.rs")).exists(),
            "no cargo-fuzz target for {n}"
        );
    }
}

#[test]
fn image_cdr() {
    slice("image_cdr");
}

#[test]
fn compressed_cdr() {
    slice("compressed_cdr");
}

#[test]
fn camera_info_cdr() {
    slice("camera_info_cdr");
}

#[test]
fn pose_cdr() {
    slice("pose_cdr");
}

#[test]
fn raw_image() {
    slice("raw_image");
}

#[test]
fn compressed_bytes() {
    slice("compressed_bytes");
}

#[test]
fn params_yaml() {
    slice("params_yaml");
}

#[test]
fn bag() {
    slice("bag");
}

#[test]
fn service_requests_cdr() {
    slice("service_requests_cdr");
}

#[test]
fn the_mutator_is_deterministic_and_changes_its_input() {
    let seed = b"0123456789abcdef".to_vec();
    let (mut a, mut b) = (Mutator::new(7), Mutator::new(7));
    let runs: Vec<Vec<u8>> = (0..50).map(|_| a.mutate(&seed, b"xyz")).collect();
    assert_eq!(runs, (0..50).map(|_| b.mutate(&seed, b"xyz")).collect::<Vec<_>>());
    assert!(runs.iter().filter(|r| **r != seed).count() > 40);
}
