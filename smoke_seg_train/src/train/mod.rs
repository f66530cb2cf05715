//! `smoke_seg_train train`: a network (PIDNet or EfficientNet-Lite + FPN) learns smoke masks,
//! either by distillation from a teacher's masks (the method: the four-term PIDNet loss) or from
//! boxes alone (box supervision, the `boxsup` teacher: projection and pairwise losses). One loop
//! serves both.
//!
//! * [`TrainConfig`] and its choices (`config.rs`); [`EpochRow`], the rows of `metrics.csv`
//!   (`rows.rs`); [`load_data`], the run's images, targets, split and human masks (`run_data.rs`).
//! * [`samples`]: images and targets in memory, crops, batches.
//! * [`augment`]: the method's TrivialAugment-style augmentation.
//! * [`loss`]: the losses.
//! * [`optim`]: AdamW with a checkpointable state.
//! * [`mimic`]: a PIDNet backbone's start from an ImageNet encoder's feature maps (`--mimic`).
//!
//! A run directory holds `state.safetensors` (model + optimiser, written atomically after every
//! epoch and every `--checkpoint-minutes` within one, where it also records the epoch's place
//! ([`PartialEpoch`]); `--resume` continues from it and gives the same numbers as an unbroken run),
//! `best.safetensors` (the best epoch by validation mIoU), `metrics.csv` (deterministic: same
//! seed, same file; with human masks also the best mIoU over [`SWEEP_THRESHOLDS`] and its
//! threshold), `per_view.csv`, `thresholds.csv` (the sweep), `timing.csv`, `curves.png`,
//! `config.json` and, at the end, `model.onnx`.

pub mod augment;
mod config;
pub mod loss;
pub mod mimic;
pub mod optim;
mod rows;
mod run_data;
pub mod samples;

use smoke_seg_infer::contract::key;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::{self, Checkpoint, META_VARIANT};
use crate::effnet::seg::ENCODER_PREFIX;
use crate::metrics::{Counts, MetricsAcc};
use crate::net::{Arch, Net};
use crate::pictures::{line_chart, save_png, Series};
use augment::Op;
use samples::{batch, draw_sample, CropConfig, Item};

pub use config::{
    cpu_has_bf16, default_channels_last, BestBy, CropStage, HeadInit, LrSchedule, Target, TrainConfig, TrainPrecision,
};
pub use rows::EpochRow;
use rows::{csv_header, csv_line, has_sweep, per_view_csv, thresholds_csv, write_atomic};
use run_data::{draw_item, same_size_runs};
pub use run_data::{load_data, RunData};

/// A 64-bit mix of the seed and a counter (SplitMix64), for per-epoch random streams.
fn mix(seed: u64, k: u64) -> u64 {
    let mut z = seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Pixel counts of a `[1, 1, H, W]` 0/1 prediction against a label of the same shape.
fn counts(pred: &Tensor, label: &Tensor) -> Counts {
    let total = pred.numel() as u64;
    let sum = |t: &Tensor| t.sum(Kind::Int64).int64_value(&[]).max(0) as u64;
    let (tp, p, l) = (sum(&(pred * label)), sum(pred), sum(label));
    Counts { tp, fp: p - tp, fn_: l - tp, tn: (total + tp).saturating_sub(p + l) }
}

/// Initialises the output convolution of every head for training from scratch: weights
/// N(0, 0.01²) and the bias of a prior probability `prior` (RetinaNet's prior initialisation).
/// The reference's Kaiming init gives these logits a standard deviation near 11, where the
/// sigmoid saturates and sigmoid-based losses (the projection dice of box supervision) get no
/// gradient; with small logits every loss starts learning at once.
pub fn prior_init_heads(vs: &VarStore, prior: f64) {
    let vars = vs.variables();
    tch::no_grad(|| {
        for head in ["final_layer.conv2", "seghead_p.conv2", "seghead_d.conv2", "decoder.head"] {
            if let Some(w) = vars.get(&format!("{head}.weight")) {
                let _ = w.shallow_clone().normal_(0.0, 0.01);
            }
            if let Some(b) = vars.get(&format!("{head}.bias")) {
                let _ = b.shallow_clone().fill_(-((1.0 - prior) / prior).ln());
            }
        }
    });
}

/// Validation figures of one epoch.
pub struct Validation {
    pub loss: f64,
    /// Against the targets (teacher masks, or filled boxes).
    pub teacher: crate::metrics::Metrics,
    /// Against the human masks (box supervision: the mask inside the boxes).
    pub human: Option<crate::metrics::Metrics>,
    /// Box supervision: the whole prediction against the human masks.
    pub detector: Option<crate::metrics::Metrics>,
    /// The selection score (detector for box supervision, else human) per validation view.
    pub by_view: BTreeMap<String, f64>,
    /// The whole prediction's mIoU against the human masks at each of [`SWEEP_THRESHOLDS`].
    pub whole_by_threshold: Vec<(f64, f64)>,
}

/// The probability thresholds validation also scores the whole prediction at (beside 0.5, the
/// selection's): a network trained from scratch places smoke below 0.5 for its first hours.
pub const SWEEP_THRESHOLDS: [f64; 5] = [0.1, 0.2, 0.3, 0.4, 0.5];

/// Where the selection's threshold, 0.5, sits in [`SWEEP_THRESHOLDS`]: its mask and counts are
/// the sweep's, computed once.
const SELECTION: usize = SWEEP_THRESHOLDS.len() - 1;
const _: () = assert!(SWEEP_THRESHOLDS[SELECTION] == 0.5, "the sweep ends at the selection's 0.5");

/// What turns a chunk of draws into batches: crop, augmentation and stacking (one batch per
/// image size in the chunk). Shared read-only with the prefetch thread.
#[derive(Clone, Copy)]
struct BatchPrep<'a> {
    train: &'a [Item],
    negatives: &'a [Item],
    crop: CropConfig,
    ops: &'static [Op],
    augment: bool,
    with_lab: bool,
}

