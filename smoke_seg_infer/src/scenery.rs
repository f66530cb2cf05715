//! Scenery memory: where one camera's detections habitually are, so that the alert can tell a
//! new plume from the haze, ridges and clouds the detector finds on that view again and again.
//!
//! The view is divided into square cells of [`CELL_PIXELS`] model-input pixels. Each cell holds
//! the decayed share of recent frames in which a detection's box covered it or one of its eight
//! neighbours (the margin absorbs a few pixels of jitter). Frames are weighted by
//! `exp(-age / window)` in message time, and the share is taken over the frames the memory has
//! seen plus [`PRIOR_FRAMES`] empty ones: a fresh memory knows nothing yet, so what is in view
//! when it starts (a fire already burning among it) stays novel for its first few frames, and
//! becomes scenery after them unless it grows out of its cells. A cell is *habitual* while
//! its share reaches the `habit` level. A region's *novelty* is the share of the cells its box
//! touches that are not habitual; growth out of a habitual place shows as novel cells, one cell
//! (16 model-input pixels) beyond the margin being the smallest change that counts.
//!
//! With the camera's pose known, the memory is kept in world directions: [`SceneryMemory::set_shift`]
//! gives the view's offset, in cells, from the direction the memory started in, so that a
//! hovering vehicle's yaw and pitch move the image over the memory instead of erasing it.
//! Without a pose, [`ViewMonitor`] tells when the camera moved (a global shift of the image, or a
//! different picture), after which the memory starts afresh.

use crate::decode::Pixels;

/// Side of a memory cell, in model-input pixels.
pub const CELL_PIXELS: u32 = 16;

/// Frames without detections a memory counts beside those it has seen: what was in view since
/// the memory started is habitual (share 0.5) after this many frames.
pub const PRIOR_FRAMES: f32 = 5.0;

/// Frame and model-input sizes of one processed frame, (width, height) each: boxes come in frame
/// pixels, cells are in model-input pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameGeometry {
    pub frame: (u32, u32),
    pub model: (u32, u32),
}

impl FrameGeometry {
    /// Columns and rows of the memory's grid.
    pub fn grid(&self) -> (usize, usize) {
        let cells = |m: u32| m.div_ceil(CELL_PIXELS).max(1) as usize;
        (cells(self.model.0), cells(self.model.1))
    }

    /// The image's cells (column and row ranges, exclusive ends) a box in frame pixels touches.
    pub fn cells_of(&self, b: BBox) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let (cols, rows) = self.grid();
        let (fw, fh) = (self.frame.0.max(1) as f64, self.frame.1.max(1) as f64);
        let (mw, mh) = (f64::from(self.model.0), f64::from(self.model.1));
        let cell = f64::from(CELL_PIXELS);
        let to_cell =
            |v: u32, frame: f64, model: f64, n: usize| ((f64::from(v) * model / frame / cell) as usize).min(n);
        let c0 = to_cell(b.0, fw, mw, cols - 1);
        let r0 = to_cell(b.1, fh, mh, rows - 1);
        let c1 = to_cell(b.2.saturating_sub(1).max(b.0), fw, mw, cols - 1) + 1;
        let r1 = to_cell(b.3.saturating_sub(1).max(b.1), fh, mh, rows - 1) + 1;
        (c0..c1, r0..r1)
    }
}

/// A region's box in frame pixels: x0, y0, x1, y1 (exclusive).
pub type BBox = (u32, u32, u32, u32);

/// The decayed per-cell record of where detections occurred (see the module's documentation).
#[derive(Clone, Debug)]
pub struct SceneryMemory {
    geometry: FrameGeometry,
    cols: usize,
    rows: usize,
    /// Decayed count of frames in which the cell (or a neighbour) was covered.
    covered: Vec<f32>,
    /// Decayed count of frames observed.
    observed: f32,
    last_ns: Option<i64>,
    /// The view's offset (columns, rows) from where the memory started: image cell (c, r) is
    /// memory cell (c + shift.0, r + shift.1).
    shift: (i32, i32),
}

impl SceneryMemory {
    pub fn new(geometry: FrameGeometry) -> Self {
        let (cols, rows) = geometry.grid();
        SceneryMemory {
            geometry,
            cols,
            rows,
            covered: vec![0.0; cols * rows],
            observed: 0.0,
            last_ns: None,
            shift: (0, 0),
        }
    }

