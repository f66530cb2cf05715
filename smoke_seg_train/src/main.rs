//! `smoke_seg_train`: PIDNet training tools. A thin binary over the `smoke_seg_train` library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use smoke_seg_train::commands;
use smoke_seg_train::pidnet::Variant;

#[derive(Parser)]
#[command(name = "smoke_seg_train", version, about = "Train, export and benchmark PIDNet smoke segmentation models")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a freshly initialised checkpoint (safetensors, reference tensor names).
    Init {
        #[arg(long, default_value = "s")]
        variant: Variant,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: i64,
        /// Random BatchNorm statistics (for testing inference and export).
        #[arg(long)]
        random_bn: bool,
        /// Leave out the auxiliary heads (seghead_p, seghead_d), which only training uses.
        #[arg(long)]
        no_aux: bool,
        /// A constant model: main-head output weights zero and this bias, so every pixel's
        /// probability is sigmoid(bias) (a known answer for pipeline tests).
        #[arg(long, allow_hyphen_values = true)]
        output_bias: Option<f64>,
    },
    /// Export a checkpoint's inference graph to ONNX (BatchNorm folded, opset 17).
    Export {
        #[arg(long)]
        checkpoint: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Half-precision weights (for GPU targets); input and output stay float32.
        #[arg(long)]
        fp16: bool,
        /// Recommended threshold stored in the model's metadata.
        #[arg(long)]
        threshold: Option<f32>,
        /// Variant, when the checkpoint does not say (converted reference checkpoints).
        #[arg(long)]
        variant: Option<Variant>,
        /// Load only the tensors that match (for example a backbone-only checkpoint).
        #[arg(long)]
        allow_partial: bool,
    },
    /// Print the parameter counts of PIDNet-S, -M and -L (one class).
    Params,
    /// Turn every image's boxes into a pseudo-mask PNG (resumable: existing masks are kept).
    Teach {
        /// box (filled boxes; more teachers arrive with the teachers issue).
        #[arg(long, default_value = "box")]
        teacher: String,
        /// Folder of Pascal VOC XML files.
        #[arg(long)]
        boxes: PathBuf,
        /// Folder of the images the boxes refer to.
        #[arg(long)]
        images: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// A teacher's masks against human masks (the metrics of the method), as JSON.
    TeacherReport {
        #[arg(long)]
        masks_dir: PathBuf,
        /// Human masks: a folder with masks/ and index.csv (image, source, view).
        #[arg(long)]
        human: PathBuf,
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Time tch against ONNX Runtime on the exported graph, same input, one run.
    Bench {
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
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Init { variant, out, seed, random_bn, no_aux, output_bias } => {
            commands::init(variant, &out, seed, random_bn, !no_aux, output_bias)
        }
        Command::Export { checkpoint, out, fp16, threshold, variant, allow_partial } => {
            commands::export(&checkpoint, &out, fp16, threshold, variant, allow_partial)
        }
        Command::Params => {
            println!("variant  inference      with aux heads");
            for (v, inf, aux) in commands::params() {
                println!("PIDNet-{}  {inf:>12}  {aux:>12}", v.as_str().to_uppercase());
            }
            Ok(())
        }
        Command::Teach { teacher, boxes, images, out } => {
            if teacher != "box" {
                anyhow::bail!("teacher {teacher:?} is not available yet (available: box)");
            }
            let (labelled, skipped) = smoke_seg_train::data::boxes::read_voc_dir(&boxes, &images, "smoke")?;
            for s in &skipped {
                eprintln!("warning: {s}");
            }
            let s = smoke_seg_train::teach::teach(&labelled, &out, |l| Ok(smoke_seg_train::teach::box_mask(l)), true)?;
            for sk in &s.skipped {
                eprintln!("warning: {sk}");
            }
            println!(
                "teach ({teacher}): {} masks written, {} already there, {} label files and {} images skipped; masks in {}",
                s.written,
                s.kept,
                skipped.len(),
                s.skipped.len(),
                out.display()
            );
            Ok(())
        }
        Command::TeacherReport { masks_dir, human, json } => {
            let r = smoke_seg_train::teach::report(&masks_dir, &human, None)?;
            let text = serde_json::to_string_pretty(&r)?;
            println!("{text}");
            if let Some(p) = json {
                std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
            }
            Ok(())
        }
        Command::Bench { variant, sizes, threads, iterations, ort_path, json } => {
            let sizes = sizes.iter().map(|s| commands::parse_size(s)).collect::<Result<Vec<_>>>()?;
            let scratch = commands::scratch_dir();
            std::fs::create_dir_all(&scratch)?;
            let rows = smoke_seg_train::bench::run(variant, &sizes, threads, iterations.max(1), &scratch, ort_path.as_deref());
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
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
