//! Pixels to the model's input: one resampling to the model input size fused with the
//! normalisation the model's metadata names, straight into an NCHW float tensor. Enlarging is
//! bilinear (half-pixel centres, as PyTorch's `align_corners=False`), in one pass. Reducing is
//! antialiased: a triangle filter as wide as the reduction (PyTorch's `antialias=True`, PIL's
//! bilinear), by `fast_image_resize` (SIMD) to 8-bit pixels, then the normalisation. A plain
//! two-tap bilinear reduction skips source pixels
//! and aliases fine texture into speckle, which the shipped model took for smoke: on the rm
//! scene's smokeless frames (1920x1280 to 576x864) its false-positive rate was 0.40 with it.

use ndarray::Array4;

use crate::decode::Pixels;
use crate::encodings::PixelFormat;

/// The ImageNet mean and standard deviation (RGB, of pixel / 255): the one normalisation every
/// smoke_seg network is trained with, written into each exported model's metadata.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Source indices and weight for each destination index along one axis: half-pixel centres
/// (PyTorch's `align_corners=False`), clamped at the edges. Pre- and post-processing share it.
pub(crate) fn axis_taps(src_len: usize, dst_len: usize) -> Vec<(usize, usize, f32)> {
    let scale = src_len as f32 / dst_len as f32;
    (0..dst_len)
        .map(|d| {
            let s = ((d as f32 + 0.5) * scale - 0.5).max(0.0);
            let i0 = (s.floor() as usize).min(src_len - 1);
            let i1 = (i0 + 1).min(src_len - 1);
            (i0, i1, s - i0 as f32)
        })
        .collect()
}

/// Resizes `px` to `height` x `width` and normalises each channel: `(v / 255 - mean) / std`.
/// Returns a 1 x 3 x height x width RGB tensor.
pub fn preprocess(px: &Pixels<'_>, height: usize, width: usize, mean: [f32; 3], std: [f32; 3]) -> Array4<f32> {
    let scale: [f32; 3] = [1.0 / (255.0 * std[0]), 1.0 / (255.0 * std[1]), 1.0 / (255.0 * std[2])];
    let shift: [f32; 3] = [-mean[0] / std[0], -mean[1] / std[1], -mean[2] / std[2]];
    if (px.width, px.height) == (width, height) {
        normalise(px, scale, shift)
    } else if px.width > width || px.height > height {
        reduce(px, height, width, scale, shift)
    } else {
        enlarge(px, height, width, scale, shift)
    }
}

/// The normalisation alone, for pixels already at the model input's size.
fn normalise(px: &Pixels<'_>, scale: [f32; 3], shift: [f32; 3]) -> Array4<f32> {
    let (w, h) = (px.width, px.height);
    let mut out = Array4::<f32>::zeros((1, 3, h, w));
    let bpp = px.format.bytes_per_pixel();
    let offsets = px.format.rgb_offsets();
    let buf = out.as_slice_mut().unwrap_or_default();
    for y in 0..h {
        let Some(src) = px.data.get(y * px.stride..y * px.stride + w * bpp) else { continue };
        for (c, &off) in offsets.iter().enumerate() {
            let dst = &mut buf[(c * h + y) * w..(c * h + y + 1) * w];
            for (d, p) in dst.iter_mut().zip(src.chunks_exact(bpp)) {
                *d = p[off] as f32 * scale[c] + shift[c];
            }
        }
    }
    out
}

