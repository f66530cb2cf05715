//! PIDNet (Xu et al., CVPR 2023) for binary smoke segmentation: the reference's
//! `models/pidnet.py` in tch. `model_utils` holds the parts (`models/model_utils.py`).
//!
//! Variable paths equal the reference state_dict keys (`conv1.0.weight`, `layer3.1.bn2.running_var`,
//! `spp.scale1.1.weight`, `seghead_p.conv2.bias`, ...), so converted PyTorch checkpoints load by
//! name. The auxiliary heads (`seghead_p`, `seghead_d`) exist only when built with `aux_heads`.

pub mod model_utils;

use std::fmt;
use std::str::FromStr;

use tch::nn::Path;
use tch::Tensor;

use self::model_utils::{Bag, BasicBlock, Bottleneck, Dappm, LightBag, PagFM, Pappm, SegmentHead};
use crate::graph::{Graph, OnnxResult};
use crate::layers::upsample;
use crate::layers::{conv_bn_seq, BatchNorm2d, Conv2d, ConvBn};

/// The three published sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    S,
    M,
    L,
}

impl Variant {
    pub const ALL: [Variant; 3] = [Variant::S, Variant::M, Variant::L];

    /// `(m, n, planes, ppm_planes, head_planes)` of `../shared/docs/pidnet.md`.
    pub fn config(self) -> PidNetConfig {
        match self {
            Variant::S => PidNetConfig { m: 2, n: 3, planes: 32, ppm_planes: 96, head_planes: 128 },
            Variant::M => PidNetConfig { m: 2, n: 3, planes: 64, ppm_planes: 96, head_planes: 128 },
            Variant::L => PidNetConfig { m: 3, n: 4, planes: 64, ppm_planes: 112, head_planes: 256 },
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Variant::S => "s",
            Variant::M => "m",
            Variant::L => "l",
        }
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().trim_start_matches("pidnet-").trim_start_matches("pidnet_") {
            "s" => Ok(Variant::S),
            "m" => Ok(Variant::M),
            "l" => Ok(Variant::L),
            other => Err(format!("unknown PIDNet variant {other:?} (expected s, m or l)")),
        }
    }
}

/// Widths and depths of one PIDNet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PidNetConfig {
    pub m: i64,
    pub n: i64,
    pub planes: i64,
    pub ppm_planes: i64,
    pub head_planes: i64,
}

/// The outputs of one forward pass, all at 1/8 of the input resolution.
#[derive(Debug)]
pub struct PidNetOutput {
    /// P-branch auxiliary logit (`seghead_p`), when built with auxiliary heads.
    pub p_logit: Option<Tensor>,
    /// The main smoke logit (`final_layer`), the inference output.
    pub logit: Tensor,
    /// D-branch boundary logit (`seghead_d`), when built with auxiliary heads.
    pub boundary_logit: Option<Tensor>,
}

/// A residual layer: the reference's `_make_layer` output (an `nn.Sequential` of blocks).
#[derive(Debug)]
enum Layer {
    Basic(Vec<BasicBlock>),
    Bottle(Vec<Bottleneck>),
}

impl Layer {
    /// `_make_layer(BasicBlock, ...)`: the last block of a multi-block layer has no final ReLU.
    fn basic(p: &Path, inplanes: i64, planes: i64, blocks: i64, stride: i64) -> Self {
        let mut v = vec![BasicBlock::new(&(p / "0"), inplanes, planes, stride, false)];
        for i in 1..blocks {
            v.push(BasicBlock::new(&(p / i), planes * BasicBlock::EXPANSION, planes, 1, i == blocks - 1));
        }
        Layer::Basic(v)
    }

    /// `_make_layer(Bottleneck, ...)`: Bottleneck's own default is no final ReLU, and the
    /// reference keeps it for the first block.
    fn bottleneck(p: &Path, inplanes: i64, planes: i64, blocks: i64, stride: i64) -> Self {
        let mut v = vec![Bottleneck::new(&(p / "0"), inplanes, planes, stride, true)];
        for i in 1..blocks {
            v.push(Bottleneck::new(&(p / i), planes * Bottleneck::EXPANSION, planes, 1, i == blocks - 1));
        }
        Layer::Bottle(v)
    }

    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let mut y = x.shallow_clone();
        match self {
            Layer::Basic(blocks) => blocks.iter().for_each(|b| y = b.forward(&y, train)),
            Layer::Bottle(blocks) => blocks.iter().for_each(|b| y = b.forward(&y, train)),
        }
        y
    }

    fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let mut y = x.to_string();
        match self {
            Layer::Basic(blocks) => {
                for b in blocks {
                    y = b.onnx(g, &y)?;
                }
            }
            Layer::Bottle(blocks) => {
                for b in blocks {
                    y = b.onnx(g, &y)?;
                }
            }
        }
        Ok(y)
    }
}