impl BatchPrep<'_> {
    fn prepare(&self, chunk: &[usize], rng: &mut rand::rngs::StdRng) -> Vec<samples::Batch> {
        // Whole images of different sizes cannot share a batch: one batch per size.
        let mut by_size: BTreeMap<(u32, u32), Vec<augment::Sample>> = BTreeMap::new();
        for &i in chunk {
            let s = draw_sample(draw_item(self.train, self.negatives, i), &self.crop, self.ops, self.augment, rng);
            by_size.entry(s.image.dimensions()).or_default().push(s);
        }
        by_size.values().map(|group| batch(group, self.with_lab)).collect()
    }
}

/// Where an epoch stood when a checkpoint within it was written: enough for `--resume` to
/// continue after its last batch with the numbers of an unbroken run (the model and optimiser
/// are in the same file; the epoch's random stream is replayed through the batches done).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartialEpoch {
    pub epoch: usize,
    /// Batches (chunks of the epoch's draws) trained.
    pub batches_done: usize,
    /// The running sums of the epoch's loss and terms, weighted by images, and the images.
    pub loss_sum: f64,
    pub terms: Vec<(String, f64)>,
    pub images: usize,
    /// Training seconds of the epoch so far (the work a cut lost after the save not counted).
    pub seconds: f64,
}

/// Metadata key of [`PartialEpoch`] in `state.safetensors`.
const META_PARTIAL: &str = "smoke_seg.partial";

/// Metadata key of the run's settings in `state.safetensors` (what marks a file as a run's state).
pub const META_RUN_CONFIG: &str = "smoke_seg.run_config";

/// Whether a tensor of a run's `state.safetensors` is training scaffolding (the optimiser's
/// moments, the mimic adapters), not part of the network.
pub fn is_scaffolding(name: &str) -> bool {
    name.starts_with(optim::M_PREFIX) || name.starts_with(optim::V_PREFIX) || name.starts_with(mimic::PREFIX)
}

/// An epoch's running loss and its progress display (a bar, or without a terminal a line
/// every tenth of the epoch).
struct EpochProgress {
    bar: indicatif::ProgressBar,
    epochs: usize,
    batches: usize,
    /// The running sums and batches done; its `seconds` are those earlier processes spent on
    /// the epoch (0 for a new one).
    so_far: PartialEpoch,
    /// When this process began the epoch.
    started: Instant,
}

