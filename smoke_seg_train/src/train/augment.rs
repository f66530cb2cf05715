//! Training augmentation, as the method: a horizontal flip half the time, plus one operation
//! drawn uniformly per sample with a uniformly random strength (TrivialAugment style). Geometric
//! operations move the image and its label planes (mask, boundary, soft targets) with one
//! transform (bilinear for the image, nearest for the labels), so they stay aligned.

use image::{GrayImage, Rgb, RgbImage};
use imageproc::geometric_transformations::{warp, Border, Interpolation, Projection};
use rand::Rng;

/// One training sample: an RGB image with its 0/1 mask and 0/1 boundary labels, same size.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub image: RgbImage,
    pub mask: GrayImage,
    pub boundary: GrayImage,
    /// The teacher's smoke probability x 255 (`--soft-targets`); `None`: the mask stands in.
    pub soft: Option<GrayImage>,
}

impl Sample {
    /// An image with empty labels (a smokeless frame).
    pub fn smokeless(image: RgbImage) -> Self {
        let (w, h) = image.dimensions();
        Sample { image, mask: GrayImage::new(w, h), boundary: GrayImage::new(w, h), soft: None }
    }

    /// The same geometric change applied to the image (`image`) and every label plane (`label`).
    pub fn transformed(&self, image: impl Fn(&RgbImage) -> RgbImage, label: impl Fn(&GrayImage) -> GrayImage) -> Self {
        Sample {
            image: image(&self.image),
            mask: label(&self.mask),
            boundary: label(&self.boundary),
            soft: self.soft.as_ref().map(&label),
        }
    }
}

/// The operations TrivialAugment draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Crop,
    VFlip,
    Rotate,
    Perspective,
    Erase,
    Grayscale,
    Blur,
    Invert,
    Sharpness,
    ColourJitter,
}

impl Op {
    pub const ALL: [Op; 10] = [
        Op::Crop,
        Op::VFlip,
        Op::Rotate,
        Op::Perspective,
        Op::Erase,
        Op::Grayscale,
        Op::Blur,
        Op::Invert,
        Op::Sharpness,
        Op::ColourJitter,
    ];

    /// Operations that keep an axis-aligned box axis-aligned (box supervision needs them).
    pub const BOX_SAFE: [Op; 8] =
        [Op::Crop, Op::VFlip, Op::Erase, Op::Grayscale, Op::Blur, Op::Invert, Op::Sharpness, Op::ColourJitter];

    pub fn is_geometric(self) -> bool {
        matches!(self, Op::Crop | Op::VFlip | Op::Rotate | Op::Perspective)
    }
}

/// Applies the same projective map to image (bilinear) and labels (nearest).
fn warp_all(s: &Sample, p: &Projection) -> Sample {
    s.transformed(
        |i| warp(i, *p, Interpolation::Bilinear, Border::Constant(Rgb([0, 0, 0]))),
        |l| warp(l, *p, Interpolation::Nearest, Border::Constant(image::Luma([0]))),
    )
}

