//! Training data in memory: each image with its target (a teacher mask, or the filled boxes for
//! box supervision), boundary labels from the mask's Canny edges, and the regions crops are
//! drawn around; then crops, augmentation and batches as tensors.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use image::{GrayImage, RgbImage};
use rand::Rng;
use tch::Tensor;

use super::augment::{augment, Op, Sample};
use crate::data::masks::{read_mask, read_soft, soft_path};
use crate::data::{find_image, BBox, Labelled, Skipped};

/// One image ready for training.
#[derive(Clone, Debug)]
pub struct Item {
    pub name: String,
    pub sample: Sample,
    /// Boxes crops are drawn around: the label boxes, or the teacher mask's region boxes.
    pub anchors: Vec<BBox>,
}

/// Boundary labels as the reference makes them: Canny edges of the mask, dilated with a 4x4
/// kernel (OpenCV anchor: offsets -2..=1), and a 6-pixel image border cleared. 0/1.
pub fn boundary_from_mask(mask: &GrayImage) -> GrayImage {
    let scaled = GrayImage::from_fn(mask.width(), mask.height(), |x, y| {
        image::Luma([if mask.get_pixel(x, y).0[0] != 0 { 255 } else { 0 }])
    });
    let edges = imageproc::edges::canny(&scaled, 50.0, 100.0);
    let (w, h) = (mask.width() as i64, mask.height() as i64);
    let mut out = GrayImage::new(mask.width(), mask.height());
    const BORDER: i64 = 6;
    for y in BORDER..(h - BORDER).max(BORDER) {
        for x in BORDER..(w - BORDER).max(BORDER) {
            // Dilation: any edge pixel under the kernel placed at (x, y).
            let hit = (-2..=1).any(|dy| {
                (-2..=1).any(|dx| {
                    let (sx, sy) = (x + dx, y + dy);
                    sx >= 0 && sy >= 0 && sx < w && sy < h && edges.get_pixel(sx as u32, sy as u32).0[0] != 0
                })
            });
            if hit {
                out.put_pixel(x as u32, y as u32, image::Luma([1]));
            }
        }
    }
    out
}

/// Bounding boxes of the 8-connected regions of a 0/1 mask.
pub fn region_boxes(mask: &GrayImage) -> Vec<BBox> {
    let labels = imageproc::region_labelling::connected_components(
        mask,
        imageproc::region_labelling::Connectivity::Eight,
        image::Luma([0u8]),
    );
    let mut boxes: BTreeMap<u32, BBox> = BTreeMap::new();
    for (x, y, l) in labels.enumerate_pixels() {
        let l = l.0[0];
        if l == 0 {
            continue;
        }
        let (xf, yf) = (x as f32, y as f32);
        let b = boxes.entry(l).or_insert(BBox { x0: xf, y0: yf, x1: xf + 1.0, y1: yf + 1.0 });
        b.x0 = b.x0.min(xf);
        b.y0 = b.y0.min(yf);
        b.x1 = b.x1.max(xf + 1.0);
        b.y1 = b.y1.max(yf + 1.0);
    }
    boxes.into_values().collect()
}

fn read_rgb(path: &Path) -> Result<RgbImage> {
    Ok(image::open(path).with_context(|| format!("cannot decode image {}", path.display()))?.to_rgb8())
}

/// Loads images with their teacher masks (`<masks>/<name>.png`) and, with `soft`, the teacher's
/// probability maps (`<masks>/soft/<name>.png`). Images without a mask (or map), or whose files
/// cannot be read or differ in size, are skipped by name.
pub fn load_distillation(names: &[String], images: &Path, masks: &Path, soft: bool) -> (Vec<Item>, Vec<Skipped>) {
    let mut items = Vec::new();
    let mut skipped = Vec::new();
    let bar = indicatif::ProgressBar::new(names.len() as u64).with_message("loading images and teacher masks");
    for name in names {
        bar.inc(1);
        let image_path = find_image(images, name);
        let mask_path = masks.join(format!("{name}.png"));
        let res = (|| -> Result<Item> {
            let image_path = image_path.with_context(|| format!("no image for {name} in {}", images.display()))?;
            let image = read_rgb(&image_path)?;
            let m = read_mask(&mask_path)?;
            if (m.width, m.height) != image.dimensions() {
                anyhow::bail!(
                    "mask {} is {}x{}, its image {}x{}",
                    mask_path.display(),
                    m.width,
                    m.height,
                    image.width(),
                    image.height()
                );
            }
            let soft = if soft { Some(read_soft_beside(masks, name, image.dimensions())?) } else { None };
            let mask = GrayImage::from_raw(m.width, m.height, m.data).context("mask buffer")?;
            let boundary = boundary_from_mask(&mask);
            let anchors = region_boxes(&mask);
            Ok(Item { name: name.clone(), sample: Sample { image, mask, boundary, soft }, anchors })
        })();
        match res {
            Ok(i) => items.push(i),
            Err(e) => skipped.push(Skipped { path: mask_path, reason: format!("{e:#}") }),
        }
    }
    bar.finish_and_clear();
    (items, skipped)
}

