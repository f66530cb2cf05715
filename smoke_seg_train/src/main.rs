//! `smoke_seg_train`: training, teachers, evaluation and export (PIDNet, EfficientNet-Lite + FPN).
//! A thin binary over the `smoke_seg_train` library: it parses flags (the `train` ones into a
//! `TrainConfig`) and calls `smoke_seg_train::commands`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use smoke_seg_train::commands;
use smoke_seg_train::net::Arch;
use smoke_seg_train::pidnet::Variant;
use smoke_seg_train::train::loss::{BoxSupWeights, DistillWeights};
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
        #[command(flatten)]
        calibration: CalibrationArgs,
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
    /// An fp32 export to int8 (static QDQ), calibrated on camera frames; the metadata carries over.
    Quantize {
        /// The fp32 model (`export --precision fp32`).
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        calibration: CalibrationArgs,
    },
    /// Print the parameter counts of PIDNet-S, -M and -L (one class).
    Params,
    /// Turn every image's boxes into a pseudo-mask PNG (resumable: existing masks are kept).
    Teach(commands::TeachArgs),
    /// A teacher's masks against human masks (the metrics of the method), as JSON.
    TeacherReport(commands::TeacherReportArgs),
    /// Train a PIDNet: distil a teacher's masks (--masks), or learn from boxes alone (--boxes,
    /// box supervision: the boxsup teacher). Resumable; writes metrics.csv, curves.png and
    /// model.onnx into --out.
    Train(Box<TrainArgs>),
    /// Measure an exported model the way the method reports it, through the node's pre- and
    /// post-processing: mIoU, accuracy, precision, recall, F1 (overall, per source) and the
    /// false-positive rate on smokeless images.
    Eval(commands::EvalArgs),
    /// Images per second of a PIDNet training step (forward, loss, backward, AdamW) in tch.
    BenchTrain(commands::BenchTrainArgs),
    /// Time tch against ONNX Runtime on the exported graph, same input, one run.
    Bench(commands::BenchArgs),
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
        /// LABEL=VALUE: a flat line at VALUE across the runs' hours (a figure to beat, a goal;
        /// repeat the flag).
        #[arg(long = "level")]
        levels: Vec<String>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Where an int8 build's activation ranges come from.
#[derive(clap::Args)]
struct CalibrationArgs {
    /// Folder of camera frames whose activation ranges calibrate an int8 build (repeat the flag
    /// to draw from several).
    #[arg(long)]
    calibration: Vec<PathBuf>,
    /// How many of the folders' images (evenly spaced over their sorted names).
    #[arg(long, default_value_t = 24)]
    calibration_images: usize,
    /// Model input size the calibration images are resized to (the node's default).
    #[arg(long, default_value = "576x1024")]
    calibration_size: String,
    /// Each image's range of an activation is the central P percent of its values (for example
    /// 99.99) instead of its minimum and maximum.
    #[arg(long, conflicts_with = "calibration_entropy")]
    calibration_percentile: Option<f32>,
    /// Each activation's min/max range with its longer side clipped where the KL divergence
    /// between its histogram over the images and the uint8 grid is least (TensorRT's entropy
    /// calibration).
    #[arg(long)]
    calibration_entropy: bool,
    /// 7-bit weights (-63..63): what ONNX Runtime's int8 kernels need on x86 CPUs without
    /// AVX-512 VNNI, where full-range weights can saturate (see the model card).
    #[arg(long)]
    reduce_range: bool,
    /// The last N convolutions in graph order stay fp32 (a head whose activations one uint8
    /// scale cannot hold; 8 for a from-scratch PIDNet-S: the pyramid pooling's last four, the
    /// last fusion's two, the segmentation head's 3x3 and the logit); the single-channel logit
    /// convolution always does.
    #[arg(long, default_value_t = 0)]
    fp32_tail: usize,
    /// libonnxruntime for calibration (default: as the node finds it).
    #[arg(long)]
    ort_path: Option<PathBuf>,
}

