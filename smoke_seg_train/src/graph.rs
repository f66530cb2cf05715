//! A small ONNX graph builder (opset 17) over the `onnx-protobuf` types: just the operators the
//! networks' inference paths (PIDNet, EfficientNet-Lite + FPN) need. Weights become raw
//! little-endian initializers, in float32 or (for `--fp16`) float16. A leaf: the networks write
//! themselves into it, and `onnx` (export, quantize, calibrate) builds on it.

use onnx_protobuf::attribute_proto::AttributeType;
use onnx_protobuf::tensor_proto::DataType;
use onnx_protobuf::{AttributeProto, NodeProto, TensorProto};
use tch::{Kind, Tensor};

/// Why a graph could not be built or written.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("reading a weight tensor from libtorch: {0}")]
    Tch(#[from] tch::TchError),
    #[error("encoding the ONNX model: {0}")]
    Protobuf(#[from] protobuf::Error),
    #[error("writing {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

pub type OnnxResult<T> = Result<T, OnnxError>;

/// Element type of the graph's floating-point values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F16,
}

impl Precision {
    pub fn data_type(self) -> DataType {
        match self {
            Precision::F32 => DataType::FLOAT,
            Precision::F16 => DataType::FLOAT16,
        }
    }
}

/// Nodes and initializers under construction. Every helper returns the name of its output.
pub struct Graph {
    pub nodes: Vec<NodeProto>,
    pub initializers: Vec<TensorProto>,
    pub precision: Precision,
    counter: usize,
    one: Option<String>,
}

pub(crate) fn attr_int(name: &str, v: i64) -> AttributeProto {
    AttributeProto { name: name.into(), i: v, type_: AttributeType::INT.into(), ..Default::default() }
}

fn attr_ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto { name: name.into(), ints: v.to_vec(), type_: AttributeType::INTS.into(), ..Default::default() }
}

fn attr_string(name: &str, v: &str) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        s: v.as_bytes().to_vec(),
        type_: AttributeType::STRING.into(),
        ..Default::default()
    }
}

impl Graph {
    pub fn new(precision: Precision) -> Self {
        Graph { nodes: Vec::new(), initializers: Vec::new(), precision, counter: 0, one: None }
    }

    fn fresh(&mut self, hint: &str) -> String {
        self.counter += 1;
        format!("{hint}_{}", self.counter)
    }

    /// Adds a node with one output and returns that output's name.
    pub fn node(&mut self, op: &str, inputs: &[&str], attributes: Vec<AttributeProto>) -> String {
        let out = self.fresh(op);
        self.node_named(op, inputs, attributes, &out);
        out
    }

    /// Adds a node whose single output has the given name.
    pub fn node_named(&mut self, op: &str, inputs: &[&str], attributes: Vec<AttributeProto>, output: &str) {
        let name = format!("{output}_node");
        self.nodes.push(NodeProto {
            op_type: op.into(),
            name,
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            attribute: attributes,
            ..Default::default()
        });
    }

    /// A floating-point initializer (in the graph's precision) from a libtorch tensor.
    pub fn float_initializer(&mut self, hint: &str, t: &Tensor, dims: &[i64]) -> OnnxResult<String> {
        let name = self.fresh(hint);
        let flat = t.detach().to_device(tch::Device::Cpu).contiguous().view([-1]);
        let raw_data = match self.precision {
            Precision::F32 => {
                let v = Vec::<f32>::try_from(&flat.to_kind(Kind::Float))?;
                v.iter().flat_map(|x| x.to_le_bytes()).collect()
            }
            Precision::F16 => {
                let v = Vec::<half::f16>::try_from(&flat.to_kind(Kind::Half))?;
                v.iter().flat_map(|x| x.to_le_bytes()).collect()
            }
        };
        self.initializers.push(TensorProto {
            name: name.clone(),
            dims: dims.to_vec(),
            data_type: self.precision.data_type() as i32,
            raw_data,
            ..Default::default()
        });
        Ok(name)
    }

    /// A 1-D int64 initializer.
    pub fn int64_initializer(&mut self, hint: &str, values: &[i64]) -> String {
        let name = self.fresh(hint);
        self.initializers.push(TensorProto {
            name: name.clone(),
            dims: vec![values.len() as i64],
            data_type: DataType::INT64 as i32,
            int64_data: values.to_vec(),
            ..Default::default()
        });
        name
    }

    pub fn conv(
        &mut self,
        x: &str,
        w: &Tensor,
        b: Option<&Tensor>,
        stride: i64,
        pads: [i64; 4],
        groups: i64,
    ) -> OnnxResult<String> {
        let size = w.size();
        let (k_h, k_w) = (size[2], size[3]);
        let w_name = self.float_initializer("weight", w, &size)?;
        let mut inputs = vec![x.to_string(), w_name];
        if let Some(b) = b {
            inputs.push(self.float_initializer("bias", b, &[size[0]])?);
        }
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        Ok(self.node(
            "Conv",
            &inputs,
            vec![
                attr_ints("kernel_shape", &[k_h, k_w]),
                attr_ints("strides", &[stride, stride]),
                attr_ints("pads", &pads),
                attr_ints("dilations", &[1, 1]),
                attr_int("group", groups),
            ],
        ))
    }