/// The D branch's first two stages differ between S/M (`m == 2`) and L.
// Network parts, built once: boxing the larger variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum DStage {
    /// `_make_single_layer(BasicBlock, ...)`: one block, no final ReLU, no index in its name.
    Single(BasicBlock),
    Layer(Layer),
}

impl DStage {
    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        match self {
            DStage::Single(b) => b.forward(x, train),
            DStage::Layer(l) => l.forward(x, train),
        }
    }

    fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        match self {
            DStage::Single(b) => b.onnx(g, x),
            DStage::Layer(l) => l.onnx(g, x),
        }
    }
}

// Network parts, built once: boxing the larger variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Spp {
    Pappm(Pappm),
    Dappm(Dappm),
}

// Network parts, built once: boxing the larger variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Fusion {
    Light(LightBag),
    Bag(Bag),
}

/// The stem: `conv1 = Sequential(Conv2d(bias), BN, ReLU, Conv2d(bias), BN, ReLU)`, 1/4 resolution.
#[derive(Debug)]
struct Stem {
    first: ConvBn,
    second: ConvBn,
}

/// PIDNet with a one-logit (smoke) output.
#[derive(Debug)]
pub struct PidNet {
    pub variant: Variant,
    conv1: Stem,
    layer1: Layer,
    layer2: Layer,
    layer3: Layer,
    layer4: Layer,
    layer5: Layer,
    compression3: ConvBn,
    compression4: ConvBn,
    pag3: PagFM,
    pag4: PagFM,
    layer3_: Layer,
    layer4_: Layer,
    layer5_: Layer,
    layer3_d: DStage,
    layer4_d: DStage,
    diff3: ConvBn,
    diff4: ConvBn,
    spp: Spp,
    dfm: Fusion,
    layer5_d: Layer,
    seghead_p: Option<SegmentHead>,
    seghead_d: Option<SegmentHead>,
    final_layer: SegmentHead,
}

/// Number of output classes: one smoke logit per pixel.
pub const NUM_CLASSES: i64 = 1;