impl EpochProgress {
    /// A new epoch, or (`resumed`) one continued from a checkpoint within it.
    fn new(epoch: usize, epochs: usize, batches: usize, resumed: Option<&PartialEpoch>) -> Self {
        let bar = indicatif::ProgressBar::new(batches as u64).with_style(
            indicatif::ProgressStyle::with_template("epoch {prefix} [{bar:30}] {pos}/{len} batches, {msg}, eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_prefix(format!("{epoch}/{epochs}"));
        let so_far = resumed.cloned().unwrap_or(PartialEpoch {
            epoch,
            batches_done: 0,
            loss_sum: 0.0,
            terms: Vec::new(),
            images: 0,
            seconds: 0.0,
        });
        bar.set_position(so_far.batches_done as u64);
        bar.reset_eta();
        EpochProgress { bar, epochs, batches, so_far, started: Instant::now() }
    }

    fn seconds(&self) -> f64 {
        self.so_far.seconds + self.started.elapsed().as_secs_f64()
    }

    /// Whether batches of the epoch are left.
    fn within(&self) -> bool {
        self.so_far.batches_done < self.batches
    }

    /// Where the epoch stands, for a checkpoint within it.
    fn snapshot(&self) -> PartialEpoch {
        PartialEpoch { seconds: self.seconds(), ..self.so_far.clone() }
    }

    fn add(&mut self, loss: f64, terms: &[(&str, f64)], images: usize) {
        let s = &mut self.so_far;
        s.loss_sum += loss * images as f64;
        s.images += images;
        for (i, (name, x)) in terms.iter().enumerate() {
            if s.terms.len() <= i {
                s.terms.push((name.to_string(), 0.0));
            }
            s.terms[i].1 += x * images as f64;
        }
    }

    fn mean(&self) -> f64 {
        self.so_far.loss_sum / self.so_far.images.max(1) as f64
    }

    fn batch_done(&mut self) {
        self.so_far.batches_done += 1;
        self.bar.set_message(format!("loss {:.4}", self.mean()));
        self.bar.inc(1);
        let (done, epoch) = (self.so_far.batches_done, self.so_far.epoch);
        if self.bar.is_hidden() && (done.is_multiple_of(self.batches.div_ceil(10).max(1)) || done == self.batches) {
            eprintln!("epoch {epoch}/{}: batch {done}/{}, loss {:.4}", self.epochs, self.batches, self.mean());
        }
    }

    /// The epoch's mean loss, mean terms and training seconds.
    fn finish(self) -> EpochTrained {
        self.bar.finish_and_clear();
        let seconds = self.seconds();
        let n = self.so_far.images.max(1) as f64;
        let terms = self.so_far.terms.into_iter().map(|(k, v)| (k, v / n)).collect();
        EpochTrained { loss: self.so_far.loss_sum / n, terms, seconds }
    }
}

/// What an epoch's training gave: its mean loss and terms, and its training seconds (in all
/// the processes that trained it).
pub struct EpochTrained {
    pub loss: f64,
    pub terms: Vec<(String, f64)>,
    pub seconds: f64,
}

/// A run in progress: the network, its optimiser and where it stands.
pub struct Trainer {
    pub cfg: TrainConfig,
    pub vs: VarStore,
    pub net: Net,
    pub opt: optim::AdamW,
    pub rows: Vec<EpochRow>,
    pub best: Option<(usize, f64)>,
    /// `--mimic`: the teacher encoder and the adapters.
    pub mimic: Option<mimic::Mimic>,
    /// Where the network and each batch live (`cfg.device`, resolved).
    pub device: Device,
    /// A resumed run whose state was saved within an epoch: where that epoch stood.
    pub partial: Option<PartialEpoch>,
}

/// What a run's state holds besides the weights: the finished epochs' rows, the best epoch
/// and score, and the epoch in progress when it was saved within one.
type RunState = (Vec<EpochRow>, Option<(usize, f64)>, Option<PartialEpoch>);

/// Loads a run's `state.safetensors` into `vs` and `opt` (refused when other settings wrote
/// it) and says where the run resumes.
fn read_state(cfg: &TrainConfig, state: &Path, vs: &VarStore, opt: &mut optim::AdamW) -> Result<RunState> {
    let ck = Checkpoint::read(state)?;
    let stored = ck
        .metadata
        .get(META_RUN_CONFIG)
        .and_then(|c| serde_json::from_str::<TrainConfig>(c).ok())
        .map(|c| c.fingerprint());
    if stored.as_deref() != Some(cfg.fingerprint().as_str()) {
        bail!(
            "{} was written by a run with other settings (see {}); resume with the same flags, or use another --out",
            state.display(),
            cfg.out.join("config.json").display()
        );
    }
    let model: BTreeMap<String, Tensor> = ck
        .tensors
        .iter()
        .filter(|(k, _)| !k.starts_with("adamw."))
        .map(|(k, v)| (k.clone(), v.shallow_clone()))
        .collect();
    Checkpoint { path: ck.path.clone(), tensors: model, metadata: BTreeMap::new() }.load_into(vs, false)?;
    let step = ck.metadata.get("smoke_seg.step").and_then(|s| s.parse().ok()).unwrap_or(0);
    opt.load_state(&ck.tensors, step);
    let json = |key: &str| ck.metadata.get(key).map(String::as_str);
    let rows: Vec<EpochRow> = json("smoke_seg.rows")
        .map(serde_json::from_str)
        .transpose()
        .context("reading the rows of the run's state")?
        .unwrap_or_default();
    let best: Option<(usize, f64)> =
        json("smoke_seg.best").map(serde_json::from_str).transpose().context("reading the best epoch")?.flatten();
    let partial: Option<PartialEpoch> = json(META_PARTIAL)
        .map(serde_json::from_str)
        .transpose()
        .context("reading the epoch in progress of the run's state")?;
    match &partial {
        Some(p) if p.epoch == rows.len() + 1 => eprintln!(
            "resuming {} in epoch {} after batch {} (its state saved within the epoch)",
            cfg.out.display(),
            p.epoch,
            p.batches_done
        ),
        Some(p) => bail!(
            "{} holds epoch {} in progress after {} finished epochs; the file is inconsistent: use another --out",
            state.display(),
            p.epoch,
            rows.len()
        ),
        None => eprintln!("resuming {} after epoch {}", cfg.out.display(), rows.len()),
    }
    Ok((rows, best, partial))
}

impl Trainer {
    /// A fresh network (seeded), initial weights if asked, or the run directory's state with
    /// `resume`.
    pub fn new(cfg: TrainConfig, resume: bool) -> Result<Self> {
        tch::manual_seed(cfg.seed as i64);
        let device = cfg.device.resolve()?;
        let vs = VarStore::new(device);
        let mut net = Net::new(&vs.root(), cfg.variant, true);
        net.freeze_to_stride(cfg.freeze_stride);
        let mimic = cfg.mimic.as_ref().map(|m| mimic::Mimic::new(m, &vs, &net)).transpose()?;
        let mut opt = optim::AdamW::new(&vs, cfg.lr, cfg.weight_decay);
        let (mut rows, mut best, mut partial) = (Vec::new(), None, None);
        let state = cfg.out.join("state.safetensors");
        if resume && state.is_file() {
            (rows, best, partial) = read_state(&cfg, &state, &vs, &mut opt)?;
        } else {
            if state.is_file() {
                bail!(
                    "{} already holds a run; pass --resume to continue it, or choose another --out",
                    cfg.out.display()
                );
            }
            if resume {
                eprintln!("no {} yet: starting the run from the beginning", state.display());
            }
            if cfg.head_init == HeadInit::Prior {
                prior_init_heads(&vs, 0.01);
            }
            if let Some(init) = &cfg.init {
                let ck = Checkpoint::read(init)?;
                let report = ck.load_into(&vs, true)?;
                eprintln!("initial weights from {}: {report}", init.display());
            }
            match (&cfg.pretrained, cfg.variant) {
                (Some(p), Arch::Lite(_)) => {
                    let report = checkpoint::load_prefixed(&vs, p, ENCODER_PREFIX, &crate::effnet::CLASSIFIER_KEYS)?;
                    eprintln!("ImageNet encoder weights from {}: {report}", p.display());
                }
                (Some(_), Arch::Pid(_)) => {
                    bail!(
                        "--pretrained is for the EfficientNet-Lite variants; a PIDNet starts from --init (or --mimic)"
                    )
                }
                (None, Arch::Lite(v)) if cfg.init.is_none() => eprintln!(
                    "warning: EfficientNet-{v} from scratch; --pretrained takes its ImageNet weights \
                     (scripts/setup.sh converts them to .cache/pretrained/efficientnet-{v}.safetensors)"
                ),
                (None, _) => {}
            }
        }
        Ok(Trainer { cfg, vs, net, opt, rows, best, mimic, device, partial })
    }

    /// The learning rate of optimiser step `step` (0-based) of a run of `total` steps.
    pub fn lr_at(&self, step: i64, total: usize) -> f64 {
        match self.cfg.lr_schedule {
            LrSchedule::Constant => self.cfg.lr,
            LrSchedule::Poly => self.cfg.lr * (1.0 - (step as f64 / total.max(1) as f64).min(1.0)).powf(0.9),
        }
    }

    /// The draws of `epoch` in training order: every training image once and the epoch's share
    /// of negatives (indices past the training images), shuffled by the epoch's random stream,
    /// which goes on to draw the crops and augmentations.
    fn epoch_order(&self, data: &RunData, epoch: usize) -> (Vec<usize>, rand::rngs::StdRng) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(mix(self.cfg.seed, epoch as u64));
        let n = data.train.len();
        let mut order: Vec<usize> = (0..n).collect();
        if !data.negatives.is_empty() {
            let k = self.negative_draws(data);
            let base = mix(self.cfg.seed ^ 0x0E6A_71FE, epoch as u64);
            order.extend((0..k).map(|j| n + (mix(base, j as u64) % data.negatives.len() as u64) as usize));
        }
        order.shuffle(&mut rng);
        (order, rng)
    }

    /// Negative draws an epoch: `negative_share` of the training images (0 without negatives).
    fn negative_draws(&self, data: &RunData) -> usize {
        match data.negatives.is_empty() {
            true => 0,
            false => (self.cfg.negative_share * data.train.len() as f64).round() as usize,
        }
    }

    /// The size a draw of `item` has in `epoch`: the crop size (within the image), or the
    /// whole image.
    fn draw_size(&self, item: &Item, epoch: usize) -> (u32, u32) {
        let (w, h) = item.sample.image.dimensions();
        self.cfg.crop_at(epoch).map_or((w, h), |(ch, cw)| (cw.min(w), ch.min(h)))
    }

    /// The optimiser steps of `epoch`: a batch of draws of several sizes takes a step per size.
    fn steps_in_epoch(&self, data: &RunData, epoch: usize) -> usize {
        let (order, _) = self.epoch_order(data, epoch);
        order
            .chunks(self.cfg.batch_size.max(1))
            .map(|c| {
                c.iter().map(|&i| self.draw_size(data.item(i), epoch)).collect::<std::collections::BTreeSet<_>>().len()
            })
            .sum()
    }

    /// The run's optimiser steps over all its epochs (the poly schedule's length).
    pub fn total_steps(&self, data: &RunData) -> usize {
        (1..=self.cfg.epochs).map(|e| self.steps_in_epoch(data, e)).sum()
    }

    /// With `--mimic`, every row of `metrics.csv` has the run's loss terms and the mimic terms
    /// (NaN where an epoch had none), so that mimic and later epochs share the columns.
    fn all_terms(&self, terms: Vec<(String, f64)>) -> Vec<(String, f64)> {
        if self.mimic.is_none() {
            return terms;
        }
        let own = match self.cfg.is_boxsup() {
            true => loss::boxsup_terms(&self.cfg.boxsup),
            false => loss::DISTILL_TERMS.to_vec(),
        };
        own.into_iter()
            .chain(mimic::TERMS)
            .map(|n| (n.to_string(), terms.iter().find(|(k, _)| k == n).map_or(f64::NAN, |(_, v)| *v)))
            .collect()
    }

    fn ops(&self) -> &'static [Op] {
        if self.cfg.is_boxsup() {
            &Op::BOX_SAFE
        } else {
            &Op::ALL
        }
    }

