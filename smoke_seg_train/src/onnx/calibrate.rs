//! Activation ranges for [`quantize`](super::quantize::quantize): the fp32 graph run by ONNX
//! Runtime over calibration images with every planned tensor exposed as an extra output.
//!
//! A [`RangeRule`] says how: each image contributes the minimum and maximum of a tensor
//! (`MinMax`, the default: the networks' activations are ReLU6-bounded almost everywhere, so
//! outliers cannot stretch a range far, and the rare strong responses that a clip would cut are
//! the smoke pixels the model exists to find), or the central `p` percent of its values
//! (`Percentile`), and a tensor's range is the union over the images; or (`Entropy`) a second
//! pass collects each tensor's histogram over that union and clips the range's longer side where
//! the uint8 grid loses the least information (the KL divergence of TensorRT's calibrator).

use std::collections::HashMap;
use std::path::Path;

use ndarray::Array4;
use onnx_protobuf::{Message, ModelProto};
use ort::session::Session;
use ort::value::TensorRef;

use super::export::INPUT_NAME;
use super::quantize::{with_outputs, Range};
use crate::graph::{OnnxError, OnnxResult};

fn ort_error(e: impl std::fmt::Display) -> OnnxError {
    OnnxError::Invalid(format!("ONNX Runtime, calibrating: {e}"))
}

/// The range one image gives a tensor: all its finite values (`None`) or the central `p` percent
/// of them, from the `(100 - p) / 2` to the `(100 + p) / 2` percentile.
pub fn image_range(values: impl Iterator<Item = f32>, percentile: Option<f32>) -> Range {
    let mut r = Range::default();
    let Some(p) = percentile else {
        r.observe(values);
        return r;
    };
    let mut v: Vec<f32> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return r;
    }
    let tail = ((1.0 - f64::from(p.clamp(0.0, 100.0)) / 100.0) / 2.0 * v.len() as f64).floor() as usize;
    let (lo_i, hi_i) = (tail.min(v.len() - 1), (v.len() - 1).saturating_sub(tail));
    let hi = *v.select_nth_unstable_by(hi_i, f32::total_cmp).1;
    let lo = *v.select_nth_unstable_by(lo_i.min(hi_i), f32::total_cmp).1;
    r.observe([lo, hi]);
    r
}

/// How a tensor's range is drawn from the calibration images.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum RangeRule {
    /// The union of each image's minimum and maximum.
    #[default]
    MinMax,
    /// The union of each image's central `p` percent.
    Percentile(f32),
    /// The min/max range with its longer side clipped where the KL divergence between the
    /// values' histogram and its uint8 quantization is least ([`entropy_clip`]).
    Entropy,
}

impl RangeRule {
    /// The rule in words, for the model's metadata.
    pub fn describe(self) -> String {
        match self {
            RangeRule::MinMax => "min/max".into(),
            RangeRule::Percentile(p) => format!("the central {p} % of each image's values"),
            RangeRule::Entropy => format!("min/max, the longer side clipped at least KL divergence ({BINS} bins)"),
        }
    }
}

/// Histogram bins of the entropy rule (TensorRT's 2048).
pub const BINS: usize = 2048;

/// Quantization levels of a uint8 activation.
const LEVELS: usize = 256;

/// The fp32 graph with `tensors` as outputs, in an ONNX Runtime session.
struct Probe {
    session: Session,
    inner: Vec<String>,
}

impl Probe {
    fn new(model: &ModelProto, tensors: &[String], ort_path: Option<&Path>, threads: usize) -> OnnxResult<Self> {
        let inner: Vec<String> = tensors.iter().filter(|t| t.as_str() != INPUT_NAME).cloned().collect();
        let bytes = with_outputs(model, &inner)?.write_to_bytes()?;
        let runtime = smoke_seg_infer::runtime::init_runtime(ort_path).map_err(ort_error)?;
        let session = Session::builder(&runtime.env)
            .map_err(ort_error)?
            .with_intra_threads(threads)
            .map_err(ort_error)?
            .commit_from_memory(&bytes)
            .map_err(ort_error)?;
        Ok(Probe { session, inner })
    }

