//! The exported graph, as the model contract states it (`smoke_seg_infer::contract`): `image`
//! (float32 NCHW RGB, normalised with the ImageNet mean and std, H and W dynamic multiples of
//! the architecture's `smoke_seg.size_multiple`, 8 or 32) -> `smoke_prob` (float32 N x 1 x H x W),
//! the sigmoid of the main logit upsampled bilinearly to the input size. BatchNorm is folded
//! away; opset 17.

use std::collections::BTreeMap;
use std::path::Path;

use onnx_protobuf::tensor_proto::DataType;
use onnx_protobuf::tensor_shape_proto::{dimension, Dimension};
use onnx_protobuf::type_proto::{self, Tensor as TypeTensor};
use onnx_protobuf::{
    Message, ModelProto, OperatorSetIdProto, StringStringEntryProto, TensorShapeProto, TypeProto, ValueInfoProto,
};

use crate::effnet::EfficientNet;
use crate::graph::{Graph, OnnxError, OnnxResult, Precision};
use crate::net::{Arch, OnnxNet};
use crate::pidnet::PidNet;

use smoke_seg_infer::contract::{format_triplet, key, FORMAT_VERSION};
pub use smoke_seg_infer::contract::{INPUT_NAME, OUTPUT_NAME};
pub const OPSET: i64 = 17;
/// ONNX IR version matching opset 17.
pub const IR_VERSION: i64 = 8;

/// ImageNet normalisation the network is trained with (defined once, in `smoke_seg_infer`).
pub use smoke_seg_infer::preprocess::{IMAGENET_MEAN as MEAN, IMAGENET_STD as STD};

/// Export settings. `metadata` is merged over the defaults (variant, normalisation, threshold).
#[derive(Clone, Debug)]
pub struct ExportOptions {
    pub precision: Precision,
    pub threshold: f32,
    pub metadata: BTreeMap<String, String>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { precision: Precision::F32, threshold: 0.5, metadata: BTreeMap::new() }
    }
}

/// The keys an export carries over from the checkpoint it is made of: what the network was
/// trained on, and its operating point when the checkpoint has one (`smoke_seg_train export
/// --threshold`'s, kept by a re-export).
pub const CARRIED_KEYS: [&str; 3] = [key::TRAINING_DATA, key::TRAINED, key::THRESHOLD];

impl ExportOptions {
    /// Takes [`CARRIED_KEYS`] from a checkpoint's metadata, where it has them.
    pub fn carry_from(&mut self, checkpoint_metadata: &BTreeMap<String, String>) {
        for k in CARRIED_KEYS {
            if let Some(v) = checkpoint_metadata.get(k) {
                self.metadata.insert(k.to_string(), v.clone());
            }
        }
    }
}

pub fn dim(name: &str) -> Dimension {
    Dimension { value: Some(dimension::Value::DimParam(name.into())), ..Default::default() }
}

pub fn dim_fixed(v: i64) -> Dimension {
    Dimension { value: Some(dimension::Value::DimValue(v)), ..Default::default() }
}

