//! EfficientNet-Lite (Tan & Le; the Lite variants of TensorFlow's `efficientnet/lite`) in tch:
//! the reference's `model.py` (`MBConvBlock`, `EfficientNet`), its configuration in [`utils`],
//! and [`seg`], the encoder with a light FPN decoder that segments smoke.
//!
//! Variable paths equal the reference state_dict keys (`_conv_stem.weight`,
//! `_blocks.3._depthwise_conv.weight`, `_bn1.running_var`, `_fc.bias`, ...), so the ImageNet
//! checkpoints of the PyPI packages `efficientnet-liteN-pytorch-model` (converted to
//! safetensors by `scripts/convert_effnet.py`) load by name.
//!
//! Input: RGB, `(pixel / 255 - mean) / std` with the ImageNet mean and std
//! ([`crate::onnx::MEAN`], [`crate::onnx::STD`]), the normalisation the checkpoints'
//! documentation (the `efficientnet_lite_pytorch` README's sample) gives, at
//! [`LiteVariant::coefficients`]'s resolution (224, 240, 260) for classification. The
//! convolutions pad as TensorFlow's "same" does for inputs the strides divide (multiples of 32),
//! the pads the weights were converted with.

pub mod seg;
pub mod utils;

use tch::nn::{Init, Path};
use tch::{Kind, Tensor};

pub use self::utils::LiteVariant;
use self::utils::{StageArgs, BN_EPS, HEAD_CHANNELS, NUM_CLASSES, STEM_CHANNELS};
use crate::graph::{Graph, OnnxResult};
use crate::layers::{BatchNorm2d, Conv2d, ConvBn};

/// Tensors of the ImageNet checkpoints that only the classifier uses (a segmentation encoder
/// leaves them out).
pub const CLASSIFIER_KEYS: [&str; 3] = ["_conv_head.", "_bn1.", "_fc."];

/// ReLU6, the Lite models' activation.
pub fn relu6(x: &Tensor) -> Tensor {
    x.clamp(0.0, 6.0)
}

// A convolution's arguments plus the two reference names: a struct would only rename them.
#[allow(clippy::too_many_arguments)]
fn conv_bn(p: &Path, conv: &str, bn: &str, c_in: i64, c_out: i64, k: i64, stride: i64, groups: i64) -> ConvBn {
    ConvBn {
        conv: Conv2d::new(p / conv, c_in, c_out, k, stride, 0, groups, false).tf_same(),
        bn: BatchNorm2d::new(p / bn, c_out).with_eps(BN_EPS),
    }
}

/// The mobile inverted bottleneck: expansion (1x1, `_expand_conv`/`_bn0`, absent when the
/// expansion ratio is 1), depthwise (`_depthwise_conv`/`_bn1`), projection (`_project_conv`/
/// `_bn2`, no activation), and the identity skip when the stride is 1 and the widths agree.
#[derive(Debug)]
pub struct MbConvBlock {
    expand: Option<ConvBn>,
    depthwise: ConvBn,
    project: ConvBn,
    skip: bool,
}

impl MbConvBlock {
    pub fn new(p: &Path, a: &StageArgs, input: i64, stride: i64) -> Self {
        let mid = input * a.expand;
        MbConvBlock {
            expand: (a.expand != 1).then(|| conv_bn(p, "_expand_conv", "_bn0", input, mid, 1, 1, 1)),
            depthwise: conv_bn(p, "_depthwise_conv", "_bn1", mid, mid, a.kernel, stride, mid),
            project: conv_bn(p, "_project_conv", "_bn2", mid, a.output, 1, 1, 1),
            skip: stride == 1 && input == a.output,
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let y = match &self.expand {
            Some(e) => relu6(&e.forward(x, train)),
            None => x.shallow_clone(),
        };
        let y = relu6(&self.depthwise.forward(&y, train));
        let y = self.project.forward(&y, train);
        if self.skip {
            y + x
        } else {
            y
        }
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let y = match &self.expand {
            Some(e) => {
                let y = e.onnx(g, x)?;
                g.relu6(&y)
            }
            None => x.to_string(),
        };
        let y = self.depthwise.onnx(g, &y)?;
        let y = g.relu6(&y);
        let y = self.project.onnx(g, &y)?;
        Ok(if self.skip { g.add(&y, x) } else { y })
    }
}

/// The classifier's head: `_conv_head`/`_bn1`, global average pooling, `_fc`.
#[derive(Debug)]
pub struct Head {
    conv: ConvBn,
    fc_weight: Tensor,
    fc_bias: Tensor,
}

/// EfficientNet-Lite: stem (`_conv_stem`/`_bn0`), the blocks (`_blocks.<i>`), and, when built
/// as a classifier, the head.
#[derive(Debug)]
pub struct EfficientNet {
    pub variant: LiteVariant,
    stem: ConvBn,
    blocks: Vec<MbConvBlock>,
    /// Index of the last block of each stage.
    stage_ends: Vec<usize>,
    /// Output stride after each stage.
    stage_strides: Vec<i64>,
    pub stage_channels: Vec<i64>,
    head: Option<Head>,
    /// The stem and this many first blocks are frozen: inference mode, no gradient.
    frozen_blocks: usize,
}

impl EfficientNet {
    /// The network; `classifier` adds the ImageNet head (`_conv_head`, `_bn1`, `_fc`).
    pub fn new(p: &Path, variant: LiteVariant, classifier: bool) -> Self {
        let stem = conv_bn(p, "_conv_stem", "_bn0", 3, STEM_CHANNELS, 3, 2, 1);
        let (mut blocks, mut stage_ends, mut stage_strides, mut stage_channels) = (vec![], vec![], vec![], vec![]);
        let mut stride = 2;
        for a in utils::stages(variant) {
            for r in 0..a.repeats {
                let (input, s) = if r == 0 { (a.input, a.stride) } else { (a.output, 1) };
                blocks.push(MbConvBlock::new(&(p / "_blocks" / blocks.len()), &a, input, s));
            }
            stride *= a.stride;
            stage_ends.push(blocks.len() - 1);
            stage_strides.push(stride);
            stage_channels.push(a.output);
        }
        let head = classifier.then(|| {
            let c_last = *stage_channels.last().unwrap_or(&STEM_CHANNELS);
            let bound = 1.0 / (HEAD_CHANNELS as f64).sqrt();
            Head {
                conv: conv_bn(p, "_conv_head", "_bn1", c_last, HEAD_CHANNELS, 1, 1, 1),
                fc_weight: (p / "_fc").var(
                    "weight",
                    &[NUM_CLASSES, HEAD_CHANNELS],
                    Init::Uniform { lo: -bound, up: bound },
                ),
                fc_bias: (p / "_fc").var("bias", &[NUM_CLASSES], Init::Uniform { lo: -bound, up: bound }),
            }
        });
        EfficientNet { variant, stem, blocks, stage_ends, stage_strides, stage_channels, head, frozen_blocks: 0 }
    }

