//! `smoke_seg alert-eval`: what an operator would have seen on a recorded fire. The per-frame
//! records of a replay (the node's own pipeline) against the ignition time: minutes from ignition
//! to the first alert, the alert intervals, false alerts per hour before ignition and frames with
//! a detection before it; and a sweep of the alert rule's settings over the same records (the
//! temporal filter run again on the recorded regions, without the model).

use std::path::{Path, PathBuf};

use serde::Serialize;
use smoke_seg_infer::postprocess::Region;
use smoke_seg_infer::scenery::FrameGeometry;
use smoke_seg_infer::temporal::{TemporalConfig, TemporalFilter};

use crate::params::NodeConfig;
use crate::replay::{replay_with_timeline, ReplayError, ReplayOptions, TimelineRecord};

/// The alert figures of one recorded scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlertReport {
    /// Ignition, stamp in seconds.
    pub ignition: f64,
    pub frames: u64,
    pub frames_before_ignition: u64,
    pub frames_with_detection_before_ignition: u64,
    /// From the first frame to ignition.
    pub hours_before_ignition: f64,
    /// Alerts raised before ignition.
    pub false_alerts: u64,
    pub false_alerts_per_hour: f64,
    /// From ignition to the first frame at or after it with the alert active; `None`: no alert.
    pub minutes_to_first_alert: Option<f64>,
    /// Alert intervals, minutes from ignition (first and last active frame).
    pub intervals: Vec<(f64, f64)>,
    /// Intervals that overlap the time after ignition.
    pub intervals_after_ignition: usize,
    /// Exactly one interval after ignition, and it lasts to the last frame.
    pub one_alert_to_the_end: bool,
}

impl AlertReport {
    /// One line for people.
    pub fn summary_line(&self) -> String {
        let first = match self.minutes_to_first_alert {
            Some(m) => format!("first alert {m:+.1} min after ignition"),
            None => "no alert after ignition".into(),
        };
        let intervals: Vec<String> = self.intervals.iter().map(|(a, b)| format!("{a:+.0}..{b:+.0}")).collect();
        format!(
            "{first}; {} alert interval(s) after ignition{} [{} min]; {} false alert(s) before ignition ({:.2}/h over {:.2} h); {} of {} frames before ignition had a detection",
            self.intervals_after_ignition,
            if self.one_alert_to_the_end { ", one to the end" } else { "" },
            intervals.join(", "),
            self.false_alerts,
            self.false_alerts_per_hour,
            self.hours_before_ignition,
            self.frames_with_detection_before_ignition,
            self.frames_before_ignition,
        )
    }
}

/// The figures of `records` (one camera, in stamp order) against `ignition` (stamp, seconds).
pub fn evaluate(records: &[TimelineRecord], ignition: f64) -> AlertReport {
    let before: Vec<&TimelineRecord> = records.iter().filter(|r| r.stamp < ignition).collect();
    let mut intervals: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<(f64, f64)> = None;
    for r in records {
        if r.alert {
            open = Some(open.map_or((r.stamp, r.stamp), |(a, _)| (a, r.stamp)));
        } else if let Some(iv) = open.take() {
            intervals.push(iv);
        }
    }
    intervals.extend(open);
    let last = records.last().map_or(f64::NAN, |r| r.stamp);
    let after: Vec<&(f64, f64)> = intervals.iter().filter(|(_, b)| *b >= ignition).collect();
    let hours = before.first().map_or(0.0, |r| (ignition - r.stamp) / 3600.0);
    let false_alerts = intervals.iter().filter(|(a, _)| *a < ignition).count() as u64;
    AlertReport {
        ignition,
        frames: records.len() as u64,
        frames_before_ignition: before.len() as u64,
        frames_with_detection_before_ignition: before.iter().filter(|r| !r.detections.is_empty()).count() as u64,
        hours_before_ignition: hours,
        false_alerts,
        false_alerts_per_hour: if hours > 0.0 { false_alerts as f64 / hours } else { 0.0 },
        minutes_to_first_alert: records
            .iter()
            .find(|r| r.stamp >= ignition && r.alert)
            .map(|r| (r.stamp - ignition) / 60.0),
        intervals_after_ignition: after.len(),
        one_alert_to_the_end: after.len() == 1 && after[0].1 == last,
        intervals: intervals.iter().map(|(a, b)| ((a - ignition) / 60.0, (b - ignition) / 60.0)).collect(),
    }
}

