//! Dataset readers shared by every training command: box labels (Pascal VOC XML),
//! mask folders (PNG 0/255, 0/1 or palette), and train/validation splits by camera view.
//! A corrupt image or label file is reported by name and skipped with a count, never a crash.

pub mod boxes;
pub mod human;
pub mod masks;
pub mod views;

use std::path::PathBuf;

/// An axis-aligned box in pixels (x0, y0 inclusive; x1, y1 exclusive), clipped to the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BBox {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

impl BBox {
    pub fn area(&self) -> f32 {
        (self.x1 - self.x0).max(0.0) * (self.y1 - self.y0).max(0.0)
    }
}

/// The boxes of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Labelled {
    /// Image name without extension (the key used by views.csv and the mask folders).
    pub name: String,
    pub image: PathBuf,
    pub width: u32,
    pub height: u32,
    pub boxes: Vec<BBox>,
}

/// A file that was skipped, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Skipped {
    pub path: PathBuf,
    pub reason: String,
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "skipped {}: {}", self.path.display(), self.reason)
    }
}

/// The filled boxes of `l` as a 0/1 mask.
pub fn box_mask(l: &Labelled) -> masks::Mask {
    let (w, h) = (l.width as usize, l.height as usize);
    let mut data = vec![0u8; w * h];
    for b in &l.boxes {
        let (x0, x1) = (b.x0.floor().max(0.0) as usize, (b.x1.ceil() as usize).min(w));
        let (y0, y1) = (b.y0.floor().max(0.0) as usize, (b.y1.ceil() as usize).min(h));
        for y in y0..y1 {
            data[y * w + x0..y * w + x1].fill(1);
        }
    }
    masks::Mask { width: l.width, height: l.height, data }
}

/// `<dir>/<name>.jpg` (or .jpeg / .png; the extension in lower or upper case).
pub fn find_image(dir: &std::path::Path, name: &str) -> Option<PathBuf> {
    smoke_seg_infer::files::IMAGE_EXTENSIONS
        .iter()
        .flat_map(|e| [e.to_string(), e.to_ascii_uppercase()])
        .map(|e| dir.join(format!("{name}.{e}")))
        .find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_teacher_fills_every_box() {
        let l = Labelled {
            name: "a".into(),
            image: "a.jpg".into(),
            width: 6,
            height: 4,
            boxes: vec![BBox { x0: 1.0, y0: 1.0, x1: 3.0, y1: 3.0 }, BBox { x0: 4.0, y0: 0.0, x1: 6.0, y1: 1.0 }],
        };
        let m = box_mask(&l);
        assert_eq!(m.data, vec![0, 0, 0, 0, 1, 1, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    }
}
