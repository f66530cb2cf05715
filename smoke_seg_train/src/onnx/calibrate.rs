//! Activation ranges for [`quantize`](super::quantize::quantize): the fp32 graph run by ONNX
//! Runtime over calibration images with every planned tensor exposed as an extra output.
//!
//! Each image contributes the minimum and maximum of a tensor (`percentile: None`, the default:
//! the networks' activations are ReLU6-bounded almost everywhere, so outliers cannot stretch a
//! range far, and the rare strong responses that a percentile would clip are the smoke pixels
//! the model exists to find), or the central `p` percent of its values (`Some(p)`); a tensor's
//! range is the union over the images.

use std::collections::HashMap;
use std::path::Path;

use ndarray::Array4;
use onnx_protobuf::{Message, ModelProto};
use ort::session::Session;
use ort::value::TensorRef;

use super::export::INPUT_NAME;
use super::quantize::{with_outputs, Range};
use crate::graph::{OnnxError, OnnxResult};

fn ort_error(e: impl std::fmt::Display) -> OnnxError {
    OnnxError::Invalid(format!("ONNX Runtime, calibrating: {e}"))
}

/// The range one image gives a tensor: all its finite values (`None`) or the central `p` percent
/// of them, from the `(100 - p) / 2` to the `(100 + p) / 2` percentile.
pub fn image_range(values: impl Iterator<Item = f32>, percentile: Option<f32>) -> Range {
    let mut r = Range::default();
    let Some(p) = percentile else {
        r.observe(values);
        return r;
    };
    let mut v: Vec<f32> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return r;
    }
    let tail = ((1.0 - f64::from(p.clamp(0.0, 100.0)) / 100.0) / 2.0 * v.len() as f64).floor() as usize;
    let (lo_i, hi_i) = (tail.min(v.len() - 1), (v.len() - 1).saturating_sub(tail));
    let hi = *v.select_nth_unstable_by(hi_i, f32::total_cmp).1;
    let lo = *v.select_nth_unstable_by(lo_i.min(hi_i), f32::total_cmp).1;
    r.observe([lo, hi]);
    r
}

/// The range of each of `tensors` over `images` (normalised NCHW batches), each image's as
/// [`image_range`] takes it.
pub fn calibrate(
    model: &ModelProto,
    tensors: &[String],
    images: &[Array4<f32>],
    ort_path: Option<&Path>,
    threads: usize,
    percentile: Option<f32>,
) -> OnnxResult<HashMap<String, Range>> {
    let inner: Vec<String> = tensors.iter().filter(|t| t.as_str() != INPUT_NAME).cloned().collect();
    let bytes = with_outputs(model, &inner)?.write_to_bytes()?;
    let runtime = smoke_seg_infer::runtime::init_runtime(ort_path).map_err(ort_error)?;
    let mut session = Session::builder(&runtime.env)
        .map_err(ort_error)?
        .with_intra_threads(threads)
        .map_err(ort_error)?
        .commit_from_memory(&bytes)
        .map_err(ort_error)?;
    let mut ranges: HashMap<String, Range> = tensors.iter().map(|t| (t.clone(), Range::default())).collect();
    for image in images {
        let widen = |r: &mut Range, one: Range| r.observe([one.min, one.max]);
        if let Some(r) = ranges.get_mut(INPUT_NAME) {
            widen(r, image_range(image.iter().copied(), percentile));
        }
        let input = TensorRef::from_array_view(image.view()).map_err(ort_error)?;
        let outputs = session.run(ort::inputs![INPUT_NAME => input]).map_err(ort_error)?;
        for name in &inner {
            let values = outputs[name.as_str()].try_extract_array::<f32>().map_err(ort_error)?;
            if let Some(r) = ranges.get_mut(name) {
                widen(r, image_range(values.iter().copied(), percentile));
            }
        }
    }
    Ok(ranges)
}

#[cfg(test)]
mod tests {
    use super::image_range;

    #[test]
    fn a_percentile_range_leaves_out_the_tails_and_min_max_keeps_them() {
        let values: Vec<f32> = (0..1000).map(|i| i as f32).chain([1e6, f32::NAN]).collect();
        let all = image_range(values.iter().copied(), None);
        assert_eq!((all.min, all.max), (0.0, 1e6));
        let central = image_range(values.iter().copied(), Some(99.0));
        assert_eq!((central.min, central.max), (5.0, 995.0), "the outer 0.5 % of 1001 values each side");
        let one = image_range([3.0f32].into_iter(), Some(99.99));
        assert_eq!((one.min, one.max), (3.0, 3.0));
        assert_eq!(image_range(std::iter::empty(), Some(99.0)).min, f32::INFINITY);
    }
}
