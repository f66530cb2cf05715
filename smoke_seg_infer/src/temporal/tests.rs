use super::*;

const SEC: i64 = 1_000_000_000;
const GEOM: FrameGeometry = FrameGeometry { frame: (1920, 1080), model: (1024, 576) };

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

/// The tracking mechanics alone: no scenery memory.
fn no_memory() -> TemporalConfig {
    TemporalConfig { scenery_window_s: 0.0, min_growth: 0, ..TemporalConfig::default() }
}

fn cfg(k: u32, n: u32) -> TemporalConfig {
    TemporalConfig { k, n, clear_after_s: 0.0, ..no_memory() }
}

#[test]
fn persistent_smoke_confirms_after_k_of_n_and_flicker_does_not() {
    let mut f = TemporalFilter::new(cfg(3, 5));
    // frames 0,1: seen; not yet confirmed
    for i in 0..2 {
        let (s, a) = f.update(i * SEC, GEOM, &[region(100, 100)]);
        assert!(!s[0].confirmed && !a.active);
    }
    // frame 2: third hit -> confirmed, alert starts
    let (s, a) = f.update(2 * SEC, GEOM, &[region(102, 101)]);
    assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 3);
    assert_eq!((a.seconds_since_first_confirmed, a.since_ns, a.track_id), (0.0, 2 * SEC, 1));
    let (_, a) = f.update(3 * SEC, GEOM, &[region(104, 102)]);
    assert_eq!(a.seconds_since_first_confirmed, 1.0);
    assert!((a.confidence - 0.9).abs() < 1e-6 && a.area_fraction > 0.0 && a.start_area_fraction > 0.0);
    // a false positive that flickers (every third frame: at most 2 hits in any 5) never confirms
    let mut g = TemporalFilter::new(cfg(3, 5));
    for i in 0..30 {
        let regions = if i % 3 == 0 { vec![region(500, 500)] } else { vec![] };
        let (_, a) = g.update(i * SEC, GEOM, &regions);
        assert!(!a.active, "frame {i}");
    }
    // with clear_after 0 the alert ends when the confirmed smoke is gone
    let (_, a) = f.update(4 * SEC, GEOM, &[]);
    assert!(!a.active && a.seconds_since_first_confirmed == 0.0 && a.since_ns == 0);
    // regions in different places are different tracks
    let mut h = TemporalFilter::new(no_memory());
    for i in 0..5 {
        let (s, a) = h.update(i * SEC, GEOM, &[region(10 + 100 * i as u32, 10)]);
        assert!(!a.active && s[0].frames_seen == 1);
    }
}

#[test]
fn a_new_config_applies_from_the_next_frame_and_keeps_the_tracks() {
    let mut f = TemporalFilter::new(cfg(3, 5));
    let (s, a) = f.update(0, GEOM, &[region(100, 100)]);
    assert!(!s[0].confirmed && !a.active);
    f.set_config(cfg(1, 5));
    let (s, a) = f.update(1, GEOM, &[region(101, 100)]);
    assert!(s[0].confirmed && a.active && s[0].track_id == 1 && s[0].frames_seen == 2, "{s:?}");
    // clamped as at construction: k never above n
    f.set_config(TemporalConfig { k: 9, n: 2, ..cfg(1, 5) });
    assert_eq!((f.cfg.k, f.cfg.n), (2, 2));
}