/// The records' regions run through a fresh temporal filter with `cfg`: the alert (and each
/// detection's track and confirmation) as that setting would have given them.
pub fn refilter(records: &[TimelineRecord], cfg: TemporalConfig) -> Vec<TimelineRecord> {
    let mut filter = TemporalFilter::new(cfg);
    records
        .iter()
        .map(|rec| {
            let regions: Vec<Region> = rec
                .detections
                .iter()
                .map(|d| Region {
                    x0: d.bbox[0],
                    y0: d.bbox[1],
                    x1: d.bbox[2],
                    y1: d.bbox[3],
                    area_pixels: 0,
                    area_fraction: d.area_fraction,
                    centroid: (0.0, 0.0),
                    base: (0.0, 0.0),
                    score: d.score,
                    peak: d.peak,
                })
                .collect();
            if rec.view_moved {
                filter.restart_scenery();
            }
            filter.set_view_shift((rec.view_shift[0], rec.view_shift[1]));
            let geometry = FrameGeometry {
                frame: (rec.frame_size[0], rec.frame_size[1]),
                model: (rec.model_size[0], rec.model_size[1]),
            };
            let (states, alert) = filter.update(rec.stamp_ns, geometry, &regions);
            let mut out = rec.clone();
            for (d, s) in out.detections.iter_mut().zip(&states) {
                d.track_id = s.track_id;
                d.confirmed = s.confirmed;
            }
            out.alert = alert.active;
            out
        })
        .collect()
}

/// One setting of a sweep and what it gives.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub min_score: f32,
    /// The scenery memory and the growth test on (`base`'s `scenery_window` and
    /// `alert_min_growth`) or off (both 0).
    pub scenery: bool,
    pub report: AlertReport,
}

/// `alert_min_score` over `scores`, with the scenery memory and the growth test off (no memory,
/// `min_growth` 0) and on (`base`'s), the rest as `base`.
pub fn sweep(records: &[TimelineRecord], ignition: f64, base: TemporalConfig, scores: &[f32]) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for scenery in [false, true] {
        for &min_score in scores {
            let cfg = TemporalConfig {
                min_score,
                scenery_window_s: if scenery { base.scenery_window_s } else { 0.0 },
                min_growth: if scenery { base.min_growth } else { 0 },
                ..base
            };
            rows.push(SweepRow { min_score, scenery, report: evaluate(&refilter(records, cfg), ignition) });
        }
    }
    rows
}

/// What a setting costs over a set of scenes, compared in this order: false alerts, scenes
/// with no alert after ignition, scenes whose alert after ignition is not one interval to the
/// end, minutes from ignition to the first alert (summed).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize)]
pub struct Cost {
    pub false_alerts: u64,
    pub missed: u64,
    pub broken: u64,
    pub minutes: f64,
}

/// The cost of `cfg` over `scenes` (records, ignition).
pub fn cost(scenes: &[(&[TimelineRecord], f64)], cfg: TemporalConfig) -> Cost {
    let mut c = Cost { false_alerts: 0, missed: 0, broken: 0, minutes: 0.0 };
    for (records, ignition) in scenes {
        let r = evaluate(&refilter(records, cfg), *ignition);
        c.false_alerts += r.false_alerts;
        c.missed += u64::from(r.minutes_to_first_alert.is_none());
        c.broken += u64::from(!r.one_alert_to_the_end);
        c.minutes += r.minutes_to_first_alert.unwrap_or(0.0);
    }
    c
}

/// One scene left out: the setting chosen on the others, what it cost there, and what it gives
/// on the scene left out.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    pub scene: PathBuf,
    pub chosen: TemporalConfig,
    pub cost_on_the_others: Cost,
    pub report: AlertReport,
}

