//! The pipeline's moving parts, free of DDS: latest-wins hand-over slots between the stages,
//! the frame types that travel through them, and the counters behind `/diagnostics`.
//!
//! ```text
//!  receive ──slot──▶ decode + pre-process ──slot──▶ inference ──slot──▶ post-process + publish
//!  (per input)        (one thread)                  (one thread)        (one thread)
//! ```
//! A slot holds one frame. A frame put into a full slot replaces the waiting one, which is
//! counted as dropped: latency never builds up behind a busy stage. Decoding starts only when
//! inference has taken the previous frame, so exactly one frame is decoded per inference (while
//! that inference runs) and no CPU goes into frames that would be replaced.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use ndarray::{Array2, Array4};
use smoke_seg_infer::decode::{BadInput, Pixels};
use smoke_seg_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use smoke_seg_msgs::sensor_msgs::CameraInfo;
use smoke_seg_msgs::std_msgs::Header;

use crate::health::{Health, HealthConfig};
use std::sync::PoisonError;

use crate::sync::LockRecovered;

/// A one-place, latest-wins mailbox.
pub struct Slot<T> {
    value: Mutex<Option<T>>,
    ready: Condvar,
}

impl<T> Default for Slot<T> {
    fn default() -> Self {
        Slot { value: Mutex::new(None), ready: Condvar::new() }
    }
}

impl<T> Slot<T> {
    /// Puts `v`; returns true when it replaced a frame nobody took.
    pub fn put(&self, v: T) -> bool {
        let mut g = self.value.locked();
        let replaced = g.replace(v).is_some();
        self.ready.notify_all();
        replaced
    }

    /// Waits up to `timeout` until the slot is empty (its frame was taken); returns whether it is.
    pub fn wait_empty(&self, timeout: Duration) -> bool {
        let g = self.value.locked();
        let (g, _) = self.ready.wait_timeout_while(g, timeout, |v| v.is_some()).unwrap_or_else(PoisonError::into_inner);
        g.is_none()
    }

    /// Takes the waiting frame, waiting up to `timeout` for one.
    pub fn take(&self, timeout: Duration) -> Option<T> {
        let g = self.value.locked();
        let (mut g, _) =
            self.ready.wait_timeout_while(g, timeout, |v| v.is_none()).unwrap_or_else(PoisonError::into_inner);
        let v = g.take();
        if v.is_some() {
            self.ready.notify_all();
        }
        v
    }
}

/// Wakes a waiting thread when any of several slots was filled.
#[derive(Default)]
pub struct Doorbell {
    rings: Mutex<u64>,
    rung: Condvar,
}

impl Doorbell {
    pub fn ring(&self) {
        *self.rings.locked() += 1;
        self.rung.notify_all();
    }

    /// Rings so far; pass it to [`Doorbell::wait_after`] so a ring between looking and waiting
    /// is not missed.
    pub fn count(&self) -> u64 {
        *self.rings.locked()
    }

    /// Waits until the bell has rung more than `seen` times, at most `timeout`.
    pub fn wait_after(&self, seen: u64, timeout: Duration) {
        let g = self.rings.locked();
        let _ = self.rung.wait_timeout_while(g, timeout, |r| *r == seen);
    }
}

/// A decoded, pre-processed frame on its way to inference.
pub struct Prepared {
    pub input: usize,
    pub header: Header,
    pub pixels: Pixels<'static>,
    pub tensor: Array4<f32>,
    pub camera_info: Option<CameraInfo>,
    pub received: Instant,
    /// Filled in as the frame passes each stage.
    pub times: StageTimes,
}

/// The stages of a frame after it is received, in order: waiting for the prepare thread (in
/// its input's slot), decoding, pre-processing, the model run, post-processing and publishing.
pub const STAGES: [&str; 5] = ["wait", "decode", "preprocess", "inference", "post"];

/// Milliseconds a frame spent in each of [`STAGES`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes(pub [f64; 5]);

impl StageTimes {
    /// Sets stage `i` to the time since `since`.
    pub fn set(&mut self, i: usize, since: Instant) {
        self.0[i] = since.elapsed().as_secs_f64() * 1e3;
    }
}

/// A frame with its smoke probabilities (model resolution).
pub struct Inferred {
    pub frame: Prepared,
    pub prob: Array2<f32>,
}

