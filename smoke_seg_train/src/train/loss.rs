//! Losses. Distillation: the four-term PIDNet loss (binary, as the method). Box supervision
//! (the `boxsup` teacher): BoxInst's projection and pairwise colour-affinity losses.
//!
//! Term order follows PIDNet's paper and code: l0 the P-branch auxiliary BCE, l1 the D-branch
//! boundary loss (class-balanced BCE, the reference's internal x20 is λ1 = 20), l2 the main BCE,
//! l3 the boundary-awareness (BAS) BCE where sigmoid(D) > t (normalised by the batch's pixels,
//! or by the selected ones: [`BasNorm`]).

use tch::{Kind, Reduction, Tensor};

use crate::pidnet::PidNetOutput;

/// What the boundary-awareness (BAS) sum over the pixels where sigmoid(D) > t is divided by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
pub enum BasNorm {
    /// All the batch's pixels: the method's code (its zeroed logits outside the selection add a
    /// constant, not a gradient). Stable from scratch.
    All,
    /// The selected pixels (a mean over them, as PIDNet's reference OHEM loss): the first few
    /// confident pixels weigh as much as a whole term, which can blow up a run from scratch;
    /// it also pushes the smoke's edges harder (the shipped student trained better with it).
    Selected,
}

impl BasNorm {
    /// Runs saved before the option existed used `selected`.
    fn selected() -> Self {
        BasNorm::Selected
    }
}

/// Weights of the distillation loss.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DistillWeights {
    /// λ0..λ3 (0 switches a term off).
    pub lambda: [f64; 4],
    /// BAS threshold t on sigmoid(boundary logit).
    pub t: f64,
    /// BCE positive weight of the segmentation terms.
    pub pos_weight: f64,
    #[serde(default = "BasNorm::selected")]
    pub bas_norm: BasNorm,
    /// Weight of the teacher's probabilities in the segmentation terms' targets
    /// (`--soft-targets`, [`segmentation_targets`]); 0: the thresholded masks alone.
    #[serde(default)]
    pub soft: f64,
}

impl Default for DistillWeights {
    fn default() -> Self {
        DistillWeights { lambda: [0.4, 20.0, 1.0, 1.0], t: 0.8, pos_weight: 2.5, bas_norm: BasNorm::All, soft: 0.0 }
    }
}

/// Weights of the box-supervision loss.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoxSupWeights {
    pub projection: f64,
    pub pairwise: f64,
    /// Colour similarity above which a neighbour pair counts (BoxInst: 0.3).
    pub affinity_threshold: f64,
    /// Neighbour spacing in pixels (BoxInst: 2).
    pub dilation: i64,
    /// Weight of the term towards background outside every box (0: off, BoxInst's choice): a
    /// BCE on those pixels plus [`outside_projection`], the max-projections of what is marked
    /// there. Box labels enclose all the smoke of an image, so these pixels are known
    /// background; it is the only term that teaches anything on a smokeless image.
    #[serde(default)]
    pub outside: f64,
}

impl Default for BoxSupWeights {
    fn default() -> Self {
        BoxSupWeights { projection: 1.0, pairwise: 1.0, affinity_threshold: 0.3, dilation: 2, outside: 0.0 }
    }
}

/// A total loss and its terms (for logging), as tensors.
pub struct LossTerms {
    pub total: Tensor,
    pub terms: Vec<(&'static str, Tensor)>,
}

impl LossTerms {
    /// The terms as numbers.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        self.terms.iter().map(|(n, t)| (*n, t.double_value(&[]))).collect()
    }
}

fn up(x: &Tensor, like: &Tensor) -> Tensor {
    let s = like.size();
    x.upsample_bilinear2d([s[2], s[3]], false, None, None)
}

fn bce(logit: &Tensor, target: &Tensor, pos_weight: f64) -> Tensor {
    let pw = Tensor::from_slice(&[pos_weight as f32]);
    logit.binary_cross_entropy_with_logits(target, None::<Tensor>, Some(pw), Reduction::Mean)
}

