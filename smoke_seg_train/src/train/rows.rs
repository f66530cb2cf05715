//! One epoch's row of `metrics.csv` ([`EpochRow`]), the file's text, and the atomic write every
//! run file goes through.

use std::path::Path;

use anyhow::{Context, Result};

use super::config::BestBy;

/// One row of `metrics.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochRow {
    pub epoch: usize,
    pub train_loss: f64,
    /// NaN where the epoch had no such term (`--mimic`), which JSON stores as null.
    #[serde(deserialize_with = "terms_with_nan")]
    pub train_terms: Vec<(String, f64)>,
    pub val_loss: f64,
    pub val_teacher: crate::metrics::Metrics,
    pub val_human: Option<crate::metrics::Metrics>,
    /// Box supervision: the whole prediction (not only inside the boxes) against the human masks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_detector: Option<crate::metrics::Metrics>,
    /// The selection score's mIoU on each validation view (`per_view.csv`).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub val_by_view: std::collections::BTreeMap<String, f64>,
    /// The whole prediction's mIoU against the human masks at each swept threshold
    /// (`super::SWEEP_THRESHOLDS`); empty without human masks and in rows written before the sweep.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub val_whole_by_threshold: Vec<(f64, f64)>,
}

/// Loss terms as stored in a run's state: a null value (JSON has no NaN) reads back as NaN.
fn terms_with_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<(String, f64)>, D::Error> {
    let terms: Vec<(String, Option<f64>)> = serde::Deserialize::deserialize(d)?;
    Ok(terms.into_iter().map(|(k, v)| (k, v.unwrap_or(f64::NAN))).collect())
}

impl EpochRow {
    /// The best (threshold, mIoU) of the threshold sweep (the lowest threshold among equals).
    pub fn best_swept(&self) -> Option<(f64, f64)> {
        best_of_sweep(&self.val_whole_by_threshold).map(|i| self.val_whole_by_threshold[i])
    }

    /// The validation score that picks the best epoch: mIoU against human masks when given
    /// (for a box-supervised run, of the mask inside the boxes or of the whole prediction, as
    /// `best_by` says; the sweep's best with `Swept`), else against the teacher's.
    pub fn score(&self, best_by: BestBy) -> f64 {
        let whole = || self.val_detector.as_ref().or(self.val_human.as_ref()).map(|m| m.miou);
        let human = match best_by {
            BestBy::Detector => whole(),
            BestBy::Teacher => self.val_human.as_ref().map(|m| m.miou),
            BestBy::Swept => self.best_swept().map(|(_, m)| m).or_else(whole),
        };
        human.unwrap_or(self.val_teacher.miou)
    }
}

/// The index of the best mIoU in a sweep of (threshold, mIoU), the first (lowest threshold) among
/// equals.
pub(super) fn best_of_sweep(sweep: &[(f64, f64)]) -> Option<usize> {
    (0..sweep.len()).fold(None, |best, i| match best {
        Some(b) if sweep[b].1 >= sweep[i].1 => best,
        _ => Some(i),
    })
}

/// `per_view.csv`: each epoch's selection mIoU on each validation view, then the views' mean and
/// sample standard deviation (how much one view's luck moves the figure).
pub(super) fn per_view_csv(rows: &[EpochRow]) -> String {
    let mut text = String::from("epoch,view,miou\n");
    for r in rows {
        for (view, miou) in &r.val_by_view {
            text += &format!("{},{view},{miou:.6}\n", r.epoch);
        }
        let (mean, sd) = crate::metrics::mean_and_spread(&r.val_by_view.values().copied().collect::<Vec<_>>());
        text += &format!("{},mean,{mean:.6}\n{},sd,{sd:.6}\n", r.epoch, r.epoch);
    }
    text
}

/// `thresholds.csv`: each epoch's whole-prediction mIoU against the human masks at each swept
/// threshold (`metrics.csv` holds the best of them and its threshold).
pub(super) fn thresholds_csv(rows: &[EpochRow]) -> String {
    let mut text = String::from("epoch,threshold,miou\n");
    for r in rows {
        for (t, miou) in &r.val_whole_by_threshold {
            text += &format!("{},{t},{miou:.6}\n", r.epoch);
        }
    }
    text
}

/// Whether `metrics.csv` has the sweep's columns: when any row has a sweep (a run resumed across
/// the sweep's introduction leaves its earlier rows' cells empty).
pub(super) fn has_sweep(rows: &[EpochRow]) -> bool {
    rows.iter().any(|r| !r.val_whole_by_threshold.is_empty())
}

pub(super) fn csv_header(row: &EpochRow, sweep: bool) -> String {
    let mut h = vec!["epoch".to_string(), "train_loss".into()];
    h.extend(row.train_terms.iter().map(|(n, _)| format!("train_{n}")));
    h.extend(
        ["val_loss", "val_miou_teacher", "val_precision_teacher", "val_recall_teacher", "val_f1_teacher"]
            .map(String::from),
    );
    h.extend(["val_miou_human", "val_precision_human", "val_recall_human", "val_f1_human"].map(String::from));
    if row.val_detector.is_some() {
        h.extend(["val_miou_detector", "val_precision_detector", "val_recall_detector"].map(String::from));
    }
    if sweep {
        h.extend(["val_miou_whole_best", "val_threshold_whole_best"].map(String::from));
    }
    h.join(",")
}