/// Counters and latency samples; shared by every stage.
pub struct Stats {
    pub received: AtomicU64,
    pub processed: AtomicU64,
    pub dropped: AtomicU64,
    pub inference_errors: AtomicU64,
    /// Overlays computed and sent (only while `~/overlay` has a subscriber).
    pub overlays: AtomicU64,
    bad: Mutex<BTreeMap<&'static str, u64>>,
    /// The encodings refused, named in the diagnostics (the first [`MAX_NAMED_ENCODINGS`]).
    unknown_encodings: Mutex<BTreeSet<String>>,
    window: Mutex<Window>,
    /// The recent window's events, which set the levels.
    health: Mutex<Health>,
    started: Instant,
    /// Geolocation's inputs (reported only when a `pose_source` is set).
    pub pose: Mutex<PoseStats>,
}

/// How the images found their poses, and the pose messages refused.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct PoseStats {
    pub enabled: bool,
    pub matched: u64,
    pub missing: u64,
    pub stale: u64,
    pub rejected: u64,
    /// Whether the last image had a pose, and why not.
    pub last_problem: Option<String>,
    pub last_rejected: Option<String>,
}

impl PoseStats {
    /// Counts one image's pose lookup.
    pub fn count(&mut self, pose: &crate::frame::PoseAt) {
        match pose {
            None => {}
            Some(Ok(_)) => {
                self.matched += 1;
                self.last_problem = None;
            }
            Some(Err(e)) => {
                match e {
                    crate::locate::PoseMissing::Never(_) => self.missing += 1,
                    crate::locate::PoseMissing::Stale { .. } => self.stale += 1,
                }
                self.last_problem = Some(e.to_string());
            }
        }
    }

    /// The pose status: WARN while the last image had no pose.
    fn status(&self, node: &str) -> DiagnosticStatus {
        let kv = |k: &str, v: String| KeyValue { key: k.into(), value: v };
        let mut values = vec![
            kv("images_with_pose", self.matched.to_string()),
            kv("images_pose_missing", self.missing.to_string()),
            kv("images_pose_stale", self.stale.to_string()),
            kv("pose_messages_rejected", self.rejected.to_string()),
        ];
        if let Some(r) = &self.last_rejected {
            values.push(kv("last_rejected", r.clone()));
        }
        let (level, message) = match &self.last_problem {
            Some(p) => (DiagnosticStatus::WARN, format!("no pose for the last image: {p}; no bearings or locations")),
            None if self.matched == 0 => (DiagnosticStatus::WARN, "no image processed with a pose yet".into()),
            None => (DiagnosticStatus::OK, "poses matched".into()),
        };
        DiagnosticStatus { level, name: format!("{node}: pose"), message, hardware_id: node.into(), values }
    }
}

struct Window {
    since: Instant,
    received: u64,
    processed: u64,
    latencies_ms: Vec<f64>,
    stages: Vec<StageTimes>,
}

impl Stats {
    /// The counters of a pipeline over the inputs `topics`, levels from `health`'s window.
    pub fn new(health: HealthConfig, topics: &[String]) -> Self {
        let now = Instant::now();
        Stats {
            received: AtomicU64::new(0),
            processed: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            inference_errors: AtomicU64::new(0),
            overlays: AtomicU64::new(0),
            bad: Mutex::new(BadInput::KINDS.iter().map(|k| (*k, 0)).collect()),
            unknown_encodings: Mutex::new(BTreeSet::new()),
            window: Mutex::new(Window {
                since: now,
                received: 0,
                processed: 0,
                latencies_ms: Vec::new(),
                stages: Vec::new(),
            }),
            health: Mutex::new(Health::new(health, topics, now)),
            started: now,
            pose: Mutex::new(PoseStats::default()),
        }
    }
}

/// How many refused encodings the diagnostics name (each cut to 32 characters): a bounded list
/// whatever a publisher sends.
const MAX_NAMED_ENCODINGS: usize = 8;

