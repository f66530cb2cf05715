//! The temporal filter: smoke persists, false positives flicker. A region is followed from frame
//! to frame by overlap of its box; a track is *confirmed* once it was seen in at least `k` of the
//! last `n` processed frames, and the alert is active while a confirmed track is seen.

use crate::postprocess::Region;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemporalConfig {
    /// Hits needed...
    pub k: u32,
    /// ...within this many most recent frames (at most 64).
    pub n: u32,
    /// Box overlap (intersection over the smaller box) for a region to continue a track.
    pub min_overlap: f32,
}

impl Default for TemporalConfig {
    fn default() -> Self {
        TemporalConfig { k: 3, n: 5, min_overlap: 0.1 }
    }
}

/// One followed region.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    pub id: u32,
    pub bbox: (u32, u32, u32, u32),
    /// Bit i set: seen i frames ago (bit 0: this frame).
    pub history: u64,
    pub frames_seen: u32,
    pub first_seen_ns: i64,
    pub confirmed: bool,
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
#[derive(Clone, Debug, PartialEq)]
pub struct AlertState {
    pub active: bool,
    pub confirmed_count: u32,
    pub max_area_fraction: f32,
    pub seconds_since_first_confirmed: f64,
}

#[derive(Debug)]
pub struct TemporalFilter {
    cfg: TemporalConfig,
    tracks: Vec<Track>,
    next_id: u32,
    alert_since_ns: Option<i64>,
}

fn overlap(a: (u32, u32, u32, u32), b: (u32, u32, u32, u32)) -> f32 {
    let ix = a.2.min(b.2).saturating_sub(a.0.max(b.0));
    let iy = a.3.min(b.3).saturating_sub(a.1.max(b.1));
    let inter = (ix as f64) * (iy as f64);
    let area = |r: (u32, u32, u32, u32)| ((r.2 - r.0) as f64) * ((r.3 - r.1) as f64);
    let smaller = area(a).min(area(b));
    if smaller <= 0.0 {
        0.0
    } else {
        (inter / smaller) as f32
    }
}

impl TemporalFilter {
    pub fn new(cfg: TemporalConfig) -> Self {
        TemporalFilter { cfg: Self::clamped(cfg), tracks: Vec::new(), next_id: 1, alert_since_ns: None }
    }

    fn clamped(cfg: TemporalConfig) -> TemporalConfig {
        let n = cfg.n.clamp(1, 64);
        TemporalConfig { n, k: cfg.k.clamp(1, n), ..cfg }
    }

    /// New settings from the next update on; the tracks and their histories carry over.
    pub fn set_config(&mut self, cfg: TemporalConfig) {
        self.cfg = Self::clamped(cfg);
    }

    fn window(&self) -> u64 {
        if self.cfg.n >= 64 {
            u64::MAX
        } else {
            (1u64 << self.cfg.n) - 1
        }
    }

    /// Feeds one processed frame (stamp in nanoseconds, its regions) and returns each region's
    /// track state (same order) and the alert.
    pub fn update(&mut self, stamp_ns: i64, regions: &[Region]) -> (Vec<TrackState>, AlertState) {
        for t in &mut self.tracks {
            t.history <<= 1;
        }
        let mut states = Vec::with_capacity(regions.len());
        let mut claimed = vec![false; self.tracks.len()];
        for r in regions {
            let bbox = (r.x0, r.y0, r.x1, r.y1);
            let best = self
                .tracks
                .iter()
                .enumerate()
                .filter(|(i, _)| !claimed[*i])
                .map(|(i, t)| (i, overlap(t.bbox, bbox)))
                .filter(|(_, o)| *o >= self.cfg.min_overlap && *o > 0.0)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i);
            let i = match best {
                Some(i) => i,
                None => {
                    self.tracks.push(Track {
                        id: self.next_id,
                        bbox,
                        history: 0,
                        frames_seen: 0,
                        first_seen_ns: stamp_ns,
                        confirmed: false,
                    });
                    claimed.push(false);
                    self.next_id = self.next_id.wrapping_add(1).max(1);
                    self.tracks.len() - 1
                }
            };
            claimed[i] = true;
            let window = self.window();
            let t = &mut self.tracks[i];
            t.bbox = bbox;
            t.history |= 1;
            t.frames_seen += 1;
            t.confirmed = (t.history & window).count_ones() >= self.cfg.k;
            states.push(TrackState {
                track_id: t.id,
                frames_seen: t.frames_seen,
                first_seen_ns: t.first_seen_ns,
                confirmed: t.confirmed,
            });
        }
        let window = self.window();
        self.tracks.retain(|t| t.history & window != 0);