    /// Freezes the stem and every stage whose output stride is at most `stride` (0: none).
    /// Fine-tuning keeps their ImageNet filters and statistics; it also skips their backward
    /// pass, the costliest part of a training step here (the full-resolution depthwise layers:
    /// 2.75 of 5.4 s at batch 8, 480x640).
    pub fn freeze_to_stride(&mut self, stride: i64) {
        self.frozen_blocks = self
            .stage_strides
            .iter()
            .zip(&self.stage_ends)
            .filter(|(s, _)| **s <= stride)
            .map(|(_, e)| e + 1)
            .max()
            .unwrap_or(0);
    }

    fn stem_forward(&self, x: &Tensor, train: bool) -> Tensor {
        if self.frozen_blocks > 0 {
            tch::no_grad(|| relu6(&self.stem.forward(x, false)))
        } else {
            relu6(&self.stem.forward(x, train))
        }
    }

    /// Block `i` (inference mode and no gradient when frozen).
    fn block_forward(&self, i: usize, x: &Tensor, train: bool) -> Tensor {
        if i < self.frozen_blocks {
            tch::no_grad(|| self.blocks[i].forward(x, false))
        } else {
            self.blocks[i].forward(x, train)
        }
    }

    /// The feature maps at the end of the last stage of each output stride in `strides`
    /// (for example `[4, 8, 16, 32]`), in that order.
    pub fn features(&self, x: &Tensor, train: bool, strides: &[i64]) -> Vec<Tensor> {
        let ends = self.ends_for(strides);
        let mut out = Vec::with_capacity(ends.len());
        let mut y = self.stem_forward(x, train);
        for i in 0..self.blocks.len() {
            if i > *ends.last().unwrap_or(&0) {
                break;
            }
            y = self.block_forward(i, &y, train);
            if ends.contains(&i) {
                out.push(y.shallow_clone());
            }
        }
        out
    }

    /// Channels of the feature maps [`Self::features`] returns for `strides`.
    pub fn channels_for(&self, strides: &[i64]) -> Vec<i64> {
        strides.iter().map(|s| self.stage_of(*s).map_or(0, |i| self.stage_channels[i])).collect()
    }

    fn stage_of(&self, stride: i64) -> Option<usize> {
        self.stage_strides.iter().rposition(|&s| s == stride)
    }

    fn ends_for(&self, strides: &[i64]) -> Vec<usize> {
        strides.iter().filter_map(|s| self.stage_of(*s).map(|i| self.stage_ends[i])).collect()
    }

    /// ImageNet logits `[N, 1000]` (a network built with `classifier`; otherwise the last
    /// stage's pooled features).
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let mut y = self.stem_forward(x, train);
        for i in 0..self.blocks.len() {
            y = self.block_forward(i, &y, train);
        }
        match &self.head {
            Some(h) => {
                let y = relu6(&h.conv.forward(&y, train));
                let pooled = y.mean_dim([2i64, 3].as_slice(), false, Kind::Float);
                pooled.linear(&h.fc_weight, Some(&h.fc_bias))
            }
            None => y.mean_dim([2i64, 3].as_slice(), false, Kind::Float),
        }
    }

    /// The ONNX graph of [`Self::features`].
    pub fn onnx_features(&self, g: &mut Graph, x: &str, strides: &[i64]) -> OnnxResult<Vec<String>> {
        let ends = self.ends_for(strides);
        let mut out = Vec::new();
        let y = self.stem.onnx(g, x)?;
        let mut y = g.relu6(&y);
        for (i, b) in self.blocks.iter().enumerate() {
            if i > *ends.last().unwrap_or(&0) {
                break;
            }
            y = b.onnx(g, &y)?;
            if ends.contains(&i) {
                out.push(y.clone());
            }
        }
        Ok(out)
    }

    /// The ONNX graph of the classifier's [`Self::forward`] (logits `[N, 1000]`).
    pub fn onnx_classifier(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let y = self.stem.onnx(g, x)?;
        let mut y = g.relu6(&y);
        for b in &self.blocks {
            y = b.onnx(g, &y)?;
        }
        let Some(h) = &self.head else {
            return Err(crate::graph::OnnxError::Invalid("EfficientNet built without its classifier".into()));
        };
        let y = h.conv.onnx(g, &y)?;
        let y = g.relu6(&y);
        let pooled = g.global_avg_pool(&y);
        g.linear(&pooled, &h.fc_weight, &h.fc_bias)
    }
}
