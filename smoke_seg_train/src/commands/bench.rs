//! `bench-train` (images per second of a training step) and `bench` (tch against ONNX Runtime
//! on the exported graph): their flags and their bodies.

use std::path::PathBuf;

use anyhow::Result;

use crate::net::Arch;
use crate::pidnet::Variant;
use crate::train::TrainPrecision;

#[derive(clap::Args)]
pub struct BenchTrainArgs {
    /// s, m, l (PIDNet) or lite0, lite1, lite2 (EfficientNet-Lite + FPN).
    #[arg(long, default_value = "s")]
    variant: Arch,
    /// The precisions to time, side by side in this run (each row also gives its speed-up over
    /// the first).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "fp32,bf16")]
    precision: Vec<TrainPrecision>,
    /// bf16 convolutions on channels-last tensors (default: on for PIDNet, off for Lite).
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    channels_last: Option<bool>,
    /// EfficientNet-Lite: stem and stages up to this output stride frozen (0: none).
    #[arg(long, default_value_t = 0)]
    freeze_to_stride: i64,
    #[arg(long, default_value_t = 16)]
    batch: i64,
    #[arg(long, value_delimiter = ',', default_value = "480x640,320x320")]
    sizes: Vec<String>,
    #[arg(long, default_value_t = 3)]
    iterations: usize,
    #[arg(long)]
    threads: Option<usize>,
    /// Where the steps run (auto: a CUDA GPU when libtorch sees one).
    #[arg(long, value_enum, default_value_t)]
    device: crate::device::DeviceChoice,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    #[arg(long, default_value = "s")]
    variant: Variant,
    /// Input sizes, HxW, multiples of 8.
    #[arg(long, value_delimiter = ',', default_value = "576x1024,1080x1920")]
    sizes: Vec<String>,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// libonnxruntime.so.1.31.1 to load (default: ORT_DYLIB_PATH, then the setup's copy).
    #[arg(long)]
    ort_path: Option<PathBuf>,
    /// Also write the rows as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn bench_train(args: BenchTrainArgs) -> Result<()> {
    let BenchTrainArgs {
        variant,
        precision,
        channels_last,
        freeze_to_stride,
        batch,
        sizes,
        iterations,
        threads,
        device,
    } = args;
    let device = device.resolve()?;
    if let Some(t) = threads {
        tch::set_num_threads(t as i32);
    }
    let sizes = sizes.iter().map(|s| super::parse_size(s)).collect::<Result<Vec<_>>>()?;
    println!(
        "{} training step (forward, loss, backward, AdamW), batch {batch}, on {}, {} threads:",
        variant.title(),
        crate::device::describe(device),
        tch::get_num_threads()
    );
    for (h, w) in sizes {
        let mut first = None;
        for &p in &precision {
            let channels_last = channels_last.unwrap_or_else(|| crate::train::default_channels_last(variant, p));
            let opts = crate::bench::StepOptions { precision: p, channels_last, freeze_to_stride, device };
            let (secs, ips) = crate::bench::train_step(variant, opts, batch, (h, w), iterations.max(1))?;
            let speedup = ips / *first.get_or_insert(ips);
            let layout = if channels_last && p == TrainPrecision::Bf16 { ", channels-last" } else { "" };
            println!(
                "{h}x{w} {p:?}{layout}: {secs:.2} s a step (median of {iterations}), {ips:.2} images/s, {speedup:.2}x"
            );
        }
    }
    Ok(())
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let BenchArgs { variant, sizes, threads, iterations, ort_path, json } = args;
    let sizes = sizes.iter().map(|s| super::parse_size(s)).collect::<Result<Vec<_>>>()?;
    let scratch = super::scratch_dir();
    std::fs::create_dir_all(&scratch)?;
    let rows = crate::bench::run(variant, &sizes, threads, iterations.max(1), &scratch, ort_path.as_deref());
    let _ = std::fs::remove_dir_all(&scratch);
    let rows = rows?;
    println!("PIDNet-{} inference, {threads} threads, median of {iterations}:", variant.as_str().to_uppercase());
    println!("{:>10}  {:>10}  {:>10}  {:>12}  {:>10}", "size", "tch ms", "ORT ms", "tch/ORT", "max |diff|");
    for r in &rows {
        println!(
            "{:>10}  {:>10.1}  {:>10.1}  {:>12.2}  {:>10.2e}",
            format!("{}x{}", r.height, r.width),
            r.tch_ms_median,
            r.ort_ms_median,
            r.ort_speedup,
            r.max_abs_diff
        );
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_vec_pretty(&rows)?)?;
    }
    Ok(())
}
