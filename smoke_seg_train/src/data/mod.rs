//! Dataset readers shared by every training command: box labels (Pascal VOC XML, COCO JSON),
//! mask folders (PNG 0/255, 0/1 or palette), and train/validation splits by camera view.
//! A corrupt image or label file is reported by name and skipped with a count, never a crash.

pub mod boxes;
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
