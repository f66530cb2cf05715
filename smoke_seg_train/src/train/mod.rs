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
mod progress;
mod reports;
mod rows;
mod run_data;
pub mod samples;
mod state;
mod trainer;
mod validate;

use anyhow::{Context, Result};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::Checkpoint;
use crate::net::Net;

pub use config::{
    cpu_has_bf16, default_channels_last, BestBy, CropStage, HeadInit, LrSchedule, Target, TrainConfig, TrainPrecision,
};
pub use progress::{EpochTrained, PartialEpoch};
pub use reports::show_augment;
use rows::write_atomic;
pub use rows::EpochRow;
pub use run_data::{load_data, RunData};
pub use state::{is_scaffolding, META_RUN_CONFIG};
pub use trainer::{prior_init_heads, Trainer};
pub use validate::{Validation, SWEEP_THRESHOLDS};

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
        opts.carry_from(&ck.metadata);
        let model = crate::onnx::export_net(&net, &opts).context("building the ONNX graph")?;
        crate::onnx::write_model(&model, &t.cfg.out.join("model.onnx"))?;
        eprintln!("exported {}", t.cfg.out.join("model.onnx").display());
    }
    Ok(())
}

/// A tensor of `[B, 3, H, W]` standard-normal inputs (benchmarks).
pub fn random_batch(b: i64, h: i64, w: i64) -> Tensor {
    Tensor::randn([b, 3, h, w], (Kind::Float, Device::Cpu))
}

#[cfg(test)]
mod tests {
    use super::run_data::same_size_runs;
    use super::samples::Item;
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
