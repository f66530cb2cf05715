//! A picture for people: the input with smoke tinted red and each region's box drawn
//! (confirmed regions in yellow, unconfirmed in white).

use crate::decode::Pixels;
use crate::postprocess::Segmentation;

/// Packed RGB8 overlay of `px` with the mask and boxes of `seg`, at the frame's size.
/// `confirmed[i]` says whether region i is confirmed by the temporal filter.
pub fn draw_overlay(px: &Pixels<'_>, seg: &Segmentation, confirmed: &[bool]) -> Vec<u8> {
    let (w, h) = px.frame_size;
    let mut rgb = px.to_rgb8();
    if seg.width == w && seg.height == h {
        for (i, &m) in seg.mask.iter().enumerate() {
            if m != 0 {
                let p = &mut rgb[i * 3..i * 3 + 3];
                p[0] = ((p[0] as u16 + 255) / 2) as u8;
                p[1] /= 2;
                p[2] /= 2;
            }
        }
    }
    for (i, r) in seg.regions.iter().enumerate() {
        let colour = if confirmed.get(i).copied().unwrap_or(false) { [255, 255, 0] } else { [255, 255, 255] };
        let (x0, y0) = (r.x0 as usize, r.y0 as usize);
        let (x1, y1) = ((r.x1 as usize).min(w).saturating_sub(1), (r.y1 as usize).min(h).saturating_sub(1));
        for t in 0..2usize {
            for x in x0..=x1 {
                for y in [y0.saturating_add(t).min(y1), y1.saturating_sub(t).max(y0)] {
                    rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&colour);
                }
            }
            for y in y0..=y1 {
                for x in [x0.saturating_add(t).min(x1), x1.saturating_sub(t).max(x0)] {
                    rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    rgb
}