    /// Runs one image and hands `visit` each tensor's values (the input's too).
    fn visit(
        &mut self,
        image: &Array4<f32>,
        mut visit: impl FnMut(&str, &mut dyn Iterator<Item = f32>),
    ) -> OnnxResult<()> {
        visit(INPUT_NAME, &mut image.iter().copied());
        let input = TensorRef::from_array_view(image.view()).map_err(ort_error)?;
        let outputs = self.session.run(ort::inputs![INPUT_NAME => input]).map_err(ort_error)?;
        for name in &self.inner {
            let values = outputs[name.as_str()].try_extract_array::<f32>().map_err(ort_error)?;
            visit(name, &mut values.iter().copied());
        }
        Ok(())
    }
}

/// The range of each of `tensors` over `images` (normalised NCHW batches), as `rule` draws it.
pub fn calibrate(
    model: &ModelProto,
    tensors: &[String],
    images: &[Array4<f32>],
    ort_path: Option<&Path>,
    threads: usize,
    rule: RangeRule,
) -> OnnxResult<HashMap<String, Range>> {
    let mut probe = Probe::new(model, tensors, ort_path, threads)?;
    let percentile = match rule {
        RangeRule::Percentile(p) => Some(p),
        RangeRule::MinMax | RangeRule::Entropy => None,
    };
    let mut ranges: HashMap<String, Range> = tensors.iter().map(|t| (t.clone(), Range::default())).collect();
    for image in images {
        probe.visit(image, |name, values| {
            if let Some(r) = ranges.get_mut(name) {
                let one = image_range(values, percentile);
                r.observe([one.min, one.max]);
            }
        })?;
    }
    if rule != RangeRule::Entropy {
        return Ok(ranges);
    }
    let mut hists: HashMap<String, Histogram> = ranges.iter().map(|(n, r)| (n.clone(), Histogram::new(*r))).collect();
    for image in images {
        probe.visit(image, |name, values| {
            if let Some(h) = hists.get_mut(name) {
                h.add(values);
            }
        })?;
    }
    Ok(hists.into_iter().map(|(n, h)| (n, h.entropy_range())).collect())
}

/// Whether a range of this width can be binned (finite and above 0).
fn spans(width: f32) -> bool {
    width.is_finite() && width > 0.0
}

/// A tensor's values counted in [`BINS`] bins over its range widened to hold 0 (the uint8
/// grid's range), so that 0 sits on a bin edge.
struct Histogram {
    lo: f32,
    hi: f32,
    counts: Vec<u64>,
}

impl Histogram {
    fn new(r: Range) -> Self {
        Histogram { lo: r.min.min(0.0), hi: r.max.max(0.0), counts: vec![0; BINS] }
    }

    fn add(&mut self, values: &mut dyn Iterator<Item = f32>) {
        let width = self.hi - self.lo;
        if !spans(width) {
            return;
        }
        let scale = BINS as f32 / width;
        for v in values.filter(|v| v.is_finite()) {
            let i = ((v - self.lo) * scale).floor().clamp(0.0, (BINS - 1) as f32) as usize;
            self.counts[i] += 1;
        }
    }

    /// The range with its longer side (from 0) clipped at the KL-optimal edge.
    fn entropy_range(&self) -> Range {
        let width = self.hi - self.lo;
        if !spans(width) || self.counts.iter().all(|&c| c == 0) {
            return Range { min: self.lo, max: self.hi };
        }
        let bin = width / BINS as f32;
        if self.hi >= -self.lo {
            // Clip the top: keep bins 0..k.
            let k = entropy_clip(&self.counts);
            Range { min: self.lo, max: self.lo + k as f32 * bin }
        } else {
            let mirrored: Vec<u64> = self.counts.iter().rev().copied().collect();
            let k = entropy_clip(&mirrored);
            Range { min: self.hi - k as f32 * bin, max: self.hi }
        }
    }
}

/// Candidate edges of [`entropy_clip`] are this many bins apart (and the last bin).
const STEP: usize = 4;

