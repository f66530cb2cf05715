//! A training run's configuration ([`TrainConfig`]) and the choices it names: what the network
//! learns from, the learning-rate schedule, the crop stages, the best-epoch rule, the precision
//! and the head's initialisation.

use std::path::PathBuf;

use super::loss::{BoxSupWeights, DistillWeights};
use super::mimic;
use crate::net::Arch;

/// What the network learns from.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Target {
    /// Teacher masks, `<dir>/<name>.png` (distillation).
    Masks(PathBuf),
    /// Pascal VOC boxes (box supervision: the `boxsup` teacher).
    Boxes(PathBuf),
}

/// How the learning rate changes over a run. One default, for the command line and for saved
/// configurations alike: `poly`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
pub enum LrSchedule {
    Constant,
    #[default]
    Poly,
}

/// A training run's settings (validated flags).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    pub images: PathBuf,
    pub target: Target,
    pub views: PathBuf,
    pub out: PathBuf,
    pub variant: Arch,
    pub epochs: usize,
    pub batch_size: usize,
    pub lr: f64,
    /// `poly`: lr · (1 - step / steps)^0.9 over the run (PIDNet's schedule); `constant`.
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    pub weight_decay: f64,
    /// Crop size (height, width); `None`: whole images.
    pub crop: Option<(u32, u32)>,
    /// Share of crops anchored on smoke.
    pub anchored: f64,
    pub augment: bool,
    pub distill: DistillWeights,
    pub boxsup: BoxSupWeights,
    /// Steps over which the pairwise weight ramps from 0 to 1.
    pub pairwise_warmup: usize,
    /// Share of images (by view) held out for validation; 0: validate on the training images.
    pub val_fraction: f64,
    pub seed: u64,
    /// The train/validation split's seed; `None`: `seed`.
    pub split_seed: Option<u64>,
    /// Human masks for validation (a folder with `masks/`, or of PNGs).
    pub human_masks: Option<PathBuf>,
    /// Initial weights (safetensors, reference names; partial loads are reported).
    pub init: Option<PathBuf>,
    /// Use only the first N training / validation images (quick runs and tests).
    pub max_train: Option<usize>,
    pub max_val: Option<usize>,
    pub threads: Option<usize>,
    /// Export `best.safetensors` to `model.onnx` at the end.
    pub export: bool,
    /// Training batches over which BatchNorm statistics are re-estimated before each
    /// validation (0: keep the running averages).
    pub precise_bn: usize,
    /// Stop after this epoch (the schedule still spans `epochs`): reruns of a run's first
    /// epochs, to check they reproduce its metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_after: Option<usize>,
    /// How a fresh run initialises the heads' output convolutions.
    #[serde(default = "HeadInit::prior")]
    pub head_init: HeadInit,
    /// Convolutions in bf16 (mixed precision) or fp32. (Runs saved before the option were fp32.)
    #[serde(default = "TrainPrecision::fp32")]
    pub precision: TrainPrecision,
    /// ImageNet weights of an EfficientNet-Lite encoder (safetensors by reference names, from
    /// `scripts/convert_effnet.py`), loaded into `encoder.*` of a fresh run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pretrained: Option<PathBuf>,
    /// Smokeless images mixed into training with all-background targets (hard negatives).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub negatives: Vec<PathBuf>,
    /// Negative draws per epoch, as a share of the training images.
    #[serde(default)]
    pub negative_share: f64,
    /// EfficientNet-Lite: the stem and the stages up to this output stride stay frozen (0: none).
    #[serde(default)]
    pub freeze_stride: i64,
    /// EfficientNet-Lite: from this epoch (1-based) on, the whole encoder trains (the freeze
    /// of `freeze_stride` lifted) at `encoder_lr_scale` times the learning rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unfreeze_from: Option<usize>,
    /// The encoder's share of the learning rate from `unfreeze_from` on.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub encoder_lr_scale: f64,
    /// bf16 convolutions on channels-last (NHWC) tensors.
    #[serde(default)]
    pub channels_last: bool,
    /// Box supervision: which validation mIoU picks the best epoch — the mask inside the boxes
    /// (`teacher`, what `teach --teacher boxsup` uses) or the whole prediction (`detector`).
    #[serde(default)]
    pub best_by: BestBy,
    /// The resolution schedule: from each stage's first epoch on, its crop replaces `crop`
    /// (for example crops for most epochs, whole frames for the last ones).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crop_schedule: Vec<CropStage>,
    /// Batches prepared ahead of the training step on a second thread (0: prepared in turn).
    /// The draws are the same either way: it changes the speed, never the numbers.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub prefetch: usize,
    /// Validation images a forward pass takes (consecutive images of one size; 0 counts as 1).
    /// The metrics are per image either way.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub val_batch: usize,
    /// The first epochs mimic an ImageNet encoder's feature maps ([`mimic`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mimic: Option<mimic::MimicConfig>,
    /// Validation views held back from selection (the best epoch, the threshold) and scored
    /// once at the end (`eval --split run/split.json --holdout`): how much selection flatters.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub holdout_views: usize,
    /// Where the run trains (`--device`, resolved: cpu or cuda). It changes the speed and the
    /// last digits, not the recipe: a run may resume on another device.
    #[serde(default)]
    pub device: crate::device::DeviceChoice,
    /// Minutes between checkpoints within an epoch (0: at epoch ends only): a run cut short
    /// loses at most this much work, and `--resume` continues after the last batch saved with
    /// the numbers of an unbroken run. It changes where the state is saved, never the numbers.
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub checkpoint_minutes: f64,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