/// Leave-one-scene-out: for each scene, the setting of `grid` with the least [`Cost`] on the
/// other scenes (the first in `grid` order among equals), evaluated on the scene left out.
pub fn leave_one_out(scenes: &[(PathBuf, Vec<TimelineRecord>, f64)], grid: &[TemporalConfig]) -> Vec<HeldOut> {
    let mut out = Vec::new();
    for (i, (scene, records, ignition)) in scenes.iter().enumerate() {
        let others: Vec<(&[TimelineRecord], f64)> =
            scenes.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, (_, r, ig))| (r.as_slice(), *ig)).collect();
        let mut best: Option<(TemporalConfig, Cost)> = None;
        for &cfg in grid {
            let c = cost(&others, cfg);
            if best.as_ref().is_none_or(|(_, b)| c < *b) {
                best = Some((cfg, c));
            }
        }
        if let Some((cfg, c)) = best {
            out.push(HeldOut {
                scene: scene.clone(),
                chosen: cfg,
                cost_on_the_others: c,
                report: evaluate(&refilter(records, cfg), *ignition),
            });
        }
    }
    out
}

/// The grid of settings: every combination of the values given (`base`'s own where a list is
/// empty), `base`'s values first.
pub fn grid(base: TemporalConfig, values: &GridValues) -> Vec<TemporalConfig> {
    fn with_base<T: Copy + PartialEq>(v: &[T], b: T) -> Vec<T> {
        let mut all = vec![b];
        all.extend(v.iter().copied().filter(|x| *x != b));
        all
    }
    let mut out = Vec::new();
    for s in with_base(&values.min_score, base.min_score) {
        for n in with_base(&values.min_novelty, base.min_novelty) {
            for h in with_base(&values.habit, base.habit) {
                for g in with_base(&values.min_growth, base.min_growth) {
                    out.push(TemporalConfig { min_score: s, min_novelty: n, habit: h, min_growth: g, ..base });
                }
            }
        }
    }
    out
}

/// The values a leave-one-scene-out grid takes (each empty: the parameter's own).
#[derive(Debug, Clone, Default)]
pub struct GridValues {
    pub min_score: Vec<f32>,
    pub min_novelty: Vec<f32>,
    pub habit: Vec<f32>,
    pub min_growth: Vec<u32>,
}

/// Why an evaluation could not be made.
#[derive(Debug, thiserror::Error)]
pub enum AlertEvalError {
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The flags do not go together.
    #[error("{0}")]
    Usage(String),
    /// An input timeline that cannot be evaluated (its path and the fix in the message).
    #[error("{}: {message}", path.display())]
    Timeline { path: PathBuf, message: String },
    /// An output (timeline, JSON, chart) could not be written.
    #[error("writing {}: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

impl AlertEvalError {
    fn write(path: &Path, e: impl std::fmt::Display) -> Self {
        AlertEvalError::Write { path: path.into(), message: e.to_string() }
    }

    fn timeline(path: &Path, message: impl Into<String>) -> Self {
        AlertEvalError::Timeline { path: path.into(), message: message.into() }
    }
}

type Result<T, E = AlertEvalError> = std::result::Result<T, E>;

/// Reads a replay's `--timeline` JSON.
pub fn read_timeline(path: &Path) -> Result<Vec<TimelineRecord>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| AlertEvalError::timeline(path, format!("cannot read it: {e}")))?;
    let records: Vec<TimelineRecord> = serde_json::from_str(&text).map_err(|e| {
        AlertEvalError::timeline(
            path,
            format!("not a timeline ({e}); write one with `smoke_seg replay BAG --timeline FILE`"),
        )
    })?;
    if records.iter().any(|r| r.model_size.contains(&0) || r.frame_size.contains(&0)) {
        return Err(AlertEvalError::timeline(
            path,
            "has no frame and model-input sizes (written before the scenery memory): replay its bag again with `smoke_seg replay BAG --timeline FILE`",
        ));
    }
    one_camera(records, path)
}