fn corners(w: f32, h: f32) -> [(f32, f32); 4] {
    [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
}

/// Applies `op` with `strength` in [0, 1]; `rng` draws the operation's own random choices.
// One short arm per operation of the method's table, side by side so that they can be compared
// with it: splitting the match would only scatter the table.
#[allow(clippy::too_many_lines)]
pub fn apply(op: Op, strength: f32, s: &Sample, rng: &mut impl Rng) -> Sample {
    let (w, h) = (s.image.width() as f32, s.image.height() as f32);
    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    match op {
        Op::Crop => {
            // A sub-rectangle (sides 1 - 0.5 * strength of the image) zoomed to the full size.
            let f = 1.0 - 0.5 * strength;
            let (cw, ch) = (w * f, h * f);
            let (x0, y0) = (rng.random_range(0.0..=(w - cw)), rng.random_range(0.0..=(h - ch)));
            let from = [(x0, y0), (x0 + cw, y0), (x0 + cw, y0 + ch), (x0, y0 + ch)];
            match Projection::from_control_points(from, corners(w, h)) {
                Some(p) => warp_all(s, &p),
                None => s.clone(),
            }
        }
        Op::VFlip => s.transformed(image::imageops::flip_vertical, image::imageops::flip_vertical),
        Op::Rotate => {
            let a = sign * strength * 30f32.to_radians();
            let (cx, cy) = (w / 2.0, h / 2.0);
            let rot = |(x, y): (f32, f32)| {
                (cx + (x - cx) * a.cos() - (y - cy) * a.sin(), cy + (x - cx) * a.sin() + (y - cy) * a.cos())
            };
            let c = corners(w, h);
            match Projection::from_control_points(c, c.map(rot)) {
                Some(p) => warp_all(s, &p),
                None => s.clone(),
            }
        }
        Op::Perspective => {
            let d = 0.25 * strength;
            let c = corners(w, h);
            let to = [
                (rng.random_range(0.0..=d) * w, rng.random_range(0.0..=d) * h),
                (w - rng.random_range(0.0..=d) * w, rng.random_range(0.0..=d) * h),
                (w - rng.random_range(0.0..=d) * w, h - rng.random_range(0.0..=d) * h),
                (rng.random_range(0.0..=d) * w, h - rng.random_range(0.0..=d) * h),
            ];
            match Projection::from_control_points(c, to) {
                Some(p) => warp_all(s, &p),
                None => s.clone(),
            }
        }
        Op::Erase => {
            // A rectangle of up to 20 % of the image, random colour (image only, as torchvision's
            // RandomErasing).
            let area = (0.02 + 0.18 * strength) * w * h;
            let aspect: f32 = rng.random_range(0.3f32..3.3).sqrt();
            let (ew, eh) = (((area * aspect).sqrt()).min(w) as u32, ((area / aspect).sqrt()).min(h) as u32);
            let x0 = rng.random_range(0..=(w as u32 - ew));
            let y0 = rng.random_range(0..=(h as u32 - eh));
            let colour = Rgb([rng.random(), rng.random(), rng.random()]);
            let mut out = s.clone();
            for y in y0..y0 + eh {
                for x in x0..x0 + ew {
                    out.image.put_pixel(x, y, colour);
                }
            }
            out
        }
        Op::Grayscale => map_image(s, |p| {
            let g = (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32).round() as u8;
            [g, g, g]
        }),
        Op::Blur => {
            let sigma = 0.1 + 1.9 * strength;
            Sample { image: imageproc::filter::gaussian_blur_f32(&s.image, sigma), ..s.clone() }
        }
        Op::Invert => map_image(s, |p| [255 - p[0], 255 - p[1], 255 - p[2]]),
        Op::Sharpness => {
            // Blend with the smoothed image (PIL's SMOOTH kernel), factor 1 +- 0.9 * strength.
            let factor = 1.0 + sign * 0.9 * strength;
            let (iw, ih) = s.image.dimensions();
            let mut out = s.clone();
            for y in 0..ih {
                for x in 0..iw {
                    let centre = s.image.get_pixel(x, y).0;
                    let mut acc = [0f32; 3];
                    for dy in -1i64..=1 {
                        for dx in -1i64..=1 {
                            let (sx, sy) = (
                                (x as i64 + dx).clamp(0, iw as i64 - 1) as u32,
                                (y as i64 + dy).clamp(0, ih as i64 - 1) as u32,
                            );
                            let k = if (dx, dy) == (0, 0) { 5.0 / 13.0 } else { 1.0 / 13.0 };
                            let p = s.image.get_pixel(sx, sy).0;
                            for c in 0..3 {
                                acc[c] += k * p[c] as f32;
                            }
                        }
                    }
                    let o = out.image.get_pixel_mut(x, y);
                    for c in 0..3 {
                        o.0[c] = (acc[c] + factor * (centre[c] as f32 - acc[c])).round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            out
        }
        Op::ColourJitter => {
            let f =
                |rng: &mut dyn rand::RngCore| 1.0 + (if rng.random_bool(0.5) { 1.0 } else { -1.0 }) * 0.4 * strength;
            let (b, c, sat) = (f(rng), f(rng), f(rng));
            let mean = {
                let n = (s.image.width() * s.image.height()).max(1) as f64;
                s.image.pixels().map(|p| 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64).sum::<f64>()
                    / n
            } as f32;
            map_image(s, |p| {
                let v = [p[0] as f32 * b, p[1] as f32 * b, p[2] as f32 * b];
                let v = v.map(|x| (x - mean * b) * c + mean * b);
                let g = 0.299 * v[0] + 0.587 * v[1] + 0.114 * v[2];
                v.map(|x| ((x - g) * sat + g).round().clamp(0.0, 255.0) as u8)
            })
        }
    }
}

fn map_image(s: &Sample, f: impl Fn([u8; 3]) -> [u8; 3]) -> Sample {
    let mut out = s.clone();
    for p in out.image.pixels_mut() {
        p.0 = f(p.0);
    }
    out
}

/// The method's augmentation: horizontal flip with probability 1/2, then one of `ops` with a
/// uniform strength. Returns the sample and the operation drawn.
pub fn augment(s: Sample, ops: &[Op], rng: &mut impl Rng) -> (Sample, Option<Op>) {
    let s = if rng.random_bool(0.5) {
        s.transformed(image::imageops::flip_horizontal, image::imageops::flip_horizontal)
    } else {
        s
    };
    if ops.is_empty() {
        return (s, None);
    }
    let op = ops[rng.random_range(0..ops.len())];
    let strength = rng.random_range(0.0f32..=1.0);
    (apply(op, strength, &s, rng), Some(op))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A drawn square: white in the image, 1 in mask and boundary.
    fn square() -> Sample {
        let (w, h) = (96, 64);
        let inside = |x: u32, y: u32| (30..60).contains(&x) && (20..44).contains(&y);
        Sample {
            image: RgbImage::from_fn(w, h, |x, y| if inside(x, y) { Rgb([255, 255, 255]) } else { Rgb([0, 0, 0]) }),
            mask: GrayImage::from_fn(w, h, |x, y| image::Luma([u8::from(inside(x, y))])),
            boundary: GrayImage::from_fn(w, h, |x, y| image::Luma([u8::from(inside(x, y))])),
            soft: Some(GrayImage::from_fn(w, h, |x, y| image::Luma([u8::from(inside(x, y))]))),
        }
    }

    #[test]
    fn geometric_operations_keep_image_and_label_planes_aligned() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for op in Op::ALL.into_iter().filter(|o| o.is_geometric()) {
            for _ in 0..4 {
                let s = apply(op, rng.random_range(0.3..1.0), &square(), &mut rng);
                let (mut both, mut either) = (0, 0);
                for (i, (p, (m, b))) in s.image.pixels().zip(s.mask.pixels().zip(s.boundary.pixels())).enumerate() {
                    let lit = p.0[0] > 127;
                    assert_eq!(m.0[0], b.0[0], "{op:?}: mask and boundary differ at pixel {i}");
                    assert_eq!(s.soft.as_ref().map(|t| t.as_raw()[i]), Some(m.0[0]), "{op:?}: soft plane moved apart");
                    if lit && m.0[0] == 1 {
                        both += 1;
                    }
                    if lit || m.0[0] == 1 {
                        either += 1;
                    }
                }
                assert!(either > 100, "{op:?}: the square left the picture");
                let iou = both as f64 / either as f64;
                assert!(iou > 0.9, "{op:?}: image and mask overlap only {iou:.3}");
            }
        }
    }

    #[test]
    fn photometric_operations_leave_labels_alone_and_are_seeded() {
        for op in Op::ALL.into_iter().filter(|o| !o.is_geometric()) {
            let a = apply(op, 0.7, &square(), &mut rand::rngs::StdRng::seed_from_u64(9));
            let b = apply(op, 0.7, &square(), &mut rand::rngs::StdRng::seed_from_u64(9));
            assert_eq!(a, b, "{op:?} is not reproducible");
            assert_eq!(a.mask, square().mask, "{op:?} changed the mask");
            assert_eq!(a.boundary, square().boundary, "{op:?} changed the boundary");
            assert_eq!(a.soft, square().soft, "{op:?} changed the soft targets");
        }
        let inv = apply(Op::Invert, 0.5, &square(), &mut rand::rngs::StdRng::seed_from_u64(0));
        assert_eq!(inv.image.get_pixel(0, 0).0, [255, 255, 255]);
    }
}
