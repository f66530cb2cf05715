//! Static int8 quantization of an exported fp32 graph, in the QDQ form that ONNX Runtime fuses
//! into integer kernels (`DequantizeLinear -> Conv -> QuantizeLinear` becomes `QLinearConv`).
//!
//! - **Weights**: per output channel, symmetric int8 (`[-127, 127]`, zero point 0), stored as
//!   int8 initializers behind a `DequantizeLinear` (axis 0). Biases become int32 at the scale
//!   `input scale x weight scale` of their channel, as the integer kernels add them.
//! - **Activations**: one uint8 scale and zero point per tensor, from the ranges seen in
//!   calibration ([`Range`]), widened to hold 0. Each tensor a convolution reads, and each it
//!   writes, gets one `QuantizeLinear -> DequantizeLinear` pair that all its readers share. Where
//!   a convolution's only reader is its `Relu`/`Clip` (ReLU6), the pair goes after the activation,
//!   which ONNX Runtime then folds into the quantization.
//! - **Resampling and sums**: a `Resize` of a quantized tensor resizes its uint8 values (same
//!   scale and zero point); an `Add` of two quantized tensors gets its own pair (`QLinearAdd`).
//!   A `Shape` reads the uint8 tensor, so no tensor is dequantized just for its size.
//! - **Kept in fp32**: convolutions with a single output channel (the logit of a one-class
//!   model: int8 rounding there moves probabilities across the threshold), the last N
//!   convolutions when asked (`plan`'s `fp32_tail`: a head whose activations one scale cannot
//!   hold), and every other operator (they read and write fp32 between the pairs). The stem,
//!   which reads the image, is quantized: in fp32 it is faster alone (3.7 against 6.3 ms for
//!   Lite0 at 576x1024 here) but the layout change and quantization after it cost more than the
//!   difference.

use smoke_seg_infer::contract::key;
use std::collections::{HashMap, HashSet};

use onnx_protobuf::tensor_proto::DataType;
use onnx_protobuf::{GraphProto, ModelProto, NodeProto, StringStringEntryProto, TensorProto};

use crate::graph::{attr_int, OnnxError, OnnxResult};

/// The smallest and largest value a tensor took over the calibration images.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: f32,
    pub max: f32,
}

impl Default for Range {
    fn default() -> Self {
        Range { min: f32::INFINITY, max: f32::NEG_INFINITY }
    }
}

impl Range {
    /// Widens the range to hold every finite value of `values`.
    pub fn observe(&mut self, values: impl IntoIterator<Item = f32>) {
        for v in values.into_iter().filter(|v| v.is_finite()) {
            self.min = self.min.min(v);
            self.max = self.max.max(v);
        }
    }

    /// Asymmetric uint8 quantization of the range widened to hold 0: `(scale, zero_point)` with
    /// `real = scale * (q - zero_point)`. An empty or single-point range gets scale 1.
    pub fn uint8_params(&self) -> (f32, u8) {
        let (lo, hi) = (self.min.min(0.0), self.max.max(0.0));
        if hi <= lo || !lo.is_finite() || !hi.is_finite() {
            return (1.0, 0);
        }
        let scale = (hi - lo) / 255.0;
        let zero_point = (-lo / scale).round().clamp(0.0, 255.0) as u8;
        (scale, zero_point)
    }
}

/// What [`quantize`] changes: the convolutions by node index, the activation tensors that get a
/// quantize/dequantize pair (in graph order), the convolutions left in fp32 (by output name), and
/// the resampled tensors that share the quantization of their source (output -> input).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuantPlan {
    pub convs: Vec<usize>,
    pub activations: Vec<String>,
    pub kept_fp32: Vec<String>,
    pub aliases: HashMap<String, String>,
}

impl QuantPlan {
    fn add(&mut self, name: &str) {
        if !self.activations.iter().any(|a| a == name) {
            self.activations.push(name.to_string());
        }
    }

    fn has(&self, name: Option<&String>) -> bool {
        name.is_some_and(|n| self.activations.contains(n))
    }
}

fn graph_of(model: &ModelProto) -> OnnxResult<&GraphProto> {
    model.graph.as_ref().ok_or_else(|| OnnxError::Invalid("the model has no graph".into()))
}

