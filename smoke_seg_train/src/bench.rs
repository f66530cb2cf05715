//! `smoke_seg_train bench`: PIDNet inference in tch (eval, no grad) against ONNX Runtime on the
//! exported file, on the same random input, in one run, with the same thread count.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use ndarray::Array4;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::randomize_batchnorm;
use crate::onnx::{export_pidnet, write_model, ExportOptions};
use crate::pidnet::{PidNet, Variant};

/// One size's timings.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub variant: String,
    pub height: i64,
    pub width: i64,
    pub threads: usize,
    pub iterations: usize,
    pub tch_ms_median: f64,
    pub ort_ms_median: f64,
    /// tch time / ONNX Runtime time: above 1 means ONNX Runtime is faster.
    pub ort_speedup: f64,
    pub max_abs_diff: f32,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `iterations` runs of each engine after one warm-up, alternating engines each
/// iteration so drifts in machine load hit both alike.
pub fn run(
    variant: Variant,
    sizes: &[(i64, i64)],
    threads: usize,
    iterations: usize,
    scratch: &Path,
    ort_path: Option<&Path>,
) -> Result<Vec<BenchRow>> {
    tch::set_num_threads(threads as i32);
    let vs = VarStore::new(Device::Cpu);
    let net = PidNet::new(&vs.root(), variant, false);
    randomize_batchnorm(&net, &vs, 1);
    let model_path = scratch.join(format!("bench_pidnet_{variant}.onnx"));
    write_model(&export_pidnet(&net, &ExportOptions::default())?, &model_path)?;
    let mut model = smoke_seg_infer::SmokeModel::load(
        &model_path,
        ort_path,
        &smoke_seg_infer::SessionConfig { threads, ..Default::default() },
    )
    .with_context(|| format!("opening {}", model_path.display()))?;

    let mut rows = Vec::new();
    for &(h, w) in sizes {
        tch::manual_seed(h * 7 + w);
        let x = Tensor::randn([1, 3, h, w], (Kind::Float, Device::Cpu));
        let data = Vec::<f32>::try_from(&x.view([-1]))?;
        let arr = Array4::from_shape_vec((1, 3, h as usize, w as usize), data)?;
        // warm-up (also the parity figure)
        let t_prob = net.smoke_prob(&x);
        let o_prob = model.run(arr.view())?;
        let t_vec = Vec::<f32>::try_from(&t_prob.view([-1]))?;
        let max_abs_diff = t_vec.iter().zip(o_prob.iter()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let (mut tt, mut to) = (Vec::new(), Vec::new());
        for _ in 0..iterations {
            let s = Instant::now();
            let _ = net.smoke_prob(&x);
            tt.push(s.elapsed().as_secs_f64() * 1e3);
            let s = Instant::now();
            let _ = model.run(arr.view())?;
            to.push(s.elapsed().as_secs_f64() * 1e3);
        }
        let (tm, om) = (median(tt), median(to));
        rows.push(BenchRow {
            variant: variant.to_string(),
            height: h,
            width: w,
            threads,
            iterations,
            tch_ms_median: tm,
            ort_ms_median: om,
            ort_speedup: tm / om,
            max_abs_diff,
        });
    }
    Ok(rows)
}

/// How a benchmarked training step runs.
#[derive(Clone, Copy, Debug)]
pub struct StepOptions {
    pub precision: crate::train::TrainPrecision,
    pub channels_last: bool,
    pub freeze_to_stride: i64,
    pub device: Device,
}

/// Median seconds of one training step of `arch` (PIDNet with auxiliary heads) at batch `b`
/// and `h` x `w` (forward in train mode, the distillation loss, backward, AdamW), with the
/// convolutions in `precision`, and images per second from it. One warm-up step first.
pub fn train_step(
    arch: crate::net::Arch,
    opts: StepOptions,
    b: i64,
    (h, w): (i64, i64),
    iterations: usize,
) -> anyhow::Result<(f64, f64)> {
    use crate::train::{loss, optim::AdamW};
    tch::manual_seed(0);
    let vs = tch::nn::VarStore::new(opts.device);
    let mut net = crate::net::Net::new(&vs.root(), arch, true);
    net.freeze_to_stride(opts.freeze_to_stride);
    crate::layers::set_bf16_convolutions(opts.precision == crate::train::TrainPrecision::Bf16);
    crate::layers::set_channels_last(opts.channels_last);
    let mut opt = AdamW::new(&vs, 1e-4, 1e-2);
    let x = crate::train::random_batch(b, h, w).to_device(opts.device);
    let masks = Tensor::rand([b, 1, h, w], (Kind::Float, opts.device)).gt(0.9).to_kind(Kind::Float);
    let weights = loss::DistillWeights::default();
    let mut times = Vec::new();
    for i in 0..=iterations {
        let t0 = std::time::Instant::now();
        let out = net.forward(&x, true);
        let l = loss::distillation_loss(&out, &masks, &masks, &weights);
        opt.zero_grad();
        l.total.backward();
        opt.step();
        crate::device::synchronize(opts.device);
        if i > 0 {
            times.push(t0.elapsed().as_secs_f64());
        }
    }
    crate::layers::set_bf16_convolutions(false);
    crate::layers::set_channels_last(false);
    let med = median(times);
    Ok((med, b as f64 / med))
}
