//! `smoke_seg_train`: PIDNet training tools. A thin binary over the `smoke_seg_train` library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use smoke_seg_train::commands;
use smoke_seg_train::net::Arch;
use smoke_seg_train::pidnet::Variant;
use smoke_seg_train::train::TrainPrecision;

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
        /// fp32; fp16 weights (for GPU targets); or int8: static QDQ quantization calibrated on
        /// --calibration (input and output stay float32 in all three).
        #[arg(long, value_enum, default_value = "fp32")]
        precision: commands::ExportPrecision,
        /// The same as --precision fp16.
        #[arg(long, conflicts_with = "precision")]
        fp16: bool,
        /// Folder of camera frames whose activation ranges calibrate an int8 export.
        #[arg(long, required_if_eq("precision", "int8"))]
        calibration: Option<PathBuf>,
        /// How many of the folder's images (evenly spaced over its sorted names).
        #[arg(long, default_value_t = 24)]
        calibration_images: usize,
        /// Model input size the calibration images are resized to (the node's default).
        #[arg(long, default_value = "576x1024")]
        calibration_size: String,
        /// libonnxruntime for calibration (default: as the node finds it).
        #[arg(long)]
        ort_path: Option<PathBuf>,
        /// Recommended threshold stored in the model's metadata.
        #[arg(long)]
        threshold: Option<f32>,
        /// Architecture, when the checkpoint does not say (converted reference checkpoints).
        #[arg(long)]
        variant: Option<Arch>,
        /// Load only the tensors that match (for example a backbone-only checkpoint).
        #[arg(long)]
        allow_partial: bool,
    },
    /// Print the parameter counts of PIDNet-S, -M and -L (one class).
    Params,
    /// Turn every image's boxes into a pseudo-mask PNG (resumable: existing masks are kept).
    Teach(TeachArgs),
    /// A teacher's masks against human masks (the metrics of the method), as JSON.
    TeacherReport(TeacherReportArgs),
    /// Train a PIDNet: distil a teacher's masks (--masks), or learn from boxes alone (--boxes,
    /// box supervision: the boxsup teacher). Resumable; writes metrics.csv, curves.png and
    /// model.onnx into --out.
    Train(Box<TrainArgs>),
    /// Measure an exported model the way the method reports it, through the node's pre- and
    /// post-processing: mIoU, accuracy, precision, recall, F1 (overall, per source) and the
    /// false-positive rate on smokeless images.
    Eval(EvalArgs),
    /// Images per second of a PIDNet training step (forward, loss, backward, AdamW) in tch.
    BenchTrain(BenchTrainArgs),
    /// Time tch against ONNX Runtime on the exported graph, same input, one run.
    Bench(BenchArgs),
    /// Validation mIoU against cumulative training hours for one or more runs (their
    /// metrics.csv and timing.csv), as a PNG chart, one line per run.
    HoursCurve {
        /// LABEL=RUN_DIR, or LABEL=RUN_DIR@COLUMN for a run whose metrics.csv names the
        /// whole prediction's mIoU otherwise (repeat the flag).
        #[arg(long = "run", required = true)]
        runs: Vec<String>,
        /// The metrics.csv column to plot.
        #[arg(long, default_value = "val_miou_detector")]
        column: String,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
struct TeachArgs {
    /// box (filled boxes), boxsup (a box-supervised PIDNet-M/L: --checkpoint) or sam
    /// (box-prompted Segment Anything in ONNX: --sam-encoder, --sam-decoder).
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
    /// boxsup: the trained teacher (best.safetensors of `train --boxes`).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// boxsup: share of a box the network must fill, else the box is used.
    #[arg(long, default_value_t = 0.3)]
    min_fill: f32,
    /// boxsup: probability above which a pixel is smoke.
    #[arg(long, default_value_t = 0.5)]
    boxsup_threshold: f32,
    /// boxsup: smallest side of the window the network sees around each box (whole frames:
    /// at least the image's larger side).
    #[arg(long, default_value_t = 192)]
    window: u32,
    /// sam: the image encoder and prompt decoder ONNX files.
    #[arg(long)]
    sam_encoder: Option<PathBuf>,
    #[arg(long)]
    sam_decoder: Option<PathBuf>,
    /// sam: margin around each box (share of its size) its mask is clipped to.
    #[arg(long, default_value_t = 0.1)]
    margin: f32,
    /// sam: prompts per box; above 1, corners are jittered and pixels take the majority vote.
    #[arg(long, default_value_t = 1)]
    prompts: usize,
    /// sam: largest corner shift of a jittered prompt (share of the box size).
    #[arg(long, default_value_t = 0.1)]
    jitter: f32,
    /// libonnxruntime.so.1.31.1 to load (default: ORT_DYLIB_PATH, then the setup's copy).
    #[arg(long)]
    ort_path: Option<PathBuf>,
    /// boxsup: also write the network's probabilities inside the boxes to --out/soft/ (for
    /// `train --soft-targets`).
    #[arg(long)]
    soft: bool,
}

#[derive(clap::Args)]
struct TeacherReportArgs {
    #[arg(long)]
    masks_dir: PathBuf,
    /// Human masks: a folder with masks/ and index.csv (image, source, view).
    #[arg(long)]
    human: PathBuf,
    /// Only the validation views of a training run (its split.json), with views.csv.
    #[arg(long, requires = "views")]
    split: Option<PathBuf>,
    #[arg(long)]
    views: Option<PathBuf>,
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overlay gallery PNG (teacher mask red, human outline green).
    #[arg(long)]
    gallery: Option<PathBuf>,
    /// Image folders for the gallery (default: <human>/images and ../afm/images beside it).
    #[arg(long)]
    images: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct EvalArgs {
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
    #[arg(long, default_value_t = 1e-4)]
    min_area: f32,
    #[arg(long, default_value_t = 2)]
    threads: usize,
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

#[derive(clap::Args)]
struct BenchTrainArgs {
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
}

#[derive(clap::Args)]
struct BenchArgs {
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

#[derive(clap::Args)]
struct TrainArgs {
    /// Folder of the training images.
    #[arg(long)]
    images: PathBuf,
    /// Teacher masks (one PNG per image): distillation.
    #[arg(long, conflicts_with = "boxes", required_unless_present = "boxes")]
    masks: Option<PathBuf>,
    /// Pascal VOC boxes: box supervision (projection + pairwise losses), the boxsup teacher.
    #[arg(long)]
    boxes: Option<PathBuf>,
    /// views.csv (image,view): the validation split is by camera view.
    #[arg(long)]
    views: PathBuf,
    /// Run directory (checkpoints, metrics.csv, curves.png, model.onnx).
    #[arg(long)]
    out: PathBuf,
    /// s, m, l (PIDNet) or lite0, lite1, lite2 (EfficientNet-Lite encoder + FPN decoder).
    #[arg(long, default_value = "s")]
    variant: Arch,
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    #[arg(long, default_value_t = 16)]
    batch_size: usize,
    #[arg(long, default_value_t = 1e-4)]
    lr: f64,
    /// Learning-rate schedule: poly (lr · (1 - step/steps)^0.9, PIDNet's) or constant.
    #[arg(long, value_enum, default_value_t)]
    lr_schedule: smoke_seg_train::train::LrSchedule,
    #[arg(long, default_value_t = 1e-2)]
    weight_decay: f64,
    /// Training crop HxW, or "full" for whole images (the method's choice). Crops around the
    /// smoke are cheaper and keep its detail, and suit a teacher that runs on windows around
    /// boxes; a student that will see whole frames learns from whole frames (trained on crops,
    /// its pyramid pooling saw another context and it found nothing on whole frames).
    #[arg(long, default_value = "full")]
    crop: String,
    /// Share of crops that contain smoke (a random point of a random box or teacher region).
    #[arg(long, default_value_t = 0.75)]
    anchored: f64,
    /// Turn augmentation off.
    #[arg(long)]
    no_augment: bool,
    /// λ0..λ3 of the distillation loss: P-branch BCE, boundary, main BCE, BAS (0 turns a term off).
    #[arg(long, default_value_t = 0.4)]
    lambda0: f64,
    #[arg(long, default_value_t = 20.0)]
    lambda1: f64,
    #[arg(long, default_value_t = 1.0)]
    lambda2: f64,
    #[arg(long, default_value_t = 1.0)]
    lambda3: f64,
    /// BAS threshold on sigmoid(boundary logit).
    #[arg(long, default_value_t = 0.8)]
    bas_threshold: f64,
    /// BCE positive weight.
    #[arg(long, default_value_t = 2.5)]
    pos_weight: f64,
    /// What the BAS sum is divided by: `all` the batch's pixels (the method's code) or the
    /// `selected` ones (PIDNet's reference; the shipped student's choice).
    #[arg(long, value_enum, default_value = "all")]
    bas_norm: smoke_seg_train::train::loss::BasNorm,
    /// Distillation: weight W in (0, 1] of the teacher's probabilities (`<masks>/soft/`, written
    /// by `teach --soft`) in the segmentation targets, (1 - W) mask + W probability.
    #[arg(long, default_value_t = 0.0)]
    soft_targets: f64,
    /// Box supervision: weight of the pairwise colour-affinity term, and the steps it ramps in over.
    #[arg(long, default_value_t = 1.0)]
    pairwise_weight: f64,
    #[arg(long, default_value_t = 100)]
    pairwise_warmup: usize,
    /// Share of images (whole camera views) held out for validation; 0 validates on the training images.
    #[arg(long, default_value_t = 0.2)]
    val_fraction: f64,
    /// Initialisation, sampling and augmentation seed; also the split's unless --split-seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seed of the train/validation split by view (default: --seed), so that runs of several
    /// seeds can be scored on the same validation views.
    #[arg(long)]
    split_seed: Option<u64>,
    /// Human masks for validation (a folder with masks/ or of PNGs); picks the best epoch.
    #[arg(long)]
    human_masks: Option<PathBuf>,
    /// Initial weights (safetensors by reference names, e.g. converted ImageNet PIDNet weights).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Only the first N training / validation images.
    #[arg(long)]
    max_train: Option<usize>,
    #[arg(long)]
    max_val: Option<usize>,
    /// libtorch threads (default: libtorch's choice).
    #[arg(long)]
    threads: Option<usize>,
    /// Training batches over which BatchNorm statistics are re-estimated before each
    /// validation (PreciseBN; 0 keeps the running averages).
    #[arg(long, default_value_t = 8)]
    precise_bn: usize,
    /// Do not export the best checkpoint to model.onnx at the end.
    #[arg(long)]
    no_export: bool,
    /// Stop after epoch N; the learning-rate schedule still spans --epochs (to rerun a run's
    /// first epochs and compare their metrics.csv rows).
    #[arg(long)]
    stop_after: Option<usize>,
    /// Heads' output convolutions of a fresh run: `prior` (small weights, bias of probability
    /// 0.01; sigmoid losses learn at once) or `reference` (PIDNet's Kaiming init).
    #[arg(long, value_enum, default_value = "prior")]
    head_init: smoke_seg_train::train::HeadInit,
    /// Convolutions in bf16 (mixed precision; fp32 weights, BatchNorm, optimiser and losses) or
    /// fp32. Default: bf16 where the CPU has native bf16 (AVX-512 BF16 or AMX), else fp32.
    #[arg(long, value_enum)]
    precision: Option<TrainPrecision>,
    /// EfficientNet-Lite variants: the encoder's ImageNet weights (safetensors of
    /// scripts/convert_effnet.py; `make setup` writes .cache/pretrained/efficientnet-lite0.safetensors).
    #[arg(long)]
    pretrained: Option<PathBuf>,
    /// A folder of smokeless images mixed into training with all-background targets (hard
    /// negatives; a FIgLib scene folder gives its frames before ignition). Repeatable.
    #[arg(long)]
    negatives: Vec<PathBuf>,
    /// Negative draws per epoch as a share of the training images.
    #[arg(long, default_value_t = 0.15)]
    negative_share: f64,
    /// Box supervision: weight of a BCE towards background outside every box (0: off).
    #[arg(long, default_value_t = 0.0)]
    outside_weight: f64,
    /// Box supervision: pick the best epoch by the mask inside the boxes (teacher) or by the
    /// whole prediction (detector), both against the human masks.
    #[arg(long, value_enum, default_value_t)]
    best_by: smoke_seg_train::train::BestBy,
    /// EfficientNet-Lite: keep the stem and the stages up to this output stride frozen at their
    /// ImageNet weights (2, 4, 8, 16; 0 trains everything).
    #[arg(long, default_value_t = 0)]
    freeze_to_stride: i64,
    /// bf16 convolutions on channels-last tensors (default: on for PIDNet with bf16, 1.4x faster
    /// here; off for Lite, whose depthwise backward is slower so).
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    channels_last: Option<bool>,
    /// The resolution schedule: FROM:SIZE entries (SIZE HxW or "full"); from epoch FROM on, the
    /// draws are SIZE instead of --crop. "9:full" trains the last epochs of a 10-epoch run on
    /// whole frames.
    #[arg(long, value_delimiter = ',')]
    crop_schedule: Vec<String>,
    /// Batches prepared ahead on a second thread, overlapping the training step (0: in turn;
    /// the numbers are the same either way). Off by default: with libtorch's threads on every
    /// core the extra thread stalls them (2 cores: 4.9 images/s in turn, 1.9 with 2 ahead);
    /// it pays where --threads leaves a core free.
    #[arg(long, default_value_t = 0)]
    prefetch: usize,
    /// Validation images per forward pass (1 was measured fastest on 2 cores: 17.8 s for 96
    /// images one by one, 22.8 s in batches of 8).
    #[arg(long, default_value_t = 1)]
    val_batch: usize,
    /// A PIDNet's first --mimic-epochs train its backbone to reproduce this ImageNet encoder's
    /// feature maps at strides 8 and 16 (lite0, lite1, lite2; --pretrained gives its weights),
    /// then the run goes on with its own loss.
    #[arg(long)]
    mimic: Option<Arch>,
    /// Epochs of --mimic at the start of the run.
    #[arg(long, default_value_t = 1)]
    mimic_epochs: usize,
    /// Write a PNG grid of N augmented samples to --out/augment.png and stop.
    #[arg(long)]
    show_augment: Option<usize>,
}

impl TrainArgs {
    fn into_config(self) -> Result<(smoke_seg_train::train::TrainConfig, bool, Option<usize>)> {
        use smoke_seg_train::train::{loss, Target, TrainConfig};
        let crop = parse_crop(&self.crop).with_context(|| format!("--crop {}", self.crop))?;
        let crop_schedule = self
            .crop_schedule
            .iter()
            .map(|e| parse_crop_stage(e).with_context(|| format!("--crop-schedule {e}")))
            .collect::<Result<Vec<_>>>()?;
        if !(0.0..1.0).contains(&self.val_fraction) {
            anyhow::bail!("--val-fraction {} must be in [0, 1)", self.val_fraction);
        }
        if self.epochs == 0 || self.batch_size == 0 {
            anyhow::bail!("--epochs and --batch-size must be at least 1");
        }
        if !(0.0..=4.0).contains(&self.negative_share) {
            anyhow::bail!("--negative-share {} must be in [0, 4]", self.negative_share);
        }
        if self.stop_after == Some(0) {
            anyhow::bail!("--stop-after must be at least 1 (it is the last epoch to train)");
        }
        if !(0.0..=1.0).contains(&self.soft_targets) {
            anyhow::bail!("--soft-targets {} must be in [0, 1]", self.soft_targets);
        }
        if self.soft_targets > 0.0 && self.masks.is_none() {
            anyhow::bail!("--soft-targets distils a teacher's probabilities: it takes --masks, not --boxes");
        }
        let precision = self.precision.unwrap_or_else(smoke_seg_train::train::TrainPrecision::best_available);
        let (pretrained, mimic) = match self.mimic {
            None => (self.pretrained, None),
            Some(teacher) => {
                let weights = self.pretrained.context(
                    "--mimic needs the encoder's ImageNet weights: --pretrained .cache/pretrained/efficientnet-lite0.safetensors",
                )?;
                if self.mimic_epochs >= self.epochs {
                    anyhow::bail!(
                        "--mimic-epochs {} leaves none of --epochs {} to train",
                        self.mimic_epochs,
                        self.epochs
                    );
                }
                let m = smoke_seg_train::train::mimic::MimicConfig { teacher, weights, epochs: self.mimic_epochs };
                (None, Some(m))
            }
        };
        let target = match (self.masks, self.boxes) {
            (Some(m), None) => Target::Masks(m),
            (None, Some(b)) => Target::Boxes(b),
            _ => anyhow::bail!("give exactly one of --masks (distillation) and --boxes (box supervision)"),
        };
        let cfg = TrainConfig {
            images: self.images,
            target,
            views: self.views,
            out: self.out,
            variant: self.variant,
            epochs: self.epochs,
            batch_size: self.batch_size,
            lr: self.lr,
            lr_schedule: self.lr_schedule,
            weight_decay: self.weight_decay,
            crop,
            anchored: self.anchored,
            augment: !self.no_augment,
            distill: loss::DistillWeights {
                lambda: [self.lambda0, self.lambda1, self.lambda2, self.lambda3],
                t: self.bas_threshold,
                pos_weight: self.pos_weight,
                bas_norm: self.bas_norm,
                soft: self.soft_targets,
            },
            boxsup: loss::BoxSupWeights {
                pairwise: self.pairwise_weight,
                outside: self.outside_weight,
                ..Default::default()
            },
            pairwise_warmup: self.pairwise_warmup,
            val_fraction: self.val_fraction,
            seed: self.seed,
            split_seed: self.split_seed,
            human_masks: self.human_masks,
            init: self.init,
            max_train: self.max_train,
            max_val: self.max_val,
            threads: self.threads,
            export: !self.no_export,
            precise_bn: self.precise_bn,
            stop_after: self.stop_after,
            head_init: self.head_init,
            precision,
            pretrained,
            negative_share: if self.negatives.is_empty() { 0.0 } else { self.negative_share },
            freeze_stride: self.freeze_to_stride,
            channels_last: self
                .channels_last
                .unwrap_or_else(|| smoke_seg_train::train::default_channels_last(self.variant, precision)),
            best_by: self.best_by,
            negatives: self.negatives,
            crop_schedule,
            prefetch: self.prefetch,
            val_batch: self.val_batch,
            mimic,
        };
        Ok((cfg, self.resume, self.show_augment))
    }
}

/// A crop size "HxW", or "full" (whole images: `None`).
fn parse_crop(s: &str) -> Result<Option<(u32, u32)>> {
    if s == "full" {
        return Ok(None);
    }
    let (h, w) = commands::parse_size(s)?;
    Ok(Some((h as u32, w as u32)))
}

/// One `--crop-schedule` entry, "FROM:SIZE".
fn parse_crop_stage(s: &str) -> Result<smoke_seg_train::train::CropStage> {
    let (from, size) = s.split_once(':').context("expected FROM:SIZE, for example 9:full or 7:480x640")?;
    let from_epoch: usize = from.trim().parse().with_context(|| format!("{from:?} is not an epoch number"))?;
    if from_epoch == 0 {
        anyhow::bail!("epochs count from 1");
    }
    Ok(smoke_seg_train::train::CropStage { from_epoch, crop: parse_crop(size.trim())? })
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Init { variant, out, seed, random_bn, no_aux, output_bias } => {
            commands::init(variant, &out, seed, random_bn, !no_aux, output_bias)
        }
        Command::Export {
            checkpoint,
            out,
            precision,
            fp16,
            calibration,
            calibration_images,
            calibration_size,
            ort_path,
            threshold,
            variant,
            allow_partial,
        } => {
            let precision = if fp16 { commands::ExportPrecision::Fp16 } else { precision };
            let size = commands::parse_size(&calibration_size)
                .with_context(|| format!("--calibration-size {calibration_size}"))?;
            let calibration =
                calibration.map(|dir| commands::Calibration { dir, images: calibration_images, size, ort_path });
            commands::export(&checkpoint, &out, precision, calibration.as_ref(), threshold, variant, allow_partial)
        }
        Command::Params => {
            println!("variant  inference      with aux heads");
            for (v, inf, aux) in commands::params() {
                println!("PIDNet-{}  {inf:>12}  {aux:>12}", v.as_str().to_uppercase());
            }
            Ok(())
        }
        Command::Teach(args) => teach(args),
        Command::TeacherReport(args) => teacher_report(args),
        Command::Train(args) => {
            let (cfg, resume, show) = args.into_config()?;
            match show {
                Some(n) => {
                    std::fs::create_dir_all(&cfg.out)?;
                    let path = cfg.out.join("augment.png");
                    smoke_seg_train::train::show_augment(&cfg, n, &path)?;
                    println!("wrote {}", path.display());
                    Ok(())
                }
                None => smoke_seg_train::train::train(cfg, resume),
            }
        }
        Command::Eval(args) => eval(args),
        Command::BenchTrain(args) => bench_train(args),
        Command::Bench(args) => bench(args),
        Command::HoursCurve { runs, column, out } => {
            let runs = runs
                .iter()
                .map(|r| match r.split_once('=') {
                    Some((label, rest)) => {
                        let (dir, col) = match rest.rsplit_once('@') {
                            Some((d, c)) => (d, Some(c.to_string())),
                            None => (rest, None),
                        };
                        Ok((label.to_string(), PathBuf::from(dir), col))
                    }
                    None => anyhow::bail!("--run {r}: expected LABEL=RUN_DIR[@COLUMN]"),
                })
                .collect::<Result<Vec<_>>>()?;
            for (label, points) in commands::hours_curve(&runs, &column, &out)? {
                let text: Vec<String> = points.iter().map(|(h, m)| format!("{h:.2} h {m:.3}")).collect();
                println!("{label}: {}", text.join(", "));
            }
            println!("wrote {}", out.display());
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

fn teach(args: TeachArgs) -> Result<()> {
    let TeachArgs {
        teacher,
        boxes,
        images,
        out,
        checkpoint,
        min_fill,
        boxsup_threshold,
        window,
        sam_encoder,
        sam_decoder,
        margin,
        prompts,
        jitter,
        ort_path,
        soft,
    } = args;
    if soft && teacher != "boxsup" {
        anyhow::bail!("--soft writes a network's probabilities: it takes --teacher boxsup, not {teacher}");
    }
    use smoke_seg_train::teach;
    let (labelled, skipped) = smoke_seg_train::data::boxes::read_voc_dir(&boxes, &images, "smoke")?;
    for s in &skipped {
        eprintln!("warning: {s}");
    }
    let s = match teacher.as_str() {
        "box" => teach::teach(&labelled, &out, |l| Ok(teach::box_mask(l).into()), false, true)?,
        "boxsup" => {
            let ck = checkpoint.context(
                "--teacher boxsup needs --checkpoint (best.safetensors of `smoke_seg_train train --boxes ...`)",
            )?;
            let t = teach::boxsup::BoxSupTeacher::load(
                &ck,
                teach::boxsup::BoxSupConfig { min_fill, threshold: boxsup_threshold, min_window: window },
            )?;
            teach::teach(&labelled, &out, |l| t.mask_and_probs(l), soft, true)?
        }
        "sam" => {
            let (Some(enc), Some(dec)) = (sam_encoder, sam_decoder) else {
                anyhow::bail!("--teacher sam needs --sam-encoder and --sam-decoder (README: SAM teacher)");
            };
            let cfg = teach::sam::SamConfig { margin, prompts, jitter, seed: 0 };
            let mut t = teach::sam::SamTeacher::load(&enc, &dec, ort_path.as_deref(), cfg)?;
            teach::teach(&labelled, &out, |l| t.mask(l).map(Into::into), false, true)?
        }
        other => anyhow::bail!("unknown teacher {other:?} (available: box, boxsup, sam)"),
    };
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

fn teacher_report(args: TeacherReportArgs) -> Result<()> {
    let TeacherReportArgs { masks_dir, human, split, views, json, gallery, images } = args;
    let only = match (&split, &views) {
        (Some(s), Some(v)) => Some(smoke_seg_train::teach::validation_names(s, v)?),
        _ => None,
    };
    let mut r = smoke_seg_train::teach::report(&masks_dir, &human, only.as_ref())?;
    if let Some(s) = &split {
        r["split"] = serde_json::json!({ "split_file": s, "validation_images": only.as_ref().map(|o| o.len()) });
    }
    let text = serde_json::to_string_pretty(&r)?;
    println!("{text}");
    if let Some(p) = json {
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(g) = gallery {
        let dirs = if images.is_empty() { vec![human.join("images"), human.join("../afm/images")] } else { images };
        let n = smoke_seg_train::teach::report_gallery(&masks_dir, &human, &dirs, only.as_ref(), 24, &g)?;
        eprintln!("wrote {} ({n} images)", g.display());
    }
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        model,
        images,
        masks,
        index,
        split,
        views,
        smokeless,
        smokeless_figlib,
        size,
        threshold,
        min_area,
        threads,
        ort_path,
        json,
        gallery,
        compare_to,
    } = args;
    let (h, w) = commands::parse_size(&size)?;
    let only = match (&split, &views) {
        (Some(s), Some(v)) => Some(smoke_seg_train::teach::validation_names(s, v)?),
        _ => None,
    };
    let cfg = smoke_seg_train::eval::EvalConfig {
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
        ort_path,
        gallery: gallery.clone(),
        compare_to,
    };
    let r = smoke_seg_train::eval::evaluate(&cfg)?;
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

fn bench_train(args: BenchTrainArgs) -> Result<()> {
    let BenchTrainArgs { variant, precision, channels_last, freeze_to_stride, batch, sizes, iterations, threads } =
        args;
    if let Some(t) = threads {
        tch::set_num_threads(t as i32);
    }
    let sizes = sizes.iter().map(|s| commands::parse_size(s)).collect::<Result<Vec<_>>>()?;
    println!(
        "{} training step (forward, loss, backward, AdamW), batch {batch}, {} threads:",
        variant.title(),
        tch::get_num_threads()
    );
    for (h, w) in sizes {
        let mut first = None;
        for &p in &precision {
            let channels_last =
                channels_last.unwrap_or_else(|| smoke_seg_train::train::default_channels_last(variant, p));
            let opts = smoke_seg_train::bench::StepOptions { precision: p, channels_last, freeze_to_stride };
            let (secs, ips) = smoke_seg_train::bench::train_step(variant, opts, batch, (h, w), iterations.max(1))?;
            let speedup = ips / *first.get_or_insert(ips);
            let layout = if channels_last && p == TrainPrecision::Bf16 { ", channels-last" } else { "" };
            println!(
                "{h}x{w} {p:?}{layout}: {secs:.2} s a step (median of {iterations}), {ips:.2} images/s, {speedup:.2}x"
            );
        }
    }
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    let BenchArgs { variant, sizes, threads, iterations, ort_path, json } = args;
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
