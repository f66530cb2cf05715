//! The shipped model (`models/lite0_fpn_smoke.onnx` and its int8 build
//! `models/lite0_fpn_smoke.int8.onnx`), embedded in the binary: the node and `smoke_seg replay`
//! run one of them (parameter `precision`, int8 by default) when `model_path` is empty, from any
//! directory, without the repository next to them.

use std::path::{Path, PathBuf};

use smoke_seg_infer::{ModelError, SessionConfig, SmokeModel};

use crate::params::EmbeddedPrecision;

/// The embedded fp32 model's bytes.
pub static FP32_BYTES: &[u8] = include_bytes!("../../models/lite0_fpn_smoke.onnx");
/// The embedded int8 (static QDQ) model's bytes.
pub static INT8_BYTES: &[u8] = include_bytes!("../../models/lite0_fpn_smoke.int8.onnx");

/// The embedded model of `precision`: its bytes, and the name it goes by in logs, diagnostics
/// and [`smoke_seg_infer::ModelInfo::path`].
pub fn embedded(precision: EmbeddedPrecision) -> (&'static [u8], PathBuf) {
    match precision {
        EmbeddedPrecision::Int8 => (INT8_BYTES, PathBuf::from("<embedded>/lite0_fpn_smoke.int8.onnx")),
        EmbeddedPrecision::Fp32 => (FP32_BYTES, PathBuf::from("<embedded>/lite0_fpn_smoke.onnx")),
    }
}

/// Opens `path`, or the embedded model of `precision` when there is none.
pub fn open_model(
    path: Option<&Path>,
    precision: EmbeddedPrecision,
    ort_path: Option<&Path>,
    config: &SessionConfig,
) -> Result<SmokeModel, ModelError> {
    match path {
        Some(p) => SmokeModel::load(p, ort_path, config),
        None => {
            let (bytes, name) = embedded(precision);
            SmokeModel::load_bytes(&name, bytes, ort_path, config)
        }
    }
}
