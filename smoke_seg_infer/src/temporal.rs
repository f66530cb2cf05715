//! The temporal filter: smoke persists and grows, false positives flicker or sit still.
//!
//! Regions are followed from frame to frame as *tracks*. A region continues every track whose
//! box, dilated by [`DILATION`] of its size, overlaps the region's dilated box by at least
//! `min_overlap` of the smaller of the two; so a plume that grows several times between frames
//! keeps its track, the parts of a plume that splits continue the same track, and a region that
//! touches two tracks merges them into the older one.
//!
//! A track is *confirmed* once it was seen in at least `k` of the last `n` processed frames. Each
//! sighting is *novel* when at least `min_novelty` of the cells its regions cover lie outside the
//! habitual places of the camera's [`SceneryMemory`] (the decayed record of where detections
//! occurred over the last `scenery_window_s` seconds of message time; see [`crate::scenery`]). A
//! track has *grown* once its box reached `min_growth` cells (16 model-input pixels a side)
//! beyond the cells of its first sighting with a one-cell margin: growth is judged against where
//! the track started, over its whole life, so that jitter of a few pixels on a speck is not
//! change. A confirmed track *raises* the alert when it has grown, `k` of its last `n` sightings
//! were novel and its score (the mean of its regions' peak probabilities over its last `n`
//! sightings) reaches `min_score`. So scenery that the detector finds again and again on one
//! view, with lapses and jitter, does not raise it; neither does what is in view when the memory
//! starts and sits still (a fire already burning then grows, and is novel in the memory's first
//! frames), nor a false positive that appears later and sits still; a plume that rises over a
//! habitually hazy place does, its growth being novel cells.
//! Once raised, the alert holds while its track is seen and still reaches new cells (any
//! sighting with a cell outside the habitual places); it clears after `clear_after_s` seconds of
//! message time without a detection continuing its track, or with the track only on habitual
//! cells (a region that became scenery without growing). `scenery_window_s` 0 turns the memory
//! off (every sighting is novel), `min_growth` 0 the growth test.

use std::collections::VecDeque;

use crate::postprocess::Region;
use crate::scenery::{BBox, FrameGeometry, SceneryMemory};

/// The temporal filter's settings, the one type of them: the node's run-time parameters set
/// them, and they serialise under those parameters' names (alert-eval's JSON).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TemporalConfig {
    /// Hits needed...
    #[serde(rename = "confirm_k")]
    pub k: u32,
    /// ...within this many most recent frames (at most 64).
    #[serde(rename = "confirm_n")]
    pub n: u32,
    /// Overlap of the dilated boxes (intersection over the smaller box) for a region to continue
    /// a track.
    #[serde(rename = "track_min_overlap")]
    pub min_overlap: f32,
    /// Seconds of message time without a continuing detection, or with the alerting track on
    /// habitual cells only, after which a raised alert clears.
    #[serde(rename = "alert_clear_after")]
    pub clear_after_s: f64,
    /// A confirmed track raises the alert only when its score reaches this.
    #[serde(rename = "alert_min_score")]
    pub min_score: f32,
    /// Time constant of the scenery memory, seconds of message time; 0: no memory.
    #[serde(rename = "scenery_window")]
    pub scenery_window_s: f64,
    /// Share of the memory's frames from which a cell is habitual.
    #[serde(rename = "scenery_habit")]
    pub habit: f32,
    /// Share of a sighting's cells outside the habitual places for it to be novel.
    #[serde(rename = "alert_min_novelty")]
    pub min_novelty: f32,
    /// Cells a track must reach beyond where it was first seen (with a one-cell margin) before
    /// it may raise the alert; 0: no growth needed.
    #[serde(rename = "alert_min_growth")]
    pub min_growth: u32,
}

/// The defaults, which the node's parameter table takes as its own; why these values:
/// `docs/alerts.md`.
impl Default for TemporalConfig {
    fn default() -> Self {
        TemporalConfig {
            k: 3,
            n: 5,
            min_overlap: 0.1,
            clear_after_s: 300.0,
            min_score: 0.85,
            scenery_window_s: 1800.0,
            habit: 0.5,
            min_novelty: 0.5,
            min_growth: 1,
        }
    }
}

/// Each side of a box is pushed out by this fraction of the box's larger side for association.
pub const DILATION: f32 = 0.25;

