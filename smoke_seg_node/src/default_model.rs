//! The models embedded in the binary: the shipped default, EfficientNet-Lite0 + FPN
//! (`models/lite0_fpn_smoke.onnx` and its int8 build `models/lite0_fpn_smoke.int8.onnx`), and the
//! method's PIDNet-S (`models/pidnet_s_smoke.onnx`, fp32 only: its int8 quantization loses the
//! model, see its card). The node and the bag tools run one of them (parameters `model`,
//! `precision`; Lite0 fp32 by default) when `model_path` is empty, from any directory, without
//! the repository next to them.

use std::path::{Path, PathBuf};

use smoke_seg_infer::{ModelError, SessionConfig, SmokeModel};

use crate::params::{EmbeddedModel, EmbeddedPrecision};

/// The embedded Lite0 + FPN fp32 model's bytes.
pub static LITE0_FPN_FP32: &[u8] = include_bytes!("../../models/lite0_fpn_smoke.onnx");
/// The embedded Lite0 + FPN int8 (static QDQ) model's bytes.
pub static LITE0_FPN_INT8: &[u8] = include_bytes!("../../models/lite0_fpn_smoke.int8.onnx");
/// The embedded PIDNet-S fp32 model's bytes (it has no int8 build).
pub static PIDNET_S_FP32: &[u8] = include_bytes!("../../models/pidnet_s_smoke.onnx");

/// The embedded `model` in `precision`: its bytes, and the name it goes by in logs, diagnostics
/// and [`smoke_seg_infer::ModelInfo::path`]. PIDNet-S is fp32 in either precision (the name says
/// which file runs).
pub fn embedded(model: EmbeddedModel, precision: EmbeddedPrecision) -> (&'static [u8], PathBuf) {
    let (bytes, file) = match (model, precision) {
        (EmbeddedModel::Lite0Fpn, EmbeddedPrecision::Int8) => (LITE0_FPN_INT8, "lite0_fpn_smoke.int8.onnx"),
        (EmbeddedModel::Lite0Fpn, EmbeddedPrecision::Fp32) => (LITE0_FPN_FP32, "lite0_fpn_smoke.onnx"),
        (EmbeddedModel::PidnetS, _) => (PIDNET_S_FP32, "pidnet_s_smoke.onnx"),
    };
    (bytes, Path::new("<embedded>").join(file))
}

/// Opens `path`, or the embedded `model` in `precision` when there is none; warns of an int8
/// model whose weights this CPU's int8 kernels saturate on.
pub fn open_model(
    path: Option<&Path>,
    (model, precision): (EmbeddedModel, EmbeddedPrecision),
    ort_path: Option<&Path>,
    config: &SessionConfig,
) -> Result<SmokeModel, ModelError> {
    let m = match path {
        Some(p) => SmokeModel::load(p, ort_path, config)?,
        None => {
            if (model, precision) == (EmbeddedModel::PidnetS, EmbeddedPrecision::Int8) {
                tracing::warn!(
                    "the embedded pidnet_s has no int8 build: running its fp32 model (set precision:=fp32 to say so)"
                );
            }
            let (bytes, name) = embedded(model, precision);
            SmokeModel::load_bytes(&name, bytes, ort_path, config)?
        }
    };
    if let Some(w) = m.int8_warning() {
        tracing::warn!("{w}");
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_embedded_model_is_the_network_and_build_it_is_named_for() {
        let cases = [
            (EmbeddedModel::Lite0Fpn, EmbeddedPrecision::Int8, "lite0", "int8"),
            (EmbeddedModel::Lite0Fpn, EmbeddedPrecision::Fp32, "lite0", "fp32"),
            // no int8 build of PIDNet-S: its fp32 model either way
            (EmbeddedModel::PidnetS, EmbeddedPrecision::Int8, "s", "fp32"),
            (EmbeddedModel::PidnetS, EmbeddedPrecision::Fp32, "s", "fp32"),
        ];
        for (model, precision, variant, build) in cases {
            let m = open_model(None, (model, precision), None, &SessionConfig::default())
                .unwrap_or_else(|e| panic!("{model:?} {precision:?}: {e}"));
            assert_eq!(
                (m.info.meta.variant.as_str(), m.info.meta.precision.as_str()),
                (variant, build),
                "{model:?} {precision:?}"
            );
            let suffix = if build == "int8" { "_smoke.int8.onnx" } else { "_smoke.onnx" };
            assert!(m.info.path.to_string_lossy().ends_with(suffix), "{}", m.info.path.display());
        }
    }
}