/// One step of the resolution schedule: from epoch `from_epoch` on, draws are `crop`
/// (height, width) crops, or whole images when `None`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CropStage {
    pub from_epoch: usize,
    pub crop: Option<(u32, u32)>,
}

/// Which validation figure picks a box-supervised run's best epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
pub enum BestBy {
    /// The prediction inside the boxes against the human masks (a teacher's quality).
    #[default]
    Teacher,
    /// The whole prediction against the human masks (a detector's quality, no boxes given).
    Detector,
    /// The whole prediction's best mIoU over the validation threshold sweep (`SWEEP_THRESHOLDS`,
    /// needs `--human-masks`): for a network trained from scratch, which finds smoke below 0.5
    /// for hours. `per_view.csv` then holds each view at the epoch's best threshold.
    Swept,
}

/// The arithmetic of a training step's convolutions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
pub enum TrainPrecision {
    /// bfloat16 convolutions (AMX / AVX-512 BF16), fp32 weights, BatchNorm, optimiser and losses.
    Bf16,
    Fp32,
}

impl TrainPrecision {
    fn fp32() -> Self {
        TrainPrecision::Fp32
    }

    /// The default on `device`: bf16 on a CUDA GPU (tensor cores; bf16 needs Ampere or later,
    /// older GPUs take `--precision fp32`) and where this CPU computes it natively (AVX-512 BF16
    /// or AMX), else fp32.
    pub fn best_on(device: tch::Device) -> Self {
        if device.is_cuda() || cpu_has_bf16() {
            TrainPrecision::Bf16
        } else {
            TrainPrecision::Fp32
        }
    }
}

/// Channels-last where it was measured faster: PIDNet with bf16 convolutions (1.78 -> 1.27 s a
/// step at batch 8, 480x640, 2 cores); not EfficientNet-Lite (its depthwise backward slows).
pub fn default_channels_last(arch: Arch, precision: TrainPrecision) -> bool {
    precision == TrainPrecision::Bf16 && matches!(arch, Arch::Pid(_))
}

/// Whether the CPU has native bf16 arithmetic (`avx512_bf16` or `amx_bf16` in /proc/cpuinfo).
pub fn cpu_has_bf16() -> bool {
    std::fs::read_to_string("/proc/cpuinfo")
        .map(|c| c.split_whitespace().any(|f| f == "avx512_bf16" || f == "amx_bf16"))
        .unwrap_or(false)
}

/// The output convolutions of the heads (`final_layer`, `seghead_p`, `seghead_d`) of a fresh run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
pub enum HeadInit {
    /// Small weights and a bias of prior probability 0.01 ([`prior_init_heads`]).
    Prior,
    /// The reference's Kaiming initialisation, as every other layer (logits of standard
    /// deviation near 11 at the start; the shipped student was trained so).
    Reference,
}