impl PidNet {
    /// Builds the network under `p` (use the var store's root for reference names).
    /// `aux_heads` adds `seghead_p` and `seghead_d`, which training needs and inference does not.
    pub fn new(p: &Path, variant: Variant, aux_heads: bool) -> Self {
        let PidNetConfig { m, n, planes, ppm_planes, head_planes } = variant.config();
        // conv1 = Sequential(Conv2d[0], BN[1], ReLU[2], Conv2d[3], BN[4], ReLU[5])
        let stem_conv = |conv_idx: i64, bn_idx: i64, c_in: i64| ConvBn {
            conv: Conv2d::new(p / "conv1" / conv_idx, c_in, planes, 3, 2, 1, 1, true),
            bn: BatchNorm2d::new(p / "conv1" / bn_idx, planes),
        };
        let conv1 = Stem { first: stem_conv(0, 1, 3), second: stem_conv(3, 4, planes) };
        let (layer3_d, layer4_d, diff3, spp, dfm) = if m == 2 {
            (
                DStage::Single(BasicBlock::new(&(p / "layer3_d"), planes * 2, planes, 1, true)),
                DStage::Layer(Layer::bottleneck(&(p / "layer4_d"), planes, planes, 1, 1)),
                conv_bn_seq(&(p / "diff3"), planes * 4, planes, 3, 1, 1),
                Spp::Pappm(Pappm::new(&(p / "spp"), planes * 16, ppm_planes, planes * 4)),
                Fusion::Light(LightBag::new(&(p / "dfm"), planes * 4, planes * 4)),
            )
        } else {
            (
                DStage::Single(BasicBlock::new(&(p / "layer3_d"), planes * 2, planes * 2, 1, true)),
                DStage::Single(BasicBlock::new(&(p / "layer4_d"), planes * 2, planes * 2, 1, true)),
                conv_bn_seq(&(p / "diff3"), planes * 4, planes * 2, 3, 1, 1),
                Spp::Dappm(Dappm::new(&(p / "spp"), planes * 16, ppm_planes, planes * 4)),
                Fusion::Bag(Bag::new(&(p / "dfm"), planes * 4, planes * 4)),
            )
        };
        PidNet {
            variant,
            conv1,
            layer1: Layer::basic(&(p / "layer1"), planes, planes, m, 1),
            layer2: Layer::basic(&(p / "layer2"), planes, planes * 2, m, 2),
            layer3: Layer::basic(&(p / "layer3"), planes * 2, planes * 4, n, 2),
            layer4: Layer::basic(&(p / "layer4"), planes * 4, planes * 8, n, 2),
            layer5: Layer::bottleneck(&(p / "layer5"), planes * 8, planes * 8, 2, 2),
            compression3: conv_bn_seq(&(p / "compression3"), planes * 4, planes * 2, 1, 1, 0),
            compression4: conv_bn_seq(&(p / "compression4"), planes * 8, planes * 2, 1, 1, 0),
            pag3: PagFM::new(&(p / "pag3"), planes * 2, planes),
            pag4: PagFM::new(&(p / "pag4"), planes * 2, planes),
            layer3_: Layer::basic(&(p / "layer3_"), planes * 2, planes * 2, m, 1),
            layer4_: Layer::basic(&(p / "layer4_"), planes * 2, planes * 2, m, 1),
            layer5_: Layer::bottleneck(&(p / "layer5_"), planes * 2, planes * 2, 1, 1),
            layer3_d,
            layer4_d,
            diff3,
            diff4: conv_bn_seq(&(p / "diff4"), planes * 8, planes * 2, 3, 1, 1),
            spp,
            dfm,
            layer5_d: Layer::bottleneck(&(p / "layer5_d"), planes * 2, planes * 2, 1, 1),
            seghead_p: aux_heads.then(|| SegmentHead::new(&(p / "seghead_p"), planes * 2, head_planes, NUM_CLASSES)),
            seghead_d: aux_heads.then(|| SegmentHead::new(&(p / "seghead_d"), planes * 2, planes, 1)),
            final_layer: SegmentHead::new(&(p / "final_layer"), planes * 4, head_planes, NUM_CLASSES),
        }
    }

    /// The reference's `forward`. `x` is a normalised NCHW RGB batch; outputs are at
    /// `(H / 8, W / 8)`. `train` selects batch statistics in BatchNorm (and updates the running
    /// ones); the auxiliary outputs are computed whenever the heads exist.
    pub fn forward(&self, x: &Tensor, train: bool) -> PidNetOutput {
        let size = x.size();
        let (h8, w8) = (size[2] / 8, size[3] / 8);

        let x = self.conv1.second.forward(&self.conv1.first.forward(x, train).relu(), train).relu();
        let x = self.layer1.forward(&x, train);
        let x = self.layer2.forward(&x.relu(), train).relu();
        let x_ = self.layer3_.forward(&x, train);
        let x_d = self.layer3_d.forward(&x, train);

        let x = self.layer3.forward(&x, train).relu();
        let x_ = self.pag3.forward(&x_, &self.compression3.forward(&x, train), train);
        let x_d = x_d + upsample(&self.diff3.forward(&x, train), h8, w8);
        let temp_p = x_.shallow_clone();

        let x = self.layer4.forward(&x, train).relu();
        let x_ = self.layer4_.forward(&x_.relu(), train);
        let x_d = self.layer4_d.forward(&x_d.relu(), train);

        let x_ = self.pag4.forward(&x_, &self.compression4.forward(&x, train), train);
        let x_d = x_d + upsample(&self.diff4.forward(&x, train), h8, w8);
        let temp_d = x_d.shallow_clone();

        let x_ = self.layer5_.forward(&x_.relu(), train);
        let x_d = self.layer5_d.forward(&x_d.relu(), train);
        let x5 = self.layer5.forward(&x, train);
        let x = upsample(
            &match &self.spp {
                Spp::Pappm(s) => s.forward(&x5, train),
                Spp::Dappm(s) => s.forward(&x5, train),
            },
            h8,
            w8,
        );
        let fused = match &self.dfm {
            Fusion::Light(f) => f.forward(&x_, &x, &x_d, train),
            Fusion::Bag(f) => f.forward(&x_, &x, &x_d, train),
        };
        PidNetOutput {
            p_logit: self.seghead_p.as_ref().map(|h| h.forward(&temp_p, train)),
            logit: self.final_layer.forward(&fused, train),
            boundary_logit: self.seghead_d.as_ref().map(|h| h.forward(&temp_d, train)),
        }
    }