/// Bilinear resampling to a size at least as large on both axes, in one pass.
fn enlarge(px: &Pixels<'_>, height: usize, width: usize, scale: [f32; 3], shift: [f32; 3]) -> Array4<f32> {
    let mut out = Array4::<f32>::zeros((1, 3, height, width));
    let bpp = px.format.bytes_per_pixel();
    let offsets = px.format.rgb_offsets();
    // byte offsets of each output column's two source pixels, and its weight
    let xs: Vec<(usize, usize, f32)> =
        axis_taps(px.width, width).into_iter().map(|(x0, x1, wx)| (x0 * bpp, x1 * bpp, wx)).collect();
    let ys = axis_taps(px.height, height);
    let plane = height * width;
    let buf = out.as_slice_mut().unwrap_or_default();
    let row_len = px.width * bpp;
    for (oy, &(y0, y1, wy)) in ys.iter().enumerate() {
        let (Some(r0), Some(r1)) = (
            px.data.get(y0 * px.stride..y0 * px.stride + row_len),
            px.data.get(y1 * px.stride..y1 * px.stride + row_len),
        ) else {
            continue; // a short buffer: decode checks the layout, so this does not happen
        };
        for (ch, &off) in offsets.iter().enumerate() {
            let dst = &mut buf[ch * plane + oy * width..ch * plane + (oy + 1) * width];
            for (d, &(x0, x1, wx)) in dst.iter_mut().zip(&xs) {
                let (a, b) = (r0[x0 + off] as f32, r0[x1 + off] as f32);
                let (c, e) = (r1[x0 + off] as f32, r1[x1 + off] as f32);
                let top = a + (b - a) * wx;
                let bottom = c + (e - c) * wx;
                let v = top + (bottom - top) * wy;
                *d = v * scale[ch] + shift[ch];
            }
        }
    }
    out
}

/// Antialiased resampling to a size smaller on at least one axis (fast_image_resize's
/// convolution with its bilinear filter, which widens with the reduction), then the
/// normalisation. Padded rows are packed first.
fn reduce(px: &Pixels<'_>, height: usize, width: usize, scale: [f32; 3], shift: [f32; 3]) -> Array4<f32> {
    use fast_image_resize::pixels;
    let bpp = px.format.bytes_per_pixel();
    let row = px.width * bpp;
    let packed;
    let data: &[u8] = if px.stride == row {
        &px.data
    } else {
        packed = (0..px.height)
            .flat_map(|y| px.data.get(y * px.stride..y * px.stride + row).unwrap_or_default().iter().copied())
            .collect::<Vec<u8>>();
        &packed
    };
    let (from, to) = ((px.width as u32, px.height as u32), (width as u32, height as u32));
    let resized = match bpp {
        1 => resize_as::<pixels::U8>(data, from, to),
        3 => resize_as::<pixels::U8x3>(data, from, to),
        _ => resize_as::<pixels::U8x4>(data, from, to),
    };
    let Ok(resized) = resized else {
        // Decoding guarantees a non-empty buffer of the stated layout, so this does not
        // happen; if it did, the bilinear path still gives the model an input.
        return enlarge(px, height, width, scale, shift);
    };
    let small = Pixels {
        width,
        height,
        stride: width * bpp,
        format: px.format,
        data: std::borrow::Cow::Owned(resized),
        frame_size: (width, height),
    };
    normalise(&small, scale, shift)
}

/// `data` (`from` = width x height pixels of type `P`, packed rows) resampled to `to` by
/// fast_image_resize's convolution with its bilinear filter, for the one pixel type `P`. Its
/// untyped `Resizer::resize` dispatches over all thirteen pixel types, and their SIMD
/// convolutions, monomorphised here, made most of this crate's build time (1.47 M LLVM lines,
/// 59 % of them in the resizer's functions).
fn resize_as<P: fast_image_resize::PixelTrait>(
    data: &[u8],
    from: (u32, u32),
    to: (u32, u32),
) -> Result<Vec<u8>, String> {
    use fast_image_resize::images::{Image, ImageRef};
    use fast_image_resize::{FilterType, IntoImageView, IntoImageViewMut, ResizeAlg, ResizeOptions};
    let src = ImageRef::new(from.0, from.1, data, P::pixel_type()).map_err(|e| e.to_string())?;
    let mut dst = Image::new(to.0, to.1, P::pixel_type());
    let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Bilinear)).use_alpha(false);
    {
        let (Some(src_view), Some(mut dst_view)) = (src.image_view::<P>(), dst.image_view_mut::<P>()) else {
            return Err("the source and destination pixel types differ".to_string());
        };
        fast_image_resize::Resizer::new()
            .resize_typed(&src_view, &mut dst_view, &options)
            .map_err(|e| e.to_string())?;
    }
    Ok(dst.into_vec())
}