    /// Columns and rows of the grid.
    pub fn grid(&self) -> (usize, usize) {
        (self.cols, self.rows)
    }

    /// The view's offset in cells from the direction the memory started in (from a pose).
    pub fn set_shift(&mut self, shift: (i32, i32)) {
        self.shift = shift;
    }

    pub fn geometry(&self) -> FrameGeometry {
        self.geometry
    }

    /// Frames the memory holds, decayed (0 for a fresh memory).
    pub fn observed(&self) -> f32 {
        self.observed
    }

    /// The memory cells (column, row ranges, exclusive ends) a box in frame pixels touches, in
    /// the view's shift; the parts outside the memory's grid are left out.
    fn cell_span(&self, b: BBox) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let (cs, rs) = self.geometry.cells_of(b);
        let moved = |r: std::ops::Range<usize>, by: i32, n: usize| {
            let at = |v: usize| (v as i64 + i64::from(by)).clamp(0, n as i64) as usize;
            at(r.start)..at(r.end)
        };
        (moved(cs, self.shift.0, self.cols), moved(rs, self.shift.1, self.rows))
    }

    /// Share of frames (those seen and [`PRIOR_FRAMES`] empty ones) in which cell (c, r) or a
    /// neighbour was covered.
    pub fn occupancy(&self, c: usize, r: usize) -> f32 {
        self.covered[r * self.cols + c] / (self.observed + PRIOR_FRAMES)
    }

    /// Of the cells the boxes touch (each counted once): how many, and how many are not
    /// habitual at `habit`.
    pub fn novel_cells(&self, boxes: &[BBox], habit: f32) -> (u32, u32) {
        let mut seen = vec![false; self.covered.len()];
        let (mut cells, mut novel) = (0, 0);
        for &b in boxes {
            let (cs, rs) = self.cell_span(b);
            for r in rs {
                for c in cs.clone() {
                    let i = r * self.cols + c;
                    if !std::mem::replace(&mut seen[i], true) {
                        cells += 1;
                        novel += u32::from(self.occupancy(c, r) < habit);
                    }
                }
            }
        }
        (cells, novel)
    }

    /// Adds one frame (stamp in ns) with its regions' boxes; older frames decay by
    /// `exp(-dt / window_s)`.
    pub fn observe(&mut self, stamp_ns: i64, boxes: &[BBox], window_s: f64) {
        let dt = self.last_ns.map_or(0.0, |last| (stamp_ns - last).max(0) as f64 * 1e-9);
        self.last_ns = Some(stamp_ns);
        let decay = if window_s > 0.0 { (-dt / window_s).exp() as f32 } else { 0.0 };
        for v in &mut self.covered {
            *v *= decay;
        }
        self.observed = self.observed * decay + 1.0;
        let mut hit = vec![false; self.covered.len()];
        for &b in boxes {
            let (cs, rs) = self.cell_span(b);
            let rows = rs.start.saturating_sub(1)..(rs.end + 1).min(self.rows);
            let cols = cs.start.saturating_sub(1)..(cs.end + 1).min(self.cols);
            for r in rows {
                for c in cols.clone() {
                    hit[r * self.cols + c] = true;
                }
            }
        }
        for (v, h) in self.covered.iter_mut().zip(hit) {
            *v += f32::from(u8::from(h));
        }
    }
}

/// Width of the grey thumbnails [`ViewMonitor`] compares, in pixels.
pub const THUMB_WIDTH: usize = 64;
/// Largest shift searched, in thumbnail pixels (an eighth of the width each way).
const MAX_SHIFT: i32 = 8;
/// A shift of at least this many thumbnail pixels (1/32 of the width) moves the view...
const MIN_SHIFT: i32 = 2;
/// ...when it correlates better than no shift by at least this much.
const SHIFT_GAIN: f32 = 0.1;
/// Below this correlation at every shift, the picture is another one.
const SAME_VIEW: f32 = 0.5;

/// A frame's grey thumbnail, zero mean and unit variance.
#[derive(Clone, Debug, PartialEq)]
pub struct Thumbnail {
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
}