fn initializer<'a>(g: &'a GraphProto, name: &str) -> Option<&'a TensorProto> {
    g.initializer.iter().find(|t| t.name == name)
}

/// The nodes that read each tensor, by node index.
fn readers(g: &GraphProto) -> HashMap<&str, Vec<usize>> {
    let mut m: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, n) in g.node.iter().enumerate() {
        for input in n.input.iter().filter(|s| !s.is_empty()) {
            m.entry(input.as_str()).or_default().push(i);
        }
    }
    m
}

/// Chooses the convolutions to quantize and the activations around them; then, in graph order,
/// the outputs of `Resize` nodes that read a quantized tensor (sharing its scale, so ONNX Runtime
/// resizes the uint8 values) and of `Add` nodes whose two inputs are quantized (`QLinearAdd`).
///
/// The last `fp32_tail` convolutions in graph order (a network's head) stay fp32 with the
/// single-channel ones. A from-scratch PIDNet-S needs it: its head's activations reach hundreds
/// on haze and smoke while most pixels sit within +-10, so one uint8 scale leaves those few levels
/// (docs/ablations.md, "PIDNet-S in int8").
pub fn plan(model: &ModelProto, fp32_tail: usize) -> OnnxResult<QuantPlan> {
    let g = graph_of(model)?;
    let readers = readers(g);
    let mut plan = QuantPlan::default();
    let conv_count = g.node.iter().filter(|n| n.op_type == "Conv").count();
    if fp32_tail > conv_count {
        return Err(OnnxError::Invalid(format!(
            "{fp32_tail} convolutions to keep in fp32, but the graph has {conv_count}"
        )));
    }
    for (k, (i, node)) in g.node.iter().enumerate().filter(|(_, n)| n.op_type == "Conv").enumerate() {
        let weight = node.input.get(1).and_then(|w| initializer(g, w));
        let Some(weight) = weight.filter(|w| w.dims.len() == 4 && w.data_type == DataType::FLOAT as i32) else {
            return Err(OnnxError::Invalid(format!(
                "convolution {} has no fp32 4-D weight initializer: only the project's fp32 exports can be quantized",
                node.name
            )));
        };
        if weight.dims[0] == 1 || k >= conv_count - fp32_tail {
            plan.kept_fp32.push(node.output[0].clone());
            continue;
        }
        plan.convs.push(i);
        if initializer(g, &node.input[0]).is_none() {
            plan.add(&node.input[0]);
        }
        let out = &node.output[0];
        let activation = match readers.get(out.as_str()).map(Vec::as_slice) {
            Some(&[only]) if matches!(g.node[only].op_type.as_str(), "Relu" | "Clip") => &g.node[only].output[0],
            _ => out,
        };
        plan.add(activation);
    }
    for node in &g.node {
        match node.op_type.as_str() {
            "Resize" if plan.has(node.input.first()) => {
                plan.aliases.insert(node.output[0].clone(), node.input[0].clone());
                plan.add(&node.output[0]);
            }
            "Add" if plan.has(node.input.first()) && plan.has(node.input.get(1)) => plan.add(&node.output[0]),
            _ => {}
        }
    }
    Ok(plan)
}

/// The float values of an initializer (raw little-endian data or `float_data`).
fn floats(t: &TensorProto) -> OnnxResult<Vec<f32>> {
    if t.data_type != DataType::FLOAT as i32 {
        return Err(OnnxError::Invalid(format!("initializer {} is not float32", t.name)));
    }
    if !t.raw_data.is_empty() {
        if !t.raw_data.len().is_multiple_of(4) {
            return Err(OnnxError::Invalid(format!("initializer {} has a truncated raw_data", t.name)));
        }
        return Ok(t.raw_data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect());
    }
    Ok(t.float_data.clone())
}

fn tensor(name: String, dims: Vec<i64>, data_type: DataType, raw_data: Vec<u8>) -> TensorProto {
    TensorProto { name, dims, data_type: data_type as i32, raw_data, ..Default::default() }
}

fn node(op: &str, inputs: [&str; 3], output: &str, axis: Option<i64>) -> NodeProto {
    NodeProto {
        op_type: op.into(),
        name: format!("{output}_node"),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_string()],
        attribute: axis.map(|a| attr_int("axis", a)).into_iter().collect(),
        ..Default::default()
    }
}

