//! An exported smoke model in an ONNX Runtime session.

use std::path::{Path, PathBuf};

use ndarray::{Array4, ArrayView4};
use ort::session::Session;
use ort::value::TensorRef;

use crate::runtime::{init_runtime, ExecutionProvider, RuntimeError, SessionConfig};

use crate::contract::MetaError;
pub use crate::contract::ModelMeta;
pub use crate::contract::{INPUT_NAME, INT8_WEIGHTS_7BIT, INT8_WEIGHTS_FULL, OUTPUT_NAME};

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
    NotSmokeModel { path: PathBuf, message: String },
    #[error(
        "{path}: {source}; export the model again with `smoke_seg_train export` (or set the key with the onnx package)"
    )]
    Metadata { path: PathBuf, source: MetaError },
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

/// A model file and what it says about itself (its `smoke_seg.*` metadata).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    pub path: PathBuf,
    pub meta: ModelMeta,
}

impl ModelInfo {
    /// Refuses an input size the model was not made for, naming the nearest valid sizes.
    pub fn check_input_size(&self, height: usize, width: usize) -> Result<(), ModelError> {
        let m = self.meta.size_multiple.max(1);
        if height.is_multiple_of(m) && width.is_multiple_of(m) {
            return Ok(());
        }
        Err(ModelError::InputSize { path: self.path.clone(), height, width, multiple: m })
    }

    /// The warning for an int8 model with full-range weights where ONNX Runtime's int8 kernels
    /// can saturate on them (`saturating`: the CPU provider on an x86 CPU without VNNI, see
    /// [`crate::runtime::cpu_int8_saturates`]); `None` otherwise.
    pub fn int8_saturation_warning(&self, saturating: bool) -> Option<String> {
        let full = self.meta.precision == "int8" && self.meta.int8_weights.as_deref() == Some(INT8_WEIGHTS_FULL);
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
        match self.meta.variant.strip_prefix("lite") {
            Some(n) => format!("{file} (EfficientNet-Lite{n}+FPN)"),
            None => format!("{file} (PIDNet-{})", self.meta.variant.to_uppercase()),
        }
    }
}

/// Where a model's bytes are: a file, or memory (the models embedded in the node; `name` stands
/// for the path in messages).
#[derive(Clone, Copy, Debug)]
pub enum ModelSource<'a> {
    File(&'a Path),
    Memory { name: &'a Path, bytes: &'a [u8] },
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

impl SmokeModel {
    /// Opens a model for inputs of `input` (height, width), the one way every program opens
    /// one: loads ONNX Runtime (from `ort_path` or the defaults), checks the contract and
    /// refuses an input size off the model's `smoke_seg.size_multiple`.
    pub fn open_for(
        source: ModelSource<'_>,
        ort_path: Option<&Path>,
        config: &SessionConfig,
        input: (usize, usize),
    ) -> Result<Self, ModelError> {
        let model = match source {
            ModelSource::File(path) => Self::load(path, ort_path, config)?,
            ModelSource::Memory { name, bytes } => Self::load_bytes(name, bytes, ort_path, config)?,
        };
        model.info.check_input_size(input.0, input.1)?;
        Ok(model)
    }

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
        let not_smoke = |message: String| ModelError::NotSmokeModel { path: path.into(), message };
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
            return Err(not_smoke(format!(
                "expected input [{INPUT_NAME}] and output [{OUTPUT_NAME}], found inputs {inputs:?} and outputs {outputs:?}"
            )));
        }
        let meta = session.metadata().map_err(|e| load(e.to_string()))?;
        let parsed = ModelMeta::parse(|k| meta.custom(k))
            .map_err(|source| ModelError::Metadata { path: path.into(), source })?;
        let info = ModelInfo { path: path.into(), meta: parsed };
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
    fn model_info(precision: &str, weights: Option<&str>) -> super::ModelInfo {
        super::ModelInfo {
            path: "m.onnx".into(),
            meta: super::ModelMeta {
                variant: "lite0".into(),
                mean: [0.0; 3],
                std: [1.0; 3],
                threshold: 0.5,
                precision: precision.into(),
                training_data: String::new(),
                trained: String::new(),
                size_multiple: 32,
                int8_weights: weights.map(str::to_string),
            },
        }
    }

    #[test]
    fn an_input_size_off_the_models_multiple_is_refused_with_the_nearest_valid_ones() {
        let info = model_info("fp32", None);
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
        let info = model_info;
        let full = info("int8", Some(super::INT8_WEIGHTS_FULL));
        let w = full.int8_saturation_warning(true).expect("full-range int8 on saturating kernels");
        assert!(w.contains("m.onnx") && w.contains("--reduce-range"), "{w}");
        assert_eq!(full.int8_saturation_warning(false), None, "VNNI: no saturation");
        assert_eq!(info("int8", Some(super::INT8_WEIGHTS_7BIT)).int8_saturation_warning(true), None);
        assert_eq!(info("int8", None).int8_saturation_warning(true), None, "unknown levels: no claim");
        assert_eq!(info("fp32", None).int8_saturation_warning(true), None);
    }
}
