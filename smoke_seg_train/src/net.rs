//! The networks a run can train: PIDNet S/M/L ([`crate::pidnet`]) or an EfficientNet-Lite
//! encoder with an FPN decoder ([`crate::effnet::seg`]). One forward, one loss, one export.

use std::fmt;
use std::str::FromStr;

use tch::nn::Path;
use tch::{Kind, Tensor};

use crate::effnet::seg::LiteSeg;
use crate::effnet::LiteVariant;
use crate::graph::{Graph, OnnxResult};
use crate::pidnet::{PidNet, PidNetOutput, Variant};

/// A network's architecture, as written in checkpoints (`smoke_seg.variant`) and on the
/// command line: `s`, `m`, `l` (PIDNet) or `lite0`, `lite1`, `lite2` (EfficientNet-Lite + FPN).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Arch {
    Pid(Variant),
    Lite(LiteVariant),
}

impl Arch {
    /// `PIDNet-S`, `EfficientNet-Lite0+FPN`.
    pub fn title(self) -> String {
        match self {
            Arch::Pid(v) => format!("PIDNet-{}", v.as_str().to_uppercase()),
            Arch::Lite(v) => format!("EfficientNet-L{}+FPN", &v.as_str()[1..]),
        }
    }
}

impl fmt::Display for Arch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Arch::Pid(v) => v.fmt(f),
            Arch::Lite(v) => v.fmt(f),
        }
    }
}

impl FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.to_ascii_lowercase().contains("lite") {
            s.parse().map(Arch::Lite)
        } else {
            s.parse().map(Arch::Pid).map_err(|e| format!("{e}, or lite0, lite1, lite2"))
        }
    }
}

impl TryFrom<String> for Arch {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Arch> for String {
    fn from(a: Arch) -> String {
        a.to_string()
    }
}

impl From<Variant> for Arch {
    fn from(v: Variant) -> Self {
        Arch::Pid(v)
    }
}

/// What the ONNX exporter needs of a network: its architecture and its inference graph.
pub trait OnnxNet {
    fn arch(&self) -> Arch;
    /// Writes the main logit's graph; `hw8` is the input's `[H/8, W/8]` (PIDNet's sizes).
    fn onnx(&self, g: &mut Graph, x: &str, hw8: &str) -> OnnxResult<String>;
}

impl OnnxNet for PidNet {
    fn arch(&self) -> Arch {
        Arch::Pid(self.variant)
    }
    fn onnx(&self, g: &mut Graph, x: &str, hw8: &str) -> OnnxResult<String> {
        PidNet::onnx(self, g, x, hw8)
    }
}

impl OnnxNet for Net {
    fn arch(&self) -> Arch {
        Net::arch(self)
    }
    fn onnx(&self, g: &mut Graph, x: &str, hw8: &str) -> OnnxResult<String> {
        Net::onnx(self, g, x, hw8)
    }
}

/// A built network.
// Built once per run and never moved in a loop: boxing the larger variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Net {
    Pid(PidNet),
    Lite(LiteSeg),
}

impl Net {
    /// Builds `arch` under `p`. `aux_heads`: PIDNet's training heads (the FPN has none).
    pub fn new(p: &Path, arch: Arch, aux_heads: bool) -> Self {
        match arch {
            Arch::Pid(v) => Net::Pid(PidNet::new(p, v, aux_heads)),
            Arch::Lite(v) => Net::Lite(LiteSeg::new(p, v)),
        }
    }

    pub fn arch(&self) -> Arch {
        match self {
            Net::Pid(n) => Arch::Pid(n.variant),
            Net::Lite(n) => Arch::Lite(n.variant),
        }
    }

    /// The logits (float32 whatever the convolutions ran in), at the network's output stride.
    pub fn forward(&self, x: &Tensor, train: bool) -> PidNetOutput {
        let f = |t: Tensor| t.to_kind(Kind::Float);
        let x = &input_layout(x);
        match self {
            Net::Pid(n) => {
                let o = n.forward(x, train);
                PidNetOutput { p_logit: o.p_logit.map(f), logit: f(o.logit), boundary_logit: o.boundary_logit.map(f) }
            }
            Net::Lite(n) => PidNetOutput { p_logit: None, logit: f(n.forward(x, train)), boundary_logit: None },
        }
    }

    /// A PIDNet's backbone feature maps at output strides 8 and 16 (training mode, as
    /// `--mimic` trains them); `None` for the FPN.
    pub fn mimic_features(&self, x: &Tensor) -> Option<[Tensor; 2]> {
        let Net::Pid(n) = self else { return None };
        Some(n.backbone_features(&input_layout(x), true))
    }

    /// Channels of [`Self::mimic_features`].
    pub fn mimic_channels(&self) -> Option<[i64; 2]> {
        match self {
            Net::Pid(n) => Some(n.backbone_channels()),
            Net::Lite(_) => None,
        }
    }

    /// Smoke probability at the input's size (inference mode, no gradient).
    pub fn smoke_prob(&self, x: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let size = x.size();
            crate::layers::upsample(&self.forward(x, false).logit, size[2], size[3]).sigmoid()
        })
    }

    /// Freezes an EfficientNet encoder's stem and stages up to output stride `stride` (ImageNet
    /// weights and BatchNorm statistics kept; they run without gradient). No-op for PIDNet.
    pub fn freeze_to_stride(&mut self, stride: i64) {
        if let Net::Lite(n) = self {
            n.encoder.freeze_to_stride(stride);
        }
    }

    /// The ONNX graph of the main logit; `hw8` is the input's `[H/8, W/8]` (PIDNet's sizes).
    pub fn onnx(&self, g: &mut Graph, x: &str, hw8: &str) -> OnnxResult<String> {
        match self {
            Net::Pid(n) => n.onnx(g, x, hw8),
            Net::Lite(n) => n.onnx(g, x),
        }
    }
}

/// The network input in the memory order the convolutions run in: channels-last when switched
/// on, else as given (a shallow copy).
fn input_layout(x: &Tensor) -> Tensor {
    if crate::layers::channels_last_enabled() {
        crate::layers::channels_last(x)
    } else {
        x.shallow_clone()
    }
}