/// The records of one camera topic; several topics are refused with the fix.
pub fn one_camera(records: Vec<TimelineRecord>, source: &Path) -> Result<Vec<TimelineRecord>> {
    let mut topics: Vec<&str> = records.iter().map(|r| r.topic.as_str()).collect();
    topics.sort_unstable();
    topics.dedup();
    if topics.len() > 1 {
        let message = format!(
            "holds {} image topics ({}); evaluate one: replay it with --topics T",
            topics.len(),
            topics.join(", ")
        );
        return Err(AlertEvalError::timeline(source, message));
    }
    Ok(records)
}

/// The sweep's chart, per scene (the scenery memory and growth test off and on): above, false alerts per
/// hour before ignition, below, minutes from ignition to the first alert (no point where none
/// came), both against `alert_min_score`.
pub fn sweep_chart(scenes: &[(String, Vec<SweepRow>)]) -> image::RgbImage {
    let (w, h) = (900, 400);
    let panel = |title: &str, figure: &dyn Fn(&AlertReport) -> Option<f64>| {
        let mut names = Vec::new();
        let mut points = Vec::new();
        for (name, rows) in scenes {
            for scenery in [false, true] {
                names.push(format!("{name}{}", if scenery { " + novelty rule" } else { "" }));
                points.push(
                    rows.iter()
                        .filter(|r| r.scenery == scenery)
                        .filter_map(|r| figure(&r.report).map(|y| (f64::from(r.min_score), y)))
                        .collect::<Vec<_>>(),
                );
            }
        }
        let series: Vec<smoke_seg_infer::sheet::Series<'_>> =
            names.iter().zip(points).map(|(name, points)| smoke_seg_infer::sheet::Series { name, points }).collect();
        smoke_seg_infer::sheet::line_chart(title, "alert_min_score", &series, w, h)
    };
    let top = panel("false alerts per hour before ignition", &|r| Some(r.false_alerts_per_hour));
    let bottom = panel("minutes from ignition to the first alert", &|r| r.minutes_to_first_alert);
    let mut out = image::RgbImage::new(w, 2 * h);
    image::imageops::replace(&mut out, &top, 0, 0);
    image::imageops::replace(&mut out, &bottom, 0, i64::from(h));
    out
}

/// What `smoke_seg alert-eval` was asked.
pub struct EvalOptions {
    pub inputs: Vec<PathBuf>,
    /// One ignition stamp per input, or one for all.
    pub ignition: Vec<f64>,
    pub sweep_min_score: Vec<f32>,
    pub json: Option<PathBuf>,
    pub curve: Option<PathBuf>,
    /// Folder for each bag input's timeline.
    pub timelines: Option<PathBuf>,
    /// Leave-one-scene-out over the grid of these values (each list empty: the parameter's own).
    pub leave_one_out: bool,
    pub grid: GridValues,
}

/// What `alert-eval` writes as JSON: each input's report and sweep, and the leave-one-scene-out
/// rows when asked.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    pub scenes: Vec<SceneReport>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub leave_one_out: Vec<HeldOut>,
}

/// One input's report and sweep, as the JSON holds them.
#[derive(Debug, Serialize)]
pub struct SceneReport {
    pub input: PathBuf,
    /// The model that ran (bag inputs).
    pub model: Option<String>,
    pub temporal: TemporalConfig,
    pub report: AlertReport,
    pub sweep: Vec<SweepRow>,
}

