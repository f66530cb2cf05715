//! The model's probabilities to what the node publishes: a 0/255 mask at the input's size and
//! the connected smoke regions in it (area, box, centroid, plume base, score); the plume base's
//! bearing comes from [`crate::camera`].

use ndarray::ArrayView2;

use crate::preprocess::axis_taps;

/// Thresholds for turning probabilities into regions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PostConfig {
    /// Probability above which a pixel is smoke.
    pub threshold: f32,
    /// Smallest region kept, as a fraction of the image.
    pub min_area_fraction: f32,
}

/// The defaults; the node's `min_area_fraction` parameter takes its default from here.
impl Default for PostConfig {
    fn default() -> Self {
        PostConfig { threshold: 0.5, min_area_fraction: 1e-4 }
    }
}

/// One connected smoke region, in input-image pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32, // exclusive
    pub y1: u32, // exclusive
    pub area_pixels: u32,
    pub area_fraction: f32,
    pub centroid: (f32, f32),
    /// Lowest smoke pixel row (largest y) and the mean x of that row's smoke pixels.
    pub base: (f32, f32),
    /// Mean smoke probability over the region.
    pub score: f32,
    /// Highest smoke probability in the region.
    pub peak: f32,
}

impl Region {
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }
}

/// A mask at the input's size with its probabilities (quantised to u8) and regions.
#[derive(Clone, Debug)]
pub struct Segmentation {
    pub width: usize,
    pub height: usize,
    /// 0 or 255 per pixel, row-major.
    pub mask: Vec<u8>,
    pub regions: Vec<Region>,
}

/// Bilinearly samples `prob` (model resolution) at every pixel of a `width` x `height` image
/// and thresholds it: `(mask 0/255, probability * 255)`. The probability bytes are exact on smoke
/// pixels (the only ones regions read) and may be 0 elsewhere.
pub fn mask_from_probabilities(
    prob: ArrayView2<'_, f32>,
    width: usize,
    height: usize,
    threshold: f32,
) -> (Vec<u8>, Vec<u8>) {
    let (ph, pw) = prob.dim();
    let mut mask = vec![0u8; width * height];
    let mut q = vec![0u8; width * height];
    if ph == 0 || pw == 0 {
        return (mask, q);
    }
    // Bilinear values are convex combinations of their four taps: an output row whose two source
    // rows never exceed the threshold is all background. Skipping those rows (most of a frame,
    // all of a smokeless one) gives the same mask and regions; `q` is only read on smoke pixels.
    let row_max: Vec<f32> =
        prob.rows().into_iter().map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max)).collect();
    let (xs, ys) = (axis_taps(pw, width), axis_taps(ph, height));
    for (y, &(y0, y1, wy)) in ys.iter().enumerate() {
        if row_max[y0].max(row_max[y1]) <= threshold {
            continue;
        }
        let (r0, r1) = (prob.row(y0), prob.row(y1));
        let row = y * width;
        for (x, &(x0, x1, wx)) in xs.iter().enumerate() {
            let top = r0[x0] + (r0[x1] - r0[x0]) * wx;
            let bottom = r1[x0] + (r1[x1] - r1[x0]) * wx;
            let p = top + (bottom - top) * wy;
            q[row + x] = (p.clamp(0.0, 1.0) * 255.0).round() as u8;
            if p > threshold {
                mask[row + x] = 255;
            }
        }
    }
    (mask, q)
}

#[derive(Clone, Copy)]
struct Acc {
    n: u64,
    sx: u64,
    sy: u64,
    sq: u64,
    peak: u8,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    base_y: u32,
    base_sx: u64,
    base_n: u64,
}

impl Acc {
    /// An empty region whose first pixel is (x, y).
    fn at(x: u32, y: u32) -> Self {
        Acc { n: 0, sx: 0, sy: 0, sq: 0, peak: 0, x0: x, y0: y, x1: x, y1: y, base_y: y, base_sx: 0, base_n: 0 }
    }

    /// Adds pixel (x, y) of probability `q` (pixels come in row order).
    fn add(&mut self, x: u32, y: u32, q: u8) {
        self.n += 1;
        self.sx += u64::from(x);
        self.sy += u64::from(y);
        self.sq += u64::from(q);
        self.peak = self.peak.max(q);
        self.x0 = self.x0.min(x);
        self.x1 = self.x1.max(x);
        self.y0 = self.y0.min(y);
        self.y1 = self.y1.max(y);
        // rows are visited top to bottom: a later row is lower
        if y > self.base_y {
            self.base_y = y;
            self.base_sx = 0;
            self.base_n = 0;
        }
        if y == self.base_y {
            self.base_sx += u64::from(x);
            self.base_n += 1;
        }
    }