/// Class-balanced BCE of the reference's boundary loss: positives weighted by the negative
/// share of the batch and negatives by the positive share.
fn boundary_bce(logit: &Tensor, target: &Tensor) -> Tensor {
    let total = target.numel() as f64;
    let pos = target.sum(Kind::Float);
    let neg = Tensor::from(total as f32) - &pos;
    let weight: Tensor = target * (&neg / total) + (1.0 - target) * (&pos / total);
    logit.binary_cross_entropy_with_logits(target, Some(weight.detach()), None::<Tensor>, Reduction::Mean)
}

/// The targets of the segmentation terms (l0, l2, l3): the teacher's thresholded `masks`, or
/// with `soft` probabilities and weight `w` > 0, `(1 - w) masks + w soft`. BCE is linear in its
/// target, so this is the weighted sum of the BCE towards each (Hinton's soft and hard targets).
pub fn segmentation_targets(masks: &Tensor, soft: Option<&Tensor>, w: f64) -> Tensor {
    match soft {
        Some(p) if w > 0.0 => masks * (1.0 - w) + p * w,
        _ => masks.shallow_clone(),
    }
}

/// The four-term distillation loss on a forward pass with auxiliary heads. `masks` (the
/// segmentation targets, in [0, 1]: [`segmentation_targets`]) and `boundaries` (0/1) are
/// `[B, 1, H, W]` at the input's size.
pub fn distillation_loss(out: &PidNetOutput, masks: &Tensor, boundaries: &Tensor, w: &DistillWeights) -> LossTerms {
    let main = up(&out.logit, masks);
    let zero = || Tensor::zeros([], (Kind::Float, masks.device()));
    let l0 = match &out.p_logit {
        Some(p) if w.lambda[0] != 0.0 => bce(&up(p, masks), masks, w.pos_weight),
        _ => zero(),
    };
    let d = out.boundary_logit.as_ref().map(|d| up(d, masks));
    let l1 = match &d {
        Some(d) if w.lambda[1] != 0.0 => boundary_bce(d, boundaries),
        _ => zero(),
    };
    let l2 = if w.lambda[2] != 0.0 { bce(&main, masks, w.pos_weight) } else { zero() };
    let l3 = match &d {
        Some(d) if w.lambda[3] != 0.0 => {
            // Only where the boundary head is confident: the selection carries no gradient.
            let sel = d.detach().sigmoid().gt(w.t).to_kind(Kind::Float);
            let pw = Tensor::from_slice(&[w.pos_weight as f32]);
            match w.bas_norm {
                BasNorm::All => main.binary_cross_entropy_with_logits(masks, Some(sel), Some(pw), Reduction::Mean),
                BasNorm::Selected => {
                    let n = sel.sum(Kind::Float).clamp_min(1.0);
                    main.binary_cross_entropy_with_logits(masks, Some(sel), Some(pw), Reduction::Sum) / n
                }
            }
        }
        _ => zero(),
    };
    let total = &l0 * w.lambda[0] + &l1 * w.lambda[1] + &l2 * w.lambda[2] + &l3 * w.lambda[3];
    let [n0, n1, n2, n3] = DISTILL_TERMS;
    LossTerms { total, terms: vec![(n0, l0), (n1, l1), (n2, l2), (n3, l3)] }
}

/// The terms [`distillation_loss`] reports, in order.
pub const DISTILL_TERMS: [&str; 4] = ["l0_p", "l1_boundary", "l2_main", "l3_bas"];

/// The terms [`boxsup_loss`] reports with these weights, in order.
pub fn boxsup_terms(w: &BoxSupWeights) -> Vec<&'static str> {
    let mut names = vec!["projection", "projection_p", "pairwise"];
    if w.outside > 0.0 {
        names.push("outside");
    }
    names
}