    /// The loss of one forward pass.
    fn loss(&self, out: &crate::pidnet::PidNetOutput, b: &samples::Batch) -> loss::LossTerms {
        if self.cfg.is_boxsup() {
            let ramp = if self.cfg.pairwise_warmup == 0 {
                1.0
            } else {
                (self.opt.step as f64 / self.cfg.pairwise_warmup as f64).min(1.0)
            };
            loss::boxsup_loss(out, &b.masks, &b.lab, &self.cfg.boxsup, ramp)
        } else {
            let targets = loss::segmentation_targets(&b.masks, b.soft.as_ref(), self.cfg.distill.soft);
            loss::distillation_loss(out, &targets, &b.boundaries, &self.cfg.distill)
        }
    }

    /// One epoch of training (with `resumed`, its rest after the batches done): its mean loss,
    /// mean terms and seconds. With `prefetch`, a second thread draws, augments and stacks the
    /// next batches while this one trains on the current batch; it takes the same random stream
    /// in the same order, so the numbers do not change. Every `checkpoint_minutes` the state is
    /// saved with the epoch's place; a resumed epoch first replays the draws of the batches
    /// done (cheap beside their training) to bring the stream where it was.
    pub fn train_epoch(
        &mut self,
        data: &RunData,
        epoch: usize,
        total_steps: usize,
        resumed: Option<&PartialEpoch>,
    ) -> Result<EpochTrained> {
        let (order, mut rng) = self.epoch_order(data, epoch);
        let prep = BatchPrep {
            train: &data.train,
            negatives: &data.negatives,
            crop: CropConfig { size: self.cfg.crop_at(epoch), anchored: self.cfg.anchored },
            ops: self.ops(),
            augment: self.cfg.augment,
            with_lab: self.cfg.is_boxsup(),
        };
        let bs = self.cfg.batch_size.max(1);
        let depth = self.cfg.prefetch;
        let chunks: Vec<Vec<usize>> = order.chunks(bs).map(<[usize]>::to_vec).collect();
        let n_chunks = chunks.len();
        let mut progress = EpochProgress::new(epoch, self.cfg.epochs, n_chunks, resumed);
        let done = resumed.map_or(0, |r| r.batches_done).min(n_chunks);
        for c in &chunks[..done] {
            let _ = prep.prepare(c, &mut rng);
        }
        let todo = chunks.into_iter().skip(done);
        let every = std::time::Duration::from_secs_f64(self.cfg.checkpoint_minutes * 60.0);
        let mut last_save = Instant::now();
        std::thread::scope(|scope| -> Result<()> {
            let prepared: Box<dyn Iterator<Item = Vec<samples::Batch>>> = if depth == 0 {
                Box::new(todo.map(move |c| prep.prepare(&c, &mut rng)))
            } else {
                let (tx, rx) = std::sync::mpsc::sync_channel(depth);
                scope.spawn(move || {
                    for c in todo {
                        // The receiver is gone only when the epoch failed: stop drawing.
                        if tx.send(prep.prepare(&c, &mut rng)).is_err() {
                            break;
                        }
                    }
                });
                Box::new(rx.into_iter())
            };
            for groups in prepared {
                for b in &groups {
                    let (v, terms) = self.train_step(b, epoch, total_steps);
                    if !v.is_finite() {
                        bail!("the training loss became {v} at epoch {epoch}; lower --lr");
                    }
                    progress.add(v, &terms, b.images.size()[0] as usize);
                }
                progress.batch_done();
                if progress.within() && !every.is_zero() && last_save.elapsed() >= every {
                    self.save(self.rows.len(), false, Some(&progress.snapshot()))?;
                    last_save = Instant::now();
                }
            }
            Ok(())
        })?;
        Ok(progress.finish())
    }

