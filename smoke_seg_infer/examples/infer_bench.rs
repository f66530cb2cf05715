//! ONNX Runtime inference alone on an exported model: the baseline of the node benchmark.
//! `cargo run --release -p smoke_seg_infer --example infer_bench -- MODEL H W ITERATIONS THREADS`
//! prints one JSON line: the median and mean milliseconds per frame and frames per second.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use ndarray::Array4;
use smoke_seg_infer::{SessionConfig, SmokeModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() != 5 {
        return Err("usage: infer_bench MODEL HEIGHT WIDTH ITERATIONS THREADS".into());
    }
    let (h, w, n, threads): (usize, usize, usize, usize) = (a[1].parse()?, a[2].parse()?, a[3].parse()?, a[4].parse()?);
    let mut model = SmokeModel::load(a[0].as_ref(), None, &SessionConfig { threads, ..Default::default() })?;
    let x = Array4::<f32>::from_shape_fn((1, 3, h, w), |(_, c, y, x)| ((c * 7 + y * 3 + x) % 17) as f32 / 17.0 - 0.5);
    model.run(x.view())?;
    let mut ms = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        model.run(x.view())?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mean = ms.iter().sum::<f64>() / n as f64;
    ms.sort_by(f64::total_cmp);
    let median = ms[n / 2];
    println!(
        "{{\"height\": {h}, \"width\": {w}, \"median_ms\": {median:.2}, \"mean_ms\": {mean:.2}, \"fps\": {:.3}}}",
        1e3 / mean
    );
    Ok(())
}