/// A bag through the node's pipeline (its output bag in a scratch folder, removed after): the
/// per-frame records and the model's name.
fn replay_records(cfg: &NodeConfig, bag: &Path) -> Result<(Vec<TimelineRecord>, String)> {
    let scratch = std::env::temp_dir().join(format!("smoke_seg_alert_eval_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let opts = ReplayOptions {
        input: bag.to_path_buf(),
        out: scratch.clone(),
        topics: Vec::new(),
        overlay: false,
        timeline: None,
        frames_dir: None,
        loops: 1,
        progress: false,
        contact_sheet: None,
        ignition: None,
        map: None,
    };
    let result = replay_with_timeline(cfg, &opts);
    let _ = std::fs::remove_dir_all(&scratch);
    let (summary, records) = result?;
    Ok((one_camera(records, bag)?, summary.model))
}

fn is_timeline(p: &Path) -> bool {
    p.is_file() && p.extension().is_some_and(|e| e == "json")
}

/// `smoke_seg alert-eval`: each input's report (one line printed), its sweep, the JSON and chart.
pub fn run(cfg: &NodeConfig, opts: &EvalOptions) -> Result<()> {
    if opts.ignition.len() != 1 && opts.ignition.len() != opts.inputs.len() {
        return Err(AlertEvalError::Usage(format!(
            "--ignition: give one stamp for all inputs or one per input ({} inputs, {} stamps)",
            opts.inputs.len(),
            opts.ignition.len()
        )));
    }
    if let Some(dir) = &opts.timelines {
        std::fs::create_dir_all(dir).map_err(|e| AlertEvalError::write(dir, e))?;
    }
    if opts.leave_one_out && opts.inputs.len() < 2 {
        return Err(AlertEvalError::Usage(
            "--leave-one-out needs at least two inputs (one is left out, the others choose)".into(),
        ));
    }
    let base = crate::frame::temporal_config(&cfg.tunables);
    let mut scenes = Vec::new();
    let mut recorded = Vec::new();
    for (i, input) in opts.inputs.iter().enumerate() {
        let ignition = opts.ignition[i.min(opts.ignition.len() - 1)];
        let (records, model) = if is_timeline(input) {
            (refilter(&read_timeline(input)?, base), None)
        } else {
            let (records, model) = replay_records(cfg, input)?;
            if let Some(dir) = &opts.timelines {
                let name = input.file_stem().map_or("bag".into(), |s| s.to_string_lossy().into_owned());
                let path = dir.join(format!("{name}.json"));
                let json = serde_json::to_vec(&records).map_err(|e| AlertEvalError::write(&path, e))?;
                std::fs::write(&path, json).map_err(|e| AlertEvalError::write(&path, e))?;
            }
            (records, Some(model))
        };
        let report = evaluate(&records, ignition);
        println!("{}: {}", input.display(), report.summary_line());
        let sweep = if opts.sweep_min_score.is_empty() {
            Vec::new()
        } else {
            sweep(&records, ignition, base, &opts.sweep_min_score)
        };
        for row in &sweep {
            println!(
                "  alert_min_score {:.2} novelty rule {:3}: {}",
                row.min_score,
                if row.scenery { "on" } else { "off" },
                row.report.summary_line()
            );
        }
        scenes.push(SceneReport { input: input.clone(), model, temporal: base, report, sweep });
        recorded.push((input.clone(), records, ignition));
    }
    let held_out = if opts.leave_one_out {
        let grid = grid(base, &opts.grid);
        let rows = leave_one_out(&recorded, &grid);
        for row in &rows {
            println!(
                "left out {}: chosen on the others alert_min_score {:.2} alert_min_novelty {:.2} scenery_habit {:.2} alert_min_growth {} ({} false alert(s), {} missed there): {}",
                row.scene.display(),
                row.chosen.min_score,
                row.chosen.min_novelty,
                row.chosen.habit,
                row.chosen.min_growth,
                row.cost_on_the_others.false_alerts,
                row.cost_on_the_others.missed,
                row.report.summary_line()
            );
        }
        rows
    } else {
        Vec::new()
    };
    if let Some(path) = &opts.json {
        let all = EvalReport { scenes, leave_one_out: held_out };
        let json = serde_json::to_vec_pretty(&all).map_err(|e| AlertEvalError::write(path, e))?;
        std::fs::write(path, json).map_err(|e| AlertEvalError::write(path, e))?;
        return chart(opts, &all.scenes);
    }
    chart(opts, &scenes)
}

/// The sweep's chart, when asked.
fn chart(opts: &EvalOptions, scenes: &[SceneReport]) -> Result<()> {
    if let Some(path) = &opts.curve {
        let named: Vec<(String, Vec<SweepRow>)> = scenes
            .iter()
            .map(|s| (s.input.file_stem().map_or(String::new(), |n| n.to_string_lossy().into_owned()), s.sweep.clone()))
            .collect();
        sweep_chart(&named).save(path).map_err(|e| AlertEvalError::write(path, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::TimelineDetection;

    /// A frame at `minute` with at most one detection: (x, height, peak) of a 20 px wide box
    /// standing on y = 500.
    fn rec(minute: i64, det: Option<(u32, u32, f32)>, alert: bool) -> TimelineRecord {
        let stamp_ns = 1_000_000_000_000 + minute * 60_000_000_000;
        TimelineRecord {
            topic: "/cam".into(),
            stamp: 1000.0 + minute as f64 * 60.0,
            stamp_ns,
            detections: det
                .map(|(x, h, peak)| TimelineDetection {
                    track_id: 0,
                    area_fraction: 1e-3,
                    score: peak,
                    peak,
                    confirmed: false,
                    bbox: [x, 500 - h, x + 20, 500],
                })
                .into_iter()
                .collect(),
            alert,
            frame_size: [1920, 1080],
            model_size: [1024, 576],
            view_moved: false,
            view_shift: [0, 0],
        }
    }

    #[test]
    fn figures_of_a_timeline() {
        let ignition = 1600.0;
        // 20 frames a minute apart; a false alert at minutes 3-4, the fire alert from 14 to the end
        let records: Vec<TimelineRecord> = (0..20)
            .map(|m| {
                rec(m, (m == 3 || m == 4 || m == 7 || m >= 12).then_some((100, 20, 0.9)), m == 3 || m == 4 || m >= 14)
            })
            .collect();
        let r = evaluate(&records, ignition);
        assert_eq!((r.frames, r.frames_before_ignition, r.frames_with_detection_before_ignition), (20, 10, 3));
        assert_eq!(r.false_alerts, 1);
        assert!((r.hours_before_ignition - 10.0 / 60.0).abs() < 1e-9 && (r.false_alerts_per_hour - 6.0).abs() < 1e-9);
        assert_eq!(r.minutes_to_first_alert, Some(4.0));
        assert_eq!(r.intervals, vec![(-7.0, -6.0), (4.0, 9.0)]);
        assert!(r.one_alert_to_the_end && r.intervals_after_ignition == 1);
        assert!(r.summary_line().contains("first alert +4.0 min"), "{}", r.summary_line());
    }

    #[test]
    fn refiltering_reproduces_the_filter_and_the_sweep_trades_false_alerts_for_time() {
        // a low-score speck before ignition (minutes 0-9), then a high-score plume from minute 10
        // that grows by 40 px a minute
        let plume = |m: i64| (100, 20 + 40 * (m - 10).min(10) as u32, 0.95);
        let mut records: Vec<TimelineRecord> =
            (0..30).map(|m| rec(m, Some(if m < 10 { (500, 20, 0.65) } else { plume(m) }), false)).collect();
        let base = TemporalConfig::default();
        records = refilter(&records, base);
        let again = refilter(&records, base);
        assert_eq!(
            records.iter().map(|r| r.alert).collect::<Vec<_>>(),
            again.iter().map(|r| r.alert).collect::<Vec<_>>()
        );
        let ignition = records[10].stamp;
        let rows = sweep(&records, ignition, base, &[0.0, 0.8]);
        let by = |s: f32, c: bool| &rows.iter().find(|r| r.min_score == s && r.scenery == c).expect("row").report;
        assert_eq!(by(0.0, false).false_alerts, 1);
        assert_eq!(by(0.8, false).false_alerts, 0);
        assert_eq!(by(0.8, false).minutes_to_first_alert, Some(2.0));
        // with the scenery memory and the growth test: the speck was there from the first frame
        // and never changed
        assert_eq!(by(0.0, true).false_alerts, 0);
        assert_eq!(by(0.0, true).minutes_to_first_alert, Some(2.0));
        let chart = sweep_chart(&[("scene".into(), rows)]);
        assert_eq!(chart.dimensions(), (900, 800));
    }
}
