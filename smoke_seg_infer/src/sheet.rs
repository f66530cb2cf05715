//! Contact sheets: tiles of the same size on a grid with a caption under each, and bitmap text
//! (the `font8x8` font, so no system font is needed). The replay's contact sheet and the training
//! tools' galleries are drawn with these; line charts (training curves, the alert sweep) too.

use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

/// Draws `text` with its top-left corner at (x, y), `scale` pixels per font pixel.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, colour: [u8; 3], scale: u32) {
    let mut cx = x;
    for ch in text.chars() {
        if let Some(glyph) = font8x8::BASIC_FONTS.get(ch) {
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                let px = cx + (col * scale + dx) as i32;
                                let py = y + (row as u32 * scale + dy) as i32;
                                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                                    img.put_pixel(px as u32, py as u32, Rgb(colour));
                                }
                            }
                        }
                    }
                }
            }
        }
        cx += 8 * scale as i32;
    }
}

/// Tiles of the same size on a grid with a caption under each.
pub fn gallery(tiles: &[(RgbImage, String)], columns: u32, tile_w: u32, tile_h: u32) -> RgbImage {
    let columns = columns.max(1);
    let rows = (tiles.len() as u32).div_ceil(columns).max(1);
    let cap = 14;
    let mut sheet = RgbImage::from_pixel(columns * (tile_w + 4) + 4, rows * (tile_h + cap + 4) + 4, Rgb([32, 32, 32]));
    for (i, (img, caption)) in tiles.iter().enumerate() {
        let small = image::imageops::resize(img, tile_w, tile_h, image::imageops::FilterType::Triangle);
        let (c, r) = (i as u32 % columns, i as u32 / columns);
        let (x, y) = (4 + c * (tile_w + 4), 4 + r * (tile_h + cap + 4));
        image::imageops::replace(&mut sheet, &small, x as i64, y as i64);
        let max_chars = (tile_w / 8) as usize;
        let text: String = caption.chars().take(max_chars).collect();
        draw_text(&mut sheet, x as i32, (y + tile_h + 3) as i32, &text, [230, 230, 230], 1);
    }
    sheet
}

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