        let confirmed: Vec<usize> = states.iter().enumerate().filter(|(_, s)| s.confirmed).map(|(i, _)| i).collect();
        let active = !confirmed.is_empty();
        if active && self.alert_since_ns.is_none() {
            self.alert_since_ns = Some(stamp_ns);
        } else if !active {
            self.alert_since_ns = None;
        }
        let alert = AlertState {
            active,
            confirmed_count: confirmed.len() as u32,
            max_area_fraction: confirmed.iter().map(|&i| regions[i].area_fraction).fold(0.0, f32::max),
            seconds_since_first_confirmed: self.alert_since_ns.map_or(0.0, |s| (stamp_ns - s) as f64 * 1e-9),
        };
        (states, alert)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn region(x0: u32, y0: u32) -> Region {
        Region {
            x0,
            y0,
            x1: x0 + 10,
            y1: y0 + 10,
            area_pixels: 100,
            area_fraction: 0.01,
            centroid: (0.0, 0.0),
            base: (0.0, 0.0),
            score: 0.9,
        }
    }

    #[test]
    fn persistent_smoke_confirms_after_k_of_n_and_flicker_does_not() {
        let mut f = TemporalFilter::new(TemporalConfig { k: 3, n: 5, min_overlap: 0.1 });
        let sec = 1_000_000_000i64;
        // frames 0,1: seen; not yet confirmed
        for i in 0..2 {
            let (s, a) = f.update(i * sec, &[region(100, 100)]);
            assert!(!s[0].confirmed && !a.active);
        }
        // frame 2: third hit -> confirmed, alert starts
        let (s, a) = f.update(2 * sec, &[region(102, 101)]);
        assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 3);
        assert_eq!(a.seconds_since_first_confirmed, 0.0);
        let (_, a) = f.update(3 * sec, &[region(104, 102)]);
        assert_eq!(a.seconds_since_first_confirmed, 1.0);
        // a false positive that flickers (every third frame: at most 2 hits in any 5) never confirms
        let mut g = TemporalFilter::new(TemporalConfig { k: 3, n: 5, min_overlap: 0.1 });
        for i in 0..30 {
            let regions = if i % 3 == 0 { vec![region(500, 500)] } else { vec![] };
            let (_, a) = g.update(i * sec, &regions);
            assert!(!a.active, "frame {i}");
        }
        // the alert ends when the confirmed smoke is gone
        let (_, a) = f.update(4 * sec, &[]);
        assert!(!a.active && a.seconds_since_first_confirmed == 0.0);
        // regions in different places are different tracks
        let mut h = TemporalFilter::new(TemporalConfig::default());
        for i in 0..5 {
            let (s, a) = h.update(i * sec, &[region(10 + 100 * i as u32, 10)]);
            assert!(!a.active && s[0].frames_seen == 1);
        }
    }

    #[test]
    fn a_new_config_applies_from_the_next_frame_and_keeps_the_tracks() {
        let mut f = TemporalFilter::new(TemporalConfig { k: 3, n: 5, min_overlap: 0.1 });
        let (s, a) = f.update(0, &[region(100, 100)]);
        assert!(!s[0].confirmed && !a.active);
        f.set_config(TemporalConfig { k: 1, n: 5, min_overlap: 0.1 });
        let (s, a) = f.update(1, &[region(101, 100)]);
        assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 2, "{s:?}");
        // clamped as at construction: k never above n
        f.set_config(TemporalConfig { k: 9, n: 2, min_overlap: 0.1 });
        assert_eq!((f.cfg.k, f.cfg.n), (2, 2));
    }
}
