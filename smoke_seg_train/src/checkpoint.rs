//! Checkpoints as safetensors files: every variable of the var store under its reference name,
//! plus string metadata (variant, training data, date, ...). Loading reports missing,
//! unexpected and shape-mismatched tensors by name and refuses a partial load unless asked.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::{Dtype, SafeTensors};
use tch::nn::VarStore;
use tch::{Kind, Tensor};

use crate::net::Arch;
use crate::pidnet::{PidNet, PidNetOutput, Variant};

/// Metadata key holding the architecture (`s`, `m`, `l`: PIDNet; `lite0`..`lite2`: EfficientNet-Lite + FPN).
pub const META_VARIANT: &str = smoke_seg_infer::contract::key::VARIANT;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read checkpoint {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path} is not a valid safetensors file ({message}); re-export or re-download it")]
    Format { path: PathBuf, message: String },
    #[error("tensor {name} in {path} has unsupported dtype {dtype:?}")]
    Dtype { path: PathBuf, name: String, dtype: Dtype },
    #[error("cannot write checkpoint {path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("libtorch: {0}")]
    Tch(#[from] tch::TchError),
    #[error(
        "{path} does not match the model: {report}\nPass --allow-partial to load only the matching tensors \
         (for example a backbone-only checkpoint)."
    )]
    Mismatch { path: PathBuf, report: LoadReport },
    #[error(
        "cannot tell the PIDNet variant of {path}: no {META_VARIANT} metadata and no conv1.0.weight; pass --variant"
    )]
    UnknownVariant { path: PathBuf },
}

/// What a load found, by tensor name.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct LoadReport {
    pub loaded: usize,
    /// In the model, not in the file.
    pub missing: Vec<String>,
    /// In the file, not in the model.
    pub unexpected: Vec<String>,
    /// In both, with different shapes: (name, model shape, file shape).
    pub mismatched: Vec<(String, Vec<i64>, Vec<i64>)>,
}

impl LoadReport {
    pub fn is_complete(&self) -> bool {
        self.missing.is_empty() && self.unexpected.is_empty() && self.mismatched.is_empty()
    }
}

impl std::fmt::Display for LoadReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} loaded", self.loaded)?;
        let list = |v: &[String]| -> String {
            let shown: Vec<&str> = v.iter().take(8).map(String::as_str).collect();
            let more = if v.len() > 8 { format!(", ... ({} more)", v.len() - 8) } else { String::new() };
            format!("{}{more}", shown.join(", "))
        };
        if !self.missing.is_empty() {
            write!(f, "; {} missing: {}", self.missing.len(), list(&self.missing))?;
        }
        if !self.unexpected.is_empty() {
            write!(f, "; {} unexpected: {}", self.unexpected.len(), list(&self.unexpected))?;
        }
        for (name, want, got) in self.mismatched.iter().take(8) {
            write!(f, "; {name}: model {want:?}, file {got:?}")?;
        }
        Ok(())
    }
}

/// A checkpoint read into memory: tensors by name and metadata.
pub struct Checkpoint {
    pub path: PathBuf,
    pub tensors: BTreeMap<String, Tensor>,
    pub metadata: BTreeMap<String, String>,
}

fn kind_of(dtype: Dtype) -> Option<Kind> {
    Some(match dtype {
        Dtype::F32 => Kind::Float,
        Dtype::F64 => Kind::Double,
        Dtype::F16 => Kind::Half,
        Dtype::BF16 => Kind::BFloat16,
        Dtype::I64 => Kind::Int64,
        Dtype::I32 => Kind::Int,
        Dtype::U8 => Kind::Uint8,
        _ => return None,
    })
}

fn dtype_of(kind: Kind) -> Option<Dtype> {
    Some(match kind {
        Kind::Float => Dtype::F32,
        Kind::Double => Dtype::F64,
        Kind::Half => Dtype::F16,
        Kind::BFloat16 => Dtype::BF16,
        Kind::Int64 => Dtype::I64,
        Kind::Int => Dtype::I32,
        Kind::Uint8 => Dtype::U8,
        _ => return None,
    })
}

