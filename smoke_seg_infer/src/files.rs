//! Small file helpers every crate above this one shares: writing a file atomically, which files
//! are images, and the `<epoch>_<offset>` names of FIgLib frames.

use std::path::{Path, PathBuf};

/// Writes `path` atomically: `write` fills a temporary file beside it (same folder, so the
/// rename cannot cross file systems), which is then renamed over `path`; a reader (or a resumed
/// run) never sees half a file. The parent folder is created when missing.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> std::io::Result<()>) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    write(&tmp)?;
    std::fs::rename(&tmp, path)
}

/// [`write_atomic`] of bytes.
pub fn write_bytes_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_atomic(path, |tmp| std::fs::write(tmp, bytes))
}

/// The image file extensions read everywhere (any case).
pub const IMAGE_EXTENSIONS: [&str; 3] = ["jpg", "jpeg", "png"];

/// Whether `path` names a JPEG or PNG file by its extension (any case).
pub fn is_image_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// The image files of `dir` ([`is_image_file`]), sorted by name.
pub fn image_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| is_image_file(p)).collect();
    v.sort();
    Ok(v)
}

/// A FIgLib frame's name, `<epoch>_<offset>` (a file stem or a name; the offset in seconds from
/// ignition, negative before it): `(epoch, offset)`, or `None` for a name not of that form.
pub fn figlib_frame(name: &str) -> Option<(i64, i64)> {
    let stem = name.split('.').next()?;
    let (epoch, offset) = stem.split_once('_')?;
    if epoch.is_empty() || !epoch.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    Some((epoch.parse().ok()?, offset.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figlib_names_read_their_epoch_and_offset() {
        assert_eq!(figlib_frame("1532815866_-00600"), Some((1532815866, -600)));
        assert_eq!(figlib_frame("1532815866_+00060.jpg"), Some((1532815866, 60)));
        assert_eq!(figlib_frame("1532815866_00000"), Some((1532815866, 0)));
        for other in ["abc_-60", "1532815866", "1532815866_x", "_-60", "-15_60"] {
            assert_eq!(figlib_frame(other), None, "{other}");
        }
    }

    #[test]
    fn images_by_extension_in_any_case() {
        for yes in ["a.jpg", "b.JPEG", "c.Png"] {
            assert!(is_image_file(Path::new(yes)), "{yes}");
        }
        for no in ["a.txt", "jpg", "a.jpg.tmp", "a"] {
            assert!(!is_image_file(Path::new(no)), "{no}");
        }
    }

    #[test]
    fn an_atomic_write_leaves_the_whole_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("smoke_seg_files_{}", std::process::id()));
        let path = dir.join("sub/out.txt");
        write_bytes_atomic(&path, "one").expect("write");
        write_bytes_atomic(&path, "two").expect("rewrite");
        assert_eq!(std::fs::read_to_string(&path).expect("read"), "two");
        assert_eq!(std::fs::read_dir(dir.join("sub")).expect("dir").count(), 1);
        let failed = write_atomic(&path, |_| Err(std::io::Error::other("no")));
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(&path).expect("read"), "two", "a failed write keeps the old file");
        std::fs::remove_dir_all(&dir).ok();
    }
}
