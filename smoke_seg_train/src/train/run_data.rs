//! A run's data ([`RunData`], [`load_data`]): the training and validation images with their
//! targets (boxes or mask folders), split by camera view, the smokeless negatives, and the human
//! masks that validation scores against.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{bail, Context, Result};
use tch::Tensor;

use super::config::{Target, TrainConfig};
use super::rows::write_atomic;
use super::samples::{self, Item};
use crate::data::masks::read_mask;

/// Training and validation data of a run.
pub struct RunData {
    pub train: Vec<Item>,
    pub val: Vec<Item>,
    /// Human masks of validation items, by position in `val`.
    pub val_human: Vec<Option<Tensor>>,
    /// The camera view of each validation item (`views.csv`; "" when it has none).
    pub val_view: Vec<String>,
    pub skipped: Vec<crate::data::Skipped>,
    pub val_on_train: bool,
    /// Smokeless images (empty targets), drawn `negative_share · train.len()` times an epoch.
    pub negatives: Vec<Item>,
}

impl RunData {
    /// Training draw `i`: a training image, or past them a negative.
    pub(super) fn item(&self, i: usize) -> &Item {
        draw_item(&self.train, &self.negatives, i)
    }
}

/// Index ranges of `items` of at most `max` consecutive images of one size (validation batches).
pub(super) fn same_size_runs(items: &[Item], max: usize) -> Vec<std::ops::Range<usize>> {
    let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
    for (i, it) in items.iter().enumerate() {
        let size = it.sample.image.dimensions();
        match runs.last_mut() {
            Some(r) if r.len() < max && items[r.start].sample.image.dimensions() == size => r.end = i + 1,
            _ => runs.push(i..i + 1),
        }
    }
    runs
}

/// Training draw `i` of `train` followed by `negatives` (repeating).
pub(super) fn draw_item<'a>(train: &'a [Item], negatives: &'a [Item], i: usize) -> &'a Item {
    train.get(i).unwrap_or_else(|| &negatives[(i - train.len()) % negatives.len().max(1)])
}

/// Reads and splits the data a config names.
pub fn load_data(cfg: &TrainConfig) -> Result<RunData> {
    let views = crate::data::views::read_views(&cfg.views)?;
    let (train_items, val_items, mut skipped, names_train, names_val, val_views, held);
    match &cfg.target {
        Target::Boxes(dir) => {
            let (labelled, sk) = crate::data::boxes::read_voc_dir(dir, &cfg.images, "smoke")?;
            let names: Vec<String> = labelled.iter().map(|l| l.name.clone()).collect();
            SplitNames { train: names_train, val: names_val, val_views, held } = split_names(cfg, &names, &views)?;
            let by_name: BTreeMap<&str, &crate::data::Labelled> =
                labelled.iter().map(|l| (l.name.as_str(), l)).collect();
            let pick = |ns: &[String]| ns.iter().filter_map(|n| by_name.get(n.as_str()).copied()).collect::<Vec<_>>();
            let (t, s1) = samples::load_boxes(&pick(&names_train));
            let (v, s2) = samples::load_boxes(&pick(&names_val));
            (train_items, val_items) = (t, v);
            skipped = sk.into_iter().chain(s1).chain(s2).collect::<Vec<_>>();
        }
        Target::Masks(dir) => {
            let mut names: Vec<String> = std::fs::read_dir(dir)
                .with_context(|| format!("reading teacher masks {}", dir.display()))?
                .filter_map(|e| e.ok())
                .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix(".png")).map(String::from))
                .collect();
            names.sort();
            if names.is_empty() {
                bail!("no mask PNGs in {}: run `smoke_seg_train teach` first", dir.display());
            }
            let soft = cfg.distill.soft > 0.0;
            if soft && !dir.join(crate::data::masks::SOFT_DIR).is_dir() {
                bail!(
                    "--soft-targets reads the teacher's probabilities from {}, which is missing: \
                     write them with `smoke_seg_train teach --teacher boxsup --soft --out {}`",
                    dir.join(crate::data::masks::SOFT_DIR).display(),
                    dir.display()
                );
            }
            SplitNames { train: names_train, val: names_val, val_views, held } = split_names(cfg, &names, &views)?;
            let (t, s1) = samples::load_distillation(&names_train, &cfg.images, dir, soft);
            let (v, s2) = samples::load_distillation(&names_val, &cfg.images, dir, false);
            (train_items, val_items) = (t, v);
            skipped = s1.into_iter().chain(s2).collect();
        }
    }
    let split_file = serde_json::json!({
        "seed": cfg.seed,
        "split_seed": cfg.split_seed.unwrap_or(cfg.seed),
        "val_fraction": cfg.val_fraction,
        "train_images": names_train,
        "val_images": names_val,
        "val_views": val_views,
        "holdout_views": held.views,
        "holdout_images": held.names,
    });
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    write_atomic(&cfg.out.join("split.json"), &serde_json::to_string_pretty(&split_file)?)?;
    if train_items.is_empty() {
        bail!("no training images could be read (images {}, {} skipped)", cfg.images.display(), skipped.len());
    }
    let val_on_train = val_items.is_empty();
    let val = if val_on_train { train_items.clone() } else { val_items };
    let val_human = match &cfg.human_masks {
        None => (0..val.len()).map(|_| None).collect(),
        Some(dir) => {
            val.iter().map(|it| human_mask(dir, &it.name, it.sample.image.dimensions(), &mut skipped)).collect()
        }
    };
    let val_view = val.iter().map(|it| views.get(&it.name).cloned().unwrap_or_default()).collect();
    let negatives = match cfg.negatives.is_empty() {
        true => Vec::new(),
        false => {
            let size = samples::common_size(&train_items);
            let (n, sk) = samples::load_negatives(&cfg.negatives, size);
            skipped.extend(sk);
            if n.is_empty() {
                bail!("no smokeless image could be read from --negatives {:?}", cfg.negatives);
            }
            n
        }
    };
    Ok(RunData { train: train_items, val, val_human, val_view, skipped, val_on_train, negatives })
}