    /// One optimiser step on one batch: its loss and terms (the mimic loss in mimic epochs).
    fn train_step(&mut self, b: &samples::Batch, epoch: usize, total_steps: usize) -> (f64, Vec<(&'static str, f64)>) {
        let b = &b.to_device(self.device);
        let terms = match self.mimic.as_ref().filter(|m| m.active(epoch)) {
            Some(m) => m.loss(&self.net, &b.images),
            None => self.loss(&self.net.forward(&b.images, true), b),
        };
        self.opt.zero_grad();
        terms.total.backward();
        self.opt.lr = self.lr_at(self.opt.step, total_steps);
        self.opt.step();
        (terms.total.double_value(&[]), terms.values())
    }

    /// Re-estimates every BatchNorm's running statistics as the plain average over `batches`
    /// training batches (PreciseBN). Momentum averages lag far behind the weights early in a
    /// run from scratch (Kaiming-initialised PIDNets start with activations near 1e4), which
    /// makes short runs validate badly; the training itself is unchanged.
    pub fn precise_bn(&self, data: &RunData, epoch: usize, batches: usize) {
        if batches == 0 {
            return;
        }
        let stats: Vec<(String, Tensor)> = self
            .vs
            .variables()
            .into_iter()
            .filter(|(n, _)| n.ends_with(".running_mean") || n.ends_with(".running_var"))
            .collect();
        let mut avg: Vec<Tensor> = stats.iter().map(|(_, t)| t.zeros_like()).collect();
        let mut rng = rand::rngs::StdRng::seed_from_u64(mix(self.cfg.seed ^ 0x005E_EDB4, epoch as u64));
        let crop = CropConfig { size: self.cfg.crop_at(epoch), anchored: self.cfg.anchored };
        let bs = self.cfg.batch_size.max(1);
        tch::no_grad(|| {
            for i in 0..batches {
                let group: Vec<_> = (0..bs)
                    .map(|_| {
                        let item = &data.train[rand::Rng::random_range(&mut rng, 0..data.train.len())];
                        draw_sample(item, &crop, &[], false, &mut rng)
                    })
                    .filter(|s| {
                        data.train
                            .first()
                            .is_none_or(|f| crop.size.is_some() || s.image.dimensions() == f.sample.image.dimensions())
                    })
                    .collect();
                if group.is_empty() {
                    continue;
                }
                let old: Vec<Tensor> = stats.iter().map(|(_, t)| t.copy()).collect();
                let _ = self.net.forward(&batch(&group, false).images.to_device(self.device), true);
                // new = (1 - m) old + m batch, m = 0.1: recover the batch statistic.
                for ((a, (_, t)), o) in avg.iter_mut().zip(&stats).zip(&old) {
                    let b = (t - o * 0.9) / 0.1;
                    *a = &*a + (b - &*a) / (i as f64 + 1.0);
                }
            }
            for (a, (_, t)) in avg.iter().zip(&stats) {
                t.shallow_clone().copy_(a);
            }
        });
    }

    /// Validation loss and metrics at full image size (threshold 0.5; the whole prediction also
    /// at each of [`SWEEP_THRESHOLDS`]), in batches of `val_batch` consecutive images of one size;
    /// the metrics are still per image.
    pub fn validate(&self, data: &RunData) -> Validation {
        let mut teacher = MetricsAcc::default();
        let mut human = MetricsAcc::default();
        let mut detector = MetricsAcc::default();
        let mut sweep = vec![MetricsAcc::default(); SWEEP_THRESHOLDS.len()];
        let mut sweep_by_view = vec![crate::metrics::ByView::default(); SWEEP_THRESHOLDS.len()];
        let mut any_human = false;
        let (mut loss_sum, mut n) = (0.0, 0usize);
        let boxsup = self.cfg.is_boxsup();
        tch::no_grad(|| {
            for range in same_size_runs(&data.val, self.cfg.val_batch.max(1)) {
                let group: Vec<_> = data.val[range.clone()].iter().map(|it| it.sample.clone()).collect();
                let b = batch(&group, boxsup);
                let on_device = b.to_device(self.device);
                let out = self.net.forward(&on_device.images, false);
                loss_sum += self.loss(&out, &on_device).total.double_value(&[]) * group.len() as f64;
                n += group.len();
                let size = b.images.size();
                let logit = out.logit.upsample_bilinear2d([size[2], size[3]], false, None, None).to_device(Device::Cpu);
                let above = |t: f64| logit.gt((t / (1.0 - t)).ln()).to_kind(Kind::Float);
                let swept: Vec<Tensor> = SWEEP_THRESHOLDS.iter().map(|&t| above(t)).collect();
                for (k, i) in range.enumerate() {
                    let p = swept[SELECTION].narrow(0, k as i64, 1);
                    teacher.add(&counts(&p, &b.masks.narrow(0, k as i64, 1)));
                    // A box-supervised network is a teacher: what counts is its mask inside the
                    // boxes (and, as a detector, its whole prediction).
                    if let Some(h) = &data.val_human[i] {
                        let by_threshold: Vec<Counts> =
                            swept.iter().map(|p_t| counts(&p_t.narrow(0, k as i64, 1), h)).collect();
                        let whole = by_threshold[SELECTION];
                        if boxsup {
                            detector.add(&whole);
                            human.add(&counts(&(&p * b.masks.narrow(0, k as i64, 1)), h));
                        } else {
                            human.add(&whole);
                        }
                        for ((acc, views), c) in sweep.iter_mut().zip(&mut sweep_by_view).zip(&by_threshold) {
                            acc.add(c);
                            views.add(&data.val_view[i], c);
                        }
                        any_human = true;
                    }
                }
            }
        });
        let whole_by_threshold: Vec<(f64, f64)> = if any_human {
            SWEEP_THRESHOLDS.iter().zip(&sweep).map(|(&t, acc)| (t, acc.metrics().miou)).collect()
        } else {
            Vec::new()
        };
        // The views at the selection's threshold: 0.5, or the sweep's best with `--best-by swept`.
        let at = match (self.cfg.best_by, rows::best_of_sweep(&whole_by_threshold)) {
            (BestBy::Swept, Some(i)) => i,
            _ => SELECTION,
        };
        Validation {
            loss: loss_sum / n.max(1) as f64,
            teacher: teacher.metrics(),
            human: any_human.then(|| human.metrics()),
            detector: (any_human && boxsup).then(|| detector.metrics()),
            by_view: sweep_by_view[at].mious(),
            whole_by_threshold,
        }
    }

    fn metadata(&self, epoch: usize) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert(META_VARIANT.to_string(), self.cfg.variant.to_string());
        let what = match &self.cfg.target {
            Target::Masks(d) => {
                format!("distilled from teacher masks {} (images {})", d.display(), self.cfg.images.display())
            }
            Target::Boxes(d) => format!(
                "box-supervised (projection + pairwise) on boxes {} (images {})",
                d.display(),
                self.cfg.images.display()
            ),
        };
        m.insert(key::TRAINING_DATA.into(), what);
        m.insert(key::TRAINED.into(), format!("{epoch} epochs, seed {}", self.cfg.seed));
        m.insert(key::EPOCH.into(), epoch.to_string());
        m
    }