/// The probability map of `name` in mask folder `masks`, which must be `size` (the image's).
fn read_soft_beside(masks: &Path, name: &str, size: (u32, u32)) -> Result<GrayImage> {
    let path = soft_path(masks, name);
    let soft = read_soft(&path)?;
    if soft.dimensions() != size {
        anyhow::bail!("probability map {} is {:?}, its image {size:?}", path.display(), soft.dimensions());
    }
    Ok(soft)
}

/// Loads labelled images for box supervision: the target is the filled boxes, the boundary is
/// empty (box supervision has no boundary labels).
pub fn load_boxes(labelled: &[&Labelled]) -> (Vec<Item>, Vec<Skipped>) {
    let mut items = Vec::new();
    let mut skipped = Vec::new();
    let bar = indicatif::ProgressBar::new(labelled.len() as u64).with_message("loading images and boxes");
    for l in labelled {
        bar.inc(1);
        match read_rgb(&l.image) {
            Ok(image) => {
                let m =
                    crate::data::box_mask(&Labelled { width: image.width(), height: image.height(), ..(*l).clone() });
                let mask = GrayImage::from_raw(m.width, m.height, m.data)
                    .unwrap_or_else(|| GrayImage::new(image.width(), image.height()));
                let boundary = GrayImage::new(image.width(), image.height());
                items.push(Item {
                    name: l.name.clone(),
                    sample: Sample { image, mask, boundary, soft: None },
                    anchors: l.boxes.clone(),
                });
            }
            Err(e) => skipped.push(Skipped { path: l.image.clone(), reason: format!("{e:#}") }),
        }
    }
    bar.finish_and_clear();
    (items, skipped)
}

/// The most common image size of `items` (ties: the larger), `(width, height)`.
pub fn common_size(items: &[Item]) -> (u32, u32) {
    let mut count: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for it in items {
        *count.entry(it.sample.image.dimensions()).or_default() += 1;
    }
    count.into_iter().max_by_key(|&(size, n)| (n, size)).map_or((640, 480), |(size, _)| size)
}

/// The largest centred part of `img` with the aspect of `(w, h)`, resized to `(w, h)`.
fn fit_to(img: &RgbImage, (w, h): (u32, u32)) -> RgbImage {
    let (iw, ih) = img.dimensions();
    let (cw, ch) = if iw as u64 * h as u64 > ih as u64 * w as u64 {
        ((ih as u64 * w as u64 / h as u64) as u32, ih)
    } else {
        (iw, (iw as u64 * h as u64 / w as u64) as u32)
    };
    let c = image::imageops::crop_imm(img, (iw - cw) / 2, (ih - ch) / 2, cw.max(1), ch.max(1)).to_image();
    image::imageops::resize(&c, w, h, image::imageops::FilterType::Triangle)
}

