//! `smoke_seg_train eval`: an exported model measured the way the method reports it, through the
//! node's own pre- and post-processing (`smoke_seg_infer`): sample-wise mIoU, accuracy,
//! precision, recall and F1 against human masks, overall and per source, and the false-positive
//! rate on smokeless images (the share with any smoke region of at least the node's minimum
//! area).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use smoke_seg_infer::decode::{pixels_from_bytes, InputLimits, Pixels};
use smoke_seg_infer::model::{ModelSource, SmokeModel};
use smoke_seg_infer::postprocess::{segment, PostConfig};
use smoke_seg_infer::preprocess::preprocess;
use smoke_seg_infer::runtime::SessionConfig;

use crate::data::masks::read_mask;
use crate::metrics::{Counts, Metrics, MetricsAcc};

/// What to evaluate.
#[derive(Clone, Debug, Default)]
pub struct EvalConfig {
    pub model: PathBuf,
    /// Folders searched, in order, for `<name>.jpg|png`.
    pub images: Vec<PathBuf>,
    /// Human masks, `<name>.png`.
    pub masks: PathBuf,
    /// `index.csv` (image, source[, view]): which masks, and their source; else every mask, source `all`.
    pub index: Option<PathBuf>,
    /// Only these images (e.g. a run's validation views).
    pub only: Option<BTreeSet<String>>,
    /// Folders whose every image is smokeless.
    pub smokeless: Vec<PathBuf>,
    /// FIgLib scene folders: frames named `<epoch>_<offset>.jpg` with a negative offset are smokeless.
    pub smokeless_figlib: Vec<PathBuf>,
    /// Model input size (height, width).
    pub size: (usize, usize),
    pub threshold: Option<f32>,
    pub min_area_fraction: f32,
    pub threads: usize,
    /// ONNX Runtime's execution provider (`--device`).
    pub provider: smoke_seg_infer::ExecutionProvider,
    pub ort_path: Option<PathBuf>,
    /// Contact sheet of the first images with overlays.
    pub gallery: Option<PathBuf>,
    /// A second model (for example the fp32 export of an int8 one) whose masks on the labelled
    /// images this model's are compared with (at its own threshold).
    pub compare_to: Option<PathBuf>,
}

/// The JSON `eval` writes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EvalReport {
    pub model: String,
    pub size: String,
    pub threshold: f32,
    pub min_area_fraction: f32,
    /// miou, accuracy, precision, recall, f1, n_images (top-level keys in the JSON).
    #[serde(flatten)]
    pub overall: Metrics,
    pub per_source: BTreeMap<String, Metrics>,
    /// Share of smokeless images with a detection; null without smokeless images.
    pub fp_rate: Option<f64>,
    pub n_smokeless: usize,
    pub fp_images: Vec<String>,
    pub skipped: Vec<String>,
    /// How far the masks agree with those of `compare_to`; null without it.
    pub agreement: Option<Agreement>,
    /// Peak smoke probability of each region found: on the labelled images, of the regions whose
    /// box holds no human-mask pixel (`outside_masks`) and of the others (`on_masks`); of every
    /// region on the smokeless images (`smokeless`). The single-frame side of the alert's
    /// `alert_min_score` (docs/alerts.md).
    pub region_peaks: RegionPeaks,
}

/// Peaks of the regions an evaluation found, by where they were.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RegionPeaks {
    pub outside_masks: Vec<f32>,
    pub on_masks: Vec<f32>,
    pub smokeless: Vec<f32>,
}

/// Whether any pixel of `label` (row-major, `width` wide, non-zero = smoke) lies in `r`'s box.
fn box_holds_label(r: &smoke_seg_infer::postprocess::Region, label: &[u8], width: usize) -> bool {
    (r.y0 as usize..r.y1 as usize).any(|y| {
        label.get(y * width + r.x0 as usize..y * width + r.x1 as usize).is_some_and(|row| row.iter().any(|&v| v != 0))
    })
}

/// The masks of two models on the same images: the mean over images of the IoU of the two
/// masks (1 where both are empty), and the IoU of all their pixels pooled.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Agreement {
    pub compared_to: String,
    pub mean_iou: f64,
    pub pooled_iou: f64,
    pub n_images: usize,
}

