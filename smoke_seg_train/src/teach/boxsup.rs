//! The `boxsup` teacher: a PIDNet (M or L) or EfficientNet-Lite + FPN trained on boxes alone (`train --boxes`: projection
//! and pairwise losses, as BoxInst), run on a window around each box. Its mask is the network's
//! smoke inside the box; where the network finds (almost) nothing in a box, the filled box stands
//! in, since the box says smoke is there.

use std::path::Path;

use anyhow::{Context, Result};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::Checkpoint;
use crate::data::masks::Mask;
use crate::data::{BBox, Labelled};
use crate::net::Net;
use crate::teach::Taught;

/// Settings of the boxsup teacher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxSupConfig {
    /// Probability above which a pixel is smoke.
    pub threshold: f32,
    /// Share of a box that must be smoke for the network's mask to be used; below it, the box
    /// (0.3: chosen on the validation views; 0.3 to 0.7 gave the same mIoU there).
    pub min_fill: f32,
    /// Smallest window side (the training crop size is a good choice).
    pub min_window: u32,
    /// Test-time augmentation: the probability is the mean over the window as it is, mirrored
    /// left to right, and both again at [`TTA_SCALE`] times the size.
    pub tta: bool,
    /// Weight of the colour model inside each box (0: off): the network's log-odds plus this
    /// times the log ratio of the pixel's colour under the box's smoke and background colour
    /// histograms ([`colour_refined`]).
    pub colour: f32,
    /// Weight of a local CRF inside each box (0: off): mean-field steps that pull each pixel
    /// towards the label of its like-coloured neighbours ([`crf_refined`]).
    pub crf: f32,
}

/// The second scale of test-time augmentation.
pub const TTA_SCALE: f64 = 1.5;

impl Default for BoxSupConfig {
    fn default() -> Self {
        BoxSupConfig { threshold: 0.5, min_fill: 0.3, min_window: 192, tta: false, colour: 0.0, crf: 0.0 }
    }
}

/// A loaded boxsup teacher.
pub struct BoxSupTeacher {
    vs: VarStore,
    net: Net,
    pub cfg: BoxSupConfig,
}

/// A window around `b`: the box plus half its size on each side, at least `min` a side, sides
/// rounded up to multiples of 32, inside the image where it fits. `(x0, y0, w, h)`.
pub fn window_around(b: &BBox, width: u32, height: u32, min: u32) -> (u32, u32, u32, u32) {
    let side = |len: f32, img: u32| -> u32 {
        let want = ((len * 2.0).ceil() as u32).max(min);
        (want.div_ceil(32) * 32).min(img / 32 * 32).max(32.min(img))
    };
    let (w, h) = (side(b.x1 - b.x0, width), side(b.y1 - b.y0, height));
    let place = |c: f32, len: u32, img: u32| -> u32 {
        ((c - len as f32 / 2.0).round().max(0.0) as u32).min(img.saturating_sub(len))
    };
    (place((b.x0 + b.x1) / 2.0, w, width), place((b.y0 + b.y1) / 2.0, h, height), w, h)
}

impl BoxSupTeacher {
    /// The teacher of `checkpoint` on `device`.
    pub fn load(checkpoint: &Path, cfg: BoxSupConfig, device: Device) -> Result<Self> {
        let ck = Checkpoint::read(checkpoint)?;
        let arch = ck.arch()?;
        let aux = ck.tensors.keys().any(|k| k.starts_with("seghead_p."));
        let vs = VarStore::new(device);
        let net = Net::new(&vs.root(), arch, aux);
        ck.load_into(&vs, false)?;
        Ok(BoxSupTeacher { vs, net, cfg })
    }

