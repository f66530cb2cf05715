//! Pictures that come with results: line charts (loss and mIoU curves), mask overlays and
//! galleries (contact sheets) of them. Text is drawn with the `font8x8` bitmap font, so no
//! system font is needed.

use std::path::Path;

use image::RgbImage;
pub use smoke_seg_infer::sheet::{draw_text, gallery, line_chart, Series, PALETTE};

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
    smoke_seg_infer::files::write_atomic(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png).map_err(std::io::Error::other)
    })
    .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use image::Rgb;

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
