//! Contact sheets: tiles of the same size on a grid with a caption under each, and bitmap text
//! (the `font8x8` font, so no system font is needed). The replay's contact sheet and the training
//! tools' galleries are drawn with these.

use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};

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