    /// The region, in an image of `total` pixels.
    fn region(self, total: f32) -> Region {
        let n = self.n as f32;
        Region {
            x0: self.x0,
            y0: self.y0,
            x1: self.x1 + 1,
            y1: self.y1 + 1,
            area_pixels: self.n as u32,
            area_fraction: n / total,
            centroid: (self.sx as f32 / n, self.sy as f32 / n),
            base: (self.base_sx as f32 / self.base_n.max(1) as f32, self.base_y as f32),
            score: self.sq as f32 / (255.0 * n),
            peak: f32::from(self.peak) / 255.0,
        }
    }
}

/// Connected regions (8-connectivity) of `mask` of at least `min_area_fraction` of the image,
/// largest first. `q` holds each pixel's probability * 255.
pub fn regions_from_mask(mask: &[u8], q: &[u8], width: usize, height: usize, min_area_fraction: f32) -> Vec<Region> {
    if width == 0 || height == 0 || !mask.iter().any(|&m| m != 0) {
        return Vec::new();
    }
    if width * height == 1 {
        // imageproc's labelling panics on a one-pixel image
        let one = Region {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
            area_pixels: 1,
            area_fraction: 1.0,
            centroid: (0.0, 0.0),
            base: (0.0, 0.0),
            score: f32::from(q.first().copied().unwrap_or_default()) / 255.0,
            peak: f32::from(q.first().copied().unwrap_or_default()) / 255.0,
        };
        return if min_area_fraction <= 1.0 { vec![one] } else { Vec::new() };
    }
    let Some(img) = image::GrayImage::from_raw(width as u32, height as u32, mask.to_vec()) else {
        return Vec::new();
    };
    let labels = imageproc::region_labelling::connected_components(
        &img,
        imageproc::region_labelling::Connectivity::Eight,
        image::Luma([0u8]),
    );
    let mut accs: Vec<Option<Acc>> = Vec::new();
    for (i, label) in labels.as_raw().iter().enumerate() {
        let l = *label as usize;
        if l == 0 {
            continue;
        }
        if accs.len() <= l {
            accs.resize(l + 1, None);
        }
        let (x, y) = ((i % width) as u32, (i / width) as u32);
        accs[l].get_or_insert(Acc::at(x, y)).add(x, y, q[i]);
    }
    let total = (width * height) as f32;
    let mut regions: Vec<Region> = accs
        .into_iter()
        .flatten()
        .filter(|a| a.n as f32 >= min_area_fraction * total && a.n > 0)
        .map(|a| a.region(total))
        .collect();
    regions.sort_by_key(|r| std::cmp::Reverse(r.area_pixels));
    regions
}

/// Mask and regions of one frame. The mask is the probabilities sampled at the input's size and
/// thresholded ([`mask_from_probabilities`]); the regions are found where the probabilities are,
/// at the model's resolution ([`regions_at_model_resolution`]): labelling the input-size mask
/// cost ten times as much (25 against 2 ms a 1920x1080 frame here).
pub fn segment(prob: ArrayView2<'_, f32>, width: usize, height: usize, cfg: &PostConfig) -> Segmentation {
    let (mask, _) = mask_from_probabilities(prob, width, height, cfg.threshold);
    let regions = regions_at_model_resolution(prob, width, height, cfg);
    Segmentation { width, height, mask, regions }
}

