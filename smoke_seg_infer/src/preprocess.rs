//! Pixels to the model's input: a bilinear resize (half-pixel centres, as PyTorch's
//! `align_corners=False`) to the model input size fused with the normalisation the model's
//! metadata names, straight into an NCHW float tensor. One pass, no intermediate image.

use ndarray::Array4;

use crate::decode::{PixelFormat, Pixels};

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
    let mut out = Array4::<f32>::zeros((1, 3, height, width));
    let bpp = px.format.bytes_per_pixel();
    let offsets = px.format.rgb_offsets();
    // byte offsets of each output column's two source pixels, and its weight
    let xs: Vec<(usize, usize, f32)> =
        axis_taps(px.width, width).into_iter().map(|(x0, x1, wx)| (x0 * bpp, x1 * bpp, wx)).collect();
    let ys = axis_taps(px.height, height);
    let scale: [f32; 3] = [1.0 / (255.0 * std[0]), 1.0 / (255.0 * std[1]), 1.0 / (255.0 * std[2])];
    let shift: [f32; 3] = [-mean[0] / std[0], -mean[1] / std[1], -mean[2] / std[2]];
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
    use crate::decode::PixelFormat;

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
    fn downscale_by_two_averages_pairs() {
        // mono 4x2 -> 2x1: half-pixel centres fall between source pixels
        let px = Pixels {
            width: 4,
            height: 2,
            stride: 4,
            format: PixelFormat::Mono8,
            data: Cow::Owned(vec![0, 100, 200, 250, 0, 100, 200, 250]),
            frame_size: (4, 2),
        };
        let t = preprocess(&px, 1, 2, [0.0; 3], [1.0 / 255.0; 3]);
        assert!((t[[0, 0, 0, 0]] - 50.0).abs() < 1e-3, "{}", t[[0, 0, 0, 0]]);
        assert!((t[[0, 1, 0, 1]] - 225.0).abs() < 1e-3, "{}", t[[0, 1, 0, 1]]);
    }
}