pub fn value_info(name: &str, dims: Vec<Dimension>) -> ValueInfoProto {
    let tensor = TypeTensor {
        elem_type: DataType::FLOAT as i32,
        shape: protobuf::MessageField::some(TensorShapeProto { dim: dims, ..Default::default() }),
        ..Default::default()
    };
    ValueInfoProto {
        name: name.into(),
        type_: protobuf::MessageField::some(TypeProto {
            value: Some(type_proto::Value::TensorType(tensor)),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// The metadata properties every export carries (keys prefixed `smoke_seg.`).
pub fn default_metadata(net: &impl OnnxNet, opts: &ExportOptions) -> BTreeMap<String, String> {
    // EfficientNet's pads equal TensorFlow's "same" ones exactly when 32 divides H and W.
    let multiple = match net.arch() {
        Arch::Pid(_) => 8,
        Arch::Lite(_) => 32,
    };
    let precision = match opts.precision {
        Precision::F32 => "fp32",
        Precision::F16 => "fp16",
    };
    [
        (key::FORMAT, FORMAT_VERSION.to_string()),
        (key::VARIANT, net.arch().to_string()),
        (
            key::INPUT,
            format!("{INPUT_NAME}: float32 NCHW RGB, (pixel / 255 - mean) / std; H and W multiples of {multiple}"),
        ),
        (key::MEAN, format_triplet(&MEAN)),
        (key::STD, format_triplet(&STD)),
        (
            key::OUTPUT,
            format!("{OUTPUT_NAME}: float32 N x 1 x H x W, sigmoid of the main logit, bilinear to the input size"),
        ),
        (key::THRESHOLD, opts.threshold.to_string()),
        (key::SIZE_MULTIPLE, multiple.to_string()),
        (key::PRECISION, precision.to_string()),
        (key::TRAINING_DATA, "untrained".to_string()),
        (key::TRAINED, "never".to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// [`export_net`] for a PIDNet.
pub fn export_pidnet(net: &PidNet, opts: &ExportOptions) -> OnnxResult<ModelProto> {
    export_net(net, opts)
}

/// Builds the ONNX model of `net`'s inference path.
pub fn export_net(net: &impl OnnxNet, opts: &ExportOptions) -> OnnxResult<ModelProto> {
    let mut g = Graph::new(opts.precision);
    let x = match opts.precision {
        Precision::F32 => INPUT_NAME.to_string(),
        Precision::F16 => g.node("Cast", &[INPUT_NAME], vec![cast_to(DataType::FLOAT16)]),
    };
    let hw = g.shape(INPUT_NAME, 2, 4);
    let eight = g.int64_initializer("eight", &[8]);
    let hw8 = g.node("Div", &[&hw, &eight], vec![]);
    let logit = net.onnx(&mut g, &x, &hw8)?;
    let up = g.resize_to_hw(&logit, &hw);
    match opts.precision {
        Precision::F32 => g.node_named("Sigmoid", &[&up], vec![], OUTPUT_NAME),
        Precision::F16 => {
            let prob = g.sigmoid(&up);
            g.node_named("Cast", &[&prob], vec![cast_to(DataType::FLOAT)], OUTPUT_NAME);
        }
    }

    let mut metadata = default_metadata(net, opts);
    metadata.extend(opts.metadata.clone());
    let graph = onnx_protobuf::GraphProto {
        name: format!("{}_smoke", net.arch().title().to_lowercase().replace(['-', '+'], "_")),
        node: g.nodes,
        initializer: g.initializers,
        input: vec![value_info(INPUT_NAME, vec![dim("batch"), dim_fixed(3), dim("height"), dim("width")])],
        output: vec![value_info(OUTPUT_NAME, vec![dim("batch"), dim_fixed(1), dim("height"), dim("width")])],
        ..Default::default()
    };
    Ok(ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET, ..Default::default() }],
        producer_name: "smoke_seg_train".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!("{} binary smoke segmentation (smoke_seg)", net.arch().title()),
        graph: protobuf::MessageField::some(graph),
        metadata_props: metadata
            .into_iter()
            .map(|(key, value)| StringStringEntryProto { key, value, ..Default::default() })
            .collect(),
        ..Default::default()
    })
}

/// The ImageNet classifier of an EfficientNet-Lite built with its head: `image` (as the smoke
/// models' input) -> `logits` `[N, 1000]`. For checking the converted weights against tch.
pub fn export_classifier(net: &EfficientNet) -> OnnxResult<ModelProto> {
    let mut g = Graph::new(Precision::F32);
    let logits = net.onnx_classifier(&mut g, INPUT_NAME)?;
    g.node_named("Identity", &[&logits], vec![], "logits");
    let graph = onnx_protobuf::GraphProto {
        name: format!("efficientnet_{}", net.variant),
        node: g.nodes,
        initializer: g.initializers,
        input: vec![value_info(INPUT_NAME, vec![dim("batch"), dim_fixed(3), dim("height"), dim("width")])],
        output: vec![value_info("logits", vec![dim("batch"), dim_fixed(1000)])],
        ..Default::default()
    };
    Ok(ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET, ..Default::default() }],
        producer_name: "smoke_seg_train".into(),
        graph: protobuf::MessageField::some(graph),
        ..Default::default()
    })
}

fn cast_to(to: DataType) -> onnx_protobuf::AttributeProto {
    onnx_protobuf::AttributeProto {
        name: "to".into(),
        i: to as i64,
        type_: onnx_protobuf::attribute_proto::AttributeType::INT.into(),
        ..Default::default()
    }
}

/// A model around a graph fragment: one float input `x` (N, `channels`, H, W), one output.
/// For checking a single module's export against its tch forward.
pub fn fragment_model(g: Graph, channels: i64, output: &str) -> ModelProto {
    let graph = onnx_protobuf::GraphProto {
        name: "fragment".into(),
        node: g.nodes,
        initializer: g.initializers,
        input: vec![value_info("x", vec![dim("batch"), dim_fixed(channels), dim("height"), dim("width")])],
        output: vec![value_info(output, vec![dim("batch"), dim("c"), dim("h"), dim("w")])],
        ..Default::default()
    };
    ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET, ..Default::default() }],
        graph: protobuf::MessageField::some(graph),
        ..Default::default()
    }
}

/// Serialises `model` to `path` atomically (temporary file, then rename).
pub fn write_model(model: &ModelProto, path: &Path) -> OnnxResult<()> {
    let io = |source| OnnxError::Io { path: path.into(), source };
    let bytes = model.write_to_bytes()?;
    smoke_seg_infer::files::write_bytes_atomic(path, bytes).map_err(io)
}
