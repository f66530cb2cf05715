//! A run's state on disk: `state.safetensors` (weights, optimiser, rows, the epoch in
//! progress, the settings that wrote it) and `best.safetensors`, written and read back.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context, Result};
use smoke_seg_infer::contract::key;
use tch::nn::VarStore;
use tch::Tensor;

use super::config::{Target, TrainConfig};
use super::mimic;
use super::optim;
use super::progress::PartialEpoch;
use super::rows::EpochRow;
use super::trainer::Trainer;
use crate::checkpoint::{self, Checkpoint, META_VARIANT};

/// Metadata key of [`PartialEpoch`] in `state.safetensors`.
pub(super) const META_PARTIAL: &str = "smoke_seg.partial";

/// Metadata keys of the optimiser's step, the finished epochs' rows and the best epoch in
/// `state.safetensors`.
const META_STEP: &str = "smoke_seg.step";
const META_ROWS: &str = "smoke_seg.rows";
const META_BEST: &str = "smoke_seg.best";

/// Metadata key of the run's settings in `state.safetensors` (what marks a file as a run's state).
pub const META_RUN_CONFIG: &str = "smoke_seg.run_config";

/// Whether a tensor of a run's `state.safetensors` is training scaffolding (the optimiser's
/// moments, the mimic adapters), not part of the network.
pub fn is_scaffolding(name: &str) -> bool {
    name.starts_with(optim::M_PREFIX) || name.starts_with(optim::V_PREFIX) || name.starts_with(mimic::PREFIX)
}

/// What a run's state holds besides the weights: the finished epochs' rows, the best epoch
/// and score, and the epoch in progress when it was saved within one.
pub(super) type RunState = (Vec<EpochRow>, Option<(usize, f64)>, Option<PartialEpoch>);

impl Trainer {
    /// Loads a run's `state.safetensors` into `vs` and `opt` (refused when other settings wrote
    /// it) and says where the run resumes.
    pub(super) fn read_state(
        cfg: &TrainConfig,
        state: &Path,
        vs: &VarStore,
        opt: &mut optim::AdamW,
    ) -> Result<RunState> {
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
        let step = ck.metadata.get(META_STEP).and_then(|s| s.parse().ok()).unwrap_or(0);
        opt.load_state(&ck.tensors, step);
        let json = |key: &str| ck.metadata.get(key).map(String::as_str);
        let rows: Vec<EpochRow> = json(META_ROWS)
            .map(serde_json::from_str)
            .transpose()
            .context("reading the rows of the run's state")?
            .unwrap_or_default();
        let best: Option<(usize, f64)> =
            json(META_BEST).map(serde_json::from_str).transpose().context("reading the best epoch")?.flatten();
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

    pub(super) fn metadata(&self, epoch: usize) -> BTreeMap<String, String> {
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
    pub(super) fn save(&self, epoch: usize, improved: bool, partial: Option<&PartialEpoch>) -> Result<()> {
        let mut meta = self.metadata(epoch);
        if improved {
            // The network alone: the mimic adapters are training scaffolding.
            let net = self.vs.variables().into_iter().filter(|(n, _)| !is_scaffolding(n));
            checkpoint::save_tensors(net, &meta, &self.cfg.out.join("best.safetensors"))?;
        }
        meta.insert(META_RUN_CONFIG.into(), self.cfg.fingerprint());
        meta.insert(META_STEP.into(), self.opt.step.to_string());
        meta.insert(META_ROWS.into(), serde_json::to_string(&self.rows)?);
        meta.insert(META_BEST.into(), serde_json::to_string(&self.best)?);
        if let Some(p) = partial {
            meta.insert(META_PARTIAL.into(), serde_json::to_string(p)?);
        }
        let tensors = self.vs.variables().into_iter().chain(self.opt.state());
        checkpoint::save_tensors(tensors, &meta, &self.cfg.out.join("state.safetensors"))?;
        Ok(())
    }
}
