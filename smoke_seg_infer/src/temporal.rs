//! The temporal filter: smoke persists and grows, false positives flicker or sit still.
//!
//! Regions are followed from frame to frame as *tracks*. A region continues every track whose
//! box, dilated by [`DILATION`] of its size, overlaps the region's dilated box by at least
//! `min_overlap` of the smaller of the two; so a plume that grows several times between frames
//! keeps its track, the parts of a plume that splits continue the same track, and a region that
//! touches two tracks merges them into the older one.
//!
//! A track is *confirmed* once it was seen in at least `k` of the last `n` processed frames. A
//! confirmed track *raises* the alert when its score (the mean of its regions' peak
//! probabilities over its last `n` sightings) reaches `min_score` and, with `require_change`,
//! when it is new: a track that was there from the first `n` frames counts only once it has
//! grown [`GROWTH`] times or moved by its own size (a fixed camera's scenery does neither).
//! Once raised, the alert holds while its track is seen and clears only after `clear_after_s`
//! seconds (of message time) without a detection continuing it.

use std::collections::VecDeque;

use crate::postprocess::Region;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemporalConfig {
    /// Hits needed...
    pub k: u32,
    /// ...within this many most recent frames (at most 64).
    pub n: u32,
    /// Overlap of the dilated boxes (intersection over the smaller box) for a region to continue
    /// a track.
    pub min_overlap: f32,
    /// Seconds of message time without a continuing detection after which a raised alert clears.
    pub clear_after_s: f64,
    /// A confirmed track raises the alert only when its score reaches this.
    pub min_score: f32,
    /// Tracks present from the first `n` frames raise the alert only once they grow or move.
    pub require_change: bool,
}

/// The node's defaults (its parameter table says the same, and a test keeps them equal):
/// `alert_min_score` 0.85 and `alert_require_change` off are chosen from the sweep in
/// `docs/alerts.md`.
impl Default for TemporalConfig {
    fn default() -> Self {
        TemporalConfig { k: 3, n: 5, min_overlap: 0.1, clear_after_s: 300.0, min_score: 0.85, require_change: false }
    }
}

/// Each side of a box is pushed out by this fraction of the box's larger side for association.
pub const DILATION: f32 = 0.25;
/// With `require_change`, a track from the first frames is new once its area reaches this
/// multiple of its area when first seen...
pub const GROWTH: f32 = 2.0;
/// ...or its box centre has moved by this multiple of its first box's larger side.
pub const MOVED: f32 = 1.0;

type BBox = (u32, u32, u32, u32);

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
    pub start_bbox: BBox,
    /// First seen within the filter's first `n` frames.
    pub from_start: bool,
    /// It has grown or moved since (latched).
    pub changed: bool,
    /// It raised the alert (latched until the track ends).
    pub raised: bool,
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
    /// The alerting track: its id, score, area when last seen and when first seen (0 when not active).
    pub track_id: u32,
    pub confidence: f32,
    pub area_fraction: f32,
    pub start_area_fraction: f32,
}

#[derive(Debug)]
pub struct TemporalFilter {
    cfg: TemporalConfig,
    tracks: Vec<Track>,
    next_id: u32,
    frames: u64,
    alert_since_ns: Option<i64>,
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

fn centre(b: BBox) -> (f32, f32) {
    ((b.0 + b.2) as f32 / 2.0, (b.1 + b.3) as f32 / 2.0)
}

impl TemporalFilter {
    pub fn new(cfg: TemporalConfig) -> Self {
        TemporalFilter { cfg: Self::clamped(cfg), tracks: Vec::new(), next_id: 1, frames: 0, alert_since_ns: None }
    }

    fn clamped(cfg: TemporalConfig) -> TemporalConfig {
        let n = cfg.n.clamp(1, 64);
        TemporalConfig { n, k: cfg.k.clamp(1, n), clear_after_s: cfg.clear_after_s.max(0.0), ..cfg }
    }

    /// New settings from the next update on; the tracks and their histories carry over.
    pub fn set_config(&mut self, cfg: TemporalConfig) {
        self.cfg = Self::clamped(cfg);
    }

