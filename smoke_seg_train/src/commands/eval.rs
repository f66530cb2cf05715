//! `eval`: an exported model measured through the node's pre- and post-processing; its flags
//! and its body.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(long)]
    model: PathBuf,
    /// Image folders, searched in order (repeat the flag).
    #[arg(long, required = true)]
    images: Vec<PathBuf>,
    /// Human masks folder (<name>.png).
    #[arg(long)]
    masks: PathBuf,
    /// index.csv (image, source, view): which masks and their source.
    #[arg(long)]
    index: Option<PathBuf>,
    /// Only the validation views of a training run (its split.json), with views.csv.
    #[arg(long, requires = "views")]
    split: Option<PathBuf>,
    #[arg(long)]
    views: Option<PathBuf>,
    /// With --split: the views the run held back from selection (`train --holdout-views`)
    /// instead of its validation views.
    #[arg(long, requires = "split")]
    holdout: bool,
    /// A folder of smokeless images (repeatable).
    #[arg(long)]
    smokeless: Vec<PathBuf>,
    /// A FIgLib scene folder: its frames with a negative offset are smokeless (repeatable).
    #[arg(long)]
    smokeless_figlib: Vec<PathBuf>,
    /// Model input size HxW.
    #[arg(long, default_value = "480x640")]
    size: String,
    /// Probability threshold (default: the model's metadata).
    #[arg(long)]
    threshold: Option<f32>,
    /// Smallest region counted as a detection, as a share of the image (the node's default).
    #[arg(long, default_value_t = smoke_seg_infer::postprocess::PostConfig::default().min_area_fraction)]
    min_area: f32,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Where ONNX Runtime runs the model: cuda takes its CUDA provider (a build with
    /// `--features cuda` and a GPU libonnxruntime in --ort-path); auto takes it there when a GPU
    /// is visible, else the CPU.
    #[arg(long, value_enum, default_value_t)]
    device: crate::device::DeviceChoice,
    #[arg(long)]
    ort_path: Option<PathBuf>,
    #[arg(long)]
    json: Option<PathBuf>,
    /// Contact sheet of overlays (prediction red, human outline green).
    #[arg(long)]
    gallery: Option<PathBuf>,
    /// Another model (for example the fp32 export of an int8 one): the IoU of its masks with
    /// this model's on the labelled images goes into the report as `agreement`.
    #[arg(long)]
    compare_to: Option<PathBuf>,
}

pub fn eval(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        model,
        images,
        masks,
        index,
        split,
        views,
        holdout,
        smokeless,
        smokeless_figlib,
        size,
        threshold,
        min_area,
        threads,
        device,
        ort_path,
        json,
        gallery,
        compare_to,
    } = args;
    let provider = device.execution_provider()?;
    let (h, w) = super::parse_size(&size)?;
    let only = match (&split, &views) {
        (Some(s), Some(v)) => {
            Some(crate::teach::split_view_names(s, v, if holdout { "holdout_views" } else { "val_views" })?)
        }
        _ => None,
    };
    let cfg = crate::eval::EvalConfig {
        model,
        images,
        masks,
        index,
        only,
        smokeless,
        smokeless_figlib,
        size: (h as usize, w as usize),
        threshold,
        min_area_fraction: min_area,
        threads,
        provider,
        ort_path,
        gallery: gallery.clone(),
        compare_to,
    };
    let r = crate::eval::evaluate(&cfg)?;
    let text = serde_json::to_string_pretty(&r)?;
    println!("{text}");
    if let Some(p) = json {
        std::fs::write(&p, &text).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(g) = gallery {
        eprintln!("wrote {}", g.display());
    }
    Ok(())
}
