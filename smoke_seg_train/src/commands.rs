//! The `smoke_seg_train` subcommands. The binary parses flags; these do the work.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use tch::nn::VarStore;
use tch::Device;

use crate::checkpoint::{self, Checkpoint, META_VARIANT};
use crate::net::{Arch, Net};
use crate::onnx::{export_net, write_model, ExportOptions, Precision};
use crate::pidnet::{PidNet, Variant};

/// `init`: a freshly initialised checkpoint (reference initialisation; optionally random
/// BatchNorm statistics, for testing inference paths).
/// `output_bias`: zero the main head's output weights and set its bias, so the model outputs
/// `sigmoid(bias)` everywhere (a known answer for pipeline tests).
pub fn init(
    variant: Variant,
    out: &Path,
    seed: i64,
    random_bn: bool,
    aux_heads: bool,
    output_bias: Option<f64>,
) -> Result<()> {
    tch::manual_seed(seed);
    let vs = VarStore::new(Device::Cpu);
    let net = PidNet::new(&vs.root(), variant, aux_heads);
    if random_bn {
        checkpoint::randomize_batchnorm(&net, &vs, seed);
    }
    if let Some(bias) = output_bias {
        let vars = vs.variables();
        tch::no_grad(|| {
            if let (Some(w), Some(b)) = (vars.get("final_layer.conv2.weight"), vars.get("final_layer.conv2.bias")) {
                let _ = w.shallow_clone().zero_();
                let _ = b.shallow_clone().fill_(bias);
            }
        });
    }
    let mut meta = BTreeMap::new();
    meta.insert(META_VARIANT.to_string(), variant.to_string());
    meta.insert("smoke_seg.training_data".to_string(), "untrained (random initialisation)".to_string());
    meta.insert("smoke_seg.seed".to_string(), seed.to_string());
    checkpoint::save(&vs, &meta, out)?;
    println!("wrote {} (PIDNet-{}, {} parameters)", out.display(), variant, checkpoint::count_parameters(&vs));
    Ok(())
}

/// Builds the network a checkpoint holds (with auxiliary heads if the file has them) and loads it.
pub fn load_network(path: &Path, arch: Option<Arch>, allow_partial: bool) -> Result<(VarStore, Net, Checkpoint)> {
    let ckpt = Checkpoint::read(path)?;
    let arch = match arch {
        Some(a) => a,
        None => ckpt.arch()?,
    };
    let aux = ckpt.tensors.keys().any(|k| k.starts_with("seghead_p."));
    let vs = VarStore::new(Device::Cpu);
    let net = Net::new(&vs.root(), arch, aux);
    let report = ckpt.load_into(&vs, allow_partial)?;
    if !report.is_complete() {
        eprintln!("warning: partial load of {}: {report}", path.display());
    }
    Ok((vs, net, ckpt))
}

/// `export`: the checkpoint's inference graph as ONNX.
pub fn export(
    checkpoint: &Path,
    out: &Path,
    fp16: bool,
    threshold: Option<f32>,
    arch: Option<Arch>,
    allow_partial: bool,
) -> Result<()> {
    let (_vs, net, ckpt) = load_network(checkpoint, arch, allow_partial)?;
    let mut opts =
        ExportOptions { precision: if fp16 { Precision::F16 } else { Precision::F32 }, ..Default::default() };
    for key in ["smoke_seg.training_data", "smoke_seg.trained", "smoke_seg.threshold"] {
        if let Some(v) = ckpt.metadata.get(key) {
            opts.metadata.insert(key.to_string(), v.clone());
        }
    }
    if let Some(t) = threshold {
        if !(0.0..=1.0).contains(&t) {
            bail!("--threshold {t} is outside 0..1");
        }
        opts.threshold = t;
        opts.metadata.insert("smoke_seg.threshold".into(), t.to_string());
    }
    let model = export_net(&net, &opts).context("building the ONNX graph")?;
    write_model(&model, out)?;
    println!("wrote {} ({}, {})", out.display(), net.arch().title(), if fp16 { "fp16 weights" } else { "fp32" });
    Ok(())
}

/// `params`: parameter counts of every variant, with and without the auxiliary heads.
pub fn params() -> Vec<(Variant, i64, i64)> {
    Variant::ALL
        .iter()
        .map(|&v| {
            let count = |aux| {
                let vs = VarStore::new(Device::Cpu);
                let _ = PidNet::new(&vs.root(), v, aux);
                checkpoint::count_parameters(&vs)
            };
            (v, count(false), count(true))
        })
        .collect()
}

/// Parses `HxW` (e.g. `576x1024`) as `(height, width)`, checking multiples of 8.
pub fn parse_size(s: &str) -> Result<(i64, i64)> {
    let (h, w) = s.split_once(['x', 'X']).with_context(|| format!("size {s:?} is not HxW"))?;
    let (h, w): (i64, i64) = (h.trim().parse()?, w.trim().parse()?);
    if h <= 0 || w <= 0 || h % 8 != 0 || w % 8 != 0 {
        bail!("size {s}: height and width must be positive multiples of 8");
    }
    Ok((h, w))
}

/// A directory for bench scratch files.
pub fn scratch_dir() -> PathBuf {
    std::env::temp_dir().join(format!("smoke_seg_bench_{}", std::process::id()))
}