/// The number of leading bins of `hist` to keep, from [`LEVELS`] to all of them: for each
/// candidate k, P is the first k bins with everything beyond folded into the last, Q the first k
/// bins merged into [`LEVELS`] levels and spread back over each level's non-empty bins; the k
/// of least KL(P || Q) wins (ties: the widest).
pub fn entropy_clip(hist: &[u64]) -> usize {
    let n = hist.len();
    if n <= LEVELS {
        return n;
    }
    let mut best = (f64::INFINITY, n);
    let mut p = Vec::with_capacity(n);
    let mut q = Vec::with_capacity(n);
    // suffix[k]: the counts from bin k on, folded into the last kept bin.
    let mut suffix = vec![0u64; n + 1];
    for k in (0..n).rev() {
        suffix[k] = suffix[k + 1] + hist[k];
    }
    for k in (LEVELS..n).step_by(STEP).chain(std::iter::once(n)) {
        let tail = suffix[k];
        p.clear();
        p.extend(hist[..k].iter().map(|&c| c as f64));
        p[k - 1] += tail as f64;
        q.clear();
        q.resize(k, 0.0);
        for level in 0..LEVELS {
            let (a, b) = (level * k / LEVELS, (level + 1) * k / LEVELS);
            let bins = &hist[a..b];
            let total: u64 = bins.iter().sum();
            let filled = bins.iter().filter(|&&c| c > 0).count();
            if filled == 0 {
                continue;
            }
            let each = total as f64 / filled as f64;
            for (j, &c) in bins.iter().enumerate() {
                if c > 0 {
                    q[a + j] = each;
                }
            }
        }
        let kl = kl_divergence(&p, &q);
        if kl <= best.0 {
            best = (kl, k);
        }
    }
    best.1
}

/// KL(P || Q) of two unnormalised distributions over the same bins; a bin where P has mass and
/// Q none counts as Q holding a small share (1e-10 of its total), as calibrators smooth it.
fn kl_divergence(p: &[f64], q: &[f64]) -> f64 {
    let (sp, sq): (f64, f64) = (p.iter().sum(), q.iter().sum());
    if sp <= 0.0 || sq <= 0.0 {
        return f64::INFINITY;
    }
    p.iter()
        .zip(q)
        .filter(|(&pi, _)| pi > 0.0)
        .map(|(&pi, &qi)| {
            let (pn, qn) = (pi / sp, (qi / sq).max(1e-10));
            pn * (pn / qn).ln()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::{entropy_clip, image_range, Histogram, Range, BINS};

    #[test]
    fn a_percentile_range_leaves_out_the_tails_and_min_max_keeps_them() {
        let values: Vec<f32> = (0..1000).map(|i| i as f32).chain([1e6, f32::NAN]).collect();
        let all = image_range(values.iter().copied(), None);
        assert_eq!((all.min, all.max), (0.0, 1e6));
        let central = image_range(values.iter().copied(), Some(99.0));
        assert_eq!((central.min, central.max), (5.0, 995.0), "the outer 0.5 % of 1001 values each side");
        let one = image_range([3.0f32].into_iter(), Some(99.99));
        assert_eq!((one.min, one.max), (3.0, 3.0));
        assert_eq!(image_range(std::iter::empty(), Some(99.0)).min, f32::INFINITY);
    }

    #[test]
    fn entropy_clips_a_long_sparse_tail_and_keeps_a_range_the_values_fill() {
        // Counts decaying as exp(-bin / 60) (a ReLU's values) and 20 outliers in the last bin:
        // the clip lands where the counts have fallen to a few, far short of the outliers.
        let decaying =
            |scale: f64| -> Vec<u64> { (0..BINS).map(|i| (1e6 * (-(i as f64) / scale).exp()) as u64).collect() };
        let mut hist = decaying(60.0);
        hist[BINS - 1] += 20;
        let k = entropy_clip(&hist);
        assert!((500..=1000).contains(&k), "kept {k} bins");
        // Values that fill the range (decay over 300 bins): nothing to clip.
        assert_eq!(entropy_clip(&decaying(300.0)), BINS);
        // Through a histogram: exponential values (mean 1) and one at 600 clip the top to at most
        // a sixth of the range, keep the bottom at 0; a negative-dominated tensor clips its bottom.
        let n = 60_000;
        let exponential = || (0..n).map(move |i| -(((i as f32) + 0.5) / n as f32).ln());
        let mut h = Histogram::new(Range { min: 0.0, max: 600.0 });
        h.add(&mut exponential().chain([600.0]));
        let r = h.entropy_range();
        assert_eq!(r.min, 0.0);
        assert!(r.max > 11.0 && r.max < 100.0, "{r:?}");
        let mut h = Histogram::new(Range { min: -600.0, max: 1.0 });
        h.add(&mut exponential().map(|v| -v).chain([-600.0, 1.0]));
        let r = h.entropy_range();
        assert_eq!(r.max, 1.0);
        assert!(r.min < -11.0 && r.min > -100.0, "{r:?}");
    }
}
