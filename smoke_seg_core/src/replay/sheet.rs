//! The contact sheet of a replay: the frames with detections, and the strip around ignition.

use std::path::Path;

/// Frames on a contact sheet: the first frames with detections, and the ignition strip.
pub(super) const SHEET_DETECTIONS: usize = 12;
/// The ignition strip: from 3 minutes before to 12 minutes after.
pub(super) const STRIP: (f64, f64) = (-180.0, 720.0);
pub(super) const TILE: (u32, u32) = (320, 180);

/// Thumbnails collected during a replay for its contact sheet.
#[derive(Default)]
pub(super) struct SheetTiles {
    pub(super) detections: Vec<(image::RgbImage, String)>,
    pub(super) strip: Vec<(image::RgbImage, String)>,
}

impl SheetTiles {
    pub(super) fn wants(&self, stamp: f64, n_det: u64, ignition: Option<f64>) -> (bool, bool) {
        let det = n_det > 0 && self.detections.len() < SHEET_DETECTIONS;
        let strip = ignition.is_some_and(|t| (STRIP.0..=STRIP.1).contains(&(stamp - t)));
        (det, strip)
    }

    pub(super) fn caption(stamp: f64, n_det: u64, ignition: Option<f64>) -> String {
        match ignition {
            Some(t) => format!("{:+.0} min, {n_det} det", (stamp - t) / 60.0),
            None => format!("{stamp:.0} s, {n_det} det"),
        }
    }

    /// The sheet: detections first, then the ignition strip, four tiles a row.
    pub(super) fn write(self, path: &Path) -> image::ImageResult<()> {
        let mut tiles = self.detections;
        if !self.strip.is_empty() {
            // The strip starts on a new row.
            while !tiles.len().is_multiple_of(4) {
                tiles.push((image::RgbImage::new(TILE.0, TILE.1), String::new()));
            }
            tiles.extend(self.strip);
        }
        let sheet = smoke_seg_infer::sheet::gallery(&tiles, 4, TILE.0, TILE.1);
        sheet.save(path)
    }
}