/// Running sums for an [`Agreement`].
#[derive(Default)]
struct AgreementAcc {
    iou_sum: f64,
    intersection: u64,
    union: u64,
    n: usize,
}

impl AgreementAcc {
    fn add(&mut self, a: &[u8], b: &[u8]) {
        let (i, u) = a
            .iter()
            .zip(b)
            .fold((0u64, 0u64), |(i, u), (&x, &y)| (i + u64::from(x != 0 && y != 0), u + u64::from(x != 0 || y != 0)));
        self.iou_sum += if u == 0 { 1.0 } else { i as f64 / u as f64 };
        self.intersection += i;
        self.union += u;
        self.n += 1;
    }

    fn finish(&self, compared_to: &Path) -> Agreement {
        Agreement {
            compared_to: compared_to.display().to_string(),
            mean_iou: self.iou_sum / self.n.max(1) as f64,
            pooled_iou: if self.union == 0 { 1.0 } else { self.intersection as f64 / self.union as f64 },
            n_images: self.n,
        }
    }
}

/// Reads an image file into pixels as the node decodes a CompressedImage: a JPEG at the
/// smallest DCT scale that covers `at_least` (width, height; the model input), `frame_size`
/// the file's own size.
pub(crate) fn read_pixels(path: &Path, at_least: Option<(usize, usize)>) -> Result<Pixels<'static>> {
    let data = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let limits = InputLimits { max_pixels: u64::from(u32::MAX), max_bytes: usize::MAX };
    pixels_from_bytes(&data, "", &limits, at_least).with_context(|| format!("cannot decode image {}", path.display()))
}

/// The model's mask and region count for one image, through the node's code.
pub struct Predictor {
    model: SmokeModel,
    size: (usize, usize),
    post: PostConfig,
}

impl Predictor {
    pub fn new(cfg: &EvalConfig) -> Result<Self> {
        Self::of(&cfg.model, cfg.threshold, cfg)
    }

    /// `model` at `threshold` (default: its metadata's) with the rest of `cfg`'s settings.
    fn of(model: &Path, threshold: Option<f32>, cfg: &EvalConfig) -> Result<Self> {
        let session = SessionConfig { threads: cfg.threads, provider: cfg.provider, ..Default::default() };
        let model = SmokeModel::open_for(ModelSource::File(model), cfg.ort_path.as_deref(), &session, cfg.size)?;
        if let Some(w) = model.int8_warning() {
            eprintln!("warning: {w}");
        }
        let threshold = threshold.unwrap_or(model.info.meta.threshold);
        Ok(Predictor {
            model,
            size: cfg.size,
            post: PostConfig { threshold, min_area_fraction: cfg.min_area_fraction },
        })
    }

    /// The model input, (width, height).
    pub fn input_size(&self) -> (usize, usize) {
        (self.size.1, self.size.0)
    }

    /// `(mask 0/1 at the image's size, number of regions)`.
    pub fn predict(&mut self, px: &Pixels<'_>) -> Result<(Vec<u8>, usize)> {
        let (mask, regions) = self.predict_regions(px)?;
        Ok((mask, regions.len()))
    }

    /// `(mask 0/1 at the image's size, its regions)`.
    pub fn predict_regions(&mut self, px: &Pixels<'_>) -> Result<(Vec<u8>, Vec<smoke_seg_infer::postprocess::Region>)> {
        let (h, w) = self.size;
        let input = preprocess(px, h, w, self.model.info.meta.mean, self.model.info.meta.std);
        let prob = self.model.run(input.view())?;
        let plane = prob.index_axis(ndarray::Axis(0), 0);
        let plane = plane.index_axis(ndarray::Axis(0), 0);
        let (fw, fh) = px.frame_size;
        let seg = segment(plane, fw, fh, &self.post);
        Ok((seg.mask.iter().map(|&v| u8::from(v != 0)).collect(), seg.regions))
    }
}

/// A FIgLib frame from before ignition (`<epoch>_<offset>` with a negative offset).
fn figlib_smokeless(name: &str) -> bool {
    smoke_seg_infer::files::figlib_frame(name).is_some_and(|(_, offset)| offset < 0)
}