/// Per-channel symmetric int8 weights: the int8 values and one scale per output channel.
pub fn quantize_weight(w: &[f32], channels: usize, levels: WeightLevels) -> (Vec<i8>, Vec<f32>) {
    let top = levels.top();
    let per = w.len() / channels.max(1);
    let mut q = Vec::with_capacity(w.len());
    let mut scales = Vec::with_capacity(channels);
    for c in w.chunks(per.max(1)) {
        let m = c.iter().fold(0f32, |m, v| m.max(v.abs()));
        let s = if m > 0.0 { m / top } else { 1.0 };
        q.extend(c.iter().map(|v| (v / s).round().clamp(-top, top) as i8));
        scales.push(s);
    }
    (q, scales)
}

/// The quantization of one activation: its scale and zero-point initializers, and the scale.
#[derive(Clone)]
struct ActParams {
    scale_name: String,
    zero_point_name: String,
    scale: f32,
}

/// Initializers added by the rewrite, and the quantization given to each activation so far.
#[derive(Default)]
struct Rewrite {
    initializers: Vec<TensorProto>,
    acts: HashMap<String, ActParams>,
    levels: WeightLevels,
}

/// How many levels the int8 weights use: all of them (`Full`, -127..127), or 7 bits (`Reduced`,
/// -63..63), which ONNX Runtime's x86 kernels need on CPUs without AVX-512 VNNI (AVX2 alone):
/// there a uint8 activation times a full-range int8 weight, summed in pairs, can overflow the
/// 16-bit intermediate (255 * 127 * 2 > 32767) and saturate, which halved the shipped int8
/// model's validation mIoU on such a CPU (docs in the model card).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WeightLevels {
    #[default]
    Full,
    Reduced,
}

impl WeightLevels {
    /// What the int8 model's [`key::INT8_WEIGHTS`] says of them.
    pub fn metadata_value(self) -> &'static str {
        match self {
            WeightLevels::Full => smoke_seg_infer::contract::INT8_WEIGHTS_FULL,
            WeightLevels::Reduced => smoke_seg_infer::contract::INT8_WEIGHTS_7BIT,
        }
    }

    fn top(self) -> f32 {
        match self {
            WeightLevels::Full => 127.0,
            WeightLevels::Reduced => 63.0,
        }
    }
}

impl Rewrite {
    /// `name -> name.q (uint8) -> name.dq` (the second only where something reads the floats).
    fn activation_pair(&mut self, name: &str, range: &Range, as_float: bool) -> Vec<NodeProto> {
        let (scale, zp) = range.uint8_params();
        let p =
            ActParams { scale_name: format!("{name}.q_scale"), zero_point_name: format!("{name}.q_zero_point"), scale };
        self.initializers.push(tensor(p.scale_name.clone(), vec![], DataType::FLOAT, scale.to_le_bytes().to_vec()));
        self.initializers.push(tensor(p.zero_point_name.clone(), vec![], DataType::UINT8, vec![zp]));
        let q = format!("{name}.q");
        let quantize = node("QuantizeLinear", [name, &p.scale_name, &p.zero_point_name], &q, None);
        self.acts.insert(name.to_string(), p);
        let mut nodes = vec![quantize];
        nodes.extend(as_float.then(|| self.dequantize(name)));
        nodes
    }

    /// `name.q -> name.dq` with the quantization registered for `name`.
    fn dequantize(&self, name: &str) -> NodeProto {
        let p = &self.acts[name];
        node("DequantizeLinear", [&format!("{name}.q"), &p.scale_name, &p.zero_point_name], &format!("{name}.dq"), None)
    }

    /// A `Resize` of `source`'s uint8 values into `out.q`, which shares `source`'s quantization.
    fn uint8_resize(&mut self, mut resize: NodeProto, source: &str, as_float: bool) -> OnnxResult<Vec<NodeProto>> {
        let p = self.acts.get(source).cloned().ok_or_else(|| {
            OnnxError::Invalid(format!("resize {} reads {source} before it is quantized", resize.name))
        })?;
        let out = resize.output[0].clone();
        resize.input[0] = format!("{source}.q");
        resize.output[0] = format!("{out}.q");
        self.acts.insert(out.clone(), p);
        let dequantize = as_float.then(|| self.dequantize(&out));
        Ok([resize].into_iter().chain(dequantize).collect())
    }

