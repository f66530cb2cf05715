//! Camera views and splits. Frames of one camera and direction are near-duplicates, so a split
//! is by view, never by frame: a fixed seed shuffles the view ids and the first share of them
//! (by image count) is validation. No view is on both sides.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rand::seq::SliceRandom;
use rand::SeedableRng;

#[derive(Debug, thiserror::Error)]
pub enum ViewsError {
    #[error("cannot read {}: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error("{} line {line}: {message}", path.display())]
    Format { path: PathBuf, line: usize, message: String },
}

/// Image name (no extension) to view id, from a `views.csv` with columns `image,view`.
pub fn read_views(path: &Path) -> Result<BTreeMap<String, String>, ViewsError> {
    let mut r =
        csv::Reader::from_path(path).map_err(|e| ViewsError::Read { path: path.into(), message: e.to_string() })?;
    let headers =
        r.headers().map_err(|e| ViewsError::Format { path: path.into(), line: 1, message: e.to_string() })?.clone();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let (Some(ci), Some(cv)) = (col("image"), col("view")) else {
        return Err(ViewsError::Format {
            path: path.into(),
            line: 1,
            message: "needs the columns image and view".into(),
        });
    };
    let mut out = BTreeMap::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| ViewsError::Format { path: path.into(), line: i + 2, message: e.to_string() })?;
        let (Some(img), Some(view)) = (rec.get(ci), rec.get(cv)) else {
            return Err(ViewsError::Format { path: path.into(), line: i + 2, message: "missing a column".into() });
        };
        out.insert(img.to_string(), view.to_string());
    }
    Ok(out)
}

/// A split of image names by view.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub val_views: BTreeSet<String>,
}

/// Splits `names` by their views: views are shuffled with `seed` and taken into validation until
/// it holds at least `val_fraction` of the images. Names without a view go to training.
pub fn split_by_view(names: &[String], views: &BTreeMap<String, String>, val_fraction: f64, seed: u64) -> Split {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for n in names {
        if let Some(v) = views.get(n) {
            *counts.entry(v.as_str()).or_insert(0) += 1;
        }
    }
    let mut ids: Vec<&str> = counts.keys().copied().collect();
    ids.shuffle(&mut rand::rngs::StdRng::seed_from_u64(seed));
    let target = (val_fraction * names.len() as f64).ceil() as usize;
    let mut val_views = BTreeSet::new();
    let mut taken = 0;
    for id in ids {
        if taken >= target {
            break;
        }
        taken += counts[id];
        val_views.insert(id.to_string());
    }
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for n in names {
        if views.get(n).is_some_and(|v| val_views.contains(v)) {
            val.push(n.clone());
        } else {
            train.push(n.clone());
        }
    }
    Split { train, val, val_views }
}

/// `k` of `val_views` held back from selection, drawn by `seed` (another stream than the
/// split's); an error unless at least one view stays for selection.
pub fn hold_out(val_views: &BTreeSet<String>, k: usize, seed: u64) -> Result<BTreeSet<String>, String> {
    if k == 0 {
        return Ok(BTreeSet::new());
    }
    if k >= val_views.len() {
        return Err(format!(
            "--holdout-views {k}: the split has {} validation views; hold back fewer (at least one must stay for selection)",
            val_views.len()
        ));
    }
    let mut ids: Vec<&String> = val_views.iter().collect();
    ids.shuffle(&mut rand::rngs::StdRng::seed_from_u64(seed ^ 0x4F1D_BAC4));
    Ok(ids.into_iter().take(k).cloned().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_out_views_are_validation_views_reproducibly_and_some_stay() {
        let v: BTreeSet<String> = (0..14).map(|i| format!("v{i}")).collect();
        let a = hold_out(&v, 3, 0).unwrap();
        assert_eq!(a.len(), 3);
        assert!(a.is_subset(&v));
        assert_eq!(a, hold_out(&v, 3, 0).unwrap());
        assert_ne!(a, hold_out(&v, 3, 1).unwrap(), "another seed, other views (14 choose 3)");
        assert!(hold_out(&v, 0, 0).unwrap().is_empty());
        assert!(hold_out(&v, 14, 0).is_err());
    }

    #[test]
    fn splits_never_share_a_view_and_are_reproducible() {
        let names: Vec<String> = (0..100).map(|i| format!("img{i}")).collect();
        let views: BTreeMap<String, String> =
            names.iter().enumerate().map(|(i, n)| (n.clone(), format!("v{}", i % 13))).collect();
        let a = split_by_view(&names, &views, 0.2, 7);
        let b = split_by_view(&names, &views, 0.2, 7);
        assert_eq!(a, b, "same seed, same split");
        assert!(a.val.len() >= 20 && a.val.len() < 40, "{}", a.val.len());
        assert_eq!(a.train.len() + a.val.len(), 100);
        for t in &a.train {
            assert!(!a.val_views.contains(&views[t]), "{t} shares a view with validation");
        }
        assert_ne!(split_by_view(&names, &views, 0.2, 8).val_views, a.val_views, "another seed, another split");
    }
}