/// Dice loss between max-projections of `prob` and `boxes` on one axis (`dim` 2 or 3), per image.
fn projection_dice(prob: &Tensor, boxes: &Tensor, dim: i64) -> Tensor {
    let p = prob.amax([dim], false).flatten(1, -1);
    let b = boxes.amax([dim], false).flatten(1, -1);
    let inter = (&p * &b).sum_dim_intlist([1i64].as_slice(), false, Kind::Float);
    let union = (&p * &p).sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
        + (&b * &b).sum_dim_intlist([1i64].as_slice(), false, Kind::Float);
    let dice: Tensor = (inter * 2.0 + 1e-5) / (union + 1e-5);
    let loss: Tensor = 1.0 - dice;
    loss.mean(Kind::Float)
}

/// BoxInst's projection loss: the mask's max-projection on each axis matches the boxes'.
pub fn projection_loss(logit_up: &Tensor, boxes: &Tensor) -> Tensor {
    let prob = logit_up.sigmoid();
    projection_dice(&prob, boxes, 2) + projection_dice(&prob, boxes, 3)
}

/// The max-projections on each axis of the probability outside every box, averaged: 0 when
/// nothing is marked outside the boxes, the share of rows and columns where something is.
///
/// The projection loss matches the boxes' max-projections, which a mask can do without covering
/// the box: marking the box's rows in one column and its columns in one row, outside it (a
/// network that did so drew them on the image's right and bottom edges). The BCE
/// outside the boxes, a mean over every pixel, barely sees such lines; this term costs them what
/// the projection loss pays for them.
pub fn outside_projection(prob: &Tensor, boxes: &Tensor) -> Tensor {
    let out: Tensor = prob * (1.0 - boxes);
    let rows = out.amax([3i64].as_slice(), false).mean(Kind::Float);
    let cols = out.amax([2i64].as_slice(), false).mean(Kind::Float);
    (rows + cols) * 0.5
}

/// The 8 neighbour offsets at `dilation`.
fn offsets(dilation: i64) -> Vec<(i64, i64)> {
    let mut v = Vec::new();
    for dy in -1..=1 {
        for dx in -1..=1 {
            if (dy, dx) != (0, 0) {
                v.push((dy * dilation, dx * dilation));
            }
        }
    }
    v
}

/// `x[.., y, x]` and `x[.., y + dy, x + dx]` over the pixels where both exist.
fn pairs(x: &Tensor, dy: i64, dx: i64) -> (Tensor, Tensor) {
    let s = x.size();
    let (h, w) = (s[2], s[3]);
    let (ya, yb) = if dy >= 0 { (0, dy) } else { (-dy, 0) };
    let (xa, xb) = if dx >= 0 { (0, dx) } else { (-dx, 0) };
    let a = x.narrow(2, ya, h - dy.abs()).narrow(3, xa, w - dx.abs());
    let b = x.narrow(2, yb, h - dy.abs()).narrow(3, xb, w - dx.abs());
    (a, b)
}

/// BoxInst's pairwise loss: for neighbour pairs inside a box whose Lab colours are similar
/// (exp(-|Δlab| / 2) >= threshold), the negative log-probability that both take the same label.
pub fn pairwise_loss(logit_up: &Tensor, lab: &Tensor, boxes: &Tensor, w: &BoxSupWeights) -> Tensor {
    let mut sum = Tensor::zeros([], (Kind::Float, logit_up.device()));
    let mut count = Tensor::zeros([], (Kind::Float, logit_up.device()));
    let log_fg = logit_up.log_sigmoid();
    let log_bg = (-logit_up).log_sigmoid();
    for (dy, dx) in offsets(w.dilation) {
        let (la, lb) = pairs(lab, dy, dx);
        let sim = (-(la - lb).square().sum_dim_intlist([1i64].as_slice(), true, Kind::Float).sqrt() * 0.5).exp();
        let (ba, _) = pairs(boxes, dy, dx);
        let weight = (sim.ge(w.affinity_threshold).to_kind(Kind::Float) * ba).detach();
        let (fa, fb) = pairs(&log_fg, dy, dx);
        let (ga, gb) = pairs(&log_bg, dy, dx);
        let same = Tensor::stack(&[fa + fb, ga + gb], 0).logsumexp([0i64].as_slice(), false);
        sum -= (same * &weight).sum(Kind::Float);
        count += weight.sum(Kind::Float);
    }
    sum / count.clamp_min(1.0)
}

