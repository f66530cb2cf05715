//! An exported smoke model in an ONNX Runtime session.

use std::path::{Path, PathBuf};

use ndarray::{Array4, ArrayView4};
use ort::session::Session;
use ort::value::TensorRef;

use crate::runtime::{init_runtime, ExecutionProvider, RuntimeError, SessionConfig};

pub const INPUT_NAME: &str = "image";
pub const OUTPUT_NAME: &str = "smoke_prob";

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("model file {0} does not exist; pass the path of an exported model (smoke_seg_train export)")]
    Missing(PathBuf),
    #[error("cannot load model {path}: {message}")]
    Load { path: PathBuf, message: String },
    #[error(
        "{path} is not a smoke_seg model export: {message}. Export one with `smoke_seg_train export --checkpoint C --out M.onnx`"
    )]
    NotPidNet { path: PathBuf, message: String },
    #[error("inference failed on {path}: {message}")]
    Run { path: PathBuf, message: String },
    #[error(
        "{path} takes inputs whose height and width are multiples of {multiple} (its smoke_seg.size_multiple), not {height}x{width}: set input_height:={} input_width:={} (the nearest valid sizes; or {} x {})",
        nearest(*height, *multiple), nearest(*width, *multiple), below(*height, *multiple), below(*width, *multiple)
    )]
    InputSize { path: PathBuf, height: usize, width: usize, multiple: usize },
}

/// The multiple of `m` nearest to `v` (ties upwards), at least `m`.
fn nearest(v: usize, m: usize) -> usize {
    (((v + m / 2) / m) * m).max(m)
}

/// The largest multiple of `m` at most `v`, at least `m`.
fn below(v: usize, m: usize) -> usize {
    ((v / m) * m).max(m)
}

/// Metadata key of an int8 model's weight levels: [`INT8_WEIGHTS_FULL`] (-127..127) or
/// [`INT8_WEIGHTS_7BIT`] (-63..63, what x86 CPUs without VNNI need).
pub const META_INT8_WEIGHTS: &str = "smoke_seg.int8_weights";
pub const INT8_WEIGHTS_FULL: &str = "full";
pub const INT8_WEIGHTS_7BIT: &str = "7-bit";

/// What the model file says about itself (its `smoke_seg.*` metadata).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    pub path: PathBuf,
    pub variant: String,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub threshold: f32,
    pub precision: String,
    pub training_data: String,
    pub trained: String,
    /// Input heights and widths must be multiples of this (`smoke_seg.size_multiple`; 8 when
    /// the file does not say: PIDNet's stride).
    pub size_multiple: usize,
    /// An int8 model's weight levels ([`META_INT8_WEIGHTS`]; `None` in older files).
    pub int8_weights: Option<String>,
}

impl ModelInfo {
    /// Refuses an input size the model was not made for, naming the nearest valid sizes.
    pub fn check_input_size(&self, height: usize, width: usize) -> Result<(), ModelError> {
        let m = self.size_multiple.max(1);
        if height.is_multiple_of(m) && width.is_multiple_of(m) {
            return Ok(());
        }
        Err(ModelError::InputSize { path: self.path.clone(), height, width, multiple: m })
    }

    /// The warning for an int8 model with full-range weights where ONNX Runtime's int8 kernels
    /// can saturate on them (`saturating`: the CPU provider on an x86 CPU without VNNI, see
    /// [`crate::runtime::cpu_int8_saturates`]); `None` otherwise.
    pub fn int8_saturation_warning(&self, saturating: bool) -> Option<String> {
        let full = self.precision == "int8" && self.int8_weights.as_deref() == Some(INT8_WEIGHTS_FULL);
        (saturating && full).then(|| {
            format!(
                "{} has full-range int8 weights and this x86 CPU has no VNNI: ONNX Runtime's int8 kernels \
                 can saturate on them here (such a build of the shipped model lost half its mIoU); \
                 quantize with --reduce-range for CPUs like this one, or run the fp32 build",
                self.display_name()
            )
        })
    }

    /// A short name for messages: file name and variant.
    pub fn display_name(&self) -> String {
        let file = self.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        match self.variant.strip_prefix("lite") {
            Some(n) => format!("{file} (EfficientNet-Lite{n}+FPN)"),
            None => format!("{file} (PIDNet-{})", self.variant.to_uppercase()),
        }
    }
}