/// Smokeless images (hard negatives) for training: every image of the folders, fitted to
/// `size` (centred crop to its aspect, then resized) so they batch with the training images,
/// with empty masks and boundaries. FIgLib scene folders (`<epoch>_<offset>.jpg`) give only
/// their frames before ignition (negative offset), the smokeless ones. Unreadable files are
/// skipped by name.
pub fn load_negatives(dirs: &[std::path::PathBuf], size: (u32, u32)) -> (Vec<Item>, Vec<Skipped>) {
    let mut items = Vec::new();
    let mut skipped = Vec::new();
    for dir in dirs {
        let mut paths: Vec<std::path::PathBuf> = match std::fs::read_dir(dir) {
            Ok(rd) => rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| is_smokeless_image(p)).collect(),
            Err(e) => {
                skipped.push(Skipped { path: dir.clone(), reason: format!("cannot read the folder: {e}") });
                continue;
            }
        };
        paths.sort();
        for path in paths {
            match read_rgb(&path) {
                Ok(img) => {
                    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
                    items.push(Item { name, sample: Sample::smokeless(fit_to(&img, size)), anchors: Vec::new() });
                }
                Err(e) => skipped.push(Skipped { path, reason: format!("{e:#}") }),
            }
        }
    }
    (items, skipped)
}

/// An image file that is not a FIgLib frame after ignition (`<epoch>_<offset>.jpg`, offset >= 0).
fn is_smokeless_image(p: &Path) -> bool {
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let after_ignition = smoke_seg_infer::files::figlib_frame(stem).is_some_and(|(_, offset)| offset >= 0);
    smoke_seg_infer::files::is_image_file(p) && !after_ignition
}

/// Where training crops come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropConfig {
    /// Crop size (height, width); `None` trains on whole images.
    pub size: Option<(u32, u32)>,
    /// Share of crops placed so that a random anchor box's random point is inside; the rest are
    /// uniform (background, for false positives).
    pub anchored: f64,
}

fn crop(s: &Sample, x0: u32, y0: u32, w: u32, h: u32) -> Sample {
    s.transformed(
        |i| image::imageops::crop_imm(i, x0, y0, w, h).to_image(),
        |l| image::imageops::crop_imm(l, x0, y0, w, h).to_image(),
    )
}

/// One training sample from `item`: a crop (anchored or uniform), then augmentation.
pub fn draw_sample(item: &Item, cfg: &CropConfig, ops: &[Op], augment_on: bool, rng: &mut impl Rng) -> Sample {
    let s = &item.sample;
    let (iw, ih) = s.image.dimensions();
    let cropped = match cfg.size {
        None => s.clone(),
        Some((ch, cw)) => {
            let (cw, ch) = (cw.min(iw), ch.min(ih));
            let (x0, y0) = if !item.anchors.is_empty() && rng.random_bool(cfg.anchored.clamp(0.0, 1.0)) {
                let b = item.anchors[rng.random_range(0..item.anchors.len())];
                let px = rng.random_range(b.x0..b.x1.max(b.x0 + 1.0)) as i64;
                let py = rng.random_range(b.y0..b.y1.max(b.y0 + 1.0)) as i64;
                let x0 = px - rng.random_range(0..cw as i64);
                let y0 = py - rng.random_range(0..ch as i64);
                (x0.clamp(0, (iw - cw) as i64) as u32, y0.clamp(0, (ih - ch) as i64) as u32)
            } else {
                (rng.random_range(0..=iw - cw), rng.random_range(0..=ih - ch))
            };
            crop(s, x0, y0, cw, ch)
        }
    };
    if augment_on {
        augment(cropped, ops, rng).0
    } else {
        cropped
    }
}

/// A batch as tensors: normalised images `[B, 3, H, W]`, masks and boundaries `[B, 1, H, W]`
/// (float 0/1), and CIE Lab images `[B, 3, H, W]` for the pairwise affinity loss.
pub struct Batch {
    pub images: Tensor,
    pub masks: Tensor,
    pub boundaries: Tensor,
    pub lab: Tensor,
    /// The teacher's probabilities `[B, 1, H, W]` in [0, 1] when a sample has them (the mask
    /// stands in for a sample without: a smokeless frame).
    pub soft: Option<Tensor>,
}

impl Batch {
    /// The batch on `device` (the same tensors on the CPU).
    pub fn to_device(&self, device: tch::Device) -> Batch {
        Batch {
            images: self.images.to_device(device),
            masks: self.masks.to_device(device),
            boundaries: self.boundaries.to_device(device),
            lab: self.lab.to_device(device),
            soft: self.soft.as_ref().map(|t| t.to_device(device)),
        }
    }
}