/// The box-supervision loss: projection on the main and P heads (P at 0.4, as PIDNet's
/// auxiliary weight) plus the pairwise term, whose weight ramps in with `pairwise_ramp` in [0, 1].
pub fn boxsup_loss(
    out: &PidNetOutput,
    boxes: &Tensor,
    lab: &Tensor,
    w: &BoxSupWeights,
    pairwise_ramp: f64,
) -> LossTerms {
    let main = up(&out.logit, boxes);
    let proj = projection_loss(&main, boxes);
    let proj_p = match &out.p_logit {
        Some(p) => projection_loss(&up(p, boxes), boxes),
        None => Tensor::zeros([], (Kind::Float, boxes.device())),
    };
    let pair = pairwise_loss(&main, lab, boxes, w);
    let mut total = (&proj + &proj_p * 0.4) * w.projection + &pair * (w.pairwise * pairwise_ramp);
    let mut values = vec![proj, proj_p, pair];
    if w.outside > 0.0 {
        let outside: Tensor = 1.0 - boxes;
        let bg =
            main.binary_cross_entropy_with_logits(&boxes.zeros_like(), Some(outside), None::<Tensor>, Reduction::Mean)
                + outside_projection(&main.sigmoid(), boxes);
        total += &bg * w.outside;
        values.push(bg);
    }
    LossTerms { total, terms: boxsup_terms(w).into_iter().zip(values).collect() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 43: a mask that marks a box's rows in the image's last column and its columns in
    /// the last row matches both max-projections as the filled box does; with the outside term
    /// it must cost clearly more than the filled box.
    #[test]
    fn marking_a_boxs_projections_on_the_image_edges_costs_more_than_filling_the_box() {
        let (h, w) = (40i64, 60i64);
        let boxes = Tensor::zeros([1, 1, h, w], (Kind::Float, tch::Device::Cpu));
        let _ = boxes.narrow(2, 10, 12).narrow(3, 20, 18).fill_(1.0);
        let logit_of = |p: &Tensor| {
            let q = p.clamp(1e-4, 1.0 - 1e-4);
            let odds: Tensor = &q / (1.0 - &q);
            odds.log()
        };
        let filled = boxes.copy();
        let edges = Tensor::zeros([1, 1, h, w], (Kind::Float, tch::Device::Cpu));
        let _ = edges.narrow(2, 10, 12).narrow(3, w - 1, 1).fill_(1.0);
        let _ = edges.narrow(2, h - 1, 1).narrow(3, 20, 18).fill_(1.0);
        // the box holds one colour, the rest another: no neighbour pair across its edge is alike
        let lab = Tensor::zeros([1, 3, h, w], (Kind::Float, tch::Device::Cpu));
        let _ = lab.narrow(1, 0, 1).narrow(2, 10, 12).narrow(3, 20, 18).fill_(50.0);
        let weights = BoxSupWeights { outside: 1.0, ..BoxSupWeights::default() };
        let loss = |p: &Tensor| {
            let out = PidNetOutput { p_logit: None, logit: logit_of(p), boundary_logit: None };
            let t = boxsup_loss(&out, &boxes, &lab, &weights, 1.0);
            (t.total.double_value(&[]), t.terms[0].1.double_value(&[]))
        };
        let ((filled_total, filled_proj), (edges_total, edges_proj)) = (loss(&filled), loss(&edges));
        eprintln!("filled {filled_total} ({filled_proj}), edges {edges_total} ({edges_proj})");
        assert!(filled_proj < 1e-3 && edges_proj < 0.1, "both match the projections: {filled_proj} {edges_proj}");
        // the edge marks lie outside the box in 13 of 40 rows and 19 of 60 columns
        let p = outside_projection(&edges, &boxes).double_value(&[]);
        assert!((p - (13.0 / 40.0 + 19.0 / 60.0) / 2.0).abs() < 1e-3, "{p}");
        assert_eq!(outside_projection(&filled, &boxes).double_value(&[]), 0.0);
        assert!(edges_total - filled_total > 0.4, "edges {edges_total} against the filled box {filled_total}");
    }

    #[test]
    fn projection_loss_is_zero_for_the_box_itself_and_positive_otherwise() {
        let mut b = vec![0f32; 16 * 16];
        for y in 4..10 {
            for x in 3..12 {
                b[y * 16 + x] = 1.0;
            }
        }
        let boxes = Tensor::from_slice(&b).view([1, 1, 16, 16]);
        let perfect = (&boxes * 40.0) - 20.0;
        assert!(projection_loss(&perfect, &boxes).double_value(&[]) < 1e-6);
        // A mask that fills only the box's middle row still projects onto the full width, but
        // only one row of the height.
        let thin = boxes.zeros_like() - 20.0;
        let _ = thin.narrow(2, 6, 1).narrow(3, 3, 9).fill_(20.0);
        let l = projection_loss(&thin, &boxes).double_value(&[]);
        assert!(l > 0.5, "{l}");
    }

    #[test]
    fn pairwise_loss_prefers_uniform_labels_on_uniform_colour() {
        let boxes = Tensor::ones([1, 1, 8, 8], (Kind::Float, tch::Device::Cpu));
        let lab = Tensor::zeros([1, 3, 8, 8], (Kind::Float, tch::Device::Cpu));
        let w = BoxSupWeights::default();
        let uniform = boxes.zeros_like() + 5.0;
        let mixed =
            Tensor::from_slice(&(0..64).map(|i| if (i % 8 / 2) % 2 == 0 { 5.0f32 } else { -5.0 }).collect::<Vec<_>>())
                .view([1, 1, 8, 8]);
        let (u, m) = (
            pairwise_loss(&uniform, &lab, &boxes, &w).double_value(&[]),
            pairwise_loss(&mixed, &lab, &boxes, &w).double_value(&[]),
        );
        assert!(u < 0.02 && m > 1.0, "uniform {u}, mixed {m}");
    }

    #[test]
    fn the_pairwise_threshold_decides_which_colour_edges_may_split_labels() {
        // Left half Lab (0, 0, 0) marked smoke, right half (3, 0, 0) marked background: the pairs
        // across the edge are exp(-3 / 2) = 0.22 alike, outside the term at BoxInst's 0.3 and
        // inside it at 0.2, where the split labels cost.
        let dev = tch::Device::Cpu;
        let boxes = Tensor::ones([1, 1, 8, 8], (Kind::Float, dev));
        let right = Tensor::from_slice(&(0..64).map(|i| if i % 8 >= 4 { 1.0f32 } else { 0.0 }).collect::<Vec<_>>())
            .view([1, 1, 8, 8]);
        let lab = Tensor::cat(&[&right * 3.0, right.zeros_like(), right.zeros_like()], 1);
        let logit = (&right * -2.0 + 1.0) * 5.0;
        let at = |t: f64| {
            let w = BoxSupWeights { affinity_threshold: t, ..Default::default() };
            pairwise_loss(&logit, &lab, &boxes, &w).double_value(&[])
        };
        let (boxinst, lower) = (at(0.3), at(0.2));
        assert!(boxinst < 0.02 && lower > 0.5, "threshold 0.3: {boxinst}, 0.2: {lower}");
    }

    /// The four terms on a 1x4 "image", computed by hand: logits and labels chosen so each term
    /// has a closed form (softplus(x) = ln(1 + e^x); BCE(x, 1) = pw·softplus(-x), BCE(x, 0) = softplus(x)).
    #[test]
    fn distillation_terms_equal_their_hand_computed_values() {
        let t = |v: &[f32]| Tensor::from_slice(v).view([1, 1, 1, 4]);
        let sp = |x: f64| (1.0 + x.exp()).ln();
        let out = PidNetOutput {
            p_logit: Some(t(&[2.0, -1.0, 0.0, 3.0])),
            logit: t(&[1.0, -2.0, 0.5, -0.5]),
            // sigmoid > 0.8 (logit > 1.386) at pixels 0 and 3 only.
            boundary_logit: Some(t(&[3.0, 0.0, -3.0, 2.0])),
        };
        let masks = t(&[1.0, 0.0, 1.0, 0.0]);
        let bounds = t(&[1.0, 0.0, 0.0, 0.0]);
        let w = DistillWeights::default();
        let pw = w.pos_weight;
        let terms = distillation_loss(&out, &masks, &bounds, &w);
        let v: std::collections::HashMap<_, _> = terms.values().into_iter().collect();
        let l0 = (pw * sp(-2.0) + sp(-1.0) + pw * sp(0.0) + sp(3.0)) / 4.0;
        // Class balance: one positive of four, so positives weigh 3/4, negatives 1/4.
        let l1 = (0.75 * sp(-3.0) + 0.25 * (sp(0.0) + sp(-3.0) + sp(2.0))) / 4.0;
        let l2 = (pw * sp(-1.0) + sp(-2.0) + pw * sp(-0.5) + sp(-0.5)) / 4.0;
        // BAS: pixels 0 and 3 counted, over all four pixels.
        let l3 = (pw * sp(-1.0) + sp(-0.5)) / 4.0;
        for (name, want) in [("l0_p", l0), ("l1_boundary", l1), ("l2_main", l2), ("l3_bas", l3)] {
            assert!((v[name] - want).abs() < 1e-6, "{name}: {} != {want}", v[name]);
        }
        let total = 0.4 * l0 + 20.0 * l1 + l2 + l3;
        assert!((terms.total.double_value(&[]) - total).abs() < 1e-5);
        // A term switched off is zero and leaves the total.
        let off = DistillWeights { lambda: [0.4, 20.0, 1.0, 0.0], ..w };
        let terms = distillation_loss(&out, &masks, &bounds, &off);
        assert!((terms.total.double_value(&[]) - (total - l3)).abs() < 1e-5);
        // The reference's normalisation: a mean over the two selected pixels.
        let sel = DistillWeights { bas_norm: BasNorm::Selected, ..w };
        let v: std::collections::HashMap<_, _> =
            distillation_loss(&out, &masks, &bounds, &sel).values().into_iter().collect();
        assert!((v["l3_bas"] - 2.0 * l3).abs() < 1e-6, "{}", v["l3_bas"]);
        // Soft targets: the segmentation terms are the weighted sum of those towards each target.
        let soft = t(&[0.9, 0.2, 0.6, 0.1]);
        let l2_of = |targets: &Tensor| -> f64 {
            let v: std::collections::HashMap<_, _> =
                distillation_loss(&out, targets, &bounds, &w).values().into_iter().collect();
            v["l2_main"]
        };
        assert!(segmentation_targets(&masks, Some(&soft), 0.0).equal(&masks));
        let mixed = l2_of(&segmentation_targets(&masks, Some(&soft), 0.3));
        assert!((mixed - (0.7 * l2 + 0.3 * l2_of(&soft))).abs() < 1e-6, "{mixed}");
    }
}