impl Thumbnail {
    /// Block means of the frame's grey level (the mean of its channels), `THUMB_WIDTH` wide.
    pub fn of(px: &Pixels<'_>) -> Option<Self> {
        if px.width == 0 || px.height == 0 {
            return None;
        }
        let width = THUMB_WIDTH.min(px.width);
        let height = (px.height * width / px.width).max(1);
        let mut values = Vec::with_capacity(width * height);
        for ty in 0..height {
            for tx in 0..width {
                // four samples inside the block
                let mut sum = 0.0f32;
                for (fx, fy) in [(1, 1), (3, 1), (1, 3), (3, 3)] {
                    let x = ((tx * 4 + fx) * px.width / (width * 4)).min(px.width - 1);
                    let y = ((ty * 4 + fy) * px.height / (height * 4)).min(px.height - 1);
                    let [r, g, b] = px.rgb(x, y);
                    sum += (f32::from(r) + f32::from(g) + f32::from(b)) / 3.0;
                }
                values.push(sum / 4.0);
            }
        }
        let n = values.len() as f32;
        let mean = values.iter().sum::<f32>() / n;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt().max(1e-3);
        values.iter_mut().for_each(|v| *v = (*v - mean) / sd);
        Some(Thumbnail { width, height, values })
    }

    /// Correlation with `other` shifted by (dx, dy) over their overlap.
    fn correlation(&self, other: &Thumbnail, dx: i32, dy: i32) -> f32 {
        let (w, h) = (self.width as i32, self.height as i32);
        let (mut sum, mut n) = (0.0f32, 0u32);
        for y in 0.max(-dy)..h.min(h - dy) {
            for x in 0.max(-dx)..w.min(w - dx) {
                sum += self.values[(y * w + x) as usize] * other.values[((y + dy) * w + x + dx) as usize];
                n += 1;
            }
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f32
        }
    }

    /// The shift (dx, dy) of `other` against this that correlates best, and the correlations at
    /// it and at no shift.
    pub fn best_shift(&self, other: &Thumbnail) -> ((i32, i32), f32, f32) {
        let max_y = MAX_SHIFT.min(self.height as i32 / 4);
        let mut best = ((0, 0), self.correlation(other, 0, 0));
        for dy in -max_y..=max_y {
            for dx in -MAX_SHIFT..=MAX_SHIFT {
                let c = self.correlation(other, dx, dy);
                if c > best.1 + 1e-6 {
                    best = ((dx, dy), c);
                }
            }
        }
        (best.0, best.1, self.correlation(other, 0, 0))
    }
}

/// Why the view counts as moved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViewChange {
    /// The image shifted by (dx, dy) thumbnail pixels.
    Shifted(i32, i32),
    /// No shift matches: another picture (best correlation given).
    Replaced(f32),
    /// The frame or model-input size changed.
    Resized,
}

/// Compares each frame with the previous one of the same input.
#[derive(Clone, Debug, Default)]
pub struct ViewMonitor {
    last: Option<(Thumbnail, (usize, usize))>,
}