impl CalibrationArgs {
    /// The calibration, or `None` when no folder was given.
    fn into_calibration(self) -> Result<Option<commands::Calibration>> {
        if self.calibration.is_empty() {
            return Ok(None);
        }
        let size = commands::parse_size(&self.calibration_size)
            .with_context(|| format!("--calibration-size {}", self.calibration_size))?;
        if let Some(p) = self.calibration_percentile.filter(|p| !(50.0..=100.0).contains(p)) {
            anyhow::bail!(
                "--calibration-percentile {p}: give the central share in percent, 50 to 100 (for example 99.99)"
            );
        }
        Ok(Some(commands::Calibration {
            dirs: self.calibration,
            images: self.calibration_images,
            size,
            ort_path: self.ort_path,
            rule: match (self.calibration_percentile, self.calibration_entropy) {
                (Some(p), _) => smoke_seg_train::onnx::calibrate::RangeRule::Percentile(p),
                (None, true) => smoke_seg_train::onnx::calibrate::RangeRule::Entropy,
                (None, false) => smoke_seg_train::onnx::calibrate::RangeRule::MinMax,
            },
            levels: if self.reduce_range {
                smoke_seg_train::onnx::quantize::WeightLevels::Reduced
            } else {
                smoke_seg_train::onnx::quantize::WeightLevels::Full
            },
            fp32_tail: self.fp32_tail,
        }))
    }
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
    #[arg(long, default_value_t = DistillWeights::default().lambda[0])]
    lambda0: f64,
    #[arg(long, default_value_t = DistillWeights::default().lambda[1])]
    lambda1: f64,
    #[arg(long, default_value_t = DistillWeights::default().lambda[2])]
    lambda2: f64,
    #[arg(long, default_value_t = DistillWeights::default().lambda[3])]
    lambda3: f64,
    /// BAS threshold on sigmoid(boundary logit).
    #[arg(long, default_value_t = DistillWeights::default().t)]
    bas_threshold: f64,
    /// BCE positive weight.
    #[arg(long, default_value_t = DistillWeights::default().pos_weight)]
    pos_weight: f64,
    /// What the BAS sum is divided by: `all` the batch's pixels (the method's code) or the
    /// `selected` ones (PIDNet's reference; the shipped student's choice).
    #[arg(long, value_enum, default_value_t = DistillWeights::default().bas_norm)]
    bas_norm: smoke_seg_train::train::loss::BasNorm,
    /// Distillation: weight W in (0, 1] of the teacher's probabilities (`<masks>/soft/`, written
    /// by `teach --soft`) in the segmentation targets, (1 - W) mask + W probability.
    #[arg(long, default_value_t = DistillWeights::default().soft)]
    soft_targets: f64,
    /// Box supervision: weight of the pairwise colour-affinity term, and the steps it ramps in over.
    #[arg(long, default_value_t = BoxSupWeights::default().pairwise)]
    pairwise_weight: f64,
    /// Box supervision: the colour similarity (exp(-|Δlab| / 2)) above which a neighbour pair
    /// enters the pairwise term (BoxInst's 0.3; higher: fewer, more alike pairs), in (0, 1).
    #[arg(long, default_value_t = BoxSupWeights::default().affinity_threshold)]
    pairwise_threshold: f64,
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
    /// Hold this many of the validation views back from selection (best epoch, threshold):
    /// they are listed in split.json and scored once at the end with `eval --holdout`.
    #[arg(long, default_value_t = 0)]
    holdout_views: usize,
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
    /// Where to train: a CUDA GPU when libtorch sees one (auto), the CPU, or CUDA (refused,
    /// with the fix, where there is none).
    #[arg(long, value_enum, default_value_t)]
    device: smoke_seg_train::device::DeviceChoice,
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
    /// fp32. Default: bf16 on a CUDA device and where the CPU has native bf16 (AVX-512 BF16 or
    /// AMX), else fp32.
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
    /// Box supervision: weight of the term towards background outside every box, a BCE on those
    /// pixels plus the max-projections of what is marked there (0: off).
    #[arg(long, default_value_t = BoxSupWeights::default().outside)]
    outside_weight: f64,
    /// Which figure picks the best epoch, against the human masks: for box supervision the mask
    /// inside the boxes (teacher) or the whole prediction (detector), at threshold 0.5; or
    /// (swept, any run) the whole prediction's best over the thresholds 0.1-0.5, for a network
    /// trained from scratch that finds smoke below 0.5 first.
    #[arg(long, value_enum, default_value_t)]
    best_by: smoke_seg_train::train::BestBy,
    /// EfficientNet-Lite: keep the stem and the stages up to this output stride frozen at their
    /// ImageNet weights (2, 4, 8, 16; 0 trains everything).
    #[arg(long, default_value_t = 0)]
    freeze_to_stride: i64,
    /// EfficientNet-Lite: from this epoch on (1-based) the whole encoder trains, the freeze of
    /// --freeze-to-stride lifted, at --encoder-lr-scale times the learning rate (with
    /// --crop-schedule EPOCH:full: the encoder unfrozen at whole frames).
    #[arg(long)]
    unfreeze_from: Option<usize>,
    /// The encoder's share of the learning rate from --unfreeze-from on, in (0, 1].
    #[arg(long, default_value_t = 1.0)]
    encoder_lr_scale: f64,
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
    /// Also checkpoint the run's state within an epoch every N minutes (0: at epoch ends
    /// only), so that a run cut short loses at most N minutes; `--resume` continues after the
    /// last batch saved, with the numbers of an unbroken run.
    #[arg(long, default_value_t = 10.0)]
    checkpoint_minutes: f64,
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
    // One line per flag into its field of the configuration: splitting it would only scatter
    // the list that has to be read against the flags above.
    #[allow(clippy::too_many_lines)]
    fn into_config(self) -> Result<(smoke_seg_train::train::TrainConfig, bool, Option<usize>)> {
        use smoke_seg_train::train::{Target, TrainConfig};
        let crop = parse_crop(&self.crop).with_context(|| format!("--crop {}", self.crop))?;
        let crop_schedule = self
            .crop_schedule
            .iter()
            .map(|e| parse_crop_stage(e).with_context(|| format!("--crop-schedule {e}")))
            .collect::<Result<Vec<_>>>()?;
        let device = self.device.resolve()?;
        let precision = self.precision.unwrap_or_else(|| smoke_seg_train::train::TrainPrecision::best_on(device));
        let (pretrained, mimic) = match self.mimic {
            None => (self.pretrained, None),
            Some(teacher) => {
                let weights = self.pretrained.context(
                    "--mimic needs the encoder's ImageNet weights: --pretrained .cache/pretrained/efficientnet-lite0.safetensors",
                )?;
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
            distill: DistillWeights {
                lambda: [self.lambda0, self.lambda1, self.lambda2, self.lambda3],
                t: self.bas_threshold,
                pos_weight: self.pos_weight,
                bas_norm: self.bas_norm,
                soft: self.soft_targets,
            },
            boxsup: BoxSupWeights {
                pairwise: self.pairwise_weight,
                affinity_threshold: self.pairwise_threshold,
                outside: self.outside_weight,
                ..Default::default()
            },
            pairwise_warmup: self.pairwise_warmup,
            val_fraction: self.val_fraction,
            seed: self.seed,
            split_seed: self.split_seed,
            holdout_views: self.holdout_views,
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
            unfreeze_from: self.unfreeze_from,
            encoder_lr_scale: self.encoder_lr_scale,
            channels_last: self
                .channels_last
                .unwrap_or_else(|| smoke_seg_train::train::default_channels_last(self.variant, precision)),
            best_by: self.best_by,
            negatives: self.negatives,
            crop_schedule,
            prefetch: self.prefetch,
            val_batch: self.val_batch,
            checkpoint_minutes: self.checkpoint_minutes,
            mimic,
            device: smoke_seg_train::device::DeviceChoice::of(device),
        };
        cfg.validate()?;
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
        Command::Export { checkpoint, out, precision, fp16, calibration, threshold, variant, allow_partial } => {
            let precision = if fp16 { commands::ExportPrecision::Fp16 } else { precision };
            let calibration = calibration.into_calibration()?;
            commands::export(&checkpoint, &out, precision, calibration.as_ref(), threshold, variant, allow_partial)
        }
        Command::Quantize { model, out, calibration } => {
            let cal = calibration.into_calibration()?.context("quantize needs --calibration DIR (camera frames)")?;
            commands::quantize_file(&model, &out, &cal)
        }
        Command::Params => {
            println!("variant  inference      with aux heads");
            for (v, inf, aux) in commands::params() {
                println!("PIDNet-{}  {inf:>12}  {aux:>12}", v.as_str().to_uppercase());
            }
            Ok(())
        }
        Command::Teach(args) => commands::teach(args),
        Command::TeacherReport(args) => commands::teacher_report(args),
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
        Command::Eval(args) => commands::eval(args),
        Command::BenchTrain(args) => commands::bench_train(args),
        Command::Bench(args) => commands::bench(args),
        Command::HoursCurve { runs, column, levels, out } => {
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
            let levels = levels
                .iter()
                .map(|l| match l.split_once('=').map(|(label, v)| (label, v.parse::<f64>())) {
                    Some((label, Ok(v))) if v.is_finite() => Ok((label.to_string(), v)),
                    _ => anyhow::bail!("--level {l}: expected LABEL=VALUE, for example \"goal=0.3\""),
                })
                .collect::<Result<Vec<_>>>()?;
            for (label, points) in commands::hours_curve(&runs, &column, &levels, &out)? {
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
