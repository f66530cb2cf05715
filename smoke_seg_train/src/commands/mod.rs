//! The `smoke_seg_train` subcommands' work, so that the binary only parses flags and the tests
//! get the same checks: `init`, `export`, `params`, `hours-curve` here; `teach` and
//! `teacher-report` in `teach.rs`, `eval` in `eval.rs`, `bench-train` and `bench` in
//! `bench.rs` (each with its flags, as `clap::Args`).

mod bench;
mod eval;
mod teach;

pub use self::bench::{bench, bench_train, BenchArgs, BenchTrainArgs};
pub use self::eval::{eval, EvalArgs};
pub use self::teach::{teach, teacher_report, TeachArgs, TeacherReportArgs};

use smoke_seg_infer::contract::key;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use tch::nn::VarStore;
use tch::Device;

use crate::checkpoint::{self, Checkpoint, META_VARIANT};
use crate::net::{Arch, Net};
use crate::onnx::{calibrate, export_net, quantize, write_model, ExportOptions, Precision};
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
    meta.insert(key::TRAINING_DATA.to_string(), "untrained (random initialisation)".to_string());
    meta.insert(key::SEED.to_string(), seed.to_string());
    checkpoint::save(&vs, &meta, out)?;
    println!("wrote {} (PIDNet-{}, {} parameters)", out.display(), variant, checkpoint::count_parameters(&vs));
    Ok(())
}

/// Builds the network a checkpoint holds (with auxiliary heads if the file has them) and loads it.
/// A run's `state.safetensors` loads as its network: the training scaffolding it also holds
/// (optimiser moments, mimic adapters) is set aside, not reported as unexpected.
pub fn load_network(path: &Path, arch: Option<Arch>, allow_partial: bool) -> Result<(VarStore, Net, Checkpoint)> {
    let mut ckpt = Checkpoint::read(path)?;
    if ckpt.metadata.contains_key(crate::train::META_RUN_CONFIG) {
        ckpt.tensors.retain(|name, _| !crate::train::is_scaffolding(name));
    }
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

/// What `export` writes: fp32, fp16 weights, or a static int8 (QDQ) model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportPrecision {
    Fp32,
    Fp16,
    Int8,
}

/// Where an int8 export's activation ranges come from: `images` images of `dirs` (evenly spaced
/// over the sorted files of all of them), pre-processed as the node does at `size` (H, W); each
/// ranges drawn by `rule`.
#[derive(Clone, Debug)]
pub struct Calibration {
    pub dirs: Vec<PathBuf>,
    pub images: usize,
    pub size: (i64, i64),
    pub ort_path: Option<PathBuf>,
    pub rule: calibrate::RangeRule,
    /// Full int8 weights, or 7-bit ones for x86 CPUs without AVX-512 VNNI.
    pub levels: quantize::WeightLevels,
    /// The last convolutions (in graph order) that stay fp32 ([`quantize::plan`]).
    pub fp32_tail: usize,
}

impl Calibration {
    /// The folders, for messages and the model's metadata.
    fn dirs_text(&self) -> String {
        self.dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
    }
}

/// `quantize`: an fp32 export (`smoke_seg_train export`) to int8, calibrated as `cal` says; its
/// metadata (variant, threshold, ...) carries over.
pub fn quantize_file(model: &Path, out: &Path, cal: &Calibration) -> Result<()> {
    use onnx_protobuf::Message;
    let bytes = std::fs::read(model).with_context(|| format!("reading {}", model.display()))?;
    let fp32 = onnx_protobuf::ModelProto::parse_from_bytes(&bytes)
        .with_context(|| format!("{} is not an ONNX model", model.display()))?;
    let precision = fp32.metadata_props.iter().find(|p| p.key == key::PRECISION).map(|p| p.value.as_str());
    if precision.is_some_and(|p| p != "fp32") {
        bail!(
            "{} is a {} model: quantize an fp32 export (`smoke_seg_train export --precision fp32`)",
            model.display(),
            precision.unwrap_or_default()
        );
    }
    let (int8, summary) = quantize_int8(&fp32, cal)?;
    write_model(&int8, out)?;
    println!("wrote {} ({summary})", out.display());
    Ok(())
}

