//! The EfficientNet-Lite configuration (the reference's `utils.py`): the variants' width and
//! depth coefficients, the per-stage block arguments and how they are scaled.
//!
//! Facts from the reference (`efficientnet_lite` in `utils.py`, after TensorFlow's
//! `efficientnet_lite_builder.py`): ReLU6 everywhere, no squeeze-excitation, BatchNorm
//! epsilon 1e-3, a fixed stem (32 channels) and head (1280 channels), and the first and last
//! stages keep their repeat counts; channel counts round to multiples of 8.

use std::fmt;
use std::str::FromStr;

/// The three Lite sizes whose ImageNet weights ship on PyPI.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LiteVariant {
    Lite0,
    Lite1,
    Lite2,
}

/// BatchNorm epsilon the weights were trained with.
pub const BN_EPS: f64 = 1e-3;
/// Stem and head widths (not scaled in the Lite models).
pub const STEM_CHANNELS: i64 = 32;
pub const HEAD_CHANNELS: i64 = 1280;
/// ImageNet classes of the pretrained classifier.
pub const NUM_CLASSES: i64 = 1000;

impl LiteVariant {
    pub const ALL: [LiteVariant; 3] = [LiteVariant::Lite0, LiteVariant::Lite1, LiteVariant::Lite2];

    /// `(width_coefficient, depth_coefficient, resolution)` of `efficientnet_params`. The
    /// resolution is the square input the ImageNet weights were evaluated at.
    pub fn coefficients(self) -> (f64, f64, i64) {
        match self {
            LiteVariant::Lite0 => (1.0, 1.0, 224),
            LiteVariant::Lite1 => (1.0, 1.1, 240),
            LiteVariant::Lite2 => (1.1, 1.2, 260),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            LiteVariant::Lite0 => "lite0",
            LiteVariant::Lite1 => "lite1",
            LiteVariant::Lite2 => "lite2",
        }
    }
}

impl fmt::Display for LiteVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for LiteVariant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().trim_start_matches("efficientnet-").trim_start_matches("efficientnet_") {
            "lite0" => Ok(LiteVariant::Lite0),
            "lite1" => Ok(LiteVariant::Lite1),
            "lite2" => Ok(LiteVariant::Lite2),
            other => Err(format!("unknown EfficientNet-Lite variant {other:?} (expected lite0, lite1 or lite2)")),
        }
    }
}

/// One stage of the reference's `blocks_args` (`r1_k3_s11_e1_i32_o16` and so on).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StageArgs {
    pub repeats: i64,
    pub kernel: i64,
    pub stride: i64,
    pub expand: i64,
    pub input: i64,
    pub output: i64,
}

/// The seven stages of EfficientNet-Lite0, before scaling.
pub const BASE_STAGES: [StageArgs; 7] = [
    StageArgs { repeats: 1, kernel: 3, stride: 1, expand: 1, input: 32, output: 16 },
    StageArgs { repeats: 2, kernel: 3, stride: 2, expand: 6, input: 16, output: 24 },
    StageArgs { repeats: 2, kernel: 5, stride: 2, expand: 6, input: 24, output: 40 },
    StageArgs { repeats: 3, kernel: 3, stride: 2, expand: 6, input: 40, output: 80 },
    StageArgs { repeats: 3, kernel: 5, stride: 1, expand: 6, input: 80, output: 112 },
    StageArgs { repeats: 4, kernel: 5, stride: 2, expand: 6, input: 112, output: 192 },
    StageArgs { repeats: 1, kernel: 3, stride: 1, expand: 6, input: 192, output: 320 },
];

/// `round_filters`: `filters · width`, rounded to a multiple of 8, never more than 10 % down.
pub fn round_filters(filters: i64, width: f64) -> i64 {
    let divisor = 8;
    let f = filters as f64 * width;
    let mut new = ((f + divisor as f64 / 2.0) as i64 / divisor * divisor).max(divisor);
    if (new as f64) < 0.9 * f {
        new += divisor;
    }
    new
}

/// `round_repeats`: `ceil(repeats · depth)`.
pub fn round_repeats(repeats: i64, depth: f64) -> i64 {
    (depth * repeats as f64).ceil() as i64
}

/// The variant's stages, scaled: widths by the width coefficient, repeats by the depth
/// coefficient except the first and last stages, the first stage's input fixed at the stem's 32.
pub fn stages(v: LiteVariant) -> Vec<StageArgs> {
    let (width, depth, _) = v.coefficients();
    let last = BASE_STAGES.len() - 1;
    BASE_STAGES
        .iter()
        .enumerate()
        .map(|(i, s)| StageArgs {
            repeats: if i == 0 || i == last { s.repeats } else { round_repeats(s.repeats, depth) },
            input: if i == 0 { STEM_CHANNELS } else { round_filters(s.input, width) },
            output: round_filters(s.output, width),
            ..*s
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lite_variants_have_the_reference_block_counts_and_widths() {
        let count = |v| stages(v).iter().map(|s| s.repeats).sum::<i64>();
        assert_eq!(count(LiteVariant::Lite0), 16);
        assert_eq!(count(LiteVariant::Lite1), 21);
        assert_eq!(count(LiteVariant::Lite2), 21);
        let widths: Vec<i64> = stages(LiteVariant::Lite2).iter().map(|s| s.output).collect();
        assert_eq!(widths, vec![16, 24, 48, 88, 120, 208, 352]);
    }
}
