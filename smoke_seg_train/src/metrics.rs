//! The method's segmentation metrics: sample-wise mIoU (the mean over images of |A∩B| / |A∪B|,
//! 1.0 for an image where both masks are empty), and accuracy, precision, recall and F1 over all
//! pixels of the set.

/// Pixel counts of one comparison.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counts {
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub tn: u64,
}

impl Counts {
    /// Compares a prediction with a label (same size; non-zero is smoke).
    pub fn of(pred: &[u8], label: &[u8]) -> Self {
        let mut c = Counts::default();
        for (&p, &l) in pred.iter().zip(label) {
            match (p != 0, l != 0) {
                (true, true) => c.tp += 1,
                (true, false) => c.fp += 1,
                (false, true) => c.fn_ += 1,
                (false, false) => c.tn += 1,
            }
        }
        c
    }

    /// |A∩B| / |A∪B|, 1.0 when both are empty.
    pub fn iou(&self) -> f64 {
        let union = self.tp + self.fp + self.fn_;
        if union == 0 {
            1.0
        } else {
            self.tp as f64 / union as f64
        }
    }

    pub fn add(&mut self, o: &Counts) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
    }
}

/// Metrics of a set of images.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    pub miou: f64,
    pub accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub n_images: usize,
}

/// Accumulates images and reports [`Metrics`].
#[derive(Clone, Debug, Default)]
pub struct MetricsAcc {
    iou_sum: f64,
    n: usize,
    total: Counts,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

impl MetricsAcc {
    pub fn add(&mut self, c: &Counts) {
        self.iou_sum += c.iou();
        self.n += 1;
        self.total.add(c);
    }

    pub fn metrics(&self) -> Metrics {
        let t = &self.total;
        Metrics {
            miou: if self.n == 0 { 0.0 } else { self.iou_sum / self.n as f64 },
            accuracy: ratio(t.tp + t.tn, t.tp + t.tn + t.fp + t.fn_),
            precision: ratio(t.tp, t.tp + t.fp),
            recall: ratio(t.tp, t.tp + t.fn_),
            f1: ratio(2 * t.tp, 2 * t.tp + t.fp + t.fn_),
            n_images: self.n,
        }
    }
}

/// [`MetricsAcc`] per camera view: how the score spreads over the views it averages.
#[derive(Clone, Debug, Default)]
pub struct ByView(std::collections::BTreeMap<String, MetricsAcc>);

impl ByView {
    pub fn add(&mut self, view: &str, c: &Counts) {
        self.0.entry(view.to_string()).or_default().add(c);
    }

    /// Each view's mIoU (the mean IoU of its images).
    pub fn mious(&self) -> std::collections::BTreeMap<String, f64> {
        self.0.iter().map(|(v, acc)| (v.clone(), acc.metrics().miou)).collect()
    }
}

/// The mean and the sample standard deviation (0 for fewer than two values).
pub fn mean_and_spread(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() < 2 { 0.0 } else { values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) };
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_scored_apart_and_spread_is_the_sample_deviation() {
        let mut by = ByView::default();
        let hit = Counts::of(&[1, 1, 0, 0], &[1, 1, 0, 0]);
        let miss = Counts::of(&[1, 0, 0, 0], &[0, 1, 0, 0]);
        by.add("a", &hit);
        by.add("b", &miss);
        by.add("b", &hit);
        let m = by.mious();
        assert_eq!((m["a"], m["b"]), (1.0, 0.5));
        let (mean, sd) = mean_and_spread(&[1.0, 0.5]);
        assert!((mean - 0.75).abs() < 1e-12 && (sd - 0.125f64.sqrt()).abs() < 1e-12, "{sd}");
    }

    #[test]
    fn hand_computed_set() {
        let mut acc = MetricsAcc::default();
        // image 1: pred 1100, label 1010 -> tp 1, fp 1, fn 1, tn 1, IoU 1/3
        acc.add(&Counts::of(&[1, 1, 0, 0], &[1, 0, 1, 0]));
        // image 2: both empty -> IoU 1
        acc.add(&Counts::of(&[0, 0, 0, 0], &[0, 0, 0, 0]));
        // image 3: empty prediction, label 0110 -> fn 2, tn 2, IoU 0
        acc.add(&Counts::of(&[0, 0, 0, 0], &[0, 1, 1, 0]));
        let m = acc.metrics();
        assert!((m.miou - (1.0 / 3.0 + 1.0 + 0.0) / 3.0).abs() < 1e-12);
        // totals: tp 1, fp 1, fn 3, tn 7
        assert!((m.accuracy - 8.0 / 12.0).abs() < 1e-12);
        assert!((m.precision - 0.5).abs() < 1e-12);
        assert!((m.recall - 0.25).abs() < 1e-12);
        assert!((m.f1 - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(m.n_images, 3);
    }
}