impl Checkpoint {
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Read { path: path.into(), source })?;
        let format =
            |e: safetensors::SafeTensorError| CheckpointError::Format { path: path.into(), message: e.to_string() };
        let (_, meta) = SafeTensors::read_metadata(&bytes).map_err(format)?;
        let st = SafeTensors::deserialize(&bytes).map_err(format)?;
        let mut tensors = BTreeMap::new();
        for (name, view) in st.tensors() {
            let kind = kind_of(view.dtype()).ok_or_else(|| CheckpointError::Dtype {
                path: path.into(),
                name: name.clone(),
                dtype: view.dtype(),
            })?;
            let shape: Vec<i64> = view.shape().iter().map(|&d| d as i64).collect();
            tensors.insert(name, Tensor::f_from_data_size(view.data(), &shape, kind)?);
        }
        let metadata = meta.metadata().clone().unwrap_or_default().into_iter().collect();
        Ok(Checkpoint { path: path.into(), tensors, metadata })
    }

    /// The variant recorded in the metadata, else inferred from the tensors (for converted
    /// reference checkpoints): L has DAPPM's `spp.process1`, S has 32 stem channels, M 64.
    pub fn variant(&self) -> Result<Variant, CheckpointError> {
        if let Some(v) = self.metadata.get(META_VARIANT).and_then(|v| v.parse().ok()) {
            return Ok(v);
        }
        if self.tensors.keys().any(|k| k.starts_with("spp.process1.")) {
            return Ok(Variant::L);
        }
        // A foreign file's `conv1.0.weight` may have any shape: only a 4-D one names a width.
        match self.tensors.get("conv1.0.weight").map(|t| t.size()).filter(|s| s.len() == 4).map(|s| s[0]) {
            Some(32) => Ok(Variant::S),
            Some(64) => Ok(Variant::M),
            _ => Err(CheckpointError::UnknownVariant { path: self.path.clone() }),
        }
    }

    /// The architecture recorded in the metadata, else a PIDNet variant inferred from the tensors.
    pub fn arch(&self) -> Result<Arch, CheckpointError> {
        if let Some(a) = self.metadata.get(META_VARIANT).and_then(|v| v.parse().ok()) {
            return Ok(a);
        }
        self.variant().map(Arch::Pid)
    }

    /// Copies the tensors into `vs` by name. Refuses (and changes nothing) when anything is
    /// missing, unexpected or mis-shaped, unless `allow_partial`, which loads what matches.
    pub fn load_into(&self, vs: &VarStore, allow_partial: bool) -> Result<LoadReport, CheckpointError> {
        self.load_vars(&vs.variables(), allow_partial)
    }

    /// [`Self::load_into`] for a chosen set of variables (by name).
    fn load_vars(&self, vars: &HashMap<String, Tensor>, allow_partial: bool) -> Result<LoadReport, CheckpointError> {
        let mut report = LoadReport::default();
        for (name, var) in vars {
            match self.tensors.get(name) {
                None => report.missing.push(name.clone()),
                Some(t) if t.size() != var.size() => report.mismatched.push((name.clone(), var.size(), t.size())),
                Some(_) => report.loaded += 1,
            }
        }
        report.unexpected = self.tensors.keys().filter(|k| !vars.contains_key(*k)).cloned().collect();
        report.missing.sort();
        report.mismatched.sort();
        if !report.is_complete() && !allow_partial {
            return Err(CheckpointError::Mismatch { path: self.path.clone(), report });
        }
        tch::no_grad(|| -> Result<(), CheckpointError> {
            for (name, var) in vars {
                if let Some(t) = self.tensors.get(name).filter(|t| t.size() == var.size()) {
                    var.shallow_clone().f_copy_(&t.f_to_kind(var.kind())?.f_to_device(var.device())?)?;
                }
            }
            Ok(())
        })?;
        Ok(report)
    }
}

/// Loads pretrained weights stored under their reference names into the variables of `vs` below
/// `prefix` (`encoder.` + `_conv_stem.weight`, ...). Every such variable must be in the file with
/// its shape (a 1-element `num_batches_tracked` of older files counts as a scalar); tensors of the
/// file starting with one of `unused` (a classifier's head) are skipped; any other is refused, by
/// name, and nothing is loaded.
pub fn load_prefixed(vs: &VarStore, path: &Path, prefix: &str, unused: &[&str]) -> Result<LoadReport, CheckpointError> {
    let ck = Checkpoint::read(path)?;
    let vars: HashMap<String, Tensor> = vs.variables().into_iter().filter(|(k, _)| k.starts_with(prefix)).collect();
    // The file's tensors under the model's names, the classifier's left out, 1-element tensors
    // in the shape of the scalar they stand for; then the ordinary load, which refuses any mismatch.
    let tensors = ck
        .tensors
        .iter()
        .filter(|(k, _)| !unused.iter().any(|u| k.starts_with(u)))
        .map(|(k, t)| {
            let name = format!("{prefix}{k}");
            let t = match vars.get(&name) {
                Some(v) if t.numel() == 1 && v.numel() == 1 => t.reshape(v.size()),
                _ => t.shallow_clone(),
            };
            (name, t)
        })
        .collect();
    Checkpoint { path: ck.path, tensors, metadata: ck.metadata }.load_vars(&vars, false)
}

/// Writes every variable of `vs` and `metadata` to `path`, atomically (a temporary file renamed
/// into place), so a crash never leaves a truncated checkpoint.
pub fn save(vs: &VarStore, metadata: &BTreeMap<String, String>, path: &Path) -> Result<(), CheckpointError> {
    save_tensors(vs.variables().into_iter(), metadata, path)
}