    /// Smoke probability of an RGB window (`w` x `h`, row-major RGB bytes).
    fn window_prob(&self, rgb: &image::RgbImage, (x0, y0, w, h): (u32, u32, u32, u32)) -> Vec<f32> {
        let crop = image::imageops::crop_imm(rgb, x0, y0, w, h).to_image();
        let mut buf = Vec::with_capacity(3 * (w * h) as usize);
        smoke_seg_infer::preprocess::normalise_rgb_into(crop.as_raw(), w as usize, h as usize, &mut buf);
        let x = Tensor::from_slice(&buf).view([1, 3, h as i64, w as i64]).to_device(self.vs.device());
        let prob = if self.cfg.tta { self.tta_prob(&x) } else { self.net.smoke_prob(&x).to_kind(Kind::Float) };
        Vec::<f32>::try_from(&prob.flatten(0, -1).to_device(Device::Cpu)).unwrap_or_default()
    }

    /// The mean probability over the window at scales 1 and [`TTA_SCALE`] (sides rounded to
    /// multiples of 32), each as it is and mirrored, mapped back to the window's pixels.
    fn tta_prob(&self, x: &Tensor) -> Tensor {
        let (h, w) = (x.size()[2], x.size()[3]);
        let round32 = |v: i64| ((v as f64 * TTA_SCALE / 32.0).round() as i64).max(1) * 32;
        let mut sum = Tensor::zeros([1, 1, h, w], (Kind::Float, x.device()));
        for scaled in [false, true] {
            let xs = if scaled {
                x.upsample_bilinear2d([round32(h), round32(w)], false, None, None)
            } else {
                x.shallow_clone()
            };
            for mirrored in [false, true] {
                let input = if mirrored { xs.flip([3]) } else { xs.shallow_clone() };
                let mut p = self.net.smoke_prob(&input).to_kind(Kind::Float);
                if mirrored {
                    p = p.flip([3]);
                }
                if scaled {
                    p = p.upsample_bilinear2d([h, w], false, None, None);
                }
                sum += p;
            }
        }
        sum / 4.0
    }

    /// The teacher's mask and its probability map (x 255): the network's probability inside the
    /// boxes where it is used, 255 inside the boxes it left to the filled box, 0 outside the boxes
    /// (the mask's own support).
    pub fn mask_and_probs(&self, l: &Labelled) -> Result<Taught> {
        let rgb =
            image::open(&l.image).with_context(|| format!("cannot decode image {}", l.image.display()))?.to_rgb8();
        let (w, h) = rgb.dimensions();
        let mut data = vec![0u8; (w * h) as usize];
        let mut soft = image::GrayImage::new(w, h);
        for b in &l.boxes {
            let win = window_around(b, w, h, self.cfg.min_window);
            let mut prob = self.window_prob(&rgb, win);
            if self.cfg.colour > 0.0 {
                prob = colour_refined(&rgb, win, b, &prob, self.cfg.threshold, self.cfg.colour);
            }
            if self.cfg.crf > 0.0 {
                prob = crf_refined(&rgb, win, b, &prob, self.cfg.crf);
            }
            let (bx0, by0) = (b.x0.floor().max(0.0) as u32, b.y0.floor().max(0.0) as u32);
            let (bx1, by1) = ((b.x1.ceil() as u32).min(w), (b.y1.ceil() as u32).min(h));
            let prob_at = |x: u32, y: u32| -> f32 {
                let in_window = x >= win.0 && y >= win.1 && x < win.0 + win.2 && y < win.1 + win.3;
                if in_window {
                    prob[((y - win.1) * win.2 + (x - win.0)) as usize]
                } else {
                    0.0
                }
            };
            let inside = |x: u32, y: u32| prob_at(x, y) > self.cfg.threshold;
            let area = ((bx1 - bx0) * (by1 - by0)).max(1);
            let hits =
                (by0..by1).flat_map(|y| (bx0..bx1).map(move |x| (x, y))).filter(|&(x, y)| inside(x, y)).count() as u32;
            let use_box = (hits as f32) < self.cfg.min_fill * area as f32;
            for y in by0..by1 {
                for x in bx0..bx1 {
                    if use_box || inside(x, y) {
                        data[(y * w + x) as usize] = 1;
                    }
                    let p = if use_box { 255 } else { (prob_at(x, y) * 255.0).round().clamp(0.0, 255.0) as u8 };
                    let v = &mut soft.get_pixel_mut(x, y).0[0];
                    *v = (*v).max(p);
                }
            }
        }
        Ok(Taught { mask: Mask { width: w, height: h, data }, soft: Some(soft) })
    }
}

