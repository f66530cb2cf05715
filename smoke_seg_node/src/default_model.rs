//! The shipped model (`models/lite0_fpn_smoke.onnx`), embedded in the binary: the node and
//! `smoke_seg replay` run it when `model_path` is empty, from any directory, without the
//! repository next to them.

use std::path::{Path, PathBuf};

use smoke_seg_infer::{ModelError, SessionConfig, SmokeModel};

/// The embedded model's bytes.
pub static BYTES: &[u8] = include_bytes!("../../models/lite0_fpn_smoke.onnx");

/// The name the embedded model goes by in logs, diagnostics and [`smoke_seg_infer::ModelInfo::path`].
pub fn name() -> PathBuf {
    PathBuf::from("<embedded>/lite0_fpn_smoke.onnx")
}

/// Opens `path`, or the embedded model when there is none.
pub fn open_model(
    path: Option<&Path>,
    ort_path: Option<&Path>,
    config: &SessionConfig,
) -> Result<SmokeModel, ModelError> {
    match path {
        Some(p) => SmokeModel::load(p, ort_path, config),
        None => SmokeModel::load_bytes(&name(), BYTES, ort_path, config),
    }
}