/// One followed region (or group of regions: a plume that split).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    pub id: u32,
    /// The union of the boxes of its regions when last seen.
    pub bbox: BBox,
    /// `bbox` before this frame: the parts of a plume that split match where it was.
    pub last_bbox: BBox,
    /// Bit i set: seen i frames ago (bit 0: this frame).
    pub history: u64,
    /// Bit i set: seen, and novel, i frames ago.
    pub novel_history: u64,
    pub frames_seen: u32,
    pub first_seen_ns: i64,
    pub last_seen_ns: i64,
    /// Seen in k of the last n frames (now or when it raised the alert).
    pub confirmed: bool,
    /// Peak probability of each of its last `n` sightings, newest last.
    pub peaks: VecDeque<f32>,
    /// Summed area fraction of its regions when first seen and when last seen.
    pub start_area: f32,
    pub area: f32,
    /// Memory cells its regions covered when last seen, and how many of them were not habitual.
    pub cells: u32,
    pub novel_cells: u32,
    /// Where it was first seen: memory cells (c0, r0, c1, r1, exclusive ends, in the view's
    /// shift) of its box, one cell of margin around.
    pub origin: CellRect,
    /// Cells of its box outside `origin` when last seen.
    pub grown: u32,
    /// It reached `min_growth` cells beyond its origin at some sighting.
    pub grew: bool,
    /// It raised the alert (until it clears).
    pub raised: bool,
    /// When it last reached a cell outside the habitual places (ns; while raised).
    pub live_ns: i64,
}

impl Track {
    /// The mean peak probability over its last sightings.
    pub fn score(&self) -> f32 {
        if self.peaks.is_empty() {
            0.0
        } else {
            self.peaks.iter().sum::<f32>() / self.peaks.len() as f32
        }
    }

    /// Share of the cells its regions covered when last seen that were not habitual.
    pub fn novelty(&self) -> f32 {
        if self.cells == 0 {
            1.0
        } else {
            self.novel_cells as f32 / self.cells as f32
        }
    }
}

/// A rectangle of memory cells: c0, r0, c1, r1 (exclusive ends); signed, a view's shift may
/// take it past the grid's edges.
pub type CellRect = (i64, i64, i64, i64);

fn rect_area(r: CellRect) -> i64 {
    (r.2 - r.0).max(0) * (r.3 - r.1).max(0)
}

fn rect_union(a: CellRect, b: CellRect) -> CellRect {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

fn rect_intersection(a: CellRect, b: CellRect) -> CellRect {
    (a.0.max(b.0), a.1.max(b.1), a.2.min(b.2), a.3.min(b.3))
}

/// What the filter says about one region of the current frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackState {
    pub track_id: u32,
    pub frames_seen: u32,
    pub first_seen_ns: i64,
    pub confirmed: bool,
}

/// The alert for the current frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AlertState {
    pub active: bool,
    /// Regions of this frame whose tracks are confirmed.
    pub confirmed_count: u32,
    /// Largest area fraction among them (0 when none).
    pub max_area_fraction: f32,
    /// Message time since the alert was raised; 0 when not active.
    pub seconds_since_first_confirmed: f64,
    /// When the active alert was raised (ns); 0 when not active.
    pub since_ns: i64,
    /// The alerting track: its id, score, novelty when last seen, area when last seen and when
    /// first seen (0 when not active).
    pub track_id: u32,
    pub confidence: f32,
    pub novelty: f32,
    pub area_fraction: f32,
    pub start_area_fraction: f32,
}

#[derive(Debug)]
pub struct TemporalFilter {
    cfg: TemporalConfig,
    tracks: Vec<Track>,
    next_id: u32,
    alert_since_ns: Option<i64>,
    scenery: Option<SceneryMemory>,
    /// The view's offset in memory cells from where the memory started (from a pose).
    view_shift: (i32, i32),
}

fn dilate(b: BBox) -> (f32, f32, f32, f32) {
    let pad = DILATION * (b.2 - b.0).max(b.3 - b.1) as f32;
    (b.0 as f32 - pad, b.1 as f32 - pad, b.2 as f32 + pad, b.3 as f32 + pad)
}

/// Intersection over the smaller box, of the two boxes dilated.
fn overlap(a: BBox, b: BBox) -> f32 {
    let (a, b) = (dilate(a), dilate(b));
    let ix = (a.2.min(b.2) - a.0.max(b.0)).max(0.0);
    let iy = (a.3.min(b.3) - a.1.max(b.1)).max(0.0);
    let area = |r: (f32, f32, f32, f32)| (r.2 - r.0) * (r.3 - r.1);
    let smaller = area(a).min(area(b));
    if smaller <= 0.0 {
        0.0
    } else {
        ix * iy / smaller
    }
}