/// Stacks samples of one size into a [`Batch`].
pub fn batch(samples: &[Sample], with_lab: bool) -> Batch {
    let n = samples.len() as i64;
    let (w, h) = samples.first().map(|s| s.image.dimensions()).unwrap_or((0, 0));
    let plane = (w * h) as usize;
    let mut img = Vec::with_capacity(samples.len() * 3 * plane);
    let mut lab = if with_lab { vec![0f32; samples.len() * 3 * plane] } else { Vec::new() };
    let mut masks = vec![0f32; samples.len() * plane];
    let mut bnd = vec![0f32; samples.len() * plane];
    for (i, s) in samples.iter().enumerate() {
        let base = i * 3 * plane;
        smoke_seg_infer::preprocess::normalise_rgb_into(s.image.as_raw(), w as usize, h as usize, &mut img);
        for (j, p) in s.image.pixels().enumerate() {
            if with_lab {
                let l = rgb_to_lab(p.0);
                for c in 0..3 {
                    lab[base + c * plane + j] = l[c];
                }
            }
        }
        for (j, m) in s.mask.as_raw().iter().enumerate() {
            masks[i * plane + j] = f32::from(*m != 0);
        }
        for (j, b) in s.boundary.as_raw().iter().enumerate() {
            bnd[i * plane + j] = f32::from(*b != 0);
        }
    }
    let soft = samples.iter().any(|s| s.soft.is_some()).then(|| {
        let mut soft = masks.clone();
        for (i, p) in samples.iter().enumerate().filter_map(|(i, s)| s.soft.as_ref().map(|p| (i, p))) {
            for (j, v) in p.as_raw().iter().enumerate() {
                soft[i * plane + j] = f32::from(*v) / 255.0;
            }
        }
        soft
    });
    let (h, w) = (h as i64, w as i64);
    Batch {
        images: Tensor::from_slice(&img).view([n, 3, h, w]),
        masks: Tensor::from_slice(&masks).view([n, 1, h, w]),
        soft: soft.map(|p| Tensor::from_slice(&p).view([n, 1, h, w])),
        boundaries: Tensor::from_slice(&bnd).view([n, 1, h, w]),
        lab: if with_lab {
            Tensor::from_slice(&lab).view([n, 3, h, w])
        } else {
            Tensor::zeros([0], (tch::Kind::Float, tch::Device::Cpu))
        },
    }
}

/// sRGB (D65) to CIE L*a*b*.
pub fn rgb_to_lab(p: [u8; 3]) -> [f32; 3] {
    let lin = |c: u8| {
        let c = c as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let (r, g, b) = (lin(p[0]), lin(p[1]), lin(p[2]));
    let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
    let f = |t: f32| if t > 0.008856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundary_labels_follow_the_mask_edge() {
        let mask =
            GrayImage::from_fn(40, 30, |x, y| image::Luma([u8::from((10..30).contains(&x) && (8..22).contains(&y))]));
        let b = boundary_from_mask(&mask);
        assert_eq!(b.get_pixel(10, 15).0[0], 1, "left edge");
        assert_eq!(b.get_pixel(20, 15).0[0], 0, "interior");
        assert_eq!(b.get_pixel(2, 2).0[0], 0, "border cleared");
        assert_eq!(region_boxes(&mask), vec![BBox { x0: 10.0, y0: 8.0, x1: 30.0, y1: 22.0 }]);
        let white = rgb_to_lab([255, 255, 255]);
        assert!((white[0] - 100.0).abs() < 0.1 && white[1].abs() < 0.1 && white[2].abs() < 0.1, "{white:?}");
    }

    #[test]
    fn a_batch_has_soft_targets_when_a_sample_has_them_and_the_mask_stands_in_for_the_rest() {
        let mut with = Sample::smokeless(RgbImage::new(2, 1));
        with.mask = GrayImage::from_raw(2, 1, vec![0, 1]).expect("mask");
        with.soft = Some(GrayImage::from_raw(2, 1, vec![51, 255]).expect("soft"));
        let mut without = Sample::smokeless(RgbImage::new(2, 1));
        without.mask = GrayImage::from_raw(2, 1, vec![1, 0]).expect("mask");
        assert!(batch(&[without.clone()], false).soft.is_none());
        let b = batch(&[with, without], false);
        let soft = Vec::<f32>::try_from(b.soft.expect("soft").flatten(0, -1)).expect("values");
        assert_eq!(soft, vec![0.2, 1.0, 1.0, 0.0]);
    }
}