    /// Saves the run's state after `epoch` (atomic), with the place of the epoch in progress
    /// when saved within one, and `best.safetensors` when it improved.
    fn save(&self, epoch: usize, improved: bool, partial: Option<&PartialEpoch>) -> Result<()> {
        let mut meta = self.metadata(epoch);
        if improved {
            // The network alone: the mimic adapters are training scaffolding.
            let net = self.vs.variables().into_iter().filter(|(n, _)| !is_scaffolding(n));
            checkpoint::save_tensors(net, &meta, &self.cfg.out.join("best.safetensors"))?;
        }
        meta.insert(META_RUN_CONFIG.into(), self.cfg.fingerprint());
        meta.insert("smoke_seg.step".into(), self.opt.step.to_string());
        meta.insert("smoke_seg.rows".into(), serde_json::to_string(&self.rows)?);
        meta.insert("smoke_seg.best".into(), serde_json::to_string(&self.best)?);
        if let Some(p) = partial {
            meta.insert(META_PARTIAL.into(), serde_json::to_string(p)?);
        }
        let tensors = self.vs.variables().into_iter().chain(self.opt.state());
        checkpoint::save_tensors(tensors, &meta, &self.cfg.out.join("state.safetensors"))?;
        Ok(())
    }

    fn write_reports(&self, timing: &[(usize, f64, f64)]) -> Result<()> {
        let Some(first) = self.rows.first() else { return Ok(()) };
        let sweep = has_sweep(&self.rows);
        let mut text = csv_header(first, sweep) + "\n";
        for r in &self.rows {
            text += &(csv_line(r, sweep) + "\n");
        }
        write_atomic(&self.cfg.out.join("metrics.csv"), &text)?;
        write_atomic(&self.cfg.out.join("per_view.csv"), &per_view_csv(&self.rows))?;
        if sweep {
            write_atomic(&self.cfg.out.join("thresholds.csv"), &thresholds_csv(&self.rows))?;
        }
        let timing_path = self.cfg.out.join("timing.csv");
        let mut t = if timing_path.is_file() {
            std::fs::read_to_string(&timing_path).unwrap_or_default()
        } else {
            "epoch,seconds,images_per_second\n".into()
        };
        for (e, s, ips) in timing {
            t += &format!("{e},{s:.1},{ips:.2}\n");
        }
        write_atomic(&timing_path, &t)?;
        let x = |f: &dyn Fn(&EpochRow) -> Option<f64>| {
            self.rows.iter().filter_map(|r| f(r).map(|v| (r.epoch as f64, v))).collect::<Vec<_>>()
        };
        let losses = line_chart(
            "loss",
            "epoch",
            &[
                Series { name: "train", points: x(&|r| Some(r.train_loss)) },
                Series { name: "validation", points: x(&|r| Some(r.val_loss)) },
            ],
            640,
            300,
        );
        let miou = line_chart(
            "validation mIoU",
            "epoch",
            &[
                Series { name: "vs teacher masks", points: x(&|r| Some(r.val_teacher.miou)) },
                Series { name: "vs human masks", points: x(&|r| r.val_human.as_ref().map(|h| h.miou)) },
            ],
            640,
            300,
        );
        let mut sheet = image::RgbImage::from_pixel(640, 600, image::Rgb([255, 255, 255]));
        image::imageops::replace(&mut sheet, &losses, 0, 0);
        image::imageops::replace(&mut sheet, &miou, 0, 300);
        save_png(&sheet, &self.cfg.out.join("curves.png"))
    }

