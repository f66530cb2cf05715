//! PIDNet in tch and its ONNX export: the real network (parameter counts to the parameter,
//! reference state_dict names), and an exported file that ONNX Runtime runs identically.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ndarray::Array4;
use smoke_seg_train::checkpoint::{self, Checkpoint, CheckpointError};
use smoke_seg_train::commands::load_network;
use smoke_seg_train::onnx::{export_pidnet, write_model, ExportOptions, Precision};
use smoke_seg_train::pidnet::{PidNet, Variant};
use smoke_seg_train::train::META_RUN_CONFIG;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

/// libtorch's random generator is one per process, and the tests run in parallel: every test
/// here (each makes networks or random tensors, which draw from it) holds this lock and seeds the
/// generator first, so each sees the same numbers in every run.
fn seeded(seed: i64) -> std::sync::MutexGuard<'static, ()> {
    static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = RNG.lock().unwrap_or_else(|e| e.into_inner());
    tch::manual_seed(seed);
    guard
}

fn scratch(name: &str) -> PathBuf {
    smoke_seg_tests::scratch_dir(&format!("train_{name}")).expect("scratch dir")
}

fn count(variant: Variant, aux: bool) -> i64 {
    let vs = VarStore::new(Device::Cpu);
    let _net = PidNet::new(&vs.root(), variant, aux);
    checkpoint::count_parameters(&vs)
}

#[test]
fn parameter_counts_match_the_reference_table() {
    let _rng = seeded(0);
    // ../shared/docs/pidnet.md: 7.623 M / 28.536 M / 36.935 M, 7.716 M / 28.758 M / 37.305 M.
    let expected = [
        (Variant::S, 7_623_393, 7_716_291),
        (Variant::M, 28_536_193, 28_758_467),
        (Variant::L, 36_934_945, 37_305_059),
    ];
    for (variant, inference, with_aux) in expected {
        let (got_inf, got_aux) = (count(variant, false), count(variant, true));
        println!("PIDNet-{variant}: {got_inf} inference, {got_aux} with auxiliary heads");
        assert_eq!(got_inf, inference, "PIDNet-{variant} inference parameters");
        assert_eq!(got_aux, with_aux, "PIDNet-{variant} parameters with auxiliary heads");
        // the table's rounding
        assert_eq!(format!("{:.3}", got_inf as f64 / 1e6), format!("{:.3}", inference as f64 / 1e6));
    }
}

/// The reference PIDNet-S state_dict, written down from the reference constructor by
/// `tests/fixtures/reference_state_dict.py` (independently of the Rust module).
fn reference_state_dict() -> Vec<(String, Vec<i64>)> {
    include_str!("fixtures/pidnet_s_state_dict.txt")
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (name, shape) = l.split_once(' ').expect("name shape");
            let shape =
                if shape == "scalar" { vec![] } else { shape.split('x').map(|d| d.parse().expect("dim")).collect() };
            (name.to_string(), shape)
        })
        .collect()
}

/// Writes a safetensors file with the given names and shapes (random floats; int64 counters).
fn write_safetensors(path: &Path, tensors: &[(String, Vec<i64>)], metadata: Option<(&str, &str)>) {
    let data: Vec<(String, Vec<usize>, safetensors::Dtype, Vec<u8>)> = tensors
        .iter()
        .map(|(name, shape)| {
            let dims: Vec<usize> = shape.iter().map(|&d| d as usize).collect();
            let n: usize = dims.iter().product();
            if name.ends_with("num_batches_tracked") {
                (name.clone(), dims, safetensors::Dtype::I64, 7i64.to_le_bytes().repeat(n))
            } else {
                let t = Tensor::randn([n as i64], (Kind::Float, Device::Cpu));
                let v = Vec::<f32>::try_from(&t).expect("floats");
                (name.clone(), dims, safetensors::Dtype::F32, v.iter().flat_map(|x| x.to_le_bytes()).collect())
            }
        })
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView)> = data
        .iter()
        .map(|(n, dims, dt, bytes)| {
            (n.clone(), safetensors::tensor::TensorView::new(*dt, dims.clone(), bytes).expect("view"))
        })
        .collect();
    let meta = metadata.map(|(k, v)| [(k.to_string(), v.to_string())].into_iter().collect());
    safetensors::serialize_to_file(views, meta, path).expect("write safetensors");
}

