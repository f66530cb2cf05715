//! The primitives every network part is made of (PIDNet's and EfficientNet-Lite's alike, as
//! candle-nn is to candle's models), with reference (PyTorch) variable names:
//! a 2-D convolution (`weight`, optional `bias`) and a BatchNorm2d (`weight`, `bias`,
//! `running_mean`, `running_var`, `num_batches_tracked`).
//!
//! Each primitive runs in tch (`forward`) and writes itself into an ONNX graph (`onnx`), so a
//! module's two paths sit side by side and cannot drift apart.

use std::cell::Cell;

use tch::nn::{Init, Path};
use tch::{Kind, Tensor};

use crate::graph::{Graph, OnnxResult};

/// BatchNorm momentum of the reference (`bn_mom = 0.1`) and PyTorch's default epsilon.
pub const BN_MOMENTUM: f64 = 0.1;
pub const BN_EPS: f64 = 1e-5;

thread_local! {
    static BF16_CONVS: Cell<bool> = const { Cell::new(false) };
    static CHANNELS_LAST: Cell<bool> = const { Cell::new(false) };
}

/// Runs every convolution of this thread's forward passes in bfloat16 (`true`) or float32.
/// Mixed precision as autocast does it: the convolution's input, weight and bias are cast to
/// bf16 and its output stays bf16; weights (the fp32 masters), BatchNorm parameters and
/// statistics, the optimiser and the losses stay fp32 (BatchNorm takes a bf16 input with fp32
/// parameters). Per thread, so parallel tests and tools do not see each other's setting.
pub fn set_bf16_convolutions(on: bool) {
    BF16_CONVS.with(|c| c.set(on));
}

pub fn bf16_convolutions() -> bool {
    BF16_CONVS.with(|c| c.get())
}

/// Feeds this thread's bf16 convolutions channels-last (NHWC) weights, and the networks an
/// NHWC input, which oneDNN's convolutions keep. Measured here (2 cores, batch 8, 480x640):
/// PIDNet-S 1.78 -> 1.27 s a step; EfficientNet-Lite0 + FPN slower (its depthwise backward).
pub fn set_channels_last(on: bool) {
    CHANNELS_LAST.with(|c| c.set(on));
}

pub fn channels_last_enabled() -> bool {
    CHANNELS_LAST.with(|c| c.get())
}

/// The same 4-D tensor in channels-last (NHWC) memory order, shape unchanged.
pub fn channels_last(x: &Tensor) -> Tensor {
    x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

/// `nn.Conv2d` with PIDNet's initialisation (Kaiming normal, fan_out, ReLU gain).
#[derive(Debug)]
pub struct Conv2d {
    pub weight: Tensor,
    pub bias: Option<Tensor>,
    pub stride: i64,
    pub padding: i64,
    /// Extra zero rows and columns at the bottom and right (TensorFlow's "same" padding of a
    /// strided convolution on an even input: EfficientNet); 0 for PIDNet.
    pub pad_end: i64,
    pub groups: i64,
}

impl Conv2d {
    // The arguments of PyTorch's `nn.Conv2d`, in its order: a struct would only rename them.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        p: Path,
        c_in: i64,
        c_out: i64,
        kernel: i64,
        stride: i64,
        padding: i64,
        groups: i64,
        bias: bool,
    ) -> Self {
        let weight = p.var(
            "weight",
            &[c_out, c_in / groups, kernel, kernel],
            Init::Kaiming {
                dist: tch::nn::init::NormalOrUniform::Normal,
                fan: tch::nn::init::FanInOut::FanOut,
                non_linearity: tch::nn::init::NonLinearity::ReLU,
            },
        );
        // PyTorch's default bias init: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
        let bound = 1.0 / ((c_in / groups * kernel * kernel) as f64).sqrt();
        let bias = bias.then(|| p.var("bias", &[c_out], Init::Uniform { lo: -bound, up: bound }));
        Conv2d { weight, bias, stride, padding, pad_end: 0, groups }
    }

    /// A bias-free convolution, the reference's default inside the network.
    pub fn no_bias(p: Path, c_in: i64, c_out: i64, kernel: i64, stride: i64, padding: i64) -> Self {
        Self::new(p, c_in, c_out, kernel, stride, padding, 1, false)
    }

    /// TensorFlow's "same" padding for an input whose size the stride divides: `k - stride` zero
    /// rows (and columns) in all, half at the top (left), the odd one at the bottom (right).
    /// The EfficientNet-Lite weights were converted with exactly these pads (input 224).
    pub fn tf_same(mut self) -> Self {
        let k = self.weight.size()[2];
        let total = (k - self.stride).max(0);
        self.padding = total / 2;
        self.pad_end = total - total / 2 - self.padding;
        self
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        let (p, e) = (self.padding, self.pad_end);
        let padded;
        let (x, padding) = if e > 0 {
            padded = x.constant_pad_nd([p, p + e, p, p + e]);
            (&padded, 0)
        } else {
            (x, p)
        };
        if bf16_convolutions() {
            let k = Kind::BFloat16;
            let b = self.bias.as_ref().map(|b| b.to_kind(k));
            let mut w = self.weight.to_kind(k);
            if channels_last_enabled() {
                w = channels_last(&w);
            }
            x.to_kind(k).conv2d(&w, b.as_ref(), [self.stride], [padding], [1], self.groups)
        } else {
            x.conv2d(&self.weight, self.bias.as_ref(), [self.stride], [padding], [1], self.groups)
        }
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        g.conv(x, &self.weight, self.bias.as_ref(), self.stride, self.pads(), self.groups)
    }

    /// ONNX `pads`: top, left, bottom, right.
    pub fn pads(&self) -> [i64; 4] {
        let (p, e) = (self.padding, self.pad_end);
        [p, p, p + e, p + e]
    }
}