fn union(a: BBox, b: BBox) -> BBox {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

impl TemporalFilter {
    pub fn new(cfg: TemporalConfig) -> Self {
        TemporalFilter {
            cfg: Self::clamped(cfg),
            tracks: Vec::new(),
            next_id: 1,
            alert_since_ns: None,
            scenery: None,
            view_shift: (0, 0),
        }
    }

    fn clamped(cfg: TemporalConfig) -> TemporalConfig {
        let n = cfg.n.clamp(1, 64);
        TemporalConfig {
            n,
            k: cfg.k.clamp(1, n),
            clear_after_s: cfg.clear_after_s.max(0.0),
            scenery_window_s: cfg.scenery_window_s.max(0.0),
            ..cfg
        }
    }

    /// New settings from the next update on; the tracks, their histories and the scenery memory
    /// carry over (a memory turned off is dropped).
    pub fn set_config(&mut self, cfg: TemporalConfig) {
        self.cfg = Self::clamped(cfg);
        if self.cfg.scenery_window_s == 0.0 {
            self.scenery = None;
        }
    }

    /// The tracks alive now.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The scenery memory, once a frame has been seen (and the memory is on).
    pub fn scenery(&self) -> Option<&SceneryMemory> {
        self.scenery.as_ref()
    }

    /// The camera moved: the scenery memory starts afresh from the next frame. The tracks carry
    /// on (a vehicle that turns to keep a plume in view keeps its track; one whose view left it
    /// behind sees it lapse), and a raised alert holds until it clears as usual.
    pub fn restart_scenery(&mut self) {
        self.scenery = None;
        self.view_shift = (0, 0);
    }

    /// From the next update on, the view is `shift` cells (columns, rows) from the direction
    /// the scenery memory started in: a camera whose pose is known keeps its memory in world
    /// directions while it turns.
    pub fn set_view_shift(&mut self, shift: (i32, i32)) {
        self.view_shift = shift;
    }

    /// The view's offset in use.
    pub fn view_shift(&self) -> (i32, i32) {
        self.view_shift
    }

    fn window(&self) -> u64 {
        if self.cfg.n >= 64 {
            u64::MAX
        } else {
            (1u64 << self.cfg.n) - 1
        }
    }

    /// The track a region continues: the oldest of those it overlaps, which absorbs the others
    /// (their regions merged); a new track when it overlaps none.
    fn associate(
        &mut self,
        bbox: BBox,
        stamp_ns: i64,
        seen_now: &mut Vec<bool>,
        merged: &mut Vec<(u32, u32)>,
    ) -> usize {
        let matches: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| {
                let t = &self.tracks[i];
                let o = overlap(t.bbox, bbox).max(overlap(t.last_bbox, bbox));
                o > 0.0 && o >= self.cfg.min_overlap
            })
            .collect();
        let Some(&keep) = matches.iter().min_by_key(|&&i| self.tracks[i].id) else {
            self.tracks.push(Track {
                id: self.next_id,
                bbox,
                last_bbox: bbox,
                history: 0,
                novel_history: 0,
                frames_seen: 0,
                first_seen_ns: stamp_ns,
                last_seen_ns: stamp_ns,
                confirmed: false,
                peaks: VecDeque::new(),
                start_area: 0.0,
                area: 0.0,
                cells: 0,
                novel_cells: 0,
                origin: (0, 0, 0, 0),
                grown: 0,
                grew: false,
                raised: false,
                live_ns: stamp_ns,
            });
            seen_now.push(false);
            self.next_id = self.next_id.wrapping_add(1).max(1);
            return self.tracks.len() - 1;
        };
        let mut absorbed: Vec<usize> = matches.into_iter().filter(|&i| i != keep).collect();
        absorbed.sort_unstable_by(|a, b| b.cmp(a));
        let mut keep = keep;
        for i in absorbed {
            let other = self.tracks.remove(i);
            let was_seen = seen_now.remove(i);
            if i < keep {
                keep -= 1;
            }
            let other_id = other.id;
            self.absorb(keep, other, was_seen, seen_now[keep], stamp_ns);
            merged.push((other_id, self.tracks[keep].id));
            seen_now[keep] |= was_seen;
        }
        keep
    }

    /// Track `keep` takes over `other`'s history; when `other` was seen in this frame, its
    /// regions so far count as the kept track's.
    fn absorb(&mut self, keep: usize, other: Track, was_seen: bool, keep_seen: bool, stamp_ns: i64) {
        let n = self.cfg.n as usize;
        let t = &mut self.tracks[keep];
        t.history |= other.history;
        t.novel_history |= other.novel_history;
        t.confirmed |= other.confirmed;
        t.origin = rect_union(t.origin, other.origin);
        t.grew |= other.grew;
        if other.raised && !t.raised {
            (t.raised, t.live_ns) = (true, other.live_ns);
        } else if other.raised {
            t.live_ns = t.live_ns.max(other.live_ns);
        }
        t.last_seen_ns = t.last_seen_ns.max(other.last_seen_ns);
        if !was_seen {
            return;
        }
        let peak = other.peaks.back().copied().unwrap_or_default();
        if keep_seen {
            t.bbox = union(t.bbox, other.bbox);
            t.area += other.area;
            t.cells += other.cells;
            t.novel_cells += other.novel_cells;
            if let Some(p) = t.peaks.back_mut() {
                *p = p.max(peak);
            }
        } else {
            (t.bbox, t.area, t.last_seen_ns) = (other.bbox, other.area, stamp_ns);
            (t.cells, t.novel_cells) = (other.cells, other.novel_cells);
            t.frames_seen += 1;
            t.peaks.push_back(peak);
            while t.peaks.len() > n {
                t.peaks.pop_front();
            }
        }
    }

    /// Adds one region of this frame to track `i`, with its memory cells (all, not habitual).
    fn add_region(&mut self, i: usize, r: &Region, cells: (u32, u32), stamp_ns: i64, first_of_frame: bool) {
        let bbox = (r.x0, r.y0, r.x1, r.y1);
        let n = self.cfg.n as usize;
        let t = &mut self.tracks[i];
        if first_of_frame {
            t.bbox = bbox;
            t.area = r.area_fraction;
            (t.cells, t.novel_cells) = cells;
            t.history |= 1;
            t.frames_seen += 1;
            t.last_seen_ns = stamp_ns;
            t.peaks.push_back(r.peak);
            while t.peaks.len() > n {
                t.peaks.pop_front();
            }
        } else {
            t.bbox = union(t.bbox, bbox);
            t.area += r.area_fraction;
            t.cells += cells.0;
            t.novel_cells += cells.1;
            if let Some(p) = t.peaks.back_mut() {
                *p = p.max(r.peak);
            }
        }
        if t.frames_seen == 1 {
            t.start_area = t.area;
        }
    }

    /// The cells of a box in frame pixels, in the view's shift.
    fn cell_rect(&self, geometry: FrameGeometry, b: BBox) -> CellRect {
        let (cs, rs) = geometry.cells_of(b);
        let (dc, dr) = (i64::from(self.view_shift.0), i64::from(self.view_shift.1));
        (cs.start as i64 + dc, rs.start as i64 + dr, cs.end as i64 + dc, rs.end as i64 + dr)
    }

    /// Each track seen now: a new one takes its box's cells, with a one-cell margin, as its
    /// origin; the others count their box's cells outside it.
    fn measure_growth(&mut self, seen_now: &[bool], geometry: FrameGeometry) {
        for i in (0..self.tracks.len()).filter(|&i| seen_now[i]) {
            let cells = self.cell_rect(geometry, self.tracks[i].bbox);
            let t = &mut self.tracks[i];
            if t.frames_seen == 1 {
                (t.origin, t.grown) = ((cells.0 - 1, cells.1 - 1, cells.2 + 1, cells.3 + 1), 0);
            } else {
                let outside = rect_area(cells) - rect_area(rect_intersection(cells, t.origin));
                t.grown = outside.max(0) as u32;
            }
        }
    }

    /// After every region of the frame: confirmation, novelty and the alert rule of each track
    /// seen now.
    fn judge(&mut self, seen_now: &[bool], stamp_ns: i64) {
        let window = self.window();
        let cfg = self.cfg;
        for (t, _) in self.tracks.iter_mut().zip(seen_now).filter(|(_, s)| **s) {
            t.confirmed = t.raised || (t.history & window).count_ones() >= cfg.k;
            t.novel_history |= u64::from(t.novelty() >= cfg.min_novelty);
            if t.raised && t.novelty() > 0.0 {
                t.live_ns = stamp_ns;
            }
            t.grew |= t.grown >= cfg.min_growth;
            let novel = (t.novel_history & window).count_ones() >= cfg.k;
            if !t.raised && t.confirmed && novel && t.grew && t.score() >= cfg.min_score {
                (t.raised, t.live_ns) = (true, stamp_ns);
            }
        }
    }

    /// Each region's memory cells, all and not habitual (every cell novel without a memory).
    fn region_cells(&mut self, geometry: FrameGeometry, regions: &[Region]) -> Vec<(u32, u32)> {
        if self.cfg.scenery_window_s == 0.0 {
            return vec![(1, 1); regions.len()];
        }
        if self.scenery.as_ref().is_some_and(|m| m.geometry() != geometry) {
            self.restart_scenery();
        }
        let memory = self.scenery.get_or_insert_with(|| SceneryMemory::new(geometry));
        memory.set_shift(self.view_shift);
        regions.iter().map(|r| memory.novel_cells(&[(r.x0, r.y0, r.x1, r.y1)], self.cfg.habit)).collect()
    }

    /// Feeds one processed frame (stamp in nanoseconds, its frame and model-input sizes, its
    /// regions) and returns each region's track state (same order) and the alert.
    pub fn update(
        &mut self,
        stamp_ns: i64,
        geometry: FrameGeometry,
        regions: &[Region],
    ) -> (Vec<TrackState>, AlertState) {
        for t in &mut self.tracks {
            t.history <<= 1;
            t.novel_history <<= 1;
            t.last_bbox = t.bbox;
        }
        let cells = self.region_cells(geometry, regions);
        let mut seen_now = vec![false; self.tracks.len()];
        let mut owner = Vec::with_capacity(regions.len());
        let mut merged = Vec::new();
        for (r, &c) in regions.iter().zip(&cells) {
            let i = self.associate((r.x0, r.y0, r.x1, r.y1), stamp_ns, &mut seen_now, &mut merged);
            let first = !seen_now[i];
            self.add_region(i, r, c, stamp_ns, first);
            seen_now[i] = true;
            owner.push(self.tracks[i].id);
        }
        self.measure_growth(&seen_now, geometry);
        self.judge(&seen_now, stamp_ns);
        let states: Vec<TrackState> = owner.iter().map(|&id| self.state_of(id, &merged, stamp_ns)).collect();
        self.expire(stamp_ns);
        if let Some(memory) = &mut self.scenery {
            let boxes: Vec<BBox> = regions.iter().map(|r| (r.x0, r.y0, r.x1, r.y1)).collect();
            memory.observe(stamp_ns, &boxes, self.cfg.scenery_window_s);
        }
        let alert = self.alert(stamp_ns, regions, &states);
        (states, alert)
    }

    /// The state of track `id`, followed through this frame's merges.
    fn state_of(&self, mut id: u32, merged: &[(u32, u32)], stamp_ns: i64) -> TrackState {
        while let Some(&(_, into)) = merged.iter().find(|(from, _)| *from == id) {
            id = into;
        }
        match self.tracks.iter().find(|t| t.id == id) {
            Some(t) => TrackState {
                track_id: t.id,
                frames_seen: t.frames_seen,
                first_seen_ns: t.first_seen_ns,
                confirmed: t.confirmed,
            },
            None => TrackState { track_id: id, frames_seen: 0, first_seen_ns: stamp_ns, confirmed: false },
        }
    }

    /// Clears the raised tracks that went `clear_after_s` unseen (dropped) or on habitual cells
    /// only (kept as ordinary tracks), then drops the tracks not seen within the window.
    fn expire(&mut self, stamp_ns: i64) {
        let window = self.window();
        let clear_ns = (self.cfg.clear_after_s * 1e9) as i64;
        for t in &mut self.tracks {
            if t.raised && stamp_ns - t.live_ns > clear_ns && stamp_ns - t.last_seen_ns <= clear_ns {
                t.raised = false;
            }
        }
        self.tracks.retain(|t| if t.raised { stamp_ns - t.last_seen_ns <= clear_ns } else { t.history & window != 0 });
    }

    fn alert(&mut self, stamp_ns: i64, regions: &[Region], states: &[TrackState]) -> AlertState {
        let confirmed: Vec<usize> = states.iter().enumerate().filter(|(_, s)| s.confirmed).map(|(i, _)| i).collect();
        let alerting = self.tracks.iter().filter(|t| t.raised).min_by_key(|t| t.id);
        let mut alert = AlertState {
            active: alerting.is_some(),
            confirmed_count: confirmed.len() as u32,
            max_area_fraction: confirmed.iter().map(|&i| regions[i].area_fraction).fold(0.0, f32::max),
            ..AlertState::default()
        };
        match alerting {
            Some(t) => {
                let since = *self.alert_since_ns.get_or_insert(stamp_ns);
                alert.since_ns = since;
                alert.seconds_since_first_confirmed = (stamp_ns - since) as f64 * 1e-9;
                alert.track_id = t.id;
                alert.confidence = t.score();
                alert.novelty = t.novelty();
                alert.area_fraction = t.area;
                alert.start_area_fraction = t.start_area;
            }
            None => self.alert_since_ns = None,
        }
        alert
    }
}

#[cfg(test)]
mod tests;