#[test]
fn a_plume_that_grows_three_times_a_frame_and_splits_keeps_one_track() {
    let mut f = TemporalFilter::new(no_memory());
    // Grows 3x in area each frame around a fixed base, from 12x8 px; at frame 3 it splits into
    // two regions (left and right halves with a gap), at frame 4 it is one again.
    let (mut w, mut h) = (12.0f32, 8.0f32);
    let mut ids = Vec::new();
    let mut active = Vec::new();
    for i in 0..7 {
        let (x0, y0) = ((900.0 - w / 2.0) as u32, (600.0 - h) as u32);
        let regions = if i == 3 {
            let half = (w / 2.0) as u32;
            vec![region_box(x0, y0, half - 4, h as u32, 0.9), region_box(x0 + half + 4, y0, half - 4, h as u32, 0.9)]
        } else {
            vec![region_box(x0, y0, w as u32, h as u32, 0.9)]
        };
        let (s, a) = f.update(i * 60 * SEC, GEOM, &regions);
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
    let mut f = TemporalFilter::new(no_memory());
    f.update(0, GEOM, &[region(100, 100), region(200, 100)]);
    let (s, _) = f.update(SEC, GEOM, &[region(100, 100), region(200, 100)]);
    assert_eq!(s.iter().map(|s| s.track_id).collect::<Vec<_>>(), [1, 2]);
    let (s, a) = f.update(2 * SEC, GEOM, &[region_box(100, 100, 110, 10, 0.9)]);
    assert_eq!((s[0].track_id, s[0].frames_seen, s[0].confirmed), (1, 3, true));
    assert!(a.active && f.tracks().len() == 1);
    // within one frame: a region continues track 2, then a wider one touches tracks 1 and 2
    let mut g = TemporalFilter::new(no_memory());
    g.update(0, GEOM, &[region(100, 100), region(200, 100)]);
    let (s, _) = g.update(SEC, GEOM, &[region(200, 100), region_box(100, 100, 110, 10, 0.95)]);
    let seen: Vec<(u32, u32)> = s.iter().map(|s| (s.track_id, s.frames_seen)).collect();
    assert_eq!(seen, [(1, 2), (1, 2)], "both regions are track 1, seen in two frames");
    let t = &g.tracks()[0];
    assert_eq!((g.tracks().len(), t.peaks.len(), t.bbox), (1, 2, (100, 100, 210, 110)));
    assert!((t.peaks[1] - 0.95).abs() < 1e-6, "{:?}", t.peaks);
}

#[test]
fn the_alert_holds_through_a_gap_and_clears_after_clear_after() {
    let c = TemporalConfig { clear_after_s: 150.0, ..no_memory() };
    let mut f = TemporalFilter::new(c);
    let seen = [true, true, true, false, false, true, false, false, false, false];
    let mut active = Vec::new();
    let mut since = Vec::new();
    for (i, &s) in seen.iter().enumerate() {
        let regions = if s { vec![region(100, 100)] } else { vec![] };
        let (_, a) = f.update(i as i64 * 60 * SEC, GEOM, &regions);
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
    let c = TemporalConfig { min_score: 0.8, ..no_memory() };
    let mut f = TemporalFilter::new(c);
    for i in 0..10 {
        let (s, a) = f.update(i * SEC, GEOM, &[region_box(100, 100, 10, 10, 0.6)]);
        assert!(!a.active, "frame {i}");
        assert_eq!(s[0].confirmed, i >= 2);
    }
    // the same place scoring higher: the mean of the last n peaks reaches 0.8 after a few frames
    let mut first = None;
    for i in 10..20 {
        let (_, a) = f.update(i * SEC, GEOM, &[region_box(100, 100, 10, 10, 1.0)]);
        if a.active && first.is_none() {
            first = Some(i);
            assert!(a.confidence >= 0.8, "{a:?}");
        }
    }
    // the mean of the last five peaks: 0.68, 0.76, then 0.84 at frame 12
    assert_eq!(first, Some(12));
}

/// A static haze speck (24x12 px at 1920x1080, peak 0.95) with jitter of up to 3 px, every
/// `lapse_every` frames a two-frame lapse and every 97th frame on a seven-frame one (its
/// track ends and comes back as a new one).
fn haze(i: i64) -> Vec<Region> {
    let lapse = i % 25 >= 23 || i % 97 >= 90;
    if lapse {
        return vec![];
    }
    let jitter = |s: i64| ((s * 7919 + 13) % 7) as u32; // 0..6, centred on 3
    vec![region_box(597 + jitter(i), 397 + jitter(i + 5), 24, 12, 0.95)]
}

#[test]
fn static_haze_with_lapses_and_jitter_raises_no_alert_over_an_hour() {
    let mut f = TemporalFilter::new(TemporalConfig::default());
    let mut g = TemporalFilter::new(no_memory());
    let mut without_memory = 0;
    // one frame every 10 s for an hour
    for i in 0..360 {
        let (_, a) = f.update(i * 10 * SEC, GEOM, &haze(i));
        assert!(!a.active, "frame {i}");
        without_memory += usize::from(g.update(i * 10 * SEC, GEOM, &haze(i)).1.active);
    }
    assert!(without_memory > 300, "without the memory the haze alerts: {without_memory} frames");
    assert!(f.tracks().iter().all(|t| t.novelty() == 0.0), "{:?}", f.tracks());
}

#[test]
fn a_plume_rising_out_of_a_habitual_haze_alerts_within_confirm_n_frames_of_its_growth() {
    let mut f = TemporalFilter::new(TemporalConfig::default());
    for i in 0..180 {
        assert!(!f.update(i * 10 * SEC, GEOM, &haze(i)).1.active, "frame {i}");
    }
    // from frame 180 the speck's top rises 60 px (32 model pixels) a frame, its base stays
    let mut first = None;
    for j in 0..7i64 {
        let h = 12 + 60 * j as u32;
        let r = region_box(597, 409 - h, 24 + 4 * j as u32, h, 0.95);
        let (_, a) = f.update((180 + j) * 10 * SEC, GEOM, &[r]);
        if a.active && first.is_none() {
            first = Some(j);
            assert!(a.novelty >= 0.5 && a.confidence >= 0.85, "{a:?}");
        }
    }
    let n = i64::from(TemporalConfig::default().n);
    assert!(first.is_some_and(|j| j >= 1 && j <= n), "first alert {first:?} frames after the growth began");
}

/// A region from minute 20 at (900, 520 - h): `h` 20 px, growing by 60 px a minute over
/// the `grow` minutes after it appears, then still.
fn appearing(i: i64, grow: i64) -> Region {
    let h = 20 + 60 * (i - 20).clamp(0, grow) as u32;
    region_box(900, 520 - h, 30, h, 0.95)
}

#[test]
fn a_region_that_appears_and_never_grows_raises_no_alert() {
    let run = |cfg: TemporalConfig| {
        let mut f = TemporalFilter::new(cfg);
        for i in 0..20 {
            f.update(i * 60 * SEC, GEOM, &[]);
        }
        (20..80).map(|i| f.update(i * 60 * SEC, GEOM, &[appearing(i, 0)]).1.active).position(|a| a)
    };
    assert_eq!(run(TemporalConfig::default()), None, "new and habitual at no time, but still");
    assert_eq!(run(TemporalConfig { min_growth: 0, ..TemporalConfig::default() }), Some(2));
}

#[test]
fn a_fire_already_burning_when_the_memory_starts_alerts() {
    // a plume in view from the first frame, growing by 20 px a minute (under a cell a frame)
    let mut f = TemporalFilter::new(TemporalConfig::default());
    let first = (0..20)
        .map(|i| {
            let h = 200 + 20 * i as u32;
            f.update(i * 60 * SEC, GEOM, &[region_box(900, 700 - h, 60 + 4 * i as u32, h, 0.95)]).1.active
        })
        .position(|a| a);
    // the fourth frame: its top has then risen a cell beyond its first box's margin, and the
    // memory is still new (its cells are habitual from the sixth)
    assert_eq!(first, Some(3));
    // still, it is what the memory starts with: no alert
    let mut g = TemporalFilter::new(TemporalConfig::default());
    assert!((0..20).all(|i| !g.update(i * 60 * SEC, GEOM, &[region_box(900, 500, 60, 200, 0.95)]).1.active));
}

#[test]
fn an_alert_on_a_region_that_stays_habitual_clears() {
    let mut f = TemporalFilter::new(TemporalConfig::default());
    for i in 0..20 {
        f.update(i * 60 * SEC, GEOM, &[]);
    }
    // a new region from minute 20 that grows for three minutes, then stays: novel at first,
    // then scenery
    let mut active = Vec::new();
    for i in 20..120 {
        let (_, a) = f.update(i * 60 * SEC, GEOM, &[appearing(i, 3)]);
        active.push(a.active);
    }
    let raised = active.iter().position(|&a| a).expect("it raises the alert while it is new");
    let cleared = active[raised..].iter().position(|&a| !a).map(|p| p + raised).expect("and clears");
    assert_eq!(raised, 2, "the third sighting");
    assert!(cleared > raised + 5 && active[cleared..].iter().all(|&a| !a), "{active:?}");
    // the same without a memory holds for ever
    let mut g = TemporalFilter::new(no_memory());
    let last = (20..120).map(|i| g.update(i * 60 * SEC, GEOM, &[appearing(i, 3)]).1.active);
    assert!(last.last() == Some(true));
}

#[test]
fn a_moved_camera_starts_a_fresh_memory() {
    let run = |restart: bool| {
        // growth aside: the memory alone tells the old view's haze from a new view's plume
        let mut f = TemporalFilter::new(TemporalConfig { min_growth: 0, ..TemporalConfig::default() });
        for i in 0..30 {
            f.update(i * 60 * SEC, GEOM, &haze(i));
        }
        if restart {
            f.restart_scenery();
            assert!(f.scenery().is_none());
        }
        // the new view: three empty frames, then a plume where the old view's haze was
        let mut alerts = Vec::new();
        for i in 30..40 {
            let regions = if i < 33 { vec![] } else { vec![region_box(600, 400, 24, 12, 0.95)] };
            alerts.push(f.update(i * 60 * SEC, GEOM, &regions).1.active);
        }
        alerts
    };
    assert_eq!(run(true).iter().position(|&a| a), Some(5), "the plume's third sighting");
    assert!(run(false).iter().all(|&a| !a), "without the restart it is the old view's scenery");
    // a different model-input size is another view too
    let mut f = TemporalFilter::new(TemporalConfig::default());
    f.update(0, GEOM, &[region(300, 300)]);
    let other = FrameGeometry { frame: (1920, 1080), model: (1920, 1088) };
    f.update(SEC, other, &[region(300, 300)]);
    assert_eq!(f.scenery().map(|m| (m.geometry(), m.observed())), Some((other, 1.0)));
}