impl HeadInit {
    fn prior() -> Self {
        HeadInit::Prior
    }
}

impl TrainConfig {
    pub fn is_boxsup(&self) -> bool {
        matches!(self.target, Target::Boxes(_))
    }

    /// Whether the whole encoder trains in `epoch` (1-based): from `unfreeze_from` on.
    pub fn unfrozen_at(&self, epoch: usize) -> bool {
        self.unfreeze_from.is_some_and(|e| epoch >= e)
    }

    /// The crop of `epoch` (1-based): the last schedule stage begun by then, else `crop`.
    pub fn crop_at(&self, epoch: usize) -> Option<(u32, u32)> {
        self.crop_schedule
            .iter()
            .filter(|s| s.from_epoch <= epoch)
            .max_by_key(|s| s.from_epoch)
            .map_or(self.crop, |s| s.crop)
    }

    /// The settings that decide the numbers (a resumed run must match them).
    /// The checks across the settings that the flags' types cannot make: ranges, and the
    /// combinations a run cannot train (named by their flags). [`super::train`] checks too.
    pub fn validate(&self) -> anyhow::Result<()> {
        use anyhow::bail;
        if !(0.0..1.0).contains(&self.val_fraction) {
            bail!("--val-fraction {} must be in [0, 1)", self.val_fraction);
        }
        if self.epochs == 0 || self.batch_size == 0 {
            bail!("--epochs and --batch-size must be at least 1");
        }
        if !(0.0..=4.0).contains(&self.negative_share) {
            bail!("--negative-share {} must be in [0, 4]", self.negative_share);
        }
        if !(self.checkpoint_minutes.is_finite() && self.checkpoint_minutes >= 0.0) {
            bail!("--checkpoint-minutes {} must be 0 (at epoch ends only) or more", self.checkpoint_minutes);
        }
        if self.stop_after == Some(0) {
            bail!("--stop-after must be at least 1 (it is the last epoch to train)");
        }
        if !(self.boxsup.affinity_threshold > 0.0 && self.boxsup.affinity_threshold < 1.0) {
            bail!("--pairwise-threshold {} must be in (0, 1)", self.boxsup.affinity_threshold);
        }
        if !(0.0..=1.0).contains(&self.distill.soft) {
            bail!("--soft-targets {} must be in [0, 1]", self.distill.soft);
        }
        if self.distill.soft > 0.0 && matches!(self.target, Target::Boxes(_)) {
            bail!("--soft-targets distils a teacher's probabilities: it takes --masks, not --boxes");
        }
        if let Some(e) = self.unfreeze_from {
            if !matches!(self.variant, crate::net::Arch::Lite(_)) {
                bail!(
                    "--unfreeze-from lifts an EfficientNet-Lite encoder's freeze: it takes --variant lite0|lite1|lite2"
                );
            }
            if e == 0 || e > self.epochs {
                bail!("--unfreeze-from {e} must be an epoch of the run (1 to --epochs {})", self.epochs);
            }
        }
        if !(self.encoder_lr_scale > 0.0 && self.encoder_lr_scale <= 1.0) {
            bail!("--encoder-lr-scale {} must be in (0, 1]", self.encoder_lr_scale);
        }
        if self.best_by == BestBy::Swept && self.human_masks.is_none() {
            bail!("--best-by swept scores the whole prediction against human masks: give --human-masks DIR");
        }
        if self.encoder_lr_scale != 1.0 && self.unfreeze_from.is_none() {
            bail!("--encoder-lr-scale applies from --unfreeze-from on: give --unfreeze-from EPOCH");
        }
        if let Some(m) = self.mimic.as_ref().filter(|m| m.epochs >= self.epochs) {
            bail!("--mimic-epochs {} leaves none of --epochs {} to train", m.epochs, self.epochs);
        }
        Ok(())
    }

    pub(super) fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.epochs = 0;
        c.threads = None;
        c.export = false;
        c.stop_after = None;
        c.prefetch = 0;
        c.val_batch = 0;
        c.checkpoint_minutes = 0.0;
        c.device = crate::device::DeviceChoice::Auto;
        // The head initialisation only acts on a fresh start: a resumed run loads its state.
        c.head_init = HeadInit::Prior;
        serde_json::to_string(&c).unwrap_or_default()
    }
}