pub(super) fn csv_line(r: &EpochRow, sweep: bool) -> String {
    let mut v = vec![r.epoch.to_string(), format!("{:.9}", r.train_loss)];
    v.extend(r.train_terms.iter().map(|(_, x)| format!("{x:.9}")));
    let t = &r.val_teacher;
    v.extend([r.val_loss, t.miou, t.precision, t.recall, t.f1].map(|x| format!("{x:.9}")));
    match &r.val_human {
        Some(h) => v.extend([h.miou, h.precision, h.recall, h.f1].map(|x| format!("{x:.9}"))),
        None => v.extend(["", "", "", ""].map(String::from)),
    }
    if let Some(d) = &r.val_detector {
        v.extend([d.miou, d.precision, d.recall].map(|x| format!("{x:.9}")));
    }
    if sweep {
        match r.best_swept() {
            Some((t, m)) => v.extend([format!("{m:.9}"), format!("{t}")]),
            None => v.extend([String::new(), String::new()]),
        }
    }
    v.join(",")
}

pub(super) fn write_atomic(path: &Path, text: &str) -> Result<()> {
    smoke_seg_infer::files::write_bytes_atomic(path, text).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_view_rows_end_with_the_views_mean_and_spread_and_old_rows_read_without_views() {
        let row = EpochRow {
            epoch: 2,
            train_loss: 0.5,
            train_terms: vec![],
            val_loss: 0.4,
            val_teacher: crate::metrics::Metrics::default(),
            val_human: None,
            val_detector: None,
            val_by_view: [("12".to_string(), 0.25), ("7".to_string(), 0.75)].into(),
            val_whole_by_threshold: vec![],
        };
        assert_eq!(
            per_view_csv(std::slice::from_ref(&row)),
            "epoch,view,miou\n2,12,0.250000\n2,7,0.750000\n2,mean,0.500000\n2,sd,0.353553\n"
        );
        // a run state written before per-view scores existed resumes
        let mut json = serde_json::to_value(&row).expect("json");
        json.as_object_mut().expect("object").remove("val_by_view");
        let old: EpochRow = serde_json::from_value(json).expect("old row");
        assert!(old.val_by_view.is_empty());
    }

    #[test]
    fn the_threshold_sweep_gives_metrics_csv_its_best_and_old_rows_empty_cells() {
        let old = EpochRow {
            epoch: 1,
            train_loss: 0.5,
            train_terms: vec![],
            val_loss: 0.4,
            val_teacher: crate::metrics::Metrics::default(),
            val_human: Some(crate::metrics::Metrics::default()),
            val_detector: None,
            val_by_view: Default::default(),
            val_whole_by_threshold: vec![],
        };
        let new = EpochRow {
            epoch: 2,
            val_whole_by_threshold: vec![(0.1, 0.05), (0.2, 0.12), (0.3, 0.12), (0.5, 0.02)],
            ..old.clone()
        };
        // the best, the lowest threshold among equals
        assert_eq!(new.best_swept(), Some((0.2, 0.12)));
        assert_eq!(old.best_swept(), None);
        // what picks the best epoch: the sweep's best with Swept, the 0.5 figure otherwise, and
        // the 0.5 figure for a row without a sweep
        let at_half = crate::metrics::Metrics { miou: 0.02, ..Default::default() };
        let new = EpochRow { val_human: Some(at_half.clone()), ..new };
        assert_eq!(
            (new.score(BestBy::Swept), new.score(BestBy::Teacher), new.score(BestBy::Detector)),
            (0.12, 0.02, 0.02)
        );
        let old_half = EpochRow { val_human: Some(at_half), ..old.clone() };
        assert_eq!(old_half.score(BestBy::Swept), 0.02);
        let rows = [old.clone(), new.clone()];
        assert!(has_sweep(&rows) && !has_sweep(std::slice::from_ref(&old)));
        let header = csv_header(&old, true);
        assert!(header.ends_with(",val_f1_human,val_miou_whole_best,val_threshold_whole_best"), "{header}");
        assert!(csv_line(&old, true).ends_with(",,"));
        assert!(csv_line(&new, true).ends_with(",0.120000000,0.2"), "{}", csv_line(&new, true));
        assert_eq!(csv_line(&new, false).split(',').count(), csv_header(&old, false).split(',').count());
        assert_eq!(
            thresholds_csv(&rows),
            "epoch,threshold,miou\n2,0.1,0.050000\n2,0.2,0.120000\n2,0.3,0.120000\n2,0.5,0.020000\n"
        );
        // a run state written before the sweep resumes
        let mut json = serde_json::to_value(&new).expect("json");
        json.as_object_mut().expect("object").remove("val_whole_by_threshold");
        let read: EpochRow = serde_json::from_value(json).expect("old row");
        assert!(read.val_whole_by_threshold.is_empty());
    }
}
