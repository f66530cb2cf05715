//! Validation after each epoch (loss, mIoU against targets and human masks, the threshold
//! sweep, per view) and PreciseBN's re-estimated BatchNorm statistics before it.

use std::collections::BTreeMap;

use rand::SeedableRng;
use tch::{Device, Kind, Tensor};

use super::config::BestBy;
use super::rows;
use super::run_data::{same_size_runs, RunData};
use super::samples::{batch, draw_sample, CropConfig};
use super::trainer::{mix, Trainer};
use crate::metrics::{Counts, MetricsAcc};

/// Pixel counts of a `[1, 1, H, W]` 0/1 prediction against a label of the same shape.
pub(super) fn counts(pred: &Tensor, label: &Tensor) -> Counts {
    let total = pred.numel() as u64;
    let sum = |t: &Tensor| t.sum(Kind::Int64).int64_value(&[]).max(0) as u64;
    let (tp, p, l) = (sum(&(pred * label)), sum(pred), sum(label));
    Counts { tp, fp: p - tp, fn_: l - tp, tn: (total + tp).saturating_sub(p + l) }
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
pub(super) const SELECTION: usize = SWEEP_THRESHOLDS.len() - 1;
const _: () = assert!(SWEEP_THRESHOLDS[SELECTION] == 0.5, "the sweep ends at the selection's 0.5");

impl Trainer {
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
}