    /// `--unfreeze-from`: from that epoch on (also when a run resumes past it) the whole
    /// encoder trains, at `encoder_lr_scale` times the learning rate.
    fn encoder_schedule(&mut self, epoch: usize) {
        if self.cfg.unfrozen_at(epoch) {
            if self.cfg.unfreeze_from == Some(epoch) {
                eprintln!(
                    "epoch {epoch}: the whole encoder trains from now on, at {} x the learning rate",
                    self.cfg.encoder_lr_scale
                );
            }
            self.net.freeze_to_stride(0);
            self.opt.scale_lr(ENCODER_PREFIX, self.cfg.encoder_lr_scale);
        }
    }

    /// Trains up to `cfg.epochs`, validating, checkpointing and reporting after each epoch.
    pub fn run(&mut self, data: &RunData) -> Result<()> {
        let start = self.rows.len() + 1;
        let last = self.cfg.stop_after.map_or(self.cfg.epochs, |s| s.min(self.cfg.epochs));
        let total_steps = self.total_steps(data);
        crate::layers::set_bf16_convolutions(self.cfg.precision == TrainPrecision::Bf16);
        crate::layers::set_channels_last(self.cfg.channels_last);
        for epoch in start..=last {
            let t0 = Instant::now();
            self.encoder_schedule(epoch);
            let resumed = self.partial.take().filter(|p| p.epoch == epoch);
            let trained = self.train_epoch(data, epoch, total_steps, resumed.as_ref())?;
            let (train_loss, train_terms) = (trained.loss, self.all_terms(trained.terms));
            let earlier_secs = resumed.as_ref().map_or(0.0, |p| p.seconds);
            self.precise_bn(data, epoch, self.cfg.precise_bn);
            let v = self.validate(data);
            let row = EpochRow {
                epoch,
                train_loss,
                train_terms,
                val_loss: v.loss,
                val_teacher: v.teacher,
                val_human: v.human,
                val_detector: v.detector,
                val_by_view: v.by_view,
                val_whole_by_threshold: v.whole_by_threshold,
            };
            let score = row.score(self.cfg.best_by);
            let improved = self.best.is_none_or(|(_, s)| score > s);
            if improved {
                self.best = Some((epoch, score));
            }
            let (view_mean, view_sd) =
                crate::metrics::mean_and_spread(&row.val_by_view.values().copied().collect::<Vec<_>>());
            eprintln!(
                "epoch {epoch}: train loss {:.4}, val loss {:.4}, val mIoU {:.4} (teacher){}{}; over {} views {view_mean:.3} +- {view_sd:.3}{}",
                row.train_loss,
                row.val_loss,
                row.val_teacher.miou,
                row.val_human.as_ref().map(|h| format!(", {:.4} (human)", h.miou)).unwrap_or_default(),
                row.val_detector.as_ref().map(|h| format!(", {:.4} (detector)", h.miou)).unwrap_or_default(),
                row.val_by_view.len(),
                if improved { ", best so far" } else { "" }
            );
            self.rows.push(row);
            self.save(epoch, improved, None)?;
            let ips = (data.train.len() + self.negative_draws(data)) as f64 / trained.seconds.max(1e-9);
            self.write_reports(&[(epoch, earlier_secs + t0.elapsed().as_secs_f64(), ips)])?;
        }
        Ok(())
    }
}