/// The JPEG and PNG files of `dir`, sorted by name.
pub(crate) fn images_in(dir: &Path) -> Result<Vec<PathBuf>> {
    smoke_seg_infer::files::image_files(dir).with_context(|| format!("reading {}", dir.display()))
}

/// Runs the evaluation.
/// `(name, source)` of every labelled image: the index's rows, or every mask in the folder.
fn labelled_rows(cfg: &EvalConfig) -> Result<Vec<(String, String)>> {
    let mut rows: Vec<(String, String)> = match &cfg.index {
        Some(index) => crate::data::human::read_index(index)?,
        None => images_in(&cfg.masks)?
            .iter()
            .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(|s| (s.to_string(), "all".to_string())))
            .collect(),
    };
    if let Some(only) = &cfg.only {
        rows.retain(|(n, _)| only.contains(n));
    }
    Ok(rows)
}

/// Segmentation metrics over the labelled images, overall and per source.
#[derive(Default)]
struct Scored {
    overall: MetricsAcc,
    by_source: BTreeMap<String, MetricsAcc>,
    tiles: Vec<Tile>,
}

/// A gallery tile: an overlay and its caption.
type Tile = (image::RgbImage, String);

/// What scoring one labelled image gives: its counts, its gallery tile, the predicted mask
/// and the pixels it was predicted from.
type ScoredImage = (Counts, Option<Tile>, Vec<u8>, Pixels<'static>);

/// Where one scored image's regions were: (peaks outside the human mask, peaks on it).
type Peaks = (Vec<f32>, Vec<f32>);

/// One labelled image's counts and its predicted mask; `Ok(None)` (with the reason in
/// `skipped`) when it cannot be scored.
fn score_one(
    pred: &mut Predictor,
    cfg: &EvalConfig,
    name: &str,
    skipped: &mut Vec<String>,
    peaks: &mut Peaks,
) -> Result<Option<ScoredImage>> {
    let Some(img_path) = cfg.images.iter().find_map(|d| crate::data::find_image(d, name)) else {
        skipped.push(format!("{name}: no image in {:?}", cfg.images));
        return Ok(None);
    };
    let Some(mask_path) = crate::data::human::mask_path(&cfg.masks, name) else {
        skipped.push(format!("{name}: no human mask in {}", cfg.masks.display()));
        return Ok(None);
    };
    let label = match read_mask(&mask_path) {
        Ok(m) => m,
        Err(e) => {
            skipped.push(e.to_string());
            return Ok(None);
        }
    };
    let px = match read_pixels(&img_path, Some(pred.input_size())) {
        Ok(p) => p,
        Err(e) => {
            skipped.push(format!("{e:#}"));
            return Ok(None);
        }
    };
    let (fw, fh) = px.frame_size;
    if (fw, fh) != (label.width as usize, label.height as usize) {
        skipped.push(format!("{name}: image {fw}x{fh} but mask {}x{}", label.width, label.height));
        return Ok(None);
    }
    let (mask, regions) = pred.predict_regions(&px)?;
    for r in &regions {
        let side = if box_holds_label(r, &label.data, fw) { &mut peaks.1 } else { &mut peaks.0 };
        side.push(r.peak);
    }
    let c = Counts::of(&mask, &label.data);
    let tile = match cfg.gallery.is_some() {
        true => {
            let rgb = image::RgbImage::from_raw(fw as u32, fh as u32, px.to_rgb8()).context("image buffer")?;
            Some((crate::pictures::overlay(&rgb, Some(&mask), Some(&label.data)), format!("IoU {:.2} {name}", c.iou())))
        }
        false => None,
    };
    Ok(Some((c, tile, mask, px)))
}

/// The smokeless images the configuration names, and those of them with a region.
fn false_positives(
    pred: &mut Predictor,
    cfg: &EvalConfig,
    skipped: &mut Vec<String>,
    peaks: &mut Vec<f32>,
) -> Result<(usize, Vec<String>)> {
    let mut smokeless: Vec<PathBuf> = Vec::new();
    for d in &cfg.smokeless {
        smokeless.extend(images_in(d)?);
    }
    for d in &cfg.smokeless_figlib {
        smokeless.extend(
            images_in(d)?.into_iter().filter(|p| p.file_stem().and_then(|s| s.to_str()).is_some_and(figlib_smokeless)),
        );
    }
    let mut fp_images = Vec::new();
    let mut n_smokeless = 0;
    for p in &smokeless {
        match read_pixels(p, Some(pred.input_size())) {
            Ok(px) => {
                n_smokeless += 1;
                let (_, regions) = pred.predict_regions(&px)?;
                peaks.extend(regions.iter().map(|r| r.peak));
                if !regions.is_empty() {
                    fp_images.push(p.display().to_string());
                }
            }
            Err(e) => skipped.push(format!("{e:#}")),
        }
    }
    Ok((n_smokeless, fp_images))
}

/// Runs the evaluation a configuration describes.
pub fn evaluate(cfg: &EvalConfig) -> Result<EvalReport> {
    let mut pred = Predictor::new(cfg)?;
    let mut reference = cfg.compare_to.as_deref().map(|m| Predictor::of(m, None, cfg)).transpose()?;
    let mut agreement = AgreementAcc::default();
    let rows = labelled_rows(cfg)?;
    let mut scored = Scored::default();
    let mut skipped = Vec::new();
    let mut peaks = Peaks::default();
    let bar = indicatif::ProgressBar::new(rows.len() as u64);
    for (name, source) in &rows {
        bar.inc(1);
        if let Some((c, tile, mask, px)) = score_one(&mut pred, cfg, name, &mut skipped, &mut peaks)? {
            scored.overall.add(&c);
            scored.by_source.entry(source.clone()).or_default().add(&c);
            if scored.tiles.len() < 24 {
                scored.tiles.extend(tile);
            }
            if let Some(r) = reference.as_mut() {
                agreement.add(&mask, &r.predict(&px)?.0);
            }
        }
    }
    bar.finish_and_clear();
    let mut smokeless_peaks = Vec::new();
    let (n_smokeless, fp_images) = false_positives(&mut pred, cfg, &mut skipped, &mut smokeless_peaks)?;
    if let Some(g) = &cfg.gallery {
        crate::pictures::save_png(&crate::pictures::gallery(&scored.tiles, 6, 320, 240), g)?;
    }
    Ok(EvalReport {
        model: cfg.model.display().to_string(),
        size: format!("{}x{}", cfg.size.0, cfg.size.1),
        threshold: pred.post.threshold,
        min_area_fraction: pred.post.min_area_fraction,
        overall: scored.overall.metrics(),
        per_source: scored.by_source.into_iter().map(|(k, v)| (k, v.metrics())).collect(),
        fp_rate: (n_smokeless > 0).then(|| fp_images.len() as f64 / n_smokeless as f64),
        n_smokeless,
        fp_images,
        skipped,
        agreement: cfg.compare_to.as_deref().map(|m| agreement.finish(m)),
        region_peaks: RegionPeaks { outside_masks: peaks.0, on_masks: peaks.1, smokeless: smokeless_peaks },
    })
}

#[cfg(test)]
mod tests {
    use super::box_holds_label;

    #[test]
    fn a_region_box_holds_the_label_only_where_a_mask_pixel_falls_in_it() {
        let w = 8;
        let mut label = vec![0u8; w * 6];
        label[3 * w + 5] = 255;
        let r = |x0, y0, x1, y1| smoke_seg_infer::postprocess::Region {
            x0,
            y0,
            x1,
            y1,
            area_pixels: 0,
            area_fraction: 0.0,
            centroid: (0.0, 0.0),
            base: (0.0, 0.0),
            score: 0.0,
            peak: 0.0,
        };
        assert!(box_holds_label(&r(4, 2, 6, 4), &label, w));
        assert!(!box_holds_label(&r(0, 0, 5, 6), &label, w), "x1 is exclusive");
        assert!(!box_holds_label(&r(5, 4, 8, 6), &label, w), "rows 4 and 5 only");
    }

    #[test]
    fn figlib_names_with_negative_offsets_are_smokeless() {
        assert!(super::figlib_smokeless("1532813226_-02400"));
        assert!(!super::figlib_smokeless("1532815326_+00000"));
        assert!(!super::figlib_smokeless("1532815386_+00060"));
        assert!(!super::figlib_smokeless("no_offset_here"));
    }
}