/// The connected regions of the probabilities over the threshold, labelled at the model's
/// resolution within the box that holds them all, then given in input pixels (`width` x
/// `height`): boxes cover every input pixel a region's model pixels cover, centroids and plume
/// bases are those of the model pixels' centres (the base on the bottom input row of the lowest
/// model row), areas are scaled; `min_area_fraction` and scores are as at the input's size.
pub fn regions_at_model_resolution(
    prob: ArrayView2<'_, f32>,
    width: usize,
    height: usize,
    cfg: &PostConfig,
) -> Vec<Region> {
    let (ph, pw) = prob.dim();
    let above = |p: f32| p > cfg.threshold;
    let rows: Vec<usize> = (0..ph).filter(|&y| prob.row(y).iter().any(|&p| above(p))).collect();
    let (Some(&r0), Some(&r1)) = (rows.first(), rows.last()) else { return Vec::new() };
    let cols = |y: usize| prob.row(y).iter().position(|&p| above(p)).zip(prob.row(y).iter().rposition(|&p| above(p)));
    let (c0, c1) = rows.iter().filter_map(|&y| cols(y)).fold((pw, 0), |(a, b), (l, r)| (a.min(l), b.max(r)));
    let (cw, ch) = (c1 + 1 - c0, r1 + 1 - r0);
    let mut mask = vec![0u8; cw * ch];
    let mut q = vec![0u8; cw * ch];
    for y in 0..ch {
        for x in 0..cw {
            let p = prob[[r0 + y, c0 + x]];
            if above(p) {
                mask[y * cw + x] = 255;
                q[y * cw + x] = (p.clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    }
    let (sx, sy) = (width as f32 / pw as f32, height as f32 / ph as f32);
    let total = (pw * ph) as f32;
    regions_from_mask(&mask, &q, cw, ch, 0.0)
        .into_iter()
        .filter(|r| r.area_pixels as f32 >= cfg.min_area_fraction * total)
        .map(|r| {
            let (ox, oy) = (c0 as f32, r0 as f32);
            let edge = |v: u32, o: f32, s: f32, max: usize, up: bool| {
                let e = (v as f32 + o) * s;
                (if up { e.ceil() } else { e.floor() }).clamp(0.0, max as f32) as u32
            };
            Region {
                x0: edge(r.x0, ox, sx, width, false),
                y0: edge(r.y0, oy, sy, height, false),
                x1: edge(r.x1, ox, sx, width, true),
                y1: edge(r.y1, oy, sy, height, true),
                area_pixels: (r.area_pixels as f32 * sx * sy).round() as u32,
                area_fraction: r.area_pixels as f32 / total,
                centroid: ((r.centroid.0 + ox + 0.5) * sx - 0.5, (r.centroid.1 + oy + 0.5) * sy - 0.5),
                base: ((r.base.0 + ox + 0.5) * sx - 0.5, (r.base.1 + oy + 1.0) * sy - 1.0),
                score: r.score,
                peak: r.peak,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use ndarray::Array2;

    use super::*;

    #[test]
    fn regions_have_box_area_centroid_base_and_score() {
        // 10x8 image, an L-shaped blob and a single stray pixel
        let (w, h) = (10usize, 8usize);
        let mut mask = vec![0u8; w * h];
        let mut q = vec![0u8; w * h];
        for &(x, y) in &[(2, 1), (3, 1), (2, 2), (2, 3), (3, 3), (4, 3), (8, 6)] {
            mask[y * w + x] = 255;
            q[y * w + x] = 204;
        }
        q[3 * w + 4] = 230;
        let regions = regions_from_mask(&mask, &q, w, h, 0.0);
        assert_eq!(regions.len(), 2);
        let r = &regions[0];
        assert_eq!((r.x0, r.y0, r.x1, r.y1), (2, 1, 5, 4));
        assert_eq!(r.area_pixels, 6);
        assert!((r.area_fraction - 6.0 / 80.0).abs() < 1e-6);
        assert!((r.centroid.0 - 16.0 / 6.0).abs() < 1e-5 && (r.centroid.1 - 13.0 / 6.0).abs() < 1e-5);
        assert_eq!(r.base, (3.0, 3.0), "lowest row is y=3 with x = 2, 3, 4");
        assert!((r.score - (5.0 * 204.0 + 230.0) / (6.0 * 255.0)).abs() < 1e-6, "mean");
        assert!((r.peak - 230.0 / 255.0).abs() < 1e-6, "peak");
        // min area drops the stray pixel
        assert_eq!(regions_from_mask(&mask, &q, w, h, 2.0 / 80.0).len(), 1);
    }

    #[test]
    fn skipping_background_rows_changes_nothing() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (ph, pw, w, h) = (9usize, 13usize, 40usize, 27usize);
        let mut prob = Array2::<f32>::zeros((ph, pw));
        // a few smoke blobs in otherwise low probabilities
        prob.iter_mut().for_each(|p| *p = rng.random_range(0.0..0.4));
        prob[[2, 3]] = 0.9;
        prob[[6, 10]] = 0.7;
        let (mask, q) = mask_from_probabilities(prob.view(), w, h, 0.5);
        // brute force: every pixel
        let taps = |src: usize, dst: usize, d: usize| {
            let s = ((d as f32 + 0.5) * src as f32 / dst as f32 - 0.5).max(0.0);
            let i0 = (s.floor() as usize).min(src - 1);
            (i0, (i0 + 1).min(src - 1), s - i0 as f32)
        };
        for y in 0..h {
            for x in 0..w {
                let (y0, y1, wy) = taps(ph, h, y);
                let (x0, x1, wx) = taps(pw, w, x);
                let top = prob[[y0, x0]] + (prob[[y0, x1]] - prob[[y0, x0]]) * wx;
                let bottom = prob[[y1, x0]] + (prob[[y1, x1]] - prob[[y1, x0]]) * wx;
                let p = top + (bottom - top) * wy;
                assert_eq!(mask[y * w + x] == 255, p > 0.5, "({x}, {y})");
                if p > 0.5 {
                    assert_eq!(q[y * w + x], (p * 255.0).round() as u8);
                }
            }
        }
        assert!(mask.contains(&255));
    }

    #[test]
    fn regions_at_model_resolution_match_those_of_the_input_size_mask() {
        // 1920x1080 from 576x1024: a plume, a speck below the minimum area, a second blob
        let (ph, pw, w, h) = (576usize, 1024usize, 1920usize, 1080usize);
        let mut prob = Array2::<f32>::from_elem((ph, pw), 0.1);
        for y in 200..260 {
            for x in 400..520 {
                prob[[y, x]] = 0.9;
            }
        }
        prob[[100, 50]] = 0.8;
        for y in 400..420 {
            for x in 900..930 {
                prob[[y, x]] = 0.7;
            }
        }
        let cfg = PostConfig { threshold: 0.5, min_area_fraction: 1e-4 };
        let ours = segment(prob.view(), w, h, &cfg);
        let (mask, q) = mask_from_probabilities(prob.view(), w, h, cfg.threshold);
        assert_eq!(ours.mask, mask, "the mask is the input-size one");
        let full = regions_from_mask(&mask, &q, w, h, cfg.min_area_fraction);
        assert_eq!((ours.regions.len(), full.len()), (2, 2), "{:?}", ours.regions);
        for (a, b) in ours.regions.iter().zip(&full) {
            for (u, v) in [(a.x0, b.x0), (a.y0, b.y0), (a.x1, b.x1), (a.y1, b.y1)] {
                assert!(u.abs_diff(v) <= 2, "boxes within 2 px: {a:?} {b:?}");
            }
            assert!((a.area_pixels as f32 / b.area_pixels as f32 - 1.0).abs() < 0.05, "{a:?} {b:?}");
            assert!((a.area_fraction - b.area_fraction).abs() < 0.05 * b.area_fraction);
            assert!((a.centroid.0 - b.centroid.0).abs() < 1.5 && (a.centroid.1 - b.centroid.1).abs() < 1.5);
            assert!((a.base.0 - b.base.0).abs() < 1.5 && (a.base.1 - b.base.1).abs() < 1.5, "{a:?} {b:?}");
            assert!((a.score - b.score).abs() < 0.02);
        }
        assert!(segment(Array2::<f32>::zeros((ph, pw)).view(), w, h, &cfg).regions.is_empty());
        // one model pixel over the threshold: a one-pixel crop (imageproc panics on those)
        let mut speck = Array2::<f32>::zeros((ph, pw));
        speck[[10, 20]] = 0.9;
        let r = regions_at_model_resolution(speck.view(), w, h, &PostConfig { threshold: 0.5, min_area_fraction: 0.0 });
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].x0, r[0].y0, r[0].x1, r[0].y1, r[0].area_pixels), (37, 18, 40, 21, 4), "{r:?}");
    }

    #[test]
    fn mask_is_upsampled_and_thresholded() {
        let mut prob = Array2::<f32>::zeros((2, 2));
        prob[[0, 1]] = 1.0;
        let (mask, q) = mask_from_probabilities(prob.view(), 4, 4, 0.5);
        // top-right quadrant is smoke, bottom-left is not
        assert_eq!(mask[3], 255);
        assert_eq!(mask[4 * 3], 0);
        assert_eq!(q[3], 255);
        assert_eq!(mask.iter().filter(|&&m| m == 255).count(), 4);
    }
}
