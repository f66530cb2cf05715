//! `LiteSeg`: an EfficientNet-Lite encoder (`encoder.*`, the reference names under a prefix,
//! so the ImageNet weights load into it) with a light FPN decoder (`decoder.*`) that gives one
//! smoke logit at 1/4 of the input resolution.
//!
//! Decoder: a 1x1 lateral convolution (+ BatchNorm, ReLU) to [`FPN_CHANNELS`] on the encoder's
//! outputs at strides 4, 8, 16 and 32; top-down, each coarser map is upsampled bilinearly and
//! added to the next; a 3x3 convolution (+ BatchNorm, ReLU) smooths the stride-4 sum and a 1x1
//! convolution with bias (`decoder.head`) makes the logit. Small objects (the smoke covers
//! 0.3 % of a median frame) keep the detail of stride 4 and the context of stride 32.

use tch::nn::Path;
use tch::Tensor;

use super::{EfficientNet, LiteVariant};
use crate::graph::{Graph, OnnxResult};
use crate::layers::upsample;
use crate::layers::{conv_bn_seq, Conv2d, ConvBn};

/// Width of every decoder map.
pub const FPN_CHANNELS: i64 = 64;
/// Encoder strides the decoder fuses, finest first.
pub const STRIDES: [i64; 4] = [4, 8, 16, 32];

/// The names of the encoder's parameters begin so (`encoder._conv_stem.weight`,
/// `encoder._blocks.0...`): the ImageNet weights' names behind this prefix (`--pretrained`).
pub const ENCODER_PREFIX: &str = "encoder.";

#[derive(Debug)]
pub struct LiteSeg {
    pub variant: LiteVariant,
    pub encoder: EfficientNet,
    lateral: Vec<ConvBn>,
    smooth: ConvBn,
    head: Conv2d,
}

impl LiteSeg {
    pub fn new(p: &Path, variant: LiteVariant) -> Self {
        let encoder = EfficientNet::new(&(p / ENCODER_PREFIX.trim_end_matches('.')), variant, false);
        let d = p / "decoder";
        let lateral = encoder
            .channels_for(&STRIDES)
            .into_iter()
            .enumerate()
            .map(|(i, c)| conv_bn_seq(&(&d / "lateral" / i), c, FPN_CHANNELS, 1, 1, 0))
            .collect();
        let smooth = conv_bn_seq(&(&d / "smooth"), FPN_CHANNELS, FPN_CHANNELS, 3, 1, 1);
        let head = Conv2d::new(&d / "head", FPN_CHANNELS, 1, 1, 1, 0, 1, true);
        LiteSeg { variant, encoder, lateral, smooth, head }
    }

    /// The smoke logit `[N, 1, H/4, W/4]`.
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let feats = self.encoder.features(x, train, &STRIDES);
        let mut top: Option<Tensor> = None;
        for (f, lat) in feats.iter().zip(&self.lateral).rev() {
            let l = lat.forward(f, train).relu();
            top = Some(match top {
                None => l,
                Some(t) => {
                    let s = l.size();
                    l + upsample(&t, s[2], s[3])
                }
            });
        }
        let Some(fused) = top else { return x.zeros_like() };
        self.head.forward(&self.smooth.forward(&fused, train).relu())
    }

    /// The ONNX graph of [`Self::forward`].
    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let feats = self.encoder.onnx_features(g, x, &STRIDES)?;
        let mut top: Option<String> = None;
        for (f, lat) in feats.iter().zip(&self.lateral).rev() {
            let l = lat.onnx(g, f)?;
            let l = g.relu(&l);
            top = Some(match top {
                None => l,
                Some(t) => {
                    let up = g.resize_like(&t, &l);
                    g.add(&l, &up)
                }
            });
        }
        let fused = top.ok_or_else(|| crate::graph::OnnxError::Invalid("an encoder without features".into()))?;
        let y = self.smooth.onnx(g, &fused)?;
        let y = g.relu(&y);
        self.head.onnx(g, &y)
    }
}