/// The whole `train` command: load, train (or resume), export the best epoch.
pub fn train(cfg: TrainConfig, resume: bool) -> Result<()> {
    cfg.validate()?;
    if let Some(t) = cfg.threads {
        tch::set_num_threads(t as i32);
    }
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    let data = load_data(&cfg)?;
    for s in data.skipped.iter().take(20) {
        eprintln!("warning: {s}");
    }
    eprintln!(
        "{} training and {} validation images{} ({} skipped), {} negatives; {}, {}, on {}",
        data.train.len(),
        data.val.len(),
        if data.val_on_train { " (validation on the training images: --val-fraction 0 or no other view)" } else { "" },
        data.skipped.len(),
        data.negatives.len(),
        cfg.variant.title(),
        if cfg.is_boxsup() { "box supervision" } else { "distillation" },
        crate::device::describe(cfg.device.resolve()?)
    );
    write_atomic(&cfg.out.join("config.json"), &serde_json::to_string_pretty(&cfg)?)?;
    let mut t = Trainer::new(cfg, resume)?;
    t.run(&data)?;
    if let Some((epoch, score)) = t.best {
        eprintln!("best epoch {epoch}: validation mIoU {score:.4}");
    }
    if t.cfg.export {
        let best = t.cfg.out.join("best.safetensors");
        let ck = Checkpoint::read(&best)?;
        let vs = VarStore::new(Device::Cpu);
        let net = Net::new(&vs.root(), t.cfg.variant, true);
        ck.load_into(&vs, false)?;
        let mut opts = crate::onnx::ExportOptions::default();
        for k in [key::TRAINING_DATA, key::TRAINED] {
            if let Some(v) = ck.metadata.get(k) {
                opts.metadata.insert(k.to_string(), v.clone());
            }
        }
        let model = crate::onnx::export_net(&net, &opts).context("building the ONNX graph")?;
        crate::onnx::write_model(&model, &t.cfg.out.join("model.onnx"))?;
        eprintln!("exported {}", t.cfg.out.join("model.onnx").display());
    }
    Ok(())
}

/// `--show-augment N`: a grid of N augmented training samples (mask red, boundary green).
pub fn show_augment(cfg: &TrainConfig, n: usize, out: &Path) -> Result<()> {
    let data = load_data(cfg)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let crop = CropConfig { size: cfg.crop, anchored: cfg.anchored };
    let ops: &[Op] = if cfg.is_boxsup() { &Op::BOX_SAFE } else { &Op::ALL };
    let mut tiles = Vec::new();
    for i in 0..n {
        let item = &data.train[i % data.train.len()];
        let s = draw_sample(item, &crop, &[], false, &mut rng);
        let (s, op) = augment::augment(s, ops, &mut rng);
        let mut img = crate::pictures::overlay(&s.image, Some(s.mask.as_raw()), None);
        for (p, b) in img.pixels_mut().zip(s.boundary.pixels()) {
            if b.0[0] != 0 {
                p.0 = [0, 255, 0];
            }
        }
        tiles.push((img, op.map(|o| format!("{o:?}")).unwrap_or_default().to_string()));
    }
    let (w, h) = tiles.first().map(|t| t.0.dimensions()).unwrap_or((64, 64));
    let scale = (240.0 / w.max(h) as f32).min(1.0);
    let sheet = crate::pictures::gallery(&tiles, 6, (w as f32 * scale) as u32, (h as f32 * scale) as u32);
    save_png(&sheet, out)
}

/// A tensor of `[B, 3, H, W]` standard-normal inputs (benchmarks).
pub fn random_batch(b: i64, h: i64, w: i64) -> Tensor {
    Tensor::randn([b, 3, h, w], (Kind::Float, Device::Cpu))
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbImage;

    fn item(w: u32, h: u32) -> Item {
        Item { name: String::new(), sample: augment::Sample::smokeless(RgbImage::new(w, h)), anchors: Vec::new() }
    }

    #[test]
    fn validation_batches_hold_consecutive_images_of_one_size() {
        let items: Vec<Item> =
            [(4, 4), (4, 4), (4, 4), (8, 4), (4, 4), (4, 4)].iter().map(|&(w, h)| item(w, h)).collect();
        assert_eq!(same_size_runs(&items, 2), vec![0..2, 2..3, 3..4, 4..6]);
        assert_eq!(same_size_runs(&items, 8), vec![0..3, 3..4, 4..6]);
        assert!(same_size_runs(&[], 8).is_empty());
    }
}
