//! What a replay records: one [`TimelineRecord`] per frame (`--timeline`), and the summary it
//! prints.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::pipeline::PoseStats;

#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TimelineDetection {
    pub track_id: u32,
    pub area_fraction: f32,
    /// Mean and peak smoke probability of the region.
    pub score: f32,
    #[serde(default)]
    pub peak: f32,
    pub confirmed: bool,
    /// The region's box in frame pixels: x0, y0, x1, y1 (exclusive).
    #[serde(default)]
    pub bbox: [u32; 4],
}

/// One record per processed frame.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TimelineRecord {
    pub topic: String,
    pub stamp: f64,
    pub stamp_ns: i64,
    pub detections: Vec<TimelineDetection>,
    pub alert: bool,
    /// The camera frame's and the model input's (width, height): the scenery memory's grid
    /// (zero in timelines written before it).
    #[serde(default)]
    pub frame_size: [u32; 2],
    #[serde(default)]
    pub model_size: [u32; 2],
    /// The camera moved before this frame (its scenery memory started afresh).
    #[serde(default)]
    pub view_moved: bool,
    /// The view's offset in memory cells from a pose (columns, rows).
    #[serde(default)]
    pub view_shift: [i32; 2],
}

/// What a replay did.
#[derive(Debug, Default, Serialize)]
pub struct ReplaySummary {
    /// The model that ran (its file name and variant) and the threshold used.
    pub model: String,
    pub threshold: f32,
    pub frames: u64,
    pub frames_with_detections: u64,
    pub detections: u64,
    /// Frames before which the camera moved (that input's scenery memory started afresh).
    pub view_moves: u64,
    pub bad_inputs: BTreeMap<String, u64>,
    /// Alert intervals by bag time: (first active stamp, last active stamp), seconds.
    pub alert_intervals: Vec<(f64, f64)>,
    pub skipped_topics: Vec<String>,
    pub damage: Vec<String>,
    pub output_counts: BTreeMap<String, u64>,
    pub seconds: f64,
    /// Peak resident memory (kB) after this many frames, when measured.
    pub peak_rss_kb: Vec<(u64, u64)>,
    /// With a `pose_source`: how the images found their poses, and each located track's last
    /// location.
    pub pose: Option<PoseStats>,
    pub locations: Vec<smoke_seg_msgs::smoke_seg_msgs::SmokeLocation>,
}

/// The summary as people read it.
pub fn print_summary(s: &ReplaySummary, out: &Path) {
    println!(
        "replayed {} frames in {:.1} s ({:.2} frames/s)",
        s.frames,
        s.seconds,
        s.frames as f64 / s.seconds.max(1e-9)
    );
    println!("  model: {} at threshold {}", s.model, s.threshold);
    println!("  detections: {} in {} frames", s.detections, s.frames_with_detections);
    if s.view_moves > 0 {
        println!("  camera moved before {} frame(s): scenery memory restarted", s.view_moves);
    }
    if s.alert_intervals.is_empty() {
        println!("  alerts: none");
    }
    for (a, b) in &s.alert_intervals {
        println!("  alert active from stamp {a:.0} to {b:.0} ({:.0} s)", b - a);
    }
    for (k, v) in &s.bad_inputs {
        println!("  bad inputs ({k}): {v}");
    }
    for t in &s.skipped_topics {
        println!("  skipped topic {t}");
    }
    for d in &s.damage {
        println!("  WARNING: {d}");
    }
    if let Some(p) = &s.pose {
        println!(
            "  poses: {} images with a pose, {} without (none yet: {}, stale: {}), {} pose messages refused",
            p.matched,
            p.missing + p.stale,
            p.missing,
            p.stale,
            p.rejected
        );
    }
    for l in &s.locations {
        let sigma = (l.position_covariance[0] + l.position_covariance[4]).max(0.0).sqrt();
        println!(
            "  fire located (track {}): {:.6}, {:.6}, {:.0} m, horizontal sigma {:.0} m, {} bearing(s) over {:.0} m, {:.0} m away",
            l.track_id, l.latitude, l.longitude, l.altitude, sigma, l.bearing_count, l.baseline, l.range
        );
    }
    for (frames, kb) in &s.peak_rss_kb {
        println!("  peak RSS after {frames} frames: {:.1} MiB", *kb as f64 / 1024.0);
    }
    println!("  output bag: {}", out.display());
}