#[test]
fn reference_state_dict_names_and_shapes_load_by_name() {
    let _rng = seeded(0);
    let reference = reference_state_dict();
    let vs = VarStore::new(Device::Cpu);
    let _net = PidNet::new(&vs.root(), Variant::S, true);
    let ours: BTreeMap<String, Vec<i64>> = vs.variables().into_iter().map(|(k, v)| (k, v.size())).collect();
    let theirs: BTreeMap<String, Vec<i64>> = reference.iter().cloned().collect();
    let only_ours: Vec<&String> = ours.keys().filter(|k| !theirs.contains_key(*k)).collect();
    let only_theirs: Vec<&String> = theirs.keys().filter(|k| !ours.contains_key(*k)).collect();
    assert!(
        only_ours.is_empty() && only_theirs.is_empty(),
        "not in reference: {only_ours:?}; missing: {only_theirs:?}"
    );
    for (name, shape) in &theirs {
        assert_eq!(&ours[name], shape, "shape of {name}");
    }
    assert_eq!(ours.len(), 479);

    // A converted reference checkpoint (no smoke_seg metadata) loads completely, and its
    // variant is recognised from the tensors.
    let dir = scratch("reference_names");
    let path = dir.join("pidnet_s_reference.safetensors");
    write_safetensors(&path, &reference, None);
    let ckpt = Checkpoint::read(&path).expect("read");
    assert_eq!(ckpt.variant().expect("variant"), Variant::S);
    let report = ckpt.load_into(&vs, false).expect("complete load");
    assert!(report.is_complete(), "{report}");
    assert_eq!(report.loaded, 479);
    let conv = &vs.variables()["layer3.1.bn2.running_var"];
    assert!(conv.allclose(&ckpt.tensors["layer3.1.bn2.running_var"], 0.0, 0.0, false), "values were copied");
}

#[test]
fn partial_and_mismatched_checkpoints_are_refused_by_name() {
    let _rng = seeded(0);
    let dir = scratch("partial");
    let mut reference = reference_state_dict();
    // backbone only: drop the heads; add a foreign tensor; change one shape
    reference.retain(|(n, _)| !n.starts_with("final_layer.") && !n.starts_with("seghead_"));
    reference.push(("fc.weight".into(), vec![1000, 1024]));
    let path = dir.join("backbone.safetensors");
    write_safetensors(&path, &reference, Some(("smoke_seg.variant", "s")));

    let vs = VarStore::new(Device::Cpu);
    let _net = PidNet::new(&vs.root(), Variant::S, true);
    let ckpt = Checkpoint::read(&path).expect("read");
    let err = ckpt.load_into(&vs, false).expect_err("partial load must be refused");
    let msg = err.to_string();
    assert!(
        msg.contains("final_layer.bn1.bias") && msg.contains("fc.weight") && msg.contains("--allow-partial"),
        "{msg}"
    );
    let before = vs.variables()["layer1.0.conv1.weight"].copy();
    assert!(before.allclose(&vs.variables()["layer1.0.conv1.weight"], 0.0, 0.0, false));
    let CheckpointError::Mismatch { report, .. } = err else { panic!("expected a mismatch") };
    assert_eq!(report.unexpected, vec!["fc.weight".to_string()]);
    assert_eq!(report.missing.len(), 3 * 13, "three heads of 13 tensors each (two BatchNorms, two convolutions)");
    // nothing was copied by the refused load
    assert!(!vs.variables()["layer1.0.conv1.weight"].allclose(&ckpt.tensors["layer1.0.conv1.weight"], 0.0, 0.0, false));

    let report = ckpt.load_into(&vs, true).expect("--allow-partial load");
    assert_eq!(report.loaded, 479 - 39);
    assert!(vs.variables()["layer1.0.conv1.weight"].allclose(&ckpt.tensors["layer1.0.conv1.weight"], 0.0, 0.0, false));

    // a shape mismatch is reported with both shapes
    let mut wrong = reference_state_dict();
    wrong.iter_mut().filter(|(n, _)| n == "final_layer.conv2.weight").for_each(|(_, s)| s[0] = 19);
    let path = dir.join("cityscapes_head.safetensors");
    write_safetensors(&path, &wrong, None);
    let msg = Checkpoint::read(&path).expect("read").load_into(&vs, false).expect_err("mismatch").to_string();
    assert!(msg.contains("final_layer.conv2.weight: model [1, 128, 1, 1], file [19, 128, 1, 1]"), "{msg}");
}