/// Writes named tensors and `metadata` to `path`, atomically (training state: the model's
/// variables plus the optimiser's).
pub fn save_tensors(
    tensors: impl Iterator<Item = (String, Tensor)>,
    metadata: &BTreeMap<String, String>,
    path: &Path,
) -> Result<(), CheckpointError> {
    let write_err = |message: String| CheckpointError::Write { path: path.into(), message };
    let mut named: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, t) in tensors {
        let t = t.detach().to_device(tch::Device::Cpu).contiguous();
        let dtype =
            dtype_of(t.kind()).ok_or_else(|| write_err(format!("{name} has unsupported kind {:?}", t.kind())))?;
        let numel = t.numel();
        let mut data = vec![0u8; numel * t.kind().elt_size_in_bytes()];
        t.f_copy_data_u8(&mut data, numel)?;
        let shape = t.size().iter().map(|&d| d as usize).collect();
        named.push((name, dtype, shape, data));
    }
    let views = named
        .iter()
        .map(|(name, dtype, shape, data)| {
            safetensors::tensor::TensorView::new(*dtype, shape.clone(), data).map(|v| (name.clone(), v))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| write_err(e.to_string()))?;
    let meta: HashMap<String, String> = metadata.clone().into_iter().collect();
    smoke_seg_infer::files::write_atomic(path, |tmp| {
        safetensors::serialize_to_file(views, Some(meta), tmp).map_err(std::io::Error::other)
    })
    .map_err(|e| write_err(e.to_string()))
}

/// Gives every BatchNorm random affine parameters (weight in [0.5, 1.5], bias ~ N(0, 0.1)) and
/// random running statistics that still keep activations at unit scale: the statistics are
/// measured on random inputs (train-mode passes of `net`), then perturbed (variance scaled by
/// [0.8, 1.25], mean shifted by N(0, 0.1) standard deviations). Tests of inference paths
/// (BatchNorm folding, export parity) then see non-trivial statistics and logits of order one,
/// as a trained network has (untouched Kaiming-initialised PIDNets have logits near 1e4); and
/// each head's output convolution is scaled so its logits have unit standard deviation.
pub fn randomize_batchnorm(net: &PidNet, vs: &VarStore, seed: i64) {
    randomize_batchnorm_with(|x, train| net.forward(x, train), vs, seed)
}

/// [`randomize_batchnorm`] for any network, given its forward pass (input, train mode).
pub fn randomize_batchnorm_with(forward: impl Fn(&Tensor, bool) -> PidNetOutput, vs: &VarStore, seed: i64) {
    tch::manual_seed(seed);
    let vars = vs.variables();
    // By name: the map's own order differs from process to process, and so would the draws.
    let names: std::collections::BTreeSet<&String> = vars.keys().collect();
    let bn_member = |name: &str| -> Option<(String, String)> {
        let (prefix, leaf) = name.rsplit_once('.')?;
        vars.contains_key(&format!("{prefix}.running_var")).then(|| (prefix.to_string(), leaf.to_string()))
    };
    tch::no_grad(|| {
        for name in &names {
            let mut v = vars[*name].shallow_clone();
            match bn_member(name).as_ref().map(|(_, leaf)| leaf.as_str()) {
                Some("weight") => {
                    let _ = v.uniform_(0.5, 1.5);
                }
                Some("bias") => {
                    let _ = v.normal_(0.0, 0.1);
                }
                _ => {}
            }
        }
        for _ in 0..CALIBRATION_PASSES {
            let x = Tensor::randn([2, 3, 128, 160], (Kind::Float, vs.device()));
            drop(forward(&x, true));
        }
        for name in &names {
            let var = &vars[*name];
            if let Some((prefix, leaf)) = bn_member(name) {
                if leaf == "running_var" {
                    let factor = Tensor::empty(var.size(), (Kind::Float, vs.device())).uniform_(0.8, 1.25);
                    let _ = var.shallow_clone().g_mul_(&factor);
                } else if leaf == "running_mean" {
                    let std = vars[&format!("{prefix}.running_var")].sqrt();
                    let shift = Tensor::randn(var.size(), (Kind::Float, vs.device())) * 0.1 * std;
                    let _ = var.shallow_clone().g_add_(&shift);
                }
            }
        }
        // Unit-scale logits, as a trained model has: Kaiming fan_out on a one-output 1x1
        // convolution gives weights of std 1.4 and logits of std ~15, where float32 rounding
        // alone (in tch as in ONNX Runtime) moves probabilities by 1e-4.
        let x = Tensor::randn([1, 3, 128, 160], (Kind::Float, vs.device()));
        let out = forward(&x, false);
        let heads = [
            ("final_layer.conv2", Some(out.logit.shallow_clone())),
            ("decoder.head", Some(out.logit)),
            ("seghead_p.conv2", out.p_logit),
            ("seghead_d.conv2", out.boundary_logit),
        ];
        for (head, logit) in heads {
            let Some(logit) = logit else { continue };
            let std = logit.std(true).double_value(&[]).max(1e-6);
            for leaf in ["weight", "bias"] {
                if let Some(v) = vars.get(&format!("{head}.{leaf}")) {
                    let _ = v.shallow_clone().g_div_scalar_(std);
                }
            }
        }
    });
}

/// Train-mode passes that measure the running statistics (momentum 0.1: 0.9^30 < 5% of the
/// starting values remain).
const CALIBRATION_PASSES: usize = 30;

/// Number of trainable parameters (running statistics and counters excluded).
pub fn count_parameters(vs: &VarStore) -> i64 {
    vs.trainable_variables().iter().map(Tensor::numel).map(|n| n as i64).sum()
}
