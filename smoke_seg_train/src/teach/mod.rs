//! Teachers turn an image's boxes into a pseudo-mask, and `teach` runs one over a whole dataset:
//! one mask PNG per image (with `--soft`, the teacher's probability map beside it, in `soft/`),
//! resumable (files already written are kept), with progress.
//! The `box` teacher (filled boxes) is the method's direct box-supervision baseline; [`boxsup`]
//! runs a box-supervised PIDNet-M/L, [`sam`] a box-prompted Segment Anything model.

pub mod boxsup;
pub mod sam;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

pub use crate::data::box_mask;
use crate::data::masks::{soft_path, write_mask, write_soft, Mask, SOFT_DIR};
use crate::data::{Labelled, Skipped};

/// What a `teach` run did.
#[derive(Debug, Default)]
pub struct TeachSummary {
    pub written: usize,
    pub kept: usize,
    pub skipped: Vec<Skipped>,
}

/// What a teacher makes of one image: its mask and, for a teacher with probabilities, the
/// probability map (x 255, the mask's size).
pub struct Taught {
    pub mask: Mask,
    pub soft: Option<image::GrayImage>,
}

impl From<Mask> for Taught {
    fn from(mask: Mask) -> Self {
        Taught { mask, soft: None }
    }
}

/// Writes `<out>/<name>.png` for every labelled image with `teacher` and, with `soft`, its
/// probability map `<out>/soft/<name>.png`; images whose files are all there are kept.
pub fn teach(
    labelled: &[Labelled],
    out: &Path,
    mut teacher: impl FnMut(&Labelled) -> Result<Taught>,
    soft: bool,
    progress: bool,
) -> Result<TeachSummary> {
    let dir = if soft { out.join(SOFT_DIR) } else { out.to_path_buf() };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let bar =
        if progress { indicatif::ProgressBar::new(labelled.len() as u64) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template("teach [{bar:30}] {pos}/{len} images, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut s = TeachSummary::default();
    for l in labelled {
        let path: PathBuf = out.join(format!("{}.png", l.name));
        let soft_file = soft.then(|| soft_path(out, &l.name));
        if path.is_file() && soft_file.as_ref().is_none_or(|p| p.is_file()) {
            s.kept += 1;
        } else {
            match teacher(l) {
                Ok(t) => {
                    if let Some(p) = &soft_file {
                        write_soft(p, t.soft.as_ref().context("this teacher has no probabilities (--soft)")?)?;
                    }
                    write_mask(&path, &t.mask)?;
                    s.written += 1;
                }
                Err(e) => s.skipped.push(Skipped { path: l.image.clone(), reason: format!("{e:#}") }),
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(s)
}

/// One teacher's masks against human masks: overall and by source (the `source` column of the
/// masks' `index.csv`). Images whose teacher mask is missing count as empty predictions.
pub fn report(
    masks_dir: &Path,
    human_dir: &Path,
    only: Option<&std::collections::BTreeSet<String>>,
) -> Result<serde_json::Value> {
    use crate::data::masks::read_mask;
    use crate::metrics::{Counts, MetricsAcc};
    let rows = crate::data::human::read_index(&human_dir.join(crate::data::human::INDEX))?;
    let mut overall = MetricsAcc::default();
    let mut by_source: std::collections::BTreeMap<String, MetricsAcc> = Default::default();
    let (mut missing, mut skipped) = (0usize, Vec::new());
    for (name, source) in &rows {
        if only.is_some_and(|o| !o.contains(name)) {
            continue;
        }
        let Some(human_path) = crate::data::human::mask_path(human_dir, name) else {
            skipped.push(format!("{name}: no human mask in {}", human_dir.display()));
            continue;
        };
        let human = match read_mask(&human_path) {
            Ok(m) => m,
            Err(e) => {
                skipped.push(e.to_string());
                continue;
            }
        };
        let pred_path = masks_dir.join(format!("{name}.png"));
        let pred = if pred_path.is_file() {
            match read_mask(&pred_path) {
                Ok(m) => m,
                Err(e) => {
                    skipped.push(e.to_string());
                    continue;
                }
            }
        } else {
            missing += 1;
            crate::data::masks::Mask { width: human.width, height: human.height, data: vec![0; human.data.len()] }
        };
        if (pred.width, pred.height) != (human.width, human.height) {
            skipped.push(format!(
                "{name}: teacher mask {}x{} vs human {}x{}",
                pred.width, pred.height, human.width, human.height
            ));
            continue;
        }
        let c = Counts::of(&pred.data, &human.data);
        overall.add(&c);
        by_source.entry(source.clone()).or_default().add(&c);
    }
    Ok(serde_json::json!({
        "overall": overall.metrics(),
        "per_source": by_source.iter().map(|(k, v)| (k.clone(), serde_json::to_value(v.metrics()).unwrap_or_default())).collect::<serde_json::Map<_, _>>(),
        "missing_teacher_masks": missing,
        "skipped": skipped,
    }))
}

/// A contact sheet of up to `n` images of the report: the teacher's mask tinted red, the human
/// mask's outline in green, the image's IoU in the caption. Images are looked up in `image_dirs`.
pub fn report_gallery(
    masks_dir: &Path,
    human_dir: &Path,
    image_dirs: &[PathBuf],
    only: Option<&std::collections::BTreeSet<String>>,
    n: usize,
    out: &Path,
) -> Result<usize> {
    use crate::data::masks::read_mask;
    let rows = crate::data::human::read_index(&human_dir.join(crate::data::human::INDEX))?;
    let mut tiles = Vec::new();
    for (name, _) in &rows {
        if tiles.len() >= n {
            break;
        }
        if only.is_some_and(|o| !o.contains(name)) {
            continue;
        }
        let Some(img_path) = image_dirs.iter().find_map(|d| crate::data::find_image(d, name)) else {
            continue;
        };
        let Some(human_path) = crate::data::human::mask_path(human_dir, name) else { continue };
        let (Ok(img), Ok(human)) = (image::open(&img_path), read_mask(&human_path)) else {
            continue;
        };
        let img = img.to_rgb8();
        if img.dimensions() != (human.width, human.height) {
            continue;
        }
        let pred =
            read_mask(&masks_dir.join(format!("{name}.png"))).ok().filter(|m| (m.width, m.height) == img.dimensions());
        let iou = pred.as_ref().map(|p| crate::metrics::Counts::of(&p.data, &human.data).iou()).unwrap_or(0.0);
        let tile = crate::pictures::overlay(&img, pred.as_ref().map(|p| p.data.as_slice()), Some(&human.data));
        tiles.push((tile, format!("IoU {iou:.2} {name}")));
    }
    let sheet = crate::pictures::gallery(&tiles, 6, 320, 240);
    crate::pictures::save_png(&sheet, out)?;
    Ok(tiles.len())
}

/// The validation images of a training run's `split.json` (`val_views` against `views.csv`,
/// so images outside the run's own list count too).
pub fn validation_names(split_json: &Path, views_csv: &Path) -> Result<std::collections::BTreeSet<String>> {
    split_view_names(split_json, views_csv, "val_views")
}

/// The images of the views a run's `split.json` lists under `key` (`val_views`, the selection
/// views; `holdout_views`, those held back from selection), by `views.csv`.
pub fn split_view_names(split_json: &Path, views_csv: &Path, key: &str) -> Result<std::collections::BTreeSet<String>> {
    let text = std::fs::read_to_string(split_json)
        .with_context(|| format!("reading {} (written by `smoke_seg_train train`)", split_json.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", split_json.display()))?;
    let val_views: std::collections::BTreeSet<String> = v[key]
        .as_array()
        .with_context(|| {
            format!("{} has no {key} list (a run trained with --holdout-views writes one)", split_json.display())
        })?
        .iter()
        .filter_map(|x| x.as_str().map(String::from))
        .collect();
    let views = crate::data::views::read_views(views_csv)?;
    Ok(views.into_iter().filter(|(_, view)| val_views.contains(view)).map(|(n, _)| n).collect())
}