/// `export`: the checkpoint's inference graph as ONNX.
pub fn export(
    checkpoint: &Path,
    out: &Path,
    precision: ExportPrecision,
    calibration: Option<&Calibration>,
    threshold: Option<f32>,
    arch: Option<Arch>,
    allow_partial: bool,
) -> Result<()> {
    let (_vs, net, ckpt) = load_network(checkpoint, arch, allow_partial)?;
    let graph_precision = if precision == ExportPrecision::Fp16 { Precision::F16 } else { Precision::F32 };
    let mut opts = ExportOptions { precision: graph_precision, ..Default::default() };
    opts.carry_from(&ckpt.metadata);
    if let Some(t) = threshold {
        if !(0.0..=1.0).contains(&t) {
            bail!("--threshold {t} is outside 0..1");
        }
        opts.threshold = t;
        opts.metadata.insert(key::THRESHOLD.into(), t.to_string());
    }
    let mut model = export_net(&net, &opts).context("building the ONNX graph")?;
    let what = match (precision, calibration) {
        (ExportPrecision::Int8, Some(cal)) => {
            let (quantized, summary) = quantize_int8(&model, cal)?;
            model = quantized;
            summary
        }
        (ExportPrecision::Int8, None) => bail!("--precision int8 needs --calibration DIR (images to calibrate on)"),
        (ExportPrecision::Fp16, _) => "fp16 weights".into(),
        (ExportPrecision::Fp32, _) => "fp32".into(),
    };
    write_model(&model, out)?;
    println!("wrote {} ({}, {what})", out.display(), net.arch().title());
    Ok(())
}

/// The int8 model of an fp32 export, and a one-line summary of what was quantized.
pub fn quantize_int8(
    model: &onnx_protobuf::ModelProto,
    cal: &Calibration,
) -> Result<(onnx_protobuf::ModelProto, String)> {
    let plan = quantize::plan(model, cal.fp32_tail)?;
    let images = calibration_images(cal)?;
    let ranges = calibrate::calibrate(model, &plan.activations, &images, cal.ort_path.as_deref(), 2, cal.rule)
        .with_context(|| format!("calibrating on {}", cal.dirs_text()))?;
    let mut q = quantize::quantize(model, &plan, &ranges, cal.levels)?;
    if cal.levels == quantize::WeightLevels::Full && smoke_seg_infer::runtime::cpu_int8_saturates() {
        eprintln!(
            "note: full-range int8 weights, and this x86 CPU has no VNNI: ONNX Runtime's int8 kernels saturate \
             on them here (so would any measurement of this build on this machine); --reduce-range makes a \
             build for such CPUs"
        );
    }
    let (h, w) = cal.size;
    let rule = cal.rule.describe();
    let weights = match cal.levels {
        quantize::WeightLevels::Full => "int8",
        quantize::WeightLevels::Reduced => "7-bit (reduced-range) int8",
    };
    let note = format!(
        "static QDQ: per-channel symmetric {weights} weights, uint8 activations ({rule} over {} images of {} at {h}x{w}); fp32: {} convolution(s) (single-channel ones and the last {}) and the non-convolution operators",
        images.len(),
        cal.dirs_text(),
        plan.kept_fp32.len(),
        cal.fp32_tail
    );
    quantize::set_metadata(&mut q, key::CALIBRATION, &note);
    let summary = format!(
        "int8: {} convolutions, {} activations calibrated on {} images, {} kept fp32",
        plan.convs.len(),
        plan.activations.len(),
        images.len(),
        plan.kept_fp32.len()
    );
    Ok((q, summary))
}