/// Whether pixel (x, y) lies in box `b` (its pixels: from the floor of its top left corner to
/// the ceiling of its bottom right one, exclusive).
fn box_holds(b: &BBox, x: u32, y: u32) -> bool {
    let (x, y) = (x as f32, y as f32);
    x >= b.x0.floor() && x < b.x1.ceil() && y >= b.y0.floor() && y < b.y1.ceil()
}

/// Bins per colour channel of [`colour_refined`]'s histograms (16: 4096 bins).
const COLOUR_BINS: usize = 16;

/// The window's probabilities with those inside box `b` moved by a colour model of the box:
/// a histogram of the colours the network calls smoke inside the box (probability above
/// `threshold`) and one of the window's pixels outside the box (background), both with one
/// count added to every bin; each pixel inside the box gets sigmoid(logit(p) + `weight` ·
/// ln(P(colour | smoke) / P(colour | background))). Pixels outside the box keep theirs. Without
/// smoke or background pixels to learn from, nothing changes.
pub fn colour_refined(
    rgb: &image::RgbImage,
    (x0, y0, w, h): (u32, u32, u32, u32),
    b: &BBox,
    prob: &[f32],
    threshold: f32,
    weight: f32,
) -> Vec<f32> {
    let bin = |p: &image::Rgb<u8>| -> usize {
        let q = |c: u8| c as usize * COLOUR_BINS / 256;
        (q(p.0[0]) * COLOUR_BINS + q(p.0[1])) * COLOUR_BINS + q(p.0[2])
    };
    let inside = |x: u32, y: u32| box_holds(b, x, y);
    let n = COLOUR_BINS * COLOUR_BINS * COLOUR_BINS;
    let (mut fg, mut bg) = (vec![1.0f64; n], vec![1.0f64; n]);
    let (mut n_fg, mut n_bg) = (0usize, 0usize);
    let pixels = (0..h).flat_map(|dy| (0..w).map(move |dx| (dx, dy)));
    for (dx, dy) in pixels.clone() {
        let (x, y) = (x0 + dx, y0 + dy);
        let c = bin(rgb.get_pixel(x, y));
        if !inside(x, y) {
            bg[c] += 1.0;
            n_bg += 1;
        } else if prob[(dy * w + dx) as usize] > threshold {
            fg[c] += 1.0;
            n_fg += 1;
        }
    }
    let mut out = prob.to_vec();
    if n_fg == 0 || n_bg == 0 {
        return out;
    }
    let (sum_fg, sum_bg) = ((n_fg + n) as f64, (n_bg + n) as f64);
    for (dx, dy) in pixels {
        let (x, y) = (x0 + dx, y0 + dy);
        if !inside(x, y) {
            continue;
        }
        let c = bin(rgb.get_pixel(x, y));
        let llr = ((fg[c] / sum_fg) / (bg[c] / sum_bg)).ln();
        let i = (dy * w + dx) as usize;
        let p = f64::from(out[i].clamp(1e-6, 1.0 - 1e-6));
        let logit = (p / (1.0 - p)).ln() + f64::from(weight) * llr;
        out[i] = (1.0 / (1.0 + (-logit).exp())) as f32;
    }
    out
}

/// Mean-field steps of [`crf_refined`].
const CRF_STEPS: usize = 5;
/// Colour scale of [`crf_refined`]'s affinities (RGB units): neighbours this far apart in colour
/// are tied at exp(-1/2).
const CRF_SIGMA: f32 = 12.0;

