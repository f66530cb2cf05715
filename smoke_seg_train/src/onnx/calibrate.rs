//! Activation ranges for [`quantize`](super::quantize::quantize): the fp32 graph run by ONNX
//! Runtime over calibration images with every planned tensor exposed as an extra output.
//!
//! Ranges are the plain minimum and maximum (not a percentile): the networks' activations are
//! ReLU6-bounded almost everywhere, so outliers cannot stretch a range far, and the rare strong
//! responses that a percentile would clip are the smoke pixels the model exists to find.

use std::collections::HashMap;
use std::path::Path;

use ndarray::Array4;
use onnx_protobuf::{Message, ModelProto};
use ort::session::Session;
use ort::value::TensorRef;

use super::export::INPUT_NAME;
use super::graph::{OnnxError, OnnxResult};
use super::quantize::{with_outputs, Range};

fn ort_error(e: impl std::fmt::Display) -> OnnxError {
    OnnxError::Invalid(format!("ONNX Runtime, calibrating: {e}"))
}

/// The range of each of `tensors` over `images` (normalised NCHW batches).
pub fn calibrate(
    model: &ModelProto,
    tensors: &[String],
    images: &[Array4<f32>],
    ort_path: Option<&Path>,
    threads: usize,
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
        if let Some(r) = ranges.get_mut(INPUT_NAME) {
            r.observe(image.iter().copied());
        }
        let input = TensorRef::from_array_view(image.view()).map_err(ort_error)?;
        let outputs = session.run(ort::inputs![INPUT_NAME => input]).map_err(ort_error)?;
        for name in &inner {
            let values = outputs[name.as_str()].try_extract_array::<f32>().map_err(ort_error)?;
            if let Some(r) = ranges.get_mut(name) {
                r.observe(values.iter().copied());
            }
        }
    }
    Ok(ranges)
}