#[test]
fn a_runs_state_loads_as_its_network_without_allow_partial() {
    let _rng = seeded(0);
    let dir = scratch("run_state");
    // A state.safetensors: the network, the optimiser's moments, a mimic adapter, the run's settings.
    let mut state = reference_state_dict();
    let moments: Vec<(String, Vec<i64>)> = state
        .iter()
        .take(3)
        .flat_map(|(n, s)| [(format!("adamw.exp_avg.{n}"), s.clone()), (format!("adamw.exp_avg_sq.{n}"), s.clone())])
        .collect();
    state.extend(moments);
    state.push(("mimic.adapter.0.weight".into(), vec![8, 32, 1, 1]));
    let path = dir.join("state.safetensors");
    write_safetensors(&path, &state, Some((META_RUN_CONFIG, "{}")));
    let (vs, _net, ckpt) = load_network(&path, None, false).expect("a run's state loads as its network");
    assert_eq!(vs.variables().len(), 479);
    let file = Checkpoint::read(&path).expect("read");
    assert!(vs.variables()["conv1.0.weight"].allclose(&file.tensors["conv1.0.weight"], 0.0, 0.0, false));
    assert!(ckpt.tensors.keys().all(|k| !k.starts_with("adamw.") && !k.starts_with("mimic.")));

    // The same tensors in a file that is not a run's state are unexpected, by name.
    let other = dir.join("other.safetensors");
    write_safetensors(&other, &state, None);
    let Err(err) = load_network(&other, None, false) else { panic!("a file that is not a run's state was loaded") };
    let msg = format!("{err:#}");
    assert!(msg.contains("adamw.exp_avg") && msg.contains("mimic.adapter.0.weight"), "{msg}");
}