/// `cal.images` images of `cal.dir`, evenly spaced over its sorted files, as model inputs.
fn calibration_images(cal: &Calibration) -> Result<Vec<ndarray::Array4<f32>>> {
    let mut files = Vec::new();
    for d in &cal.dirs {
        files.extend(crate::eval::images_in(d)?);
    }
    files.sort();
    if files.is_empty() || cal.images == 0 {
        bail!(
            "{}: no JPEG or PNG images to calibrate on (give --calibration a folder of camera frames and --calibration-images >= 1)",
            cal.dirs_text()
        );
    }
    let n = cal.images.min(files.len());
    let (h, w) = (cal.size.0 as usize, cal.size.1 as usize);
    (0..n)
        .map(|i| {
            let path = &files[i * files.len() / n];
            let px = crate::eval::read_pixels(path, Some((w, h)))?;
            Ok(smoke_seg_infer::preprocess::preprocess(&px, h, w, crate::onnx::MEAN, crate::onnx::STD))
        })
        .collect()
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

/// One column of a training run's CSV file (`metrics.csv`, `timing.csv`) by header name, an
/// empty cell as `None` (a row written before the column existed).
fn csv_column(path: &Path, column: &str) -> Result<Vec<Option<f64>>> {
    let mut r = csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let headers = r.headers().with_context(|| format!("reading {}", path.display()))?.clone();
    let i = headers
        .iter()
        .position(|h| h == column)
        .with_context(|| format!("{} has no column {column:?} (is it a training run's file?)", path.display()))?;
    r.records()
        .map(|rec| {
            let rec = rec.with_context(|| format!("reading {}", path.display()))?;
            let cell = rec.get(i).unwrap_or_default();
            if cell.is_empty() {
                return Ok(None);
            }
            cell.parse::<f64>().map(Some).with_context(|| format!("{}: {column}", path.display()))
        })
        .collect()
}

/// A named line of points `(hours, mIoU)`.
pub type HoursLine = (String, Vec<(f64, f64)>);

/// `hours-curve`: the validation mIoU (a column of metrics.csv: the run's own, else `column`) of
/// each run against its cumulative training hours (timing.csv), one line per run, as a PNG
/// (epochs with an empty cell are no point), and a flat line across the runs' hours for each of
/// `levels` (a figure to beat, a goal); returns the lines, the levels' last.
pub fn hours_curve(
    runs: &[(String, PathBuf, Option<String>)],
    column: &str,
    levels: &[(String, f64)],
    out: &Path,
) -> Result<Vec<HoursLine>> {
    let mut lines = Vec::new();
    for (label, dir, own) in runs {
        let miou = csv_column(&dir.join("metrics.csv"), own.as_deref().unwrap_or(column))?;
        // Every epoch has its seconds: an empty cell there is a damaged file, not a missing point.
        let timing = dir.join("timing.csv");
        let seconds = csv_column(&timing, "seconds")?
            .into_iter()
            .map(|s| s.with_context(|| format!("{}: an epoch without seconds", timing.display())))
            .collect::<Result<Vec<f64>>>()?;
        let hours = seconds.iter().scan(0.0, |t, s| {
            *t += s / 3600.0;
            Some(*t)
        });
        let points = hours.zip(miou).filter_map(|(h, m)| Some((h, m?))).collect::<Vec<_>>();
        lines.push((label.clone(), points));
    }
    let hours = lines.iter().flat_map(|(_, p)| p.iter().map(|&(h, _)| h));
    let (first, last) = hours.fold((f64::INFINITY, 0.0f64), |(a, b), h| (a.min(h), b.max(h)));
    let first = if first.is_finite() { first } else { 0.0 };
    lines.extend(levels.iter().map(|(label, v)| (label.clone(), vec![(first, *v), (last.max(first), *v)])));
    let series: Vec<crate::pictures::Series<'_>> =
        lines.iter().map(|(name, points)| crate::pictures::Series { name, points: points.clone() }).collect();
    // The title names the column the lines show: one for all, else "validation mIoU".
    let mut columns: Vec<&str> = runs.iter().map(|(_, _, own)| own.as_deref().unwrap_or(column)).collect();
    columns.dedup();
    let shown = if columns.len() == 1 { columns[0] } else { "validation mIoU" };
    let chart = crate::pictures::line_chart(&format!("{shown} against training hours"), "hours", &series, 900, 500);
    crate::pictures::save_png(&chart, out)?;
    Ok(lines)
}

#[cfg(test)]
mod hours_curve_tests {
    #[test]
    fn points_are_cumulative_hours_against_the_named_column() {
        let dir = std::env::temp_dir().join(format!("smoke_seg_hours_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join("metrics.csv"), "epoch,val_miou_detector,val_miou_human\n1,0.2,\n2,0.25,0.35\n")
            .expect("metrics");
        std::fs::write(dir.join("timing.csv"), "epoch,seconds\n1,1800\n2,3600\n").expect("timing");
        let out = dir.join("curve.png");
        let runs =
            [("a".to_string(), dir.clone(), None), ("b".to_string(), dir.clone(), Some("val_miou_human".into()))];
        let levels = [("goal".to_string(), 0.3)];
        let lines = super::hours_curve(&runs, "val_miou_detector", &levels, &out).expect("curve");
        assert_eq!(lines[0].1, vec![(0.5, 0.2), (1.5, 0.25)]);
        // an empty cell (a row from before the column) is no point; the hours still count
        assert_eq!(lines[1].1, vec![(1.5, 0.35)]);
        assert_eq!(lines[2], ("goal".to_string(), vec![(0.5, 0.3), (1.5, 0.3)]), "a level spans the runs' hours");
        assert!(image::open(&out).is_ok(), "a PNG");
        let e = super::hours_curve(&runs[..1], "nope", &[], &out).expect_err("no such column").to_string();
        assert!(e.contains("no column \"nope\""), "{e}");
        std::fs::write(dir.join("timing.csv"), "epoch,seconds\n1,\n2,3600\n").expect("timing");
        let e =
            format!("{:#}", super::hours_curve(&runs[..1], "val_miou_detector", &[], &out).expect_err("no seconds"));
        assert!(e.contains("an epoch without seconds"), "{e}");
    }
}