    /// The I-branch's feature maps at output strides 8 (`layer2`, after its ReLU) and 16
    /// (`layer3`, after its ReLU), as `forward` computes them, and nothing after: what
    /// `--mimic` trains.
    pub fn backbone_features(&self, x: &Tensor, train: bool) -> [Tensor; 2] {
        let x = self.conv1.second.forward(&self.conv1.first.forward(x, train).relu(), train).relu();
        let x = self.layer1.forward(&x, train);
        let s8 = self.layer2.forward(&x.relu(), train).relu();
        let s16 = self.layer3.forward(&s8, train).relu();
        [s8, s16]
    }

    /// Channels of [`Self::backbone_features`].
    pub fn backbone_channels(&self) -> [i64; 2] {
        let planes = self.variant.config().planes;
        [planes * 2, planes * 4]
    }

    /// Smoke probability at the input's resolution: `sigmoid(upsample(main logit))`, as the
    /// exported ONNX graph computes it. Inference mode, no gradient.
    pub fn smoke_prob(&self, x: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let size = x.size();
            upsample(&self.forward(x, false).logit, size[2], size[3]).sigmoid()
        })
    }

    /// Writes the inference path (main head only) into `g`; `x` is the normalised input and
    /// `hw8` a 1-D int64 value `[H / 8, W / 8]`. Returns the main logit at 1/8 resolution.
    pub fn onnx(&self, g: &mut Graph, x: &str, hw8: &str) -> OnnxResult<String> {
        let y = self.conv1.first.onnx(g, x)?;
        let y = g.relu(&y);
        let y = self.conv1.second.onnx(g, &y)?;
        let y = g.relu(&y);
        let y = self.layer1.onnx(g, &y)?;
        let y = g.relu(&y);
        let y = self.layer2.onnx(g, &y)?;
        let x = g.relu(&y);
        let x_ = self.layer3_.onnx(g, &x)?;
        let x_d = self.layer3_d.onnx(g, &x)?;

        let y = self.layer3.onnx(g, &x)?;
        let x = g.relu(&y);
        let c3 = self.compression3.onnx(g, &x)?;
        let x_ = self.pag3.onnx(g, &x_, &c3)?;
        let d3 = self.diff3.onnx(g, &x)?;
        let d3 = g.resize_to_hw(&d3, hw8);
        let x_d = g.add(&x_d, &d3);

        let y = self.layer4.onnx(g, &x)?;
        let x = g.relu(&y);
        let r = g.relu(&x_);
        let x_ = self.layer4_.onnx(g, &r)?;
        let r = g.relu(&x_d);
        let x_d = self.layer4_d.onnx(g, &r)?;

        let c4 = self.compression4.onnx(g, &x)?;
        let x_ = self.pag4.onnx(g, &x_, &c4)?;
        let d4 = self.diff4.onnx(g, &x)?;
        let d4 = g.resize_to_hw(&d4, hw8);
        let x_d = g.add(&x_d, &d4);

        let r = g.relu(&x_);
        let x_ = self.layer5_.onnx(g, &r)?;
        let r = g.relu(&x_d);
        let x_d = self.layer5_d.onnx(g, &r)?;
        let x5 = self.layer5.onnx(g, &x)?;
        let s = match &self.spp {
            Spp::Pappm(s) => s.onnx(g, &x5)?,
            Spp::Dappm(s) => s.onnx(g, &x5)?,
        };
        let x = g.resize_to_hw(&s, hw8);
        let fused = match &self.dfm {
            Fusion::Light(f) => f.onnx(g, &x_, &x, &x_d)?,
            Fusion::Bag(f) => f.onnx(g, &x_, &x, &x_d)?,
        };
        self.final_layer.onnx(g, &fused)
    }
}