    /// Int8 weight (and int32 bias) initializers behind dequantize nodes for `conv`, whose
    /// weight and bias inputs are renamed to the dequantized values; `x` is the activation it
    /// reads (quantized by its producer, whose scale the bias takes).
    fn conv_weights(&mut self, g: &GraphProto, conv: &mut NodeProto, x: &str) -> OnnxResult<Vec<NodeProto>> {
        let w_t = initializer(g, &conv.input[1]).ok_or_else(|| OnnxError::Invalid("weight vanished".into()))?;
        let c = w_t.dims[0] as usize;
        let (q, scales) = quantize_weight(&floats(w_t)?, c, self.levels);
        let w = conv.input[1].clone();
        let names = [format!("{w}.int8"), format!("{w}.scale"), format!("{w}.zero_point"), format!("{w}.dq")];
        self.initializers.push(tensor(
            names[0].clone(),
            w_t.dims.clone(),
            DataType::INT8,
            q.iter().map(|v| *v as u8).collect(),
        ));
        self.initializers.push(tensor(names[1].clone(), vec![c as i64], DataType::FLOAT, le_bytes(&scales)));
        self.initializers.push(tensor(names[2].clone(), vec![c as i64], DataType::INT8, vec![0; c]));
        let mut nodes = vec![node("DequantizeLinear", [&names[0], &names[1], &names[2]], &names[3], Some(0))];
        conv.input[1] = names[3].clone();
        if let Some(b) = conv.input.get(2).filter(|b| !b.is_empty()).cloned() {
            let x_scale =
                self.acts.get(x).map(|p| p.scale).ok_or_else(|| {
                    OnnxError::Invalid(format!("convolution {} reads an unquantized input", conv.name))
                })?;
            let bias = floats(initializer(g, &b).ok_or_else(|| OnnxError::Invalid(format!("bias {b} is missing")))?)?;
            let b_scales: Vec<f32> = scales.iter().map(|s| s * x_scale).collect();
            let b_q: Vec<i32> = bias
                .iter()
                .zip(&b_scales)
                .map(|(v, s)| (v / s).round().clamp(i32::MIN as f32, i32::MAX as f32) as i32)
                .collect();
            let bn = [format!("{b}.int32"), format!("{b}.scale"), format!("{b}.zero_point"), format!("{b}.dq")];
            let bytes: Vec<u8> = b_q.iter().flat_map(|v| v.to_le_bytes()).collect();
            self.initializers.push(tensor(bn[0].clone(), vec![c as i64], DataType::INT32, bytes));
            self.initializers.push(tensor(bn[1].clone(), vec![c as i64], DataType::FLOAT, le_bytes(&b_scales)));
            self.initializers.push(tensor(bn[2].clone(), vec![c as i64], DataType::INT32, vec![0; 4 * c]));
            nodes.push(node("DequantizeLinear", [&bn[0], &bn[1], &bn[2]], &bn[3], Some(0)));
            conv.input[2] = bn[3].clone();
        }
        Ok(nodes)
    }
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Rewrites `model` by `plan` with the calibrated `ranges` of every planned activation. The
/// metadata's `smoke_seg.precision` becomes `int8`, and `smoke_seg.int8_weights` names the
/// weight levels (the node warns of full-range weights on CPUs whose kernels saturate on them).
pub fn quantize(
    model: &ModelProto,
    plan: &QuantPlan,
    ranges: &HashMap<String, Range>,
    levels: WeightLevels,
) -> OnnxResult<ModelProto> {
    let g = graph_of(model)?;
    let planned: HashSet<&str> = plan.activations.iter().map(String::as_str).collect();
    let convs: HashSet<usize> = plan.convs.iter().copied().collect();
    let range = |name: &str| {
        let source = plan.aliases.get(name).map_or(name, String::as_str);
        ranges.get(source).ok_or_else(|| OnnxError::Invalid(format!("no calibration range for tensor {source}")))
    };
    // Tensors some node reads as floats (all but a Shape and a uint8 Resize) need a dequantized copy.
    let reads_uint8 =
        |n: &NodeProto| n.op_type == "Shape" || n.output.first().is_some_and(|o| plan.aliases.contains_key(o));
    let as_float: HashSet<&str> =
        g.node.iter().filter(|n| !reads_uint8(n)).flat_map(|n| n.input.iter()).map(String::as_str).collect();
    let as_float = |name: &str| as_float.contains(name);
    let mut rw = Rewrite { levels, ..Default::default() };
    let mut nodes = Vec::with_capacity(g.node.len() * 2);
    for input in g.input.iter().filter(|i| planned.contains(i.name.as_str())) {
        nodes.extend(rw.activation_pair(&input.name, range(&input.name)?, as_float(&input.name)));
    }
    for (i, original) in g.node.iter().enumerate() {
        let mut n = original.clone();
        // A shape is the same in uint8: reading it there spares a dequantization.
        let suffix = if n.op_type == "Shape" { ".q" } else { ".dq" };
        for input in n.input.iter_mut().filter(|s| planned.contains(s.as_str())) {
            *input = format!("{input}{suffix}");
        }
        if convs.contains(&i) {
            nodes.extend(rw.conv_weights(g, &mut n, &original.input[0])?);
        }
        if let Some(source) = n.output.first().and_then(|o| plan.aliases.get(o)) {
            let out = n.output[0].clone();
            nodes.extend(rw.uint8_resize(n, source, as_float(&out))?);
            continue;
        }
        let outputs = n.output.clone();
        nodes.push(n);
        for out in outputs.iter().filter(|o| planned.contains(o.as_str())) {
            nodes.extend(rw.activation_pair(out, range(out)?, as_float(out)));
        }
    }
    let replaced: HashSet<&str> =
        plan.convs.iter().flat_map(|&i| g.node[i].input.iter().skip(1)).map(String::as_str).collect();
    let mut graph = g.clone();
    graph.node = nodes;
    graph.initializer.retain(|t| !replaced.contains(t.name.as_str()));
    graph.initializer.extend(rw.initializers);
    let mut out = model.clone();
    out.graph = protobuf::MessageField::some(graph);
    set_metadata(&mut out, key::PRECISION, "int8");
    set_metadata(&mut out, key::INT8_WEIGHTS, levels.metadata_value());
    Ok(out)
}

/// Sets (or adds) a metadata property.
pub fn set_metadata(model: &mut ModelProto, key: &str, value: &str) {
    match model.metadata_props.iter_mut().find(|p| p.key == key) {
        Some(p) => p.value = value.into(),
        None => model.metadata_props.push(StringStringEntryProto {
            key: key.into(),
            value: value.into(),
            ..Default::default()
        }),
    }
}

/// `model` with `tensors` added as float outputs of unknown shape (for calibration runs).
pub fn with_outputs(model: &ModelProto, tensors: &[String]) -> OnnxResult<ModelProto> {
    let mut out = model.clone();
    let g = out.graph.as_mut().ok_or_else(|| OnnxError::Invalid("the model has no graph".into()))?;
    for t in tensors {
        if !g.output.iter().any(|o| &o.name == t) {
            g.output.push(float_of_any_shape(t));
        }
    }
    Ok(out)
}

fn float_of_any_shape(name: &str) -> onnx_protobuf::ValueInfoProto {
    use onnx_protobuf::type_proto::{Tensor, Value};
    let tensor = Tensor { elem_type: DataType::FLOAT as i32, ..Default::default() };
    onnx_protobuf::ValueInfoProto {
        name: name.into(),
        type_: protobuf::MessageField::some(onnx_protobuf::TypeProto {
            value: Some(Value::TensorType(tensor)),
            ..Default::default()
        }),
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uint8_params_hold_zero_exactly_and_cover_the_range() {
        let r = Range { min: -1.0, max: 3.0 };
        let (s, z) = r.uint8_params();
        assert!((s - 4.0 / 255.0).abs() < 1e-7);
        assert_eq!(z, 64, "0 maps to an integer");
        assert!((s * (0.0 - z as f32) + 1.0).abs() < s, "the low end is representable");
        // ReLU6 outputs: zero point 0, so the activation folds into the quantization.
        assert_eq!(Range { min: 0.0, max: 6.0 }.uint8_params().1, 0);
        // a positive-only range is widened to hold 0
        assert_eq!(Range { min: 2.0, max: 4.0 }.uint8_params(), (4.0 / 255.0, 0));
        assert_eq!(Range::default().uint8_params(), (1.0, 0), "never observed");
    }

    #[test]
    fn weights_are_symmetric_per_output_channel() {
        let w = [0.5, -1.0, 0.25, 0.0, 0.02, -0.012, 0.0, 0.0];
        let (q, s) = quantize_weight(&w, 4, WeightLevels::Full);
        assert_eq!(q, vec![64, -127, 127, 0, 127, -76, 0, 0]);
        let (q7, s7) = quantize_weight(&w, 4, WeightLevels::Reduced);
        assert_eq!(q7, vec![31, -63, 63, 0, 63, -38, 0, 0], "0.5 / (1 / 63) is 31.4999 in f32");
        assert!((s7[0] - 1.0 / 63.0).abs() < 1e-9);
        assert!((s[0] - 1.0 / 127.0).abs() < 1e-9 && (s[2] - 0.02 / 127.0).abs() < 1e-9);
        assert_eq!(s[3], 1.0, "an all-zero channel keeps a valid scale");
        for (i, (&v, &q)) in w.iter().zip(&q).enumerate() {
            assert!((v - q as f32 * s[i / 2]).abs() <= s[i / 2] / 2.0 + 1e-9, "weight {i} within half a step");
        }
    }

    /// `x -> a -> relu -> b -> c -> y`: three 2-channel 1x1 convolutions with fp32 weights.
    fn three_convs() -> ModelProto {
        let conv = |name: &str, x: &str, y: &str| NodeProto {
            op_type: "Conv".into(),
            name: name.into(),
            input: vec![x.into(), format!("{name}.w")],
            output: vec![y.into()],
            ..Default::default()
        };
        let relu = NodeProto {
            op_type: "Relu".into(),
            input: vec!["a_out".into()],
            output: vec!["relu".into()],
            ..Default::default()
        };
        let weight = |name: &str| tensor(format!("{name}.w"), vec![2, 2, 1, 1], DataType::FLOAT, le_bytes(&[0.5; 4]));
        let graph = GraphProto {
            node: vec![conv("a", "x", "a_out"), relu, conv("b", "relu", "b_out"), conv("c", "b_out", "y")],
            initializer: vec![weight("a"), weight("b"), weight("c")],
            ..Default::default()
        };
        ModelProto { graph: protobuf::MessageField::some(graph), ..Default::default() }
    }

    #[test]
    fn the_last_convolutions_stay_fp32_when_asked() {
        let model = three_convs();
        let all = plan(&model, 0).expect("plan");
        assert_eq!(all.convs, vec![0, 2, 3]);
        assert!(all.kept_fp32.is_empty());
        assert_eq!(all.activations, vec!["x", "relu", "b_out", "y"]);
        let tail = plan(&model, 1).expect("plan");
        assert_eq!(tail.convs, vec![0, 2], "c, the last, is left out");
        assert_eq!(tail.kept_fp32, vec!["y"]);
        assert_eq!(tail.activations, vec!["x", "relu", "b_out"], "c's output is not quantized; its input is b's");
        let two = plan(&model, 2).expect("plan");
        assert_eq!((two.convs, two.kept_fp32), (vec![0], vec!["b_out".to_string(), "y".to_string()]));
        let e = plan(&model, 4).expect_err("more than the graph has").to_string();
        assert!(e.contains("4 convolutions") && e.contains("has 3"), "{e}");
    }

    #[test]
    fn a_model_without_a_graph_or_with_foreign_convolutions_is_refused() {
        assert!(plan(&ModelProto::default(), 0).is_err());
        let conv = NodeProto {
            op_type: "Conv".into(),
            name: "c".into(),
            input: vec!["x".into(), "w_from_elsewhere".into()],
            output: vec!["y".into()],
            ..Default::default()
        };
        let model = ModelProto {
            graph: protobuf::MessageField::some(GraphProto { node: vec![conv], ..Default::default() }),
            ..Default::default()
        };
        let e = plan(&model, 0).expect_err("refused").to_string();
        assert!(e.contains("convolution c") && e.contains("fp32 exports"), "{e}");
    }
}