/// `nn.BatchNorm2d(momentum=0.1)`. In training mode it normalises with batch statistics and
/// updates the running ones, as PyTorch does.
#[derive(Debug)]
pub struct BatchNorm2d {
    pub weight: Tensor,
    pub bias: Tensor,
    pub running_mean: Tensor,
    pub running_var: Tensor,
    pub num_batches_tracked: Tensor,
    /// PyTorch's default 1e-5 ([`BN_EPS`]); EfficientNet-Lite's weights were trained with 1e-3.
    pub eps: f64,
}

impl BatchNorm2d {
    pub fn new(p: Path, channels: i64) -> Self {
        let weight = p.var("weight", &[channels], Init::Const(1.0));
        let bias = p.var("bias", &[channels], Init::Const(0.0));
        let running_mean = p.zeros_no_train("running_mean", &[channels]);
        let running_var = p.ones_no_train("running_var", &[channels]);
        let num_batches_tracked = p.add("num_batches_tracked", Tensor::zeros([], (Kind::Int64, p.device())), false);
        BatchNorm2d { weight, bias, running_mean, running_var, num_batches_tracked, eps: BN_EPS }
    }

    pub fn with_eps(mut self, eps: f64) -> Self {
        self.eps = eps;
        self
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        if train {
            tch::no_grad(|| {
                let _ = self.num_batches_tracked.shallow_clone().g_add_scalar_(1);
            });
        }
        x.batch_norm(
            Some(&self.weight),
            Some(&self.bias),
            Some(&self.running_mean),
            Some(&self.running_var),
            train,
            BN_MOMENTUM,
            self.eps,
            false,
        )
    }

    /// Per-channel `(scale, shift)` of this BatchNorm in inference mode: `y = x * scale + shift`.
    pub fn inference_affine(&self) -> (Tensor, Tensor) {
        tch::no_grad(|| {
            let scale = &self.weight / (&self.running_var + self.eps).sqrt();
            let shift = &self.bias - &self.running_mean * &scale;
            (scale, shift)
        })
    }

    /// A stand-alone BatchNorm (one not after a convolution: the pre-activation ones of the
    /// heads and pyramid pooling) as an ONNX `BatchNormalization`.
    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        g.batch_norm(x, &self.weight, &self.bias, &self.running_mean, &self.running_var, self.eps)
    }
}

/// A convolution followed by a BatchNorm (`nn.Sequential(conv, bn)` or a block's `convN`/`bnN`
/// pair). Exported with the BatchNorm folded into the convolution.
#[derive(Debug)]
pub struct ConvBn {
    pub conv: Conv2d,
    pub bn: BatchNorm2d,
}

impl ConvBn {
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        self.bn.forward(&self.conv.forward(x), train)
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let (w, b) = tch::no_grad(|| {
            let (scale, shift) = self.bn.inference_affine();
            let w = &self.conv.weight * scale.view([-1, 1, 1, 1]);
            let b = match &self.conv.bias {
                Some(bias) => bias * &scale + shift,
                None => shift,
            };
            (w, b)
        });
        g.conv(x, &w, Some(&b), self.conv.stride, self.conv.pads(), self.conv.groups)
    }
}

/// `nn.Sequential(Conv2d(bias=False), BatchNorm2d)` with the reference's `.0`/`.1` names.
pub fn conv_bn_seq(p: &Path, c_in: i64, c_out: i64, kernel: i64, stride: i64, padding: i64) -> ConvBn {
    ConvBn {
        conv: Conv2d::no_bias(p / "0", c_in, c_out, kernel, stride, padding),
        bn: BatchNorm2d::new(p / "1", c_out),
    }
}

/// `nn.Sequential(BatchNorm2d, ReLU, Conv2d(bias=False))`: the pre-activation unit of the
/// pyramid pooling modules and `Bag`, names `.0` and `.2`.
#[derive(Debug)]
pub struct BnReluConv {
    pub bn: BatchNorm2d,
    pub conv: Conv2d,
}

impl BnReluConv {
    pub fn new(p: &Path, c_in: i64, c_out: i64, kernel: i64, padding: i64, groups: i64) -> Self {
        BnReluConv {
            bn: BatchNorm2d::new(p / "0", c_in),
            conv: Conv2d::new(p / "2", c_in, c_out, kernel, 1, padding, groups, false),
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        self.conv.forward(&self.bn.forward(x, train).relu())
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let y = self.bn.onnx(g, x)?;
        let y = g.relu(&y);
        self.conv.onnx(g, &y)
    }
}

/// Bilinear resize with `align_corners = false`, the reference's interpolation everywhere.
pub fn upsample(x: &Tensor, h: i64, w: i64) -> Tensor {
    x.upsample_bilinear2d([h, w], false, None, None)
}