/// With human masks, validation images that have one come first (a `--max-val` subset then
/// holds the images the best epoch is chosen on).
/// The run's training and validation names (split by view with the split seed, each limited as
/// the configuration says, human-masked validation images first) and the validation views.
fn split_names(cfg: &TrainConfig, names: &[String], views: &BTreeMap<String, String>) -> Result<SplitNames> {
    let split_seed = cfg.split_seed.unwrap_or(cfg.seed);
    let mut split = crate::data::views::split_by_view(names, views, cfg.val_fraction, split_seed);
    let held_views =
        crate::data::views::hold_out(&split.val_views, cfg.holdout_views, split_seed).map_err(anyhow::Error::msg)?;
    let is_held = |n: &String| views.get(n).is_some_and(|v| held_views.contains(v));
    let held_names: Vec<String> = split.val.iter().filter(|n| is_held(n)).cloned().collect();
    split.val.retain(|n| !is_held(n));
    split.val_views.retain(|v| !held_views.contains(v));
    let val = limit(human_first(split.val, cfg.human_masks.as_deref()), cfg.max_val);
    Ok(SplitNames {
        train: limit(split.train, cfg.max_train),
        val,
        val_views: split.val_views,
        held: HeldOut { views: held_views, names: held_names },
    })
}

/// A run's names: training, validation (selection) and its views, and those held out.
struct SplitNames {
    train: Vec<String>,
    val: Vec<String>,
    val_views: BTreeSet<String>,
    held: HeldOut,
}

/// Validation views held back from selection, and their images.
struct HeldOut {
    views: BTreeSet<String>,
    names: Vec<String>,
}

fn human_first(mut names: Vec<String>, human: Option<&Path>) -> Vec<String> {
    if let Some(dir) = human {
        names.sort_by_key(|n| crate::data::human::mask_path(dir, n).is_none());
    }
    names
}

fn limit(mut v: Vec<String>, n: Option<usize>) -> Vec<String> {
    if let Some(n) = n {
        v.truncate(n);
    }
    v
}

/// The human mask of `name` as a `[1, 1, H, W]` float tensor, if there is one; one that cannot
/// be read or is not of the image's size is reported in `skipped` (the image validates without).
fn human_mask(dir: &Path, name: &str, (w, h): (u32, u32), skipped: &mut Vec<crate::data::Skipped>) -> Option<Tensor> {
    let path = crate::data::human::mask_path(dir, name)?;
    let m = match read_mask(&path) {
        Ok(m) if (m.width, m.height) == (w, h) => m,
        Ok(m) => {
            let reason = format!("human mask {}x{}, image {w}x{h}: validated without it", m.width, m.height);
            skipped.push(crate::data::Skipped { path, reason });
            return None;
        }
        Err(e) => {
            skipped.push(crate::data::Skipped { path, reason: format!("{e}: validated without it") });
            return None;
        }
    };
    let v: Vec<f32> = m.data.iter().map(|&x| f32::from(x != 0)).collect();
    Some(Tensor::from_slice(&v).view([1, 1, h as i64, w as i64]))
}