/// A loaded smoke model.
pub struct SmokeModel {
    session: Session,
    pub info: ModelInfo,
    provider: ExecutionProvider,
}

/// Registers the execution provider; CPU needs nothing.
fn with_provider(
    builder: ort::session::builder::SessionBuilder,
    provider: ExecutionProvider,
) -> Result<ort::session::builder::SessionBuilder, String> {
    match provider {
        ExecutionProvider::Cpu => Ok(builder),
        #[cfg(feature = "cuda")]
        ExecutionProvider::Cuda => builder
            .with_execution_providers([ort::ep::CUDA::default().build().error_on_failure()])
            .map_err(|e| e.to_string()),
        #[cfg(feature = "tensorrt")]
        ExecutionProvider::TensorRt => builder
            .with_execution_providers([ort::ep::TensorRT::default().build().error_on_failure()])
            .map_err(|e| e.to_string()),
        #[allow(unreachable_patterns)]
        other => Err(format!(
            "execution provider {other:?} needs smoke_seg built with the cargo feature of that name (cuda, tensorrt)"
        )),
    }
}

fn parse_triplet(s: &str) -> Option<[f32; 3]> {
    let v: Vec<f32> = s.split(',').map(|x| x.trim().parse().ok()).collect::<Option<_>>()?;
    v.try_into().ok()
}

impl SmokeModel {
    /// Opens `path` (loading ONNX Runtime from `ort_path` or the defaults first) and checks
    /// that it is a smoke_seg export (PIDNet or EfficientNet-Lite + FPN): input `image`, output `smoke_prob`, smoke_seg metadata.
    pub fn load(path: &Path, ort_path: Option<&Path>, config: &SessionConfig) -> Result<Self, ModelError> {
        let runtime = init_runtime(ort_path)?;
        if !path.is_file() {
            return Err(ModelError::Missing(path.into()));
        }
        Self::open(path, runtime, config, |b| b.commit_from_file(path))
    }

    /// Opens a model held in memory (the one embedded in the node); `name` stands for its path
    /// in messages and in [`ModelInfo::path`].
    pub fn load_bytes(
        name: &Path,
        bytes: &[u8],
        ort_path: Option<&Path>,
        config: &SessionConfig,
    ) -> Result<Self, ModelError> {
        let runtime = init_runtime(ort_path)?;
        Self::open(name, runtime, config, |b| b.commit_from_memory(bytes))
    }

    fn open(
        path: &Path,
        runtime: &crate::runtime::Runtime,
        config: &SessionConfig,
        commit: impl FnOnce(&mut ort::session::builder::SessionBuilder) -> ort::Result<Session>,
    ) -> Result<Self, ModelError> {
        let load = |message: String| ModelError::Load { path: path.into(), message };
        let not_pidnet = |message: String| ModelError::NotPidNet { path: path.into(), message };
        let mut builder = Session::builder(&runtime.env).map_err(|e| load(e.to_string()))?;
        if config.threads > 0 {
            builder = builder.with_intra_threads(config.threads).map_err(|e| load(e.to_string()))?;
        }
        if !config.spinning {
            builder = builder.with_intra_op_spinning(false).map_err(|e| load(e.to_string()))?;
        }
        builder = with_provider(builder, config.provider).map_err(&load)?;
        let session = commit(&mut builder).map_err(|e| load(e.to_string()))?;
        let inputs: Vec<String> = session.inputs().iter().map(|o| o.name().to_string()).collect();
        let outputs: Vec<String> = session.outputs().iter().map(|o| o.name().to_string()).collect();
        if inputs != [INPUT_NAME] || outputs != [OUTPUT_NAME] {
            return Err(not_pidnet(format!(
                "expected input [{INPUT_NAME}] and output [{OUTPUT_NAME}], found inputs {inputs:?} and outputs {outputs:?}"
            )));
        }
        let meta = session.metadata().map_err(|e| load(e.to_string()))?;
        let get = |k: &str| meta.custom(&format!("smoke_seg.{k}"));
        let variant = get("variant").ok_or_else(|| not_pidnet("no smoke_seg.variant metadata".into()))?;
        let mean =
            get("mean").as_deref().and_then(parse_triplet).ok_or_else(|| not_pidnet("bad smoke_seg.mean".into()))?;
        let std =
            get("std").as_deref().and_then(parse_triplet).ok_or_else(|| not_pidnet("bad smoke_seg.std".into()))?;
        let threshold = get("threshold").and_then(|t| t.parse().ok()).unwrap_or(0.5);
        let info = ModelInfo {
            path: path.into(),
            variant,
            mean,
            std,
            threshold,
            precision: get("precision").unwrap_or_else(|| "fp32".into()),
            training_data: get("training_data").unwrap_or_default(),
            trained: get("trained").unwrap_or_default(),
            size_multiple: get("size_multiple").and_then(|m| m.parse().ok()).filter(|&m| m > 0).unwrap_or(8),
            int8_weights: meta.custom(META_INT8_WEIGHTS),
        };
        drop(meta);
        Ok(SmokeModel { session, info, provider: config.provider })
    }