    /// The tracks alive now.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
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
                frames_seen: 0,
                first_seen_ns: stamp_ns,
                last_seen_ns: stamp_ns,
                confirmed: false,
                peaks: VecDeque::new(),
                start_area: 0.0,
                area: 0.0,
                start_bbox: bbox,
                from_start: self.frames < u64::from(self.cfg.n),
                changed: false,
                raised: false,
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
            let t = &mut self.tracks[keep];
            merged.push((other.id, t.id));
            t.history |= other.history;
            t.confirmed |= other.confirmed;
            t.raised |= other.raised;
            t.changed |= other.changed;
            t.from_start &= other.from_start;
            t.last_seen_ns = t.last_seen_ns.max(other.last_seen_ns);
            if was_seen {
                // merged within this frame: its regions so far count as the kept track's
                let peak = other.peaks.back().copied().unwrap_or_default();
                if seen_now[keep] {
                    t.bbox = union(t.bbox, other.bbox);
                    t.area += other.area;
                    if let Some(p) = t.peaks.back_mut() {
                        *p = p.max(peak);
                    }
                } else {
                    (t.bbox, t.area, t.last_seen_ns) = (other.bbox, other.area, stamp_ns);
                    t.frames_seen += 1;
                    t.peaks.push_back(peak);
                    while t.peaks.len() > self.cfg.n as usize {
                        t.peaks.pop_front();
                    }
                }
                seen_now[keep] = true;
            }
        }
        keep
    }

    /// Adds one region of this frame to track `i`.
    fn add_region(&mut self, i: usize, r: &Region, stamp_ns: i64, first_of_frame: bool) {
        let bbox = (r.x0, r.y0, r.x1, r.y1);
        let n = self.cfg.n as usize;
        let t = &mut self.tracks[i];
        if first_of_frame {
            t.bbox = bbox;
            t.area = r.area_fraction;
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
            if let Some(p) = t.peaks.back_mut() {
                *p = p.max(r.peak);
            }
        }
        if t.frames_seen == 1 && first_of_frame {
            t.start_area = r.area_fraction;
            t.start_bbox = bbox;
        } else if t.frames_seen == 1 {
            t.start_area = t.area;
            t.start_bbox = t.bbox;
        }
    }

    /// After every region of the frame: confirmation, change and the alert rule of each track
    /// seen now.
    fn judge(&mut self, seen_now: &[bool]) {
        let window = self.window();
        let cfg = self.cfg;
        for (t, _) in self.tracks.iter_mut().zip(seen_now).filter(|(_, s)| **s) {
            t.confirmed = t.raised || (t.history & window).count_ones() >= cfg.k;
            let (c0, c1) = (centre(t.start_bbox), centre(t.bbox));
            let size = (t.start_bbox.2 - t.start_bbox.0).max(t.start_bbox.3 - t.start_bbox.1).max(1) as f32;
            let moved = (c1.0 - c0.0).hypot(c1.1 - c0.1) >= MOVED * size;
            t.changed |= (t.start_area > 0.0 && t.area >= GROWTH * t.start_area) || moved;
            let novel = !cfg.require_change || !t.from_start || t.changed;
            t.raised |= t.confirmed && t.score() >= cfg.min_score && novel;
        }
    }

    /// Feeds one processed frame (stamp in nanoseconds, its regions) and returns each region's
    /// track state (same order) and the alert.
    pub fn update(&mut self, stamp_ns: i64, regions: &[Region]) -> (Vec<TrackState>, AlertState) {
        for t in &mut self.tracks {
            t.history <<= 1;
            t.last_bbox = t.bbox;
        }
        let mut seen_now = vec![false; self.tracks.len()];
        let mut owner = Vec::with_capacity(regions.len());
        let mut merged = Vec::new();
        for r in regions {
            let i = self.associate((r.x0, r.y0, r.x1, r.y1), stamp_ns, &mut seen_now, &mut merged);
            let first = !seen_now[i];
            self.add_region(i, r, stamp_ns, first);
            seen_now[i] = true;
            owner.push(self.tracks[i].id);
        }
        self.judge(&seen_now);
        let states: Vec<TrackState> = owner.iter().map(|&id| self.state_of(id, &merged, stamp_ns)).collect();
        self.expire(stamp_ns);
        self.frames += 1;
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

    /// Drops the tracks not seen within the window, except raised ones younger than
    /// `clear_after_s` since last seen.
    fn expire(&mut self, stamp_ns: i64) {
        let window = self.window();
        let clear_ns = (self.cfg.clear_after_s * 1e9) as i64;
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
                alert.area_fraction = t.area;
                alert.start_area_fraction = t.start_area;
            }
            None => self.alert_since_ns = None,
        }
        alert
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEC: i64 = 1_000_000_000;

    fn region_box(x0: u32, y0: u32, w: u32, h: u32, peak: f32) -> Region {
        Region {
            x0,
            y0,
            x1: x0 + w,
            y1: y0 + h,
            area_pixels: w * h,
            area_fraction: (w * h) as f32 / (1920.0 * 1080.0),
            centroid: (x0 as f32 + w as f32 / 2.0, y0 as f32 + h as f32 / 2.0),
            base: (x0 as f32 + w as f32 / 2.0, (y0 + h) as f32),
            score: peak * 0.8,
            peak,
        }
    }

    fn region(x0: u32, y0: u32) -> Region {
        region_box(x0, y0, 10, 10, 0.9)
    }

    fn cfg(k: u32, n: u32) -> TemporalConfig {
        TemporalConfig { k, n, clear_after_s: 0.0, ..TemporalConfig::default() }
    }

    #[test]
    fn persistent_smoke_confirms_after_k_of_n_and_flicker_does_not() {
        let mut f = TemporalFilter::new(cfg(3, 5));
        // frames 0,1: seen; not yet confirmed
        for i in 0..2 {
            let (s, a) = f.update(i * SEC, &[region(100, 100)]);
            assert!(!s[0].confirmed && !a.active);
        }
        // frame 2: third hit -> confirmed, alert starts
        let (s, a) = f.update(2 * SEC, &[region(102, 101)]);
        assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 3);
        assert_eq!((a.seconds_since_first_confirmed, a.since_ns, a.track_id), (0.0, 2 * SEC, 1));
        let (_, a) = f.update(3 * SEC, &[region(104, 102)]);
        assert_eq!(a.seconds_since_first_confirmed, 1.0);
        assert!((a.confidence - 0.9).abs() < 1e-6 && a.area_fraction > 0.0 && a.start_area_fraction > 0.0);
        // a false positive that flickers (every third frame: at most 2 hits in any 5) never confirms
        let mut g = TemporalFilter::new(cfg(3, 5));
        for i in 0..30 {
            let regions = if i % 3 == 0 { vec![region(500, 500)] } else { vec![] };
            let (_, a) = g.update(i * SEC, &regions);
            assert!(!a.active, "frame {i}");
        }
        // with clear_after 0 the alert ends when the confirmed smoke is gone
        let (_, a) = f.update(4 * SEC, &[]);
        assert!(!a.active && a.seconds_since_first_confirmed == 0.0 && a.since_ns == 0);
        // regions in different places are different tracks
        let mut h = TemporalFilter::new(TemporalConfig::default());
        for i in 0..5 {
            let (s, a) = h.update(i * SEC, &[region(10 + 100 * i as u32, 10)]);
            assert!(!a.active && s[0].frames_seen == 1);
        }
    }

    #[test]
    fn a_new_config_applies_from_the_next_frame_and_keeps_the_tracks() {
        let mut f = TemporalFilter::new(cfg(3, 5));
        let (s, a) = f.update(0, &[region(100, 100)]);
        assert!(!s[0].confirmed && !a.active);
        f.set_config(cfg(1, 5));
        let (s, a) = f.update(1, &[region(101, 100)]);
        assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 2, "{s:?}");
        // clamped as at construction: k never above n
        f.set_config(TemporalConfig { k: 9, n: 2, ..cfg(1, 5) });
        assert_eq!((f.cfg.k, f.cfg.n), (2, 2));
    }

    #[test]
    fn a_plume_that_grows_three_times_a_frame_and_splits_keeps_one_track() {
        let mut f = TemporalFilter::new(TemporalConfig::default());
        // Grows 3x in area each frame around a fixed base, from 12x8 px; at frame 3 it splits into
        // two regions (left and right halves with a gap), at frame 4 it is one again.
        let (mut w, mut h) = (12.0f32, 8.0f32);
        let mut ids = Vec::new();
        let mut active = Vec::new();
        for i in 0..7 {
            let (x0, y0) = ((900.0 - w / 2.0) as u32, (600.0 - h) as u32);
            let regions = if i == 3 {
                let half = (w / 2.0) as u32;
                vec![
                    region_box(x0, y0, half - 4, h as u32, 0.9),
                    region_box(x0 + half + 4, y0, half - 4, h as u32, 0.9),
                ]
            } else {
                vec![region_box(x0, y0, w as u32, h as u32, 0.9)]
            };
            let (s, a) = f.update(i * 60 * SEC, &regions);
            ids.extend(s.iter().map(|s| s.track_id));
            active.push(a.active);
            w *= 3f32.sqrt();
            h *= 3f32.sqrt();
        }
        assert!(ids.iter().all(|&id| id == 1), "one track: {ids:?}");
        assert_eq!(active, [false, false, true, true, true, true, true]);
        assert_eq!(f.tracks().len(), 1);
    }

    #[test]
    fn two_tracks_that_one_region_touches_merge_into_the_older() {
        let mut f = TemporalFilter::new(TemporalConfig::default());
        f.update(0, &[region(100, 100), region(200, 100)]);
        let (s, _) = f.update(SEC, &[region(100, 100), region(200, 100)]);
        assert_eq!(s.iter().map(|s| s.track_id).collect::<Vec<_>>(), [1, 2]);
        let (s, a) = f.update(2 * SEC, &[region_box(100, 100, 110, 10, 0.9)]);
        assert_eq!((s[0].track_id, s[0].frames_seen, s[0].confirmed), (1, 3, true));
        assert!(a.active && f.tracks().len() == 1);
        // within one frame: a region continues track 2, then a wider one touches tracks 1 and 2
        let mut g = TemporalFilter::new(TemporalConfig::default());
        g.update(0, &[region(100, 100), region(200, 100)]);
        let (s, _) = g.update(SEC, &[region(200, 100), region_box(100, 100, 110, 10, 0.95)]);
        let seen: Vec<(u32, u32)> = s.iter().map(|s| (s.track_id, s.frames_seen)).collect();
        assert_eq!(seen, [(1, 2), (1, 2)], "both regions are track 1, seen in two frames");
        let t = &g.tracks()[0];
        assert_eq!((g.tracks().len(), t.peaks.len(), t.bbox), (1, 2, (100, 100, 210, 110)));
        assert!((t.peaks[1] - 0.95).abs() < 1e-6, "{:?}", t.peaks);
    }

    #[test]
    fn the_alert_holds_through_a_gap_and_clears_after_clear_after() {
        let c = TemporalConfig { clear_after_s: 150.0, ..TemporalConfig::default() };
        let mut f = TemporalFilter::new(c);
        let seen = [true, true, true, false, false, true, false, false, false, false];
        let mut active = Vec::new();
        let mut since = Vec::new();
        for (i, &s) in seen.iter().enumerate() {
            let regions = if s { vec![region(100, 100)] } else { vec![] };
            let (_, a) = f.update(i as i64 * 60 * SEC, &regions);
            active.push(a.active);
            since.push(a.since_ns);
        }
        // raised at frame 2; frames 3-4 unseen (120 s <= 150 s) hold it; seen at 5; unseen from 6:
        // 60 and 120 s hold, 180 s > 150 s clears
        assert_eq!(active, [false, false, true, true, true, true, true, true, false, false]);
        assert!(since[2..8].iter().all(|&s| s == 2 * 60 * SEC), "{since:?}");
        assert_eq!(since[8], 0);
    }

    #[test]
    fn a_low_score_track_raises_no_alert() {
        let c = TemporalConfig { min_score: 0.8, ..TemporalConfig::default() };
        let mut f = TemporalFilter::new(c);
        for i in 0..10 {
            let (s, a) = f.update(i * SEC, &[region_box(100, 100, 10, 10, 0.6)]);
            assert!(!a.active, "frame {i}");
            assert_eq!(s[0].confirmed, i >= 2);
        }
        // the same place scoring higher: the mean of the last n peaks reaches 0.8 after a few frames
        let mut first = None;
        for i in 10..20 {
            let (_, a) = f.update(i * SEC, &[region_box(100, 100, 10, 10, 1.0)]);
            if a.active && first.is_none() {
                first = Some(i);
                assert!(a.confidence >= 0.8, "{a:?}");
            }
        }
        // the mean of the last five peaks: 0.68, 0.76, then 0.84 at frame 12
        assert_eq!(first, Some(12));
    }

    #[test]
    fn static_scenery_from_the_first_frames_raises_no_alert_when_change_is_required() {
        let c = TemporalConfig { require_change: true, ..TemporalConfig::default() };
        let mut f = TemporalFilter::new(c);
        let mut g = TemporalFilter::new(TemporalConfig::default());
        for i in 0..40 {
            let (_, a) = f.update(i * SEC, &[region(300, 300)]);
            assert!(!a.active, "frame {i}");
            let (_, b) = g.update(i * SEC, &[region(300, 300)]);
            assert_eq!(b.active, i >= 2, "without the rule, frame {i}");
        }
        // a new region later in the stream is not scenery
        let mut active = false;
        for i in 40..43 {
            let (_, a) = f.update(i * SEC, &[region(300, 300), region(900, 500)]);
            active = a.active;
        }
        assert!(active);
        // the scenery region that starts to grow counts once it has doubled
        let mut h = TemporalFilter::new(c);
        for i in 0..10 {
            let (_, a) = h.update(i * SEC, &[region(300, 300)]);
            assert!(!a.active);
        }
        let (_, a) = h.update(10 * SEC, &[region_box(300, 300, 15, 15, 0.9)]);
        assert!(a.active && a.start_area_fraction < a.area_fraction);
    }
}
