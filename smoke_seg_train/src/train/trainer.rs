//! A run in progress ([`Trainer`]): the network, its optimiser and where the run stands; the
//! epoch loop and its steps. The state on disk is `state.rs`'s, validation `validate.rs`'s,
//! the reports `reports.rs`'s: each an `impl Trainer` of its own.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{bail, Result};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use tch::nn::VarStore;
use tch::Device;

use super::augment::{self, Op};
use super::config::{HeadInit, LrSchedule, TrainConfig, TrainPrecision};
use super::loss;
use super::mimic;
use super::optim;
use super::progress::{EpochProgress, EpochTrained, PartialEpoch};
use super::rows::EpochRow;
use super::run_data::{draw_item, RunData};
use super::samples::{self, batch, draw_sample, CropConfig, Item};
use crate::checkpoint::{self, Checkpoint};
use crate::effnet::seg::ENCODER_PREFIX;
use crate::net::{Arch, Net};

/// A 64-bit mix of the seed and a counter (SplitMix64), for per-epoch random streams.
pub(super) fn mix(seed: u64, k: u64) -> u64 {
    let mut z = seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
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
            (rows, best, partial) = Self::read_state(&cfg, &state, &vs, &mut opt)?;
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
    pub(super) fn loss(&self, out: &crate::pidnet::PidNetOutput, b: &samples::Batch) -> loss::LossTerms {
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
