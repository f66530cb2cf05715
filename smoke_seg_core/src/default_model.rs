//! The models embedded in the binary: the shipped default, EfficientNet-Lite0 + FPN
//! (`models/lite0_fpn_smoke.onnx` and its int8 build `models/lite0_fpn_smoke.int8.onnx`), and the
//! method's PIDNet-S (`models/pidnet_s_smoke.onnx`, fp32 only: its int8 quantization loses the
//! model, see its card). The node and the bag tools run one of them (parameters `model`,
//! `precision`; Lite0 fp32 by default) when `model_path` is empty, from any directory, without
//! the repository next to them.

use std::path::{Path, PathBuf};

use smoke_seg_infer::model::ModelSource;
use smoke_seg_infer::{ExecutionProvider, ModelError, SessionConfig, SmokeModel};

use crate::params::{EmbeddedModel, EmbeddedPrecision, Provider, Startup};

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

/// How the model's session runs: `Live` spins its threads between frames (the node's pipeline,
/// frames arriving at camera rate); `Batch` lets them sleep (replay and alert-eval, one frame
/// after another on a shared machine).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionUse {
    Live,
    Batch,
}

/// Opens the configured model for the node, replay and alert-eval: `model_path`, or the
/// embedded `model` in `precision` when it is empty, on `execution_provider` with `threads`,
/// ONNX Runtime from `onnxruntime_path`, for inputs of `input_height` x `input_width`; warns of
/// an int8 model whose weights this CPU's int8 kernels saturate on.
pub fn open_model(startup: &Startup, session_use: SessionUse) -> Result<SmokeModel, ModelError> {
    let provider = match startup.execution_provider {
        Provider::Cpu => ExecutionProvider::Cpu,
        Provider::Cuda => ExecutionProvider::Cuda,
        Provider::Tensorrt => ExecutionProvider::TensorRt,
    };
    let config = SessionConfig { threads: startup.threads, provider, spinning: session_use == SessionUse::Live };
    let (bytes, name) = embedded(startup.model, startup.precision);
    let source = match startup.model_path.as_deref() {
        Some(p) => ModelSource::File(p),
        None => {
            if (startup.model, startup.precision) == (EmbeddedModel::PidnetS, EmbeddedPrecision::Int8) {
                tracing::warn!(
                    "the embedded pidnet_s has no int8 build: running its fp32 model (set precision:=fp32 to say so)"
                );
            }
            ModelSource::Memory { name: &name, bytes }
        }
    };
    let input = (startup.input_height, startup.input_width);
    let m = SmokeModel::open_for(source, startup.onnxruntime_path.as_deref(), &config, input)?;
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
            let defaults = crate::params::NodeConfig::from_args(&Default::default()).expect("the defaults are valid");
            let startup = Startup { model, precision, ..defaults.startup };
            let m = open_model(&startup, SessionUse::Batch).unwrap_or_else(|e| panic!("{model:?} {precision:?}: {e}"));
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