#[test]
fn bad_checkpoint_files_name_the_file() {
    let _rng = seeded(0);
    let dir = scratch("bad_ckpt");
    let missing = dir.join("nope.safetensors");
    let msg = Checkpoint::read(&missing).err().expect("missing").to_string();
    assert!(msg.contains("nope.safetensors"), "{msg}");
    let corrupt = dir.join("corrupt.safetensors");
    std::fs::write(&corrupt, b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all").expect("write");
    let msg = Checkpoint::read(&corrupt).err().expect("corrupt").to_string();
    assert!(msg.contains("corrupt.safetensors") && msg.contains("not a valid safetensors"), "{msg}");
}

#[test]
fn checkpoints_round_trip_with_metadata() {
    let _rng = seeded(0);
    let dir = scratch("roundtrip");
    let vs = VarStore::new(Device::Cpu);
    let net = PidNet::new(&vs.root(), Variant::S, true);
    checkpoint::randomize_batchnorm(&net, &vs, 3);
    let mut meta = BTreeMap::new();
    meta.insert("smoke_seg.variant".to_string(), "s".to_string());
    meta.insert("smoke_seg.training_data".to_string(), "unit test".to_string());
    let path = dir.join("ckpt.safetensors");
    checkpoint::save(&vs, &meta, &path).expect("save");
    let vs2 = VarStore::new(Device::Cpu);
    let net2 = PidNet::new(&vs2.root(), Variant::S, true);
    let ckpt = Checkpoint::read(&path).expect("read");
    assert_eq!(ckpt.metadata.get("smoke_seg.training_data").map(String::as_str), Some("unit test"));
    assert!(ckpt.load_into(&vs2, false).expect("load").is_complete());
    let x = Tensor::randn([1, 3, 64, 96], (Kind::Float, Device::Cpu));
    assert!(net.smoke_prob(&x).allclose(&net2.smoke_prob(&x), 0.0, 0.0, false), "identical outputs after reload");
}

fn to_array(x: &Tensor) -> Array4<f32> {
    let s: Vec<usize> = x.size().iter().map(|&d| d as usize).collect();
    Array4::from_shape_vec((s[0], s[1], s[2], s[3]), Vec::<f32>::try_from(&x.contiguous().view([-1])).expect("floats"))
        .expect("shape")
}

#[test]
fn onnx_runtime_matches_tch_for_s_m_l_at_two_sizes() {
    let _rng = seeded(1);
    let dir = scratch("parity");
    let mut files = Vec::new();
    for variant in Variant::ALL {
        let vs = VarStore::new(Device::Cpu);
        let net = PidNet::new(&vs.root(), variant, false);
        checkpoint::randomize_batchnorm(&net, &vs, 11);
        let path = dir.join(format!("pidnet_{variant}.onnx"));
        write_model(&export_pidnet(&net, &ExportOptions::default()).expect("export"), &path).expect("write");
        let mut model =
            smoke_seg_infer::SmokeModel::load(&path, None, &Default::default()).expect("ONNX Runtime loads the export");
        assert_eq!(model.info.meta.variant, variant.to_string());
        assert_eq!(model.info.meta.mean, [0.485, 0.456, 0.406]);
        for (h, w) in [(256, 320), (480, 640)] {
            let x = Tensor::randn([1, 3, h, w], (Kind::Float, Device::Cpu));
            let ours = net.smoke_prob(&x);
            let theirs = model.run(to_array(&x).view()).expect("run");
            assert_eq!(theirs.shape(), &[1, 1, h as usize, w as usize]);
            let ours = to_array(&ours);
            let max_diff = ours.iter().zip(theirs.iter()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            // probabilities away from 0 and 1, so the comparison means something
            let informative = ours.iter().filter(|p| **p > 0.01 && **p < 0.99).count() as f64 / ours.len() as f64;
            println!(
                "PIDNet-{variant} {h}x{w}: max |ORT - tch| = {max_diff:.2e}, {:.0}% of pixels in (0.01, 0.99)",
                informative * 100.0
            );
            assert!(informative > 0.2, "outputs are saturated ({informative})");
            assert!(max_diff <= 1e-4, "PIDNet-{variant} {h}x{w}: max abs difference {max_diff}");
        }
        files.push(path);
    }
    let args: Vec<&std::ffi::OsStr> = files.iter().map(|p| p.as_os_str()).collect();
    let out = smoke_seg_tests::run_python("onnx_check.py", &args).expect("onnx full check");
    assert_eq!(out.lines().filter(|l| l.starts_with("ok ")).count(), 3, "{out}");
    assert!(out.contains("opset={'ai.onnx': 17}") && out.contains("inputs=['image'] outputs=['smoke_prob']"), "{out}");
}

#[test]
fn fp16_export_is_valid_and_close() {
    let _rng = seeded(2);
    let dir = scratch("fp16");
    let vs = VarStore::new(Device::Cpu);
    let net = PidNet::new(&vs.root(), Variant::S, false);
    checkpoint::randomize_batchnorm(&net, &vs, 5);
    let f32_path = dir.join("s_fp32.onnx");
    let f16_path = dir.join("s_fp16.onnx");
    write_model(&export_pidnet(&net, &ExportOptions::default()).expect("export"), &f32_path).expect("write");
    let opts = ExportOptions { precision: Precision::F16, ..Default::default() };
    write_model(&export_pidnet(&net, &opts).expect("export fp16"), &f16_path).expect("write");
    let (a, b) = (std::fs::metadata(&f32_path).expect("f32").len(), std::fs::metadata(&f16_path).expect("f16").len());
    assert!(b * 10 < a * 6, "fp16 file ({b} bytes) about half the fp32 one ({a} bytes)");
    let out = smoke_seg_tests::run_python("onnx_check.py", &[f16_path.as_os_str()]).expect("onnx full check");
    assert!(out.starts_with("ok "), "{out}");
    let mut model = smoke_seg_infer::SmokeModel::load(&f16_path, None, &Default::default()).expect("load fp16");
    assert_eq!(model.info.meta.precision, "fp16");
    let x = Tensor::randn([1, 3, 128, 160], (Kind::Float, Device::Cpu));
    let theirs = model.run(to_array(&x).view()).expect("run fp16");
    let ours = to_array(&net.smoke_prob(&x));
    let max_diff = ours.iter().zip(theirs.iter()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    println!("fp16 max |diff| {max_diff:.2e}");
    assert!(max_diff < 2e-2, "fp16 drifts by {max_diff}");
}

#[test]
fn onnx_files_that_are_not_smoke_seg_exports_are_refused_by_name() {
    let _rng = seeded(0);
    let dir = scratch("not_smoke_seg");
    let missing = dir.join("absent.onnx");
    let msg =
        smoke_seg_infer::SmokeModel::load(&missing, None, &Default::default()).err().expect("missing").to_string();
    assert!(msg.contains("absent.onnx") && msg.contains("does not exist"), "{msg}");
    // a valid ONNX file with another signature
    let mut g = smoke_seg_train::graph::Graph::new(Precision::F32);
    let y = g.relu("x");
    let path = dir.join("relu.onnx");
    write_model(&smoke_seg_train::onnx::export::fragment_model(g, 3, &y), &path).expect("write");
    let msg = smoke_seg_infer::SmokeModel::load(&path, None, &Default::default())
        .err()
        .expect("not a smoke_seg export")
        .to_string();
    assert!(
        msg.contains("relu.onnx") && msg.contains("not a smoke_seg model export") && msg.contains("image"),
        "{msg}"
    );
    // the shipped model with a malformed or a missing key: refused, the key named
    use onnx_protobuf::Message;
    let shipped = smoke_seg_tests::repo_root().join("models/lite0_fpn_smoke.onnx");
    let bytes = std::fs::read(&shipped).expect("the shipped model");
    for (key, value) in [("smoke_seg.threshold", Some("high")), ("smoke_seg.size_multiple", None)] {
        let mut m = onnx_protobuf::ModelProto::parse_from_bytes(&bytes).expect("onnx");
        match value {
            Some(v) => smoke_seg_train::onnx::quantize::set_metadata(&mut m, key, v),
            None => m.metadata_props.retain(|p| p.key != key),
        }
        let path = dir.join("bad_meta.onnx");
        write_model(&m, &path).expect("write");
        let msg = smoke_seg_infer::SmokeModel::load(&path, None, &Default::default()).err().expect(key).to_string();
        assert!(msg.contains("bad_meta.onnx") && msg.contains(key), "{msg}");
    }
    // not ONNX at all
    let junk = dir.join("junk.onnx");
    std::fs::write(&junk, b"this is not a protobuf").expect("write");
    let msg = smoke_seg_infer::SmokeModel::load(&junk, None, &Default::default()).err().expect("junk").to_string();
    assert!(msg.contains("junk.onnx"), "{msg}");
}

// --- EfficientNet-Lite: the ImageNet checkpoint, its tch network and its export ---------------

/// The converted ImageNet Lite0 weights `make setup` writes (`scripts/convert_effnet.py`).
fn lite0_weights() -> PathBuf {
    let p = smoke_seg_tests::repo_root().join(".cache/pretrained/efficientnet-lite0.safetensors");
    assert!(p.is_file(), "{} is missing: run `make setup` (scripts/setup.sh converts it)", p.display());
    p
}

fn lite0_classifier() -> (VarStore, smoke_seg_train::effnet::EfficientNet) {
    use smoke_seg_train::effnet::{EfficientNet, LiteVariant};
    let vs = VarStore::new(Device::Cpu);
    let net = EfficientNet::new(&vs.root(), LiteVariant::Lite0, true);
    let report = checkpoint::load_prefixed(&vs, &lite0_weights(), "", &[]).expect("the converted weights load by name");
    assert_eq!(report.loaded, 296, "{report}");
    (vs, net)
}

/// Deterministic test pictures: a sky-to-ground gradient, stripes, a disc, and smooth noise.
fn generated_images(h: i64, w: i64) -> Vec<Tensor> {
    let ys = Tensor::arange(h, (Kind::Float, Device::Cpu)).view([1, 1, h, 1]) / h as f64;
    let xs = Tensor::arange(w, (Kind::Float, Device::Cpu)).view([1, 1, 1, w]) / w as f64;
    let rgb = |r: Tensor, g: Tensor, b: Tensor| {
        let img = Tensor::cat(
            &[r.expand([1, 1, h, w], false), g.expand([1, 1, h, w], false), b.expand([1, 1, h, w], false)],
            1,
        );
        let mean = Tensor::from_slice(&smoke_seg_train::onnx::MEAN).view([1, 3, 1, 1]);
        let std = Tensor::from_slice(&smoke_seg_train::onnx::STD).view([1, 3, 1, 1]);
        (img.clamp(0.0, 1.0) - mean) / std
    };
    tch::manual_seed(7);
    let noise =
        Tensor::rand([1, 3, h / 16, w / 16], (Kind::Float, Device::Cpu)).upsample_bilinear2d([h, w], false, None, None);
    let disc = ((&ys - 0.5).square() + (&xs - 0.5).square()).lt(0.08).to_kind(Kind::Float);
    vec![
        rgb(1.0 - &ys * 0.6, 1.0 - &ys * 0.4, 1.0 - &ys * 0.1 + 0.0 * &xs),
        rgb((&xs * 40.0).sin() * 0.5 + 0.5, &ys * 0.0 + 0.3, (&xs * 40.0).cos() * 0.5 + 0.5),
        rgb(&disc * 0.9 + 0.05, &disc * 0.6 + 0.2 + 0.0 * &xs, 0.0 * &ys + 0.1),
        noise * 1.0,
    ]
}

#[test]
fn converted_lite0_checkpoint_holds_the_reference_tensors() {
    let _rng = seeded(0);
    let ck = Checkpoint::read(&lite0_weights()).expect("read");
    assert_eq!(ck.tensors.len(), 296);
    let values: i64 = ck.tensors.values().map(|t| t.numel() as i64).sum();
    assert_eq!(values, 4_694_073);
    let shape = |n: &str| ck.tensors.get(n).map(|t| t.size()).unwrap_or_else(|| panic!("{n} missing"));
    assert_eq!(shape("_conv_stem.weight"), vec![32, 3, 3, 3]);
    assert_eq!(shape("_blocks.0._depthwise_conv.weight"), vec![32, 1, 3, 3]);
    assert_eq!(shape("_blocks.15._project_conv.weight"), vec![320, 1152, 1, 1]);
    assert_eq!(shape("_fc.weight"), vec![1000, 1280]);
    assert!(!ck.tensors.keys().any(|k| k.contains("_se_")), "Lite has no squeeze-excitation");
    let floats = ck.tensors.values().filter(|t| t.kind() == Kind::Float).count();
    assert_eq!((floats, ck.tensors.len() - floats), (247, 49));
}

#[test]
fn converted_lite0_classifies_as_onnx_runtime_does_on_the_projects_export() {
    let _rng = seeded(3);
    let (_vs, net) = lite0_classifier();
    let dir = scratch("lite0_classifier");
    let path = dir.join("lite0.onnx");
    write_model(&smoke_seg_train::onnx::export_classifier(&net).expect("export"), &path).expect("write");
    let runtime = smoke_seg_infer::init_runtime(None).expect("ONNX Runtime");
    let mut session =
        ort::session::Session::builder(&runtime.env).expect("builder").commit_from_file(&path).expect("load");
    for (i, x) in generated_images(224, 224).iter().enumerate() {
        let ours = tch::no_grad(|| net.forward(x, false));
        let arr = to_array(x);
        let input = ort::value::TensorRef::from_array_view(arr.view()).expect("input");
        let out = session.run(ort::inputs!["image" => input]).expect("run");
        let theirs: Vec<f32> = out["logits"].try_extract_array::<f32>().expect("logits").iter().copied().collect();
        let ours: Vec<f32> = Vec::try_from(&ours.view([-1])).expect("logits");
        let top = |v: &[f32]| v.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i).unwrap_or(0);
        let max_diff = ours.iter().zip(&theirs).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        println!("image {i}: top-1 tch {} ORT {}, max |logit diff| {max_diff:.2e}", top(&ours), top(&theirs));
        assert_eq!(top(&ours), top(&theirs), "image {i}");
        assert!(max_diff < 1e-3, "image {i}: logits differ by {max_diff}");
    }
}

#[test]
fn lite0_weights_are_refused_by_name_for_another_variant() {
    let _rng = seeded(0);
    use smoke_seg_train::effnet::{EfficientNet, LiteVariant};
    let vs = VarStore::new(Device::Cpu);
    let _net = EfficientNet::new(&vs.root(), LiteVariant::Lite1, true);
    let err = checkpoint::load_prefixed(&vs, &lite0_weights(), "", &[]).expect_err("Lite1 has 21 blocks").to_string();
    assert!(err.contains("missing") && err.contains("_blocks.16."), "{err}");
    let before = vs.variables()["_conv_stem.weight"].copy();
    assert!(before.equal(&vs.variables()["_conv_stem.weight"]), "nothing loaded");
}

#[test]
fn lite_segmenter_export_matches_tch_and_loads_the_imagenet_encoder() {
    let _rng = seeded(4);
    use smoke_seg_train::net::{Arch, Net};
    let vs = VarStore::new(Device::Cpu);
    let net = Net::new(&vs.root(), "lite0".parse::<Arch>().expect("arch"), true);
    let report =
        checkpoint::load_prefixed(&vs, &lite0_weights(), "encoder.", &smoke_seg_train::effnet::CLASSIFIER_KEYS)
            .expect("encoder weights");
    assert_eq!(report.loaded, 296 - 8, "{report}");
    checkpoint::randomize_batchnorm_with(|x, t| net.forward(x, t), &vs, 3);
    let path = scratch("lite_seg").join("lite0_seg.onnx");
    write_model(&smoke_seg_train::onnx::export_net(&net, &ExportOptions::default()).expect("export"), &path)
        .expect("write");
    let mut model = smoke_seg_infer::SmokeModel::load(&path, None, &Default::default()).expect("the node's loader");
    assert_eq!(model.info.meta.variant, "lite0");
    for (h, w) in [(224, 288), (480, 640)] {
        let x = Tensor::randn([1, 3, h, w], (Kind::Float, Device::Cpu));
        let ours = to_array(&net.smoke_prob(&x));
        let theirs = model.run(to_array(&x).view()).expect("run");
        let max_diff = ours.iter().zip(theirs.iter()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let informative = ours.iter().filter(|p| **p > 0.01 && **p < 0.99).count() as f64 / ours.len() as f64;
        println!("Lite0+FPN {h}x{w}: max |ORT - tch| = {max_diff:.2e}, {:.0}% informative", informative * 100.0);
        assert!(informative > 0.2, "saturated outputs ({informative})");
        assert!(max_diff <= 1e-4, "{h}x{w}: {max_diff}");
    }
}

#[test]
fn a_foreign_checkpoint_whose_stem_is_not_4d_is_refused_not_a_panic() {
    let _rng = seeded(0);
    let path = scratch("foreign_stem").join("foreign.safetensors");
    let t = vec![("conv1.0.weight".to_string(), Tensor::zeros([32], (Kind::Float, Device::Cpu)))];
    checkpoint::save_tensors(t.into_iter(), &BTreeMap::new(), &path).expect("write");
    let ck = Checkpoint::read(&path).expect("read");
    let err = ck.variant().expect_err("a 1-D stem names no variant");
    assert!(matches!(err, CheckpointError::UnknownVariant { .. }), "{err}");
    assert!(err.to_string().contains("--variant"), "the message names the fix: {err}");
}

/// The producer of each tensor in a model's graph.
fn producers(g: &onnx_protobuf::GraphProto) -> std::collections::HashMap<String, onnx_protobuf::NodeProto> {
    g.node.iter().flat_map(|n| n.output.iter().map(move |o| (o.clone(), n.clone()))).collect()
}

#[test]
fn int8_export_puts_qdq_pairs_around_every_convolution_and_stays_close_to_fp32() {
    let _rng = seeded(6);
    use onnx_protobuf::Message;
    use smoke_seg_train::net::{Arch, Net};
    use smoke_seg_train::onnx::{calibrate, quantize};
    let vs = VarStore::new(Device::Cpu);
    let net = Net::new(&vs.root(), "lite0".parse::<Arch>().expect("arch"), true);
    checkpoint::load_prefixed(&vs, &lite0_weights(), "encoder.", &smoke_seg_train::effnet::CLASSIFIER_KEYS)
        .expect("encoder weights");
    checkpoint::randomize_batchnorm_with(|x, t| net.forward(x, t), &vs, 3);
    let fp32 = smoke_seg_train::onnx::export_net(&net, &ExportOptions::default()).expect("export");
    let (h, w) = (224, 288);
    let images: Vec<Array4<f32>> = generated_images(h, w).iter().map(to_array).collect();
    let plan = quantize::plan(&fp32, 0).expect("plan");
    let ranges = calibrate::calibrate(&fp32, &plan.activations, &images[..3], None, 2, calibrate::RangeRule::MinMax)
        .expect("calibration");
    // The entropy rule's ranges lie inside min/max's, hold 0, and clip some activations.
    let entropy = calibrate::calibrate(&fp32, &plan.activations, &images[..3], None, 2, calibrate::RangeRule::Entropy)
        .expect("entropy calibration");
    let mut clipped = 0;
    for (name, r) in &ranges {
        let e = &entropy[name];
        let (lo, hi) = (r.min.min(0.0), r.max.max(0.0));
        assert!(
            e.min >= lo - 1e-6 && e.max <= hi + 1e-6 && e.min <= 0.0 && e.max >= 0.0,
            "{name}: {e:?} against {r:?}"
        );
        clipped += usize::from(e.max < hi - (hi - lo) * 1e-3 || e.min > lo + (hi - lo) * 1e-3);
    }
    assert!(clipped > 0, "no activation of {} was clipped", ranges.len());
    let int8 = quantize::quantize(&fp32, &plan, &ranges, quantize::WeightLevels::Full).expect("quantize");
    let dir = scratch("int8");
    let (f32_path, i8_path) = (dir.join("lite0_fp32.onnx"), dir.join("lite0_int8.onnx"));
    write_model(&fp32, &f32_path).expect("write fp32");
    write_model(&int8, &i8_path).expect("write int8");

    // The graph: every convolution but the logit reads dequantized int8 weights and a
    // dequantized activation, and its output (after its ReLU6) is quantized again.
    let g = int8.graph.as_ref().expect("graph");
    let by_output = producers(g);
    let int8_inits: std::collections::HashSet<&str> = g
        .initializer
        .iter()
        .filter(|t| t.data_type == onnx_protobuf::tensor_proto::DataType::INT8 as i32)
        .map(|t| t.name.as_str())
        .collect();
    let convs: Vec<&onnx_protobuf::NodeProto> = g.node.iter().filter(|n| n.op_type == "Conv").collect();
    let op_of = |t: &str| by_output.get(t).map(|n| n.op_type.as_str()).unwrap_or("initializer");
    let mut quantized = 0;
    for c in &convs {
        if op_of(&c.input[1]) != "DequantizeLinear" {
            assert_eq!(c.name, convs.last().expect("convs").name, "only the logit convolution stays fp32");
            continue;
        }
        assert!(int8_inits.contains(by_output[&c.input[1]].input[0].as_str()), "{}: int8 weights", c.name);
        assert_eq!(op_of(&c.input[0]), "DequantizeLinear", "{}: dequantized input", c.name);
        let readers: Vec<&onnx_protobuf::NodeProto> =
            g.node.iter().filter(|n| n.input.contains(&c.output[0])).collect();
        let next = match readers.as_slice() {
            [act] if matches!(act.op_type.as_str(), "Clip" | "Relu") => {
                g.node.iter().filter(|n| n.input.contains(&act.output[0])).collect::<Vec<_>>()
            }
            _ => readers,
        };
        assert!(next.iter().any(|n| n.op_type == "QuantizeLinear"), "{}: quantized output", c.name);
        quantized += 1;
    }
    assert_eq!(quantized, convs.len() - 1, "every convolution but the logit is int8");
    assert_eq!(quantized, plan.convs.len());
    let bytes = std::fs::read(&i8_path).expect("read int8");
    assert!(onnx_protobuf::ModelProto::parse_from_bytes(&bytes).is_ok());
    assert!(
        bytes.len() * 3 < std::fs::metadata(&f32_path).expect("fp32").len() as usize,
        "int8 weights: under a third"
    );
    let out = smoke_seg_tests::run_python("onnx_check.py", &[i8_path.as_os_str()]).expect("onnx full check");
    assert!(out.starts_with("ok "), "{out}");

    // ONNX Runtime runs it, and on an image it was not calibrated on it stays near fp32.
    let mut a = smoke_seg_infer::SmokeModel::load(&f32_path, None, &Default::default()).expect("fp32 loads");
    let mut b = smoke_seg_infer::SmokeModel::load(&i8_path, None, &Default::default()).expect("int8 loads");
    assert_eq!((a.info.meta.precision.as_str(), b.info.meta.precision.as_str()), ("fp32", "int8"));
    // Full-range weights, said so in the metadata; warned about only where the kernels saturate.
    assert_eq!(b.info.meta.int8_weights.as_deref(), Some(smoke_seg_infer::model::INT8_WEIGHTS_FULL));
    assert_eq!(b.int8_warning().is_some(), smoke_seg_infer::runtime::cpu_int8_saturates());
    assert_eq!(a.int8_warning(), None, "fp32");
    let (pa, pb) = (a.run(images[3].view()).expect("fp32 run"), b.run(images[3].view()).expect("int8 run"));
    let diffs: Vec<f32> = pa.iter().zip(pb.iter()).map(|(x, y)| (x - y).abs()).collect();
    let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
    let informative = pa.iter().filter(|p| **p > 0.01 && **p < 0.99).count() as f64 / pa.len() as f64;
    println!(
        "int8 vs fp32: mean |dp| {mean:.4}, max {:.4}, {:.0}% informative",
        diffs.iter().fold(0f32, |m, d| m.max(*d)),
        informative * 100.0
    );
    assert!(informative > 0.2, "saturated outputs ({informative})");
    // This seeded network drifts by 0.0031 on average (0.041 at most); other random-weight
    // networks measured 0.007-0.050 (the shipped model's masks agree with fp32's at IoU 0.81); a wrong
    // scale, zero point or bias scale moves probabilities by tenths.
    let max = diffs.iter().fold(0f32, |m, d| m.max(*d));
    assert!(mean < 0.05 && max < 0.3, "int8 probabilities drift from fp32 by {mean} on average, {max} at most");
}