/// An RGB image (row-major `width` x `height` x 3 bytes) normalised with the ImageNet mean and
/// std, at its own size, as CHW floats appended to `out` (training batches and teachers).
pub fn normalise_rgb_into(rgb: &[u8], width: usize, height: usize, out: &mut Vec<f32>) {
    let px = Pixels {
        width,
        height,
        stride: width * 3,
        format: PixelFormat::Rgb8,
        data: rgb.into(),
        frame_size: (width, height),
    };
    let t = preprocess(&px, height, width, IMAGENET_MEAN, IMAGENET_STD);
    out.extend_from_slice(t.as_slice().unwrap_or_default());
}

#[cfg(test)]
mod tests {
    use std::borrow::Cow;

    use super::*;
    use crate::encodings::PixelFormat;

    #[test]
    fn identity_size_normalises_each_channel_and_swaps_bgr() {
        // 2x1 bgr8: pixel 0 = (b=0, g=128, r=255), pixel 1 = (b=255, g=0, r=0)
        let px = Pixels {
            width: 2,
            height: 1,
            stride: 6,
            format: PixelFormat::Bgr8,
            data: Cow::Owned(vec![0, 128, 255, 255, 0, 0]),
            frame_size: (2, 1),
        };
        let t = preprocess(&px, 1, 2, [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]);
        // red of pixel 0 is 255 -> (1 - 0.5) / 0.5 = 1; blue of pixel 0 is 0 -> -1
        assert!((t[[0, 0, 0, 0]] - 1.0).abs() < 1e-6);
        assert!((t[[0, 2, 0, 0]] + 1.0).abs() < 1e-6);
        assert!((t[[0, 1, 0, 0]] - (128.0 / 255.0 - 0.5) / 0.5).abs() < 1e-6);
        assert!((t[[0, 2, 0, 1]] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn reduction_by_two_is_a_triangle_over_four_pixels() {
        // mono 4x2 -> 2x1: output 0 is centred at source 1.0, weights 1/8, 3/8, 3/8, 1/8 over
        // sources -1..3 (the one off the edge left out, the rest renormalised: 1/7, 3/7, 3/7),
        // rounded to 8 bits
        let px = Pixels {
            width: 4,
            height: 2,
            stride: 4,
            format: PixelFormat::Mono8,
            data: Cow::Owned(vec![0, 100, 200, 250, 0, 100, 200, 250]),
            frame_size: (4, 2),
        };
        let t = preprocess(&px, 1, 2, [0.0; 3], [1.0 / 255.0; 3]);
        let want0 = (0.0 * 3.0 + 100.0 * 3.0 + 200.0) / 7.0;
        let want1 = (100.0 + 200.0 * 3.0 + 250.0 * 3.0) / 7.0;
        assert!((t[[0, 0, 0, 0]] - want0).abs() <= 1.0, "{} vs {want0}", t[[0, 0, 0, 0]]);
        assert!((t[[0, 1, 0, 1]] - want1).abs() <= 1.0, "{} vs {want1}", t[[0, 1, 0, 1]]);
    }

    #[test]
    fn a_reduction_does_not_alias_a_fine_pattern_into_stripes() {
        // One-pixel vertical stripes (0, 255, ...) reduced by 15/8: a two-tap bilinear would
        // sample them into a coarse pattern; the triangle filter gives near-uniform grey.
        let (w, h) = (120usize, 8usize);
        let data: Vec<u8> = (0..h).flat_map(|_| (0..w).map(|x| if x % 2 == 0 { 0 } else { 255 })).collect();
        let px = Pixels {
            width: w,
            height: h,
            stride: w,
            format: PixelFormat::Mono8,
            data: Cow::Owned(data),
            frame_size: (w, h),
        };
        let t = preprocess(&px, 4, 64, [0.0; 3], [1.0 / 255.0; 3]);
        let row: Vec<f32> = (1..63).map(|x| t[[0, 0, 2, x]]).collect();
        let (lo, hi) = row.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(hi - lo < 40.0 && (lo + hi) / 2.0 > 100.0 && (lo + hi) / 2.0 < 155.0, "{lo}..{hi}");
        // the same size is untouched, larger is bilinear: unchanged paths
        let same = preprocess(&px, h, w, [0.0; 3], [1.0 / 255.0; 3]);
        assert_eq!(same[[0, 0, 3, 5]], 255.0);
    }
}