    /// [`ModelInfo::int8_saturation_warning`] for where this session runs.
    pub fn int8_warning(&self) -> Option<String> {
        self.info
            .int8_saturation_warning(self.provider == ExecutionProvider::Cpu && crate::runtime::cpu_int8_saturates())
    }

    /// Runs the model on a normalised NCHW batch and returns `smoke_prob` (N x 1 x H x W).
    pub fn run(&mut self, image: ArrayView4<'_, f32>) -> Result<Array4<f32>, ModelError> {
        let run = |message: String| ModelError::Run { path: self.info.path.clone(), message };
        let input = TensorRef::from_array_view(image).map_err(|e| run(e.to_string()))?;
        let outputs = self.session.run(ort::inputs![INPUT_NAME => input]).map_err(|e| run(e.to_string()))?;
        let prob = outputs[OUTPUT_NAME].try_extract_array::<f32>().map_err(|e| run(e.to_string()))?;
        prob.to_owned().into_dimensionality().map_err(|e| run(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_input_size_off_the_models_multiple_is_refused_with_the_nearest_valid_ones() {
        let info = super::ModelInfo {
            path: "m.onnx".into(),
            variant: "lite0".into(),
            mean: [0.0; 3],
            std: [1.0; 3],
            threshold: 0.5,
            precision: "fp32".into(),
            training_data: String::new(),
            trained: String::new(),
            size_multiple: 32,
            int8_weights: None,
        };
        assert!(info.check_input_size(576, 1024).is_ok());
        let e = info.check_input_size(584, 1024).expect_err("584 is not a multiple of 32").to_string();
        assert!(
            e.contains("multiples of 32") && e.contains("input_height:=576") && e.contains("input_width:=1024"),
            "{e}"
        );
        let e = info.check_input_size(600, 1000).expect_err("neither").to_string();
        assert!(e.contains("input_height:=608") && e.contains("input_width:=992") && e.contains("576 x 992"), "{e}");
    }

    #[test]
    fn only_a_full_range_int8_model_on_saturating_kernels_is_warned_about() {
        let info = |precision: &str, weights: Option<&str>| super::ModelInfo {
            path: "m.onnx".into(),
            variant: "lite0".into(),
            mean: [0.0; 3],
            std: [1.0; 3],
            threshold: 0.5,
            precision: precision.into(),
            training_data: String::new(),
            trained: String::new(),
            size_multiple: 32,
            int8_weights: weights.map(str::to_string),
        };
        let full = info("int8", Some(super::INT8_WEIGHTS_FULL));
        let w = full.int8_saturation_warning(true).expect("full-range int8 on saturating kernels");
        assert!(w.contains("m.onnx") && w.contains("--reduce-range"), "{w}");
        assert_eq!(full.int8_saturation_warning(false), None, "VNNI: no saturation");
        assert_eq!(info("int8", Some(super::INT8_WEIGHTS_7BIT)).int8_saturation_warning(true), None);
        assert_eq!(info("int8", None).int8_saturation_warning(true), None, "unknown levels: no claim");
        assert_eq!(info("fp32", None).int8_saturation_warning(true), None);
    }
}
