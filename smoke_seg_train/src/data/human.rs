//! The human masks' folder, as `../shared/data/masks` lays it out: `masks/<name>.png` (or the
//! PNGs at the top) and `index.csv` with an `image` column and optionally `source` (and `view`).
//! The one reader of that layout for training's validation, `teach`'s report and `eval`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// The index beside the masks.
pub const INDEX: &str = "index.csv";

/// Where the human mask of `name` is: `<dir>/masks/<name>.png`, else `<dir>/<name>.png`.
pub fn mask_path(dir: &Path, name: &str) -> Option<PathBuf> {
    [dir.join("masks").join(format!("{name}.png")), dir.join(format!("{name}.png"))].into_iter().find(|p| p.is_file())
}

/// The `(image, source)` rows of an index (`source` is `all` where the column is absent), in
/// file order; a row that cannot be read is an error naming the line.
pub fn read_index(index: &Path) -> Result<Vec<(String, String)>> {
    let mut r = csv::Reader::from_path(index).with_context(|| format!("reading {}", index.display()))?;
    let headers = r.headers().with_context(|| format!("reading {}", index.display()))?.clone();
    let col = |n: &str| headers.iter().position(|h| h == n);
    let (Some(ci), cs) = (col("image"), col("source")) else {
        bail!("{} needs an image column (and optionally source)", index.display());
    };
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{} line {}", index.display(), i + 2))?;
        let name = rec.get(ci).unwrap_or_default().to_string();
        let source = cs.and_then(|c| rec.get(c)).unwrap_or("all").to_string();
        rows.push((name, source));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_and_both_layouts_are_read() {
        let dir = std::env::temp_dir().join(format!("smoke_seg_human_{}", std::process::id()));
        std::fs::create_dir_all(dir.join("masks")).expect("dir");
        std::fs::write(dir.join(INDEX), "image,source,view\na,x,1\nb,y,2\n").expect("index");
        std::fs::write(dir.join("masks/a.png"), b"").expect("a");
        std::fs::write(dir.join("b.png"), b"").expect("b");
        assert_eq!(read_index(&dir.join(INDEX)).expect("index"), [("a".into(), "x".into()), ("b".into(), "y".into())]);
        assert_eq!(mask_path(&dir, "a"), Some(dir.join("masks/a.png")));
        assert_eq!(mask_path(&dir, "b"), Some(dir.join("b.png")));
        assert_eq!(mask_path(&dir, "c"), None);
        std::fs::write(dir.join(INDEX), "name\na\n").expect("index");
        assert!(read_index(&dir.join(INDEX)).expect_err("no image column").to_string().contains("image column"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