    /// An inference-mode BatchNorm folded into a per-channel `x * scale + shift`.
    pub fn batch_norm(
        &mut self,
        x: &str,
        weight: &Tensor,
        bias: &Tensor,
        mean: &Tensor,
        var: &Tensor,
        eps: f64,
    ) -> OnnxResult<String> {
        let (scale, shift) = tch::no_grad(|| {
            let scale = weight / (var + eps).sqrt();
            let shift = bias - mean * &scale;
            (scale, shift)
        });
        let c = scale.size()[0];
        let s = self.float_initializer("bn_scale", &scale, &[c, 1, 1])?;
        let t = self.float_initializer("bn_shift", &shift, &[c, 1, 1])?;
        let y = self.node("Mul", &[x, &s], vec![]);
        Ok(self.node("Add", &[&y, &t], vec![]))
    }

    pub fn relu(&mut self, x: &str) -> String {
        self.node("Relu", &[x], vec![])
    }

    /// ReLU6 (`min(max(x, 0), 6)`) as `Clip`.
    pub fn relu6(&mut self, x: &str) -> String {
        let lo = self.float_scalar("zero", 0.0);
        let hi = self.float_scalar("six", 6.0);
        self.node("Clip", &[x, &lo, &hi], vec![])
    }

    /// `x · wᵀ + b` for `x` of `[N, C, 1, 1]` (pooled) or `[N, C]`: `Flatten` then `Gemm`.
    pub fn linear(&mut self, x: &str, w: &Tensor, b: &Tensor) -> OnnxResult<String> {
        let flat = self.node("Flatten", &[x], vec![attr_int("axis", 1)]);
        let w_name = self.float_initializer("fc_weight", w, &w.size())?;
        let b_name = self.float_initializer("fc_bias", b, &b.size())?;
        Ok(self.node("Gemm", &[&flat, &w_name, &b_name], vec![attr_int("transB", 1)]))
    }

    pub fn sigmoid(&mut self, x: &str) -> String {
        self.node("Sigmoid", &[x], vec![])
    }

    pub fn add(&mut self, a: &str, b: &str) -> String {
        self.node("Add", &[a, b], vec![])
    }

    pub fn mul(&mut self, a: &str, b: &str) -> String {
        self.node("Mul", &[a, b], vec![])
    }

    /// A scalar floating-point constant in the graph's precision.
    pub fn float_scalar(&mut self, hint: &str, value: f32) -> String {
        let name = self.fresh(hint);
        let raw_data = match self.precision {
            Precision::F32 => value.to_le_bytes().to_vec(),
            Precision::F16 => half::f16::from_f32(value).to_le_bytes().to_vec(),
        };
        self.initializers.push(TensorProto {
            name: name.clone(),
            dims: vec![],
            data_type: self.precision.data_type() as i32,
            raw_data,
            ..Default::default()
        });
        name
    }

    /// `1 - x`.
    pub fn one_minus(&mut self, x: &str) -> String {
        let one = match &self.one {
            Some(one) => one.clone(),
            None => {
                let one = self.float_scalar("one", 1.0);
                self.one = Some(one.clone());
                one
            }
        };
        self.node("Sub", &[&one, x], vec![])
    }

    /// `(1 - s) * a + s * b`, the gated fusion of PagFM and Bag.
    pub fn gate(&mut self, s: &str, a: &str, b: &str) -> String {
        let one_minus = self.one_minus(s);
        let left = self.mul(&one_minus, a);
        let right = self.mul(s, b);
        self.add(&left, &right)
    }

    pub fn concat(&mut self, xs: &[String]) -> String {
        let inputs: Vec<&str> = xs.iter().map(String::as_str).collect();
        self.node("Concat", &inputs, vec![attr_int("axis", 1)])
    }

    /// Sum over channels, keeping the dimension: `(N, C, H, W) -> (N, 1, H, W)`.
    pub fn reduce_sum_channels(&mut self, x: &str) -> String {
        let axes = self.int64_initializer("axes", &[1]);
        self.node("ReduceSum", &[x, &axes], vec![attr_int("keepdims", 1)])
    }

    /// `AvgPool2d(kernel, stride, padding)` with PyTorch's defaults (count_include_pad, floor).
    pub fn avg_pool(&mut self, x: &str, kernel: i64, stride: i64, pad: i64) -> String {
        self.node(
            "AveragePool",
            &[x],
            vec![
                attr_ints("kernel_shape", &[kernel, kernel]),
                attr_ints("strides", &[stride, stride]),
                attr_ints("pads", &[pad, pad, pad, pad]),
                attr_int("count_include_pad", 1),
                attr_int("ceil_mode", 0),
            ],
        )
    }

    pub fn global_avg_pool(&mut self, x: &str) -> String {
        self.node("GlobalAveragePool", &[x], vec![])
    }

    /// `Shape(x)[start..end]`.
    pub fn shape(&mut self, x: &str, start: i64, end: i64) -> String {
        self.node("Shape", &[x], vec![attr_int("start", start), attr_int("end", end)])
    }

    /// Bilinear resize (align_corners = false) of `x` to the 1-D int64 `[H, W]` value `hw`.
    pub fn resize_to_hw(&mut self, x: &str, hw: &str) -> String {
        let nc = self.shape(x, 0, 2);
        let sizes = self.node("Concat", &[&nc, hw], vec![attr_int("axis", 0)]);
        self.node(
            "Resize",
            &[x, "", "", &sizes],
            vec![attr_string("mode", "linear"), attr_string("coordinate_transformation_mode", "pytorch_half_pixel")],
        )
    }

    /// Bilinear resize of `x` to the spatial size of `like`.
    pub fn resize_like(&mut self, x: &str, like: &str) -> String {
        let hw = self.shape(like, 2, 4);
        self.resize_to_hw(x, &hw)
    }
}