/// Percentile (nearest rank) of sorted samples.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Stats {
    fn health(&self) -> std::sync::MutexGuard<'_, Health> {
        self.health.locked()
    }

    /// `n` messages of input `input` arrived.
    pub fn count_received(&self, input: usize, n: u64) {
        self.received.fetch_add(n, Ordering::Relaxed);
        self.window.locked().received += n;
        self.health().received(input, n, Instant::now());
    }

    /// `n` messages of input `input` arrived while the pipeline is inactive (taken and dropped,
    /// not counted as received): the input is alive.
    pub fn note_alive(&self, input: usize, n: u64) {
        self.health().alive(input, n, Instant::now());
    }

    pub fn count_dropped(&self, n: u64) {
        self.dropped.fetch_add(n, Ordering::Relaxed);
        self.health().dropped(n, Instant::now());
    }

    /// Whether input `input`'s last processed frame raised its alert.
    pub fn set_alert(&self, input: usize, active: bool) {
        self.health().set_alert(input, active);
    }

    pub fn count_inference_error(&self) {
        self.inference_errors.fetch_add(1, Ordering::Relaxed);
        self.health().inference_error(Instant::now());
    }

    /// Counts a bad input; returns the kind's new total.
    pub fn count_bad(&self, bad: &BadInput) -> u64 {
        self.health().bad(Instant::now());
        if let BadInput::Encoding(name) = bad {
            let mut names = self.unknown_encodings.locked();
            if names.len() < MAX_NAMED_ENCODINGS {
                names.insert(name.chars().take(32).collect());
            }
        }
        let mut g = self.bad.locked();
        let c = g.entry(bad.kind()).or_insert(0);
        *c += 1;
        *c
    }

    pub fn bad_counts(&self) -> BTreeMap<&'static str, u64> {
        self.bad.locked().clone()
    }

    /// Records one published frame and its receive-to-publish latency.
    pub fn count_processed(&self, latency: Duration, times: StageTimes) {
        self.processed.fetch_add(1, Ordering::Relaxed);
        let mut w = self.window.locked();
        w.processed += 1;
        w.latencies_ms.push(latency.as_secs_f64() * 1e3);
        w.stages.push(times);
        drop(w);
        self.health().processed(Instant::now());
    }

    /// The diagnostics of the window since the last call, and a new window: the pipeline's
    /// status, one per input, and the pose's (levels: [`crate::health`]).
    pub fn diagnostics(&self, header: Header, node: &str, model: &str, active: bool) -> DiagnosticArray {
        let (secs, received, processed, mut lat, stages) = {
            let mut w = self.window.locked();
            let secs = w.since.elapsed().as_secs_f64().max(1e-3);
            let out =
                (secs, w.received, w.processed, std::mem::take(&mut w.latencies_ms), std::mem::take(&mut w.stages));
            w.since = Instant::now();
            w.received = 0;
            w.processed = 0;
            out
        };
        lat.sort_by(f64::total_cmp);
        let bad = self.bad_counts();
        let total_bad: u64 = bad.values().sum();
        let dropped = self.dropped.load(Ordering::Relaxed);
        let kv = |k: &str, v: String| KeyValue { key: k.into(), value: v };
        let mut values = vec![
            kv("input_rate_hz", format!("{:.2}", received as f64 / secs)),
            kv("processed_rate_hz", format!("{:.2}", processed as f64 / secs)),
            kv("frames_received", self.received.load(Ordering::Relaxed).to_string()),
            kv("frames_processed", self.processed.load(Ordering::Relaxed).to_string()),
            kv("frames_dropped", dropped.to_string()),
            kv("inference_errors", self.inference_errors.load(Ordering::Relaxed).to_string()),
            kv("overlays_published", self.overlays.load(Ordering::Relaxed).to_string()),
            kv("alert_active", self.health().any_alert().to_string()),
            kv("latency_p50_ms", format!("{:.1}", percentile(&lat, 50.0))),
            kv("latency_p90_ms", format!("{:.1}", percentile(&lat, 90.0))),
            kv("latency_p99_ms", format!("{:.1}", percentile(&lat, 99.0))),
            kv("latency_max_ms", format!("{:.1}", lat.last().copied().unwrap_or(0.0))),
            kv("bad_inputs", total_bad.to_string()),
        ];
        // where a frame's time went: the median of each stage over the window
        for (i, stage) in STAGES.iter().enumerate() {
            let mut t: Vec<f64> = stages.iter().map(|s| s.0[i]).collect();
            t.sort_by(f64::total_cmp);
            values.push(kv(&format!("stage_{stage}_p50_ms"), format!("{:.1}", percentile(&t, 50.0))));
        }
        values.extend(bad.iter().map(|(k, v)| kv(&format!("bad_{k}"), v.to_string())));
        let unknown = self.unknown_encodings.locked().iter().cloned().collect::<Vec<_>>();
        if !unknown.is_empty() {
            values.push(kv("unknown_encodings", unknown.join(", ")));
        }
        values.push(kv("model", model.into()));
        values.push(kv("uptime_s", format!("{:.0}", self.started.elapsed().as_secs_f64())));
        let now = Instant::now();
        let mut health = self.health();
        let pipeline = health.pipeline(now, active);
        values.extend(pipeline.values.into_iter().map(|(k, v)| kv(k, v)));
        let mut status = vec![DiagnosticStatus {
            level: pipeline.level,
            name: format!("{node}: pipeline"),
            message: pipeline.message,
            hardware_id: node.into(),
            values,
        }];
        let topics: Vec<String> = health.topics().map(String::from).collect();
        for (i, topic) in topics.iter().enumerate() {
            if let Some(l) = health.input(i, now) {
                status.push(DiagnosticStatus {
                    level: l.level,
                    name: format!("{node}: input {topic}"),
                    message: l.message,
                    hardware_id: node.into(),
                    values: l.values.into_iter().map(|(k, v)| kv(k, v)).collect(),
                });
            }
        }
        drop(health);
        let pose = self.pose.locked();
        if pose.enabled {
            status.push(pose.status(node));
        }
        DiagnosticArray { header, status }
    }
}