impl ViewMonitor {
    /// This frame against the previous: `Some` when the camera moved.
    pub fn moved(&mut self, px: &Pixels<'_>) -> Option<ViewChange> {
        let thumb = Thumbnail::of(px)?;
        let size = px.frame_size;
        let change = match &self.last {
            None => None,
            Some((prev, prev_size)) if *prev_size != size || prev.values.len() != thumb.values.len() => {
                Some(ViewChange::Resized)
            }
            Some((prev, _)) => {
                let ((dx, dy), best, still) = prev.best_shift(&thumb);
                if best < SAME_VIEW {
                    Some(ViewChange::Replaced(best))
                } else if dx.abs().max(dy.abs()) >= MIN_SHIFT && best - still >= SHIFT_GAIN {
                    Some(ViewChange::Shifted(dx, dy))
                } else {
                    None
                }
            }
        };
        self.last = Some((thumb, size));
        change
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encodings::PixelFormat;

    const GEOM: FrameGeometry = FrameGeometry { frame: (1920, 1080), model: (1024, 576) };

    #[test]
    fn boxes_map_to_cells_of_sixteen_model_pixels() {
        let m = SceneryMemory::new(GEOM);
        assert_eq!((m.cols, m.rows), (64, 36));
        // 30 frame pixels = 16 model pixels: a box inside one cell, and one across two
        assert_eq!(m.cell_span((31, 31, 59, 59)), (1..2, 1..2));
        assert_eq!(m.cell_span((31, 31, 61, 59)), (1..3, 1..2));
        assert_eq!(m.cell_span((1900, 1070, 1920, 1080)), (63..64, 35..36));
        // the view turned right by two cells: the same box is two memory cells further right,
        // and what leaves the grid is left out
        let mut m = m;
        m.set_shift((2, 0));
        assert_eq!(m.cell_span((31, 31, 61, 59)), (3..5, 1..2));
        assert_eq!(m.cell_span((1900, 1070, 1920, 1080)), (64..64, 35..36));
    }

    #[test]
    fn a_place_seen_often_becomes_habitual_with_its_margin_and_fades() {
        let mut m = SceneryMemory::new(GEOM);
        let speck = (300, 300, 310, 310);
        assert_eq!(m.novel_cells(&[speck], 0.5), (1, 1), "a fresh memory knows nothing");
        for i in 0..10 {
            m.observe(i * 60_000_000_000, &[speck], 1800.0);
        }
        assert_eq!(m.novel_cells(&[speck], 0.5), (1, 0));
        // the neighbouring cell (jitter of a few pixels) is habitual too; two cells away is not
        assert_eq!(m.novel_cells(&[(330, 300, 340, 310)], 0.5), (1, 0));
        assert_eq!(m.novel_cells(&[(360, 300, 370, 310)], 0.5), (1, 1));
        // an hour of frames without it: its share fades (decay alone keeps a share: it weighs
        // the frames it is a share of as much)
        for i in 10..70 {
            m.observe(i * 60_000_000_000, &[], 1800.0);
        }
        assert!(m.occupancy(10, 10) < 0.5 && m.occupancy(10, 10) > 0.0, "{}", m.occupancy(10, 10));
    }

    fn frame(width: usize, height: usize, shift: usize) -> Vec<u8> {
        // a ridge-like pattern with texture, shifted right by `shift` pixels
        let mut data = vec![0u8; width * height * 3];
        for y in 0..height {
            for x in 0..width {
                let xs = x as f32 - shift as f32;
                let ridge = (height as f32 * 0.5 + 60.0 * (xs / 90.0).sin()) as usize;
                let v = if y > ridge { 60 + ((xs * 0.37).sin() * 30.0) as i32 } else { 200 - (y / 8) as i32 };
                let v = (v + ((xs / 40.0).cos() * 25.0) as i32).clamp(0, 255) as u8;
                data[(y * width + x) * 3..][..3].copy_from_slice(&[v, v, v]);
            }
        }
        data
    }

    fn pixels(data: &[u8], width: usize, height: usize) -> Pixels<'_> {
        Pixels {
            width,
            height,
            stride: width * 3,
            format: PixelFormat::Rgb8,
            data: std::borrow::Cow::Borrowed(data),
            frame_size: (width, height),
        }
    }

    #[test]
    fn a_panned_camera_is_seen_to_move_and_a_still_one_is_not() {
        let (w, h) = (640, 360);
        let mut v = ViewMonitor::default();
        let still = frame(w, h, 0);
        assert_eq!(v.moved(&pixels(&still, w, h)), None, "the first frame");
        // the same view with noise and a brighter exposure
        let noisy: Vec<u8> = still.iter().enumerate().map(|(i, &p)| p.saturating_add(10 + (i % 7) as u8)).collect();
        assert_eq!(v.moved(&pixels(&noisy, w, h)), None);
        // panned by 40 pixels (4 thumbnail pixels)
        let panned = frame(w, h, 40);
        assert!(matches!(v.moved(&pixels(&panned, w, h)), Some(ViewChange::Shifted(4, 0))));
        // another picture altogether
        let other: Vec<u8> = (0..w * h * 3).map(|i| ((i / 3 * 7919) % 251) as u8).collect();
        assert!(matches!(v.moved(&pixels(&other, w, h)), Some(ViewChange::Replaced(_))));
        assert_eq!(v.moved(&pixels(&still[..w * (h / 2) * 3], w, h / 2)), Some(ViewChange::Resized));
    }
}
