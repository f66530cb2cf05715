//! Pictures that come with results: line charts (loss and mIoU curves), mask overlays and
//! galleries (contact sheets) of them. Text is drawn with the `font8x8` bitmap font, so no
//! system font is needed.

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;
pub use smoke_seg_infer::sheet::{draw_text, gallery};

/// Distinct line colours (colour-blind friendly order).
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [120, 120, 120],
    [240, 228, 66],
];

/// One line of a chart.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
}

/// A line chart of `series` (x shared), with a title, axis ranges printed and a legend.
pub fn line_chart(title: &str, x_label: &str, series: &[Series<'_>], width: u32, height: u32) -> RgbImage {
    let mut img = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    let (left, right, top, bottom) = (70i32, 20i32, 30i32, 40i32);
    let (pw, ph) = (width as i32 - left - right, height as i32 - top - bottom);
    let pts = series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-12 {
        y1 = y0 + 1.0;
    }
    let grey = Rgb([200, 200, 200]);
    let black = [0, 0, 0];
    draw_hollow_rect_mut(&mut img, Rect::at(left, top).of_size(pw as u32, ph as u32), Rgb(black));
    for i in 1..4 {
        let y = (top + ph * i / 4) as f32;
        draw_line_segment_mut(&mut img, (left as f32 + 1.0, y), ((left + pw) as f32 - 1.0, y), grey);
    }
    let to_px = |x: f64, y: f64| -> (f32, f32) {
        (
            left as f32 + ((x - x0) / (x1 - x0)) as f32 * pw as f32,
            (top + ph) as f32 - ((y - y0) / (y1 - y0)) as f32 * ph as f32,
        )
    };
    for (i, s) in series.iter().enumerate() {
        let c = Rgb(PALETTE[i % PALETTE.len()]);
        let p: Vec<(f32, f32)> =
            s.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|&(x, y)| to_px(x, y)).collect();
        for w in p.windows(2) {
            draw_line_segment_mut(&mut img, w[0], w[1], c);
            draw_line_segment_mut(&mut img, (w[0].0, w[0].1 + 1.0), (w[1].0, w[1].1 + 1.0), c);
        }
        for &(x, y) in &p {
            draw_hollow_rect_mut(&mut img, Rect::at(x as i32 - 2, y as i32 - 2).of_size(5, 5), c);
        }
        draw_text(&mut img, left + 10, top + 8 + 12 * i as i32, s.name, PALETTE[i % PALETTE.len()], 1);
    }
    draw_text(&mut img, left, 8, title, black, 2);
    draw_text(&mut img, 4, top, &short(y1), black, 1);
    draw_text(&mut img, 4, top + ph - 8, &short(y0), black, 1);
    draw_text(&mut img, left, top + ph + 6, &short(x0), black, 1);
    let xs = short(x1);
    draw_text(&mut img, left + pw - 8 * xs.len() as i32, top + ph + 6, &xs, black, 1);
    draw_text(&mut img, left + pw / 2 - 4 * x_label.len() as i32, top + ph + 22, x_label, black, 1);
    img
}

fn short(v: f64) -> String {
    if v.abs() >= 1000.0 || (v != 0.0 && v.abs() < 0.01) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

/// `image` with `pred` tinted red and the outline of `label` in green (masks 0/non-zero, same size).
pub fn overlay(image: &RgbImage, pred: Option<&[u8]>, label: Option<&[u8]>) -> RgbImage {
    let (w, h) = image.dimensions();
    let mut out = image.clone();
    let at = |m: &[u8], x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && m[(y * w as i64 + x) as usize] != 0
    };
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let p = out.get_pixel_mut(x as u32, y as u32);
            if pred.is_some_and(|m| at(m, x, y)) {
                p.0 = [((p.0[0] as u16 + 255) / 2) as u8, p.0[1] / 2, p.0[2] / 2];
            }
            if let Some(m) = label {
                let inside = at(m, x, y);
                if inside && (!at(m, x - 1, y) || !at(m, x + 1, y) || !at(m, x, y - 1) || !at(m, x, y + 1)) {
                    p.0 = [0, 255, 0];
                }
            }
        }
    }
    out
}

/// Saves a PNG atomically (temporary file, then rename), naming the file on error.
pub fn save_png(img: &RgbImage, path: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chart_draws_each_series_in_its_colour() {
        let s = [
            Series { name: "a", points: vec![(0.0, 0.0), (1.0, 1.0)] },
            Series { name: "b", points: vec![(0.0, 1.0), (1.0, 0.0)] },
        ];
        let img = line_chart("t", "epoch", &s, 300, 200);
        for colour in &PALETTE[..2] {
            assert!(img.pixels().filter(|p| p.0 == *colour).count() > 50, "series colour {colour:?} missing");
        }
    }

    #[test]
    fn overlay_tints_prediction_and_outlines_label() {
        let img = RgbImage::from_pixel(6, 6, Rgb([100, 100, 100]));
        let mut m = vec![0u8; 36];
        for y in 1..5 {
            for x in 1..5 {
                m[y * 6 + x] = 1;
            }
        }
        let o = overlay(&img, Some(&m), Some(&m));
        assert_eq!(o.get_pixel(1, 1).0, [0, 255, 0], "label edge");
        assert_eq!(o.get_pixel(2, 2).0, [177, 50, 50], "prediction inside");
        assert_eq!(o.get_pixel(0, 0).0, [100, 100, 100], "background untouched");
    }
}