/// Logs at most once per `every` per key (a rate limit for bad-input warnings).
pub struct RateLimiter {
    last: Mutex<BTreeMap<String, Instant>>,
    every: Duration,
}

impl RateLimiter {
    pub fn new(every: Duration) -> Self {
        RateLimiter { last: Mutex::new(BTreeMap::new()), every }
    }

    pub fn allow(&self, key: &str) -> bool {
        let mut g = self.last.locked();
        let now = Instant::now();
        match g.get(key) {
            Some(t) if now.duration_since(*t) < self.every => false,
            _ => {
                g.insert(key.into(), now);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slot_keeps_the_latest_and_reports_replacements() {
        let s = Slot::default();
        assert!(!s.put(1));
        assert!(s.put(2), "the unread 1 was replaced");
        assert_eq!(s.take(Duration::from_millis(1)), Some(2));
        assert_eq!(s.take(Duration::from_millis(1)), None);
    }

    #[test]
    fn percentiles_use_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&[3.0], 99.0), 3.0);
        assert_eq!(percentile(&[], 50.0), 0.0);
    }

    #[test]
    fn diagnostics_count_bad_inputs_by_kind() {
        let s = Stats::new(
            HealthConfig { window: Duration::from_secs(10), stale_after: Duration::from_secs(5), expected_rate: 0.0 },
            &["/image_raw".to_string()],
        );
        s.count_received(0, 3);
        s.count_bad(&BadInput::Encoding("yuv411".into()));
        s.count_bad(&BadInput::Encoding("nv12".into()));
        s.count_processed(Duration::from_millis(40), StageTimes([1.0, 2.0, 3.0, 30.0, 4.0]));
        let d = s.diagnostics(Header::default(), "n", "m", true);
        let get = |k: &str| d.status[0].values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(get("bad_unknown_encoding").as_deref(), Some("2"));
        assert_eq!(get("unknown_encodings").as_deref(), Some("nv12, yuv411"), "named, each once");
        assert_eq!(get("bad_zero_size").as_deref(), Some("0"));
        assert_eq!(get("frames_processed").as_deref(), Some("1"));
        assert_eq!(get("latency_p50_ms").as_deref(), Some("40.0"));
        assert_eq!(get("stage_inference_p50_ms").as_deref(), Some("30.0"));
        assert_eq!(get("stage_post_p50_ms").as_deref(), Some("4.0"));
        assert_eq!(d.status[0].level, DiagnosticStatus::WARN, "bad inputs in the window");
        assert_eq!(get("window_bad_inputs").as_deref(), Some("2"));
        assert_eq!((d.status[1].name.as_str(), d.status[1].level), ("n: input /image_raw", DiagnosticStatus::OK));
    }
}