/// The window's probabilities with those inside box `b` refined by a local CRF: [`CRF_STEPS`]
/// mean-field steps of a Potts model on the 8-neighbourhood, each pixel's log-odds its network
/// log-odds plus `weight` times the sum over its neighbours of their affinity
/// (exp(-|Δrgb|² / 2σ²), σ = [`CRF_SIGMA`]) times their current (2q - 1). Pixels outside the box
/// keep theirs (and pull on the box's edge as fixed neighbours).
pub fn crf_refined(
    rgb: &image::RgbImage,
    (x0, y0, w, h): (u32, u32, u32, u32),
    b: &BBox,
    prob: &[f32],
    weight: f32,
) -> Vec<f32> {
    let (w, h) = (w as i64, h as i64);
    let inside = |dx: i64, dy: i64| box_holds(b, (x0 as i64 + dx) as u32, (y0 as i64 + dy) as u32);
    let colour = |dx: i64, dy: i64| rgb.get_pixel((x0 as i64 + dx) as u32, (y0 as i64 + dy) as u32).0.map(f32::from);
    let unary: Vec<f32> = prob.iter().map(|p| p.clamp(1e-6, 1.0 - 1e-6)).map(|p| (p / (1.0 - p)).ln()).collect();
    // Each pixel of the box with its neighbours' indices and affinities: colours do not change
    // between the steps, so they are computed once.
    let mut edges: Vec<(usize, Vec<(usize, f32)>)> = Vec::new();
    for dy in 0..h {
        for dx in 0..w {
            if !inside(dx, dy) {
                continue;
            }
            let c = colour(dx, dy);
            let mut around = Vec::with_capacity(8);
            for (ny, nx) in [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)] {
                let (ux, uy) = (dx + nx, dy + ny);
                if ux < 0 || uy < 0 || ux >= w || uy >= h {
                    continue;
                }
                let n = colour(ux, uy);
                let d2: f32 = (0..3).map(|k| (c[k] - n[k]).powi(2)).sum();
                around.push(((uy * w + ux) as usize, (-d2 / (2.0 * CRF_SIGMA * CRF_SIGMA)).exp()));
            }
            edges.push(((dy * w + dx) as usize, around));
        }
    }
    let mut q = prob.to_vec();
    for _ in 0..CRF_STEPS {
        let mut next = q.clone();
        for (i, around) in &edges {
            let message: f32 = around.iter().map(|&(j, affinity)| affinity * (2.0 * q[j] - 1.0)).sum();
            next[*i] = 1.0 / (1.0 + (-(unary[*i] + weight * message)).exp());
        }
        q = next;
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crf_follows_the_colour_edge_where_the_network_is_unsure() {
        // A 32x32 window, all of it the box: left half grey (smoke), right half blue. The
        // network is sure of smoke on columns 10-11 and of background on 30-31, unsure (0.5)
        // elsewhere: the CRF carries each label across its own colour, and not over the edge.
        let rgb = image::RgbImage::from_fn(32, 32, |x, _| {
            if x < 16 {
                image::Rgb([200, 200, 200])
            } else {
                image::Rgb([40, 90, 200])
            }
        });
        let prob: Vec<f32> = (0..32 * 32)
            .map(|i| match i % 32 {
                10 | 11 => 0.95,
                30 | 31 => 0.05,
                _ => 0.5,
            })
            .collect();
        let b = BBox { x0: 0.0, y0: 0.0, x1: 32.0, y1: 32.0 };
        let out = crf_refined(&rgb, (0, 0, 32, 32), &b, &prob, 1.0);
        let at = |x: usize| out[16 * 32 + x];
        assert!(at(15) > 0.6 && at(6) > 0.6, "the grey side leans smoke: {} {}", at(15), at(6));
        assert!((at(16) - 0.5).abs() < 0.01, "nothing crosses the colour edge: {}", at(16));
        assert!(at(27) < 0.4, "the blue side leans background: {}", at(27));
        let unchanged = crf_refined(&rgb, (0, 0, 32, 32), &b, &prob, 0.0);
        assert!(unchanged.iter().zip(&prob).all(|(a, p)| (a - p).abs() < 1e-5), "weight 0 keeps the network's");
    }

    #[test]
    fn the_colour_model_takes_the_smoke_colour_inside_the_box_and_drops_the_background_one() {
        // A 64x64 window, the box its middle 32x32; grey smoke (160) where the network is sure,
        // sky blue outside the box. Inside the box, pixels the network is unsure of (0.4):
        // grey ones are pulled up to smoke, blue ones (the background's colour) pushed down.
        let mut rgb = image::RgbImage::from_pixel(64, 64, image::Rgb([90, 140, 220]));
        let b = BBox { x0: 16.0, y0: 16.0, x1: 48.0, y1: 48.0 };
        let mut prob = vec![0.05f32; 64 * 64];
        for y in 16..48u32 {
            for x in 16..48u32 {
                let i = (y * 64 + x) as usize;
                match (x < 32, y < 32) {
                    (true, _) => {
                        rgb.put_pixel(x, y, image::Rgb([160, 160, 160]));
                        prob[i] = if y < 40 { 0.9 } else { 0.4 };
                    }
                    (false, true) => prob[i] = 0.4,
                    (false, false) => {
                        rgb.put_pixel(x, y, image::Rgb([160, 160, 160]));
                        prob[i] = 0.4;
                    }
                }
            }
        }
        let out = colour_refined(&rgb, (0, 0, 64, 64), &b, &prob, 0.5, 1.0);
        let at = |x: u32, y: u32| out[(y * 64 + x) as usize];
        assert!(at(20, 44) > 0.5, "an unsure grey pixel became smoke: {}", at(20, 44));
        assert!(at(40, 44) > 0.5, "so did one on the other side: {}", at(40, 44));
        assert!(at(40, 20) < 0.1, "an unsure blue pixel became background: {}", at(40, 20));
        assert_eq!(at(2, 2), 0.05, "outside the box nothing moves");
        // No background to learn from (the box fills the window): nothing changes.
        let whole = BBox { x0: 0.0, y0: 0.0, x1: 64.0, y1: 64.0 };
        assert_eq!(colour_refined(&rgb, (0, 0, 64, 64), &whole, &prob, 0.5, 1.0), prob);
    }

    #[test]
    fn test_time_augmentation_makes_the_teacher_mirror_symmetric() {
        // A random PIDNet-S is not symmetric left to right; averaged with its mirror pass, the
        // teacher's probability of a mirrored window is the mirror of the window's.
        tch::manual_seed(3);
        let vs = VarStore::new(Device::Cpu);
        let arch: crate::net::Arch = "s".parse().expect("arch");
        let net = Net::new(&vs.root(), arch, false);
        crate::checkpoint::randomize_batchnorm_with(|x, t| net.forward(x, t), &vs, 3);
        let x = Tensor::rand([1, 3, 64, 96], (Kind::Float, Device::Cpu));
        let mut t = BoxSupTeacher { vs, net, cfg: BoxSupConfig::default() };
        let asymmetry = |t: &BoxSupTeacher| {
            let prob = |x: &Tensor| if t.cfg.tta { t.tta_prob(x) } else { t.net.smoke_prob(x) };
            (prob(&x.flip([3])) - prob(&x).flip([3])).abs().max().double_value(&[])
        };
        let plain = asymmetry(&t);
        t.cfg.tta = true;
        let tta = asymmetry(&t);
        assert!(plain > 1e-3, "the random network is already symmetric ({plain})");
        assert!(tta < 1e-5, "test-time augmentation left {tta}");
        let p = t.tta_prob(&x);
        assert_eq!(p.size(), [1, 1, 64, 96]);
        assert!(p.min().double_value(&[]) >= 0.0 && p.max().double_value(&[]) <= 1.0);
    }

    #[test]
    fn windows_hold_their_box_and_fit_the_image() {
        let b = BBox { x0: 600.0, y0: 10.0, x1: 630.0, y1: 40.0 };
        let (x0, y0, w, h) = window_around(&b, 640, 480, 192);
        assert_eq!((w, h), (192, 192));
        assert!(x0 + w <= 640 && y0 + h <= 480);
        assert!(x0 as f32 <= b.x0 && (x0 + w) as f32 >= b.x1 && y0 as f32 <= b.y0 && (y0 + h) as f32 >= b.y1);
        let big = BBox { x0: 0.0, y0: 0.0, x1: 500.0, y1: 300.0 };
        assert_eq!(window_around(&big, 640, 480, 192), (0, 0, 640, 480));
    }
}
