//! `smoke_seg replay`: a recorded bag through the node's own pipeline code (decode,
//! pre-process, ONNX Runtime, post-process, temporal filter, messages), as fast as the machine
//! allows, into a new bag that holds the input topics and the node's outputs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use smoke_seg_infer::decode::{BadInput, CameraMessage, InputLimits, Pixels};
use smoke_seg_infer::preprocess::preprocess;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_msgs::tf2_msgs::TFMessage;
use smoke_seg_msgs::RosMessage;

use crate::bag::{BagError, BagMessage, BagSource, BagWriter, Damage};
use crate::frame::{FrameProcessor, PoseAt};
use crate::locate::{pose_topics, PoseBuffer, PoseKind, PoseRejected};
use crate::messages::Output;
use crate::params::NodeConfig;
use crate::pipeline::PoseStats;
use crate::tf::{TfBuffer, TF_TOPICS};

mod records;
mod sheet;
pub use records::{print_summary, ReplaySummary, TimelineDetection, TimelineRecord};
use sheet::{SheetTiles, TILE};

/// Why a replay stopped (a bad frame never stops it: it is counted by kind and dropped).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Model(#[from] smoke_seg_infer::ModelError),
    #[error(transparent)]
    Param(#[from] crate::params::ParamError),
    /// No image topic to replay.
    #[error("{bag} has no image topic to replay (topics: {topics}); pass --topics with sensor_msgs/Image or CompressedImage topics")]
    NoImageTopic { bag: PathBuf, topics: String },
    /// An output file (frame, contact sheet, map, timeline) could not be written.
    #[error("writing {path}: {message}")]
    Write { path: PathBuf, message: String },
}

impl ReplayError {
    fn write(path: &Path, e: impl std::fmt::Display) -> Self {
        ReplayError::Write { path: path.into(), message: e.to_string() }
    }
}

type Result<T, E = ReplayError> = std::result::Result<T, E>;

/// Whether a bag topic of type `type_name` holds camera frames (Image or CompressedImage).
pub fn is_image_type(type_name: &str) -> bool {
    Image::has_type_name(type_name) || CompressedImage::has_type_name(type_name)
}

/// What to replay and where to.
pub struct ReplayOptions {
    pub input: PathBuf,
    pub out: PathBuf,
    /// Topics to run (default: every Image and CompressedImage topic).
    pub topics: Vec<String>,
    pub overlay: bool,
    pub timeline: Option<PathBuf>,
    pub frames_dir: Option<PathBuf>,
    /// Replay the input this many times (for soak runs); stamps advance by the bag's span each loop.
    pub loops: usize,
    pub progress: bool,
    /// A contact sheet PNG of overlays: frames with detections, and a strip of frames around
    /// `ignition` (stamp, seconds) when given.
    pub contact_sheet: Option<PathBuf>,
    pub ignition: Option<f64>,
    /// A map picture (PNG) of the bearings, the camera's track and the fires located (with a
    /// `pose_source`).
    pub map: Option<PathBuf>,
}

fn peak_rss_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()
}

/// Decodes a stored Image or CompressedImage (CDR bytes) to pixels; every failure is a
/// [`BadInput`] of its kind, as in the live node.
/// A JPEG decodes at the smallest DCT scale that covers `at_least`, the model input.
pub fn pixels_from_cdr(
    type_name: &str,
    data: &[u8],
    limits: &InputLimits,
    at_least: (usize, usize),
) -> Result<(Header, Pixels<'static>), BadInput> {
    CameraMessage::from_cdr(type_name, data)?.into_pixels(limits, at_least)
}

/// The image topics to replay: those asked for (others skipped with a warning, recorded in
/// `summary`), or every Image and CompressedImage topic of the bag.
fn choose_topics(
    types: &BTreeMap<String, String>,
    opts: &ReplayOptions,
    summary: &mut ReplaySummary,
) -> Result<Vec<String>> {
    let topics: Vec<String> = if opts.topics.is_empty() {
        types.iter().filter(|(_, t)| is_image_type(t)).map(|(k, _)| k.clone()).collect()
    } else {
        let mut v = Vec::new();
        for t in &opts.topics {
            match types.get(t).map(String::as_str) {
                Some(ty) if is_image_type(ty) => v.push(t.clone()),
                Some(other) => {
                    tracing::warn!(
                        "topic {t} has type {other}, not sensor_msgs/msg/Image or CompressedImage; skipped it"
                    );
                    summary.skipped_topics.push(format!("{t} ({other}: unsupported type)"));
                }
                None => {
                    tracing::warn!("topic {t} is not in {}; skipped it", opts.input.display());
                    summary.skipped_topics.push(format!("{t} (not in the bag)"));
                }
            }
        }
        v
    };
    if topics.is_empty() {
        return Err(ReplayError::NoImageTopic { bag: opts.input.clone(), topics: format!("{types:?}") });
    }
    Ok(topics)
}

/// One input's output topics, as the node publishes them (`~/mask`, or `~/<input name>/mask`
/// with several inputs).
struct OutputTopics {
    mask: String,
    detections: String,
    smoke_detections: String,
    alert: String,
    overlay: String,
    bearings: String,
    fire_locations: String,
    fire_fix: String,
}

impl OutputTopics {
    /// Each input's, for the replayed image topics `inputs`.
    fn of_inputs(cfg: &NodeConfig, inputs: &[String]) -> Result<Vec<Self>> {
        // the node's input_names when they name these topics, else names from the topics
        let given = if cfg.startup.input_names.len() == inputs.len() { &cfg.startup.input_names[..] } else { &[] };
        let names = crate::params::input_names(inputs, given)?;
        Ok((0..inputs.len())
            .map(|i| {
                let topic = |o: Output| cfg.output_topic(&names, i, o.name());
                OutputTopics {
                    mask: topic(Output::Mask),
                    detections: topic(Output::Detections),
                    smoke_detections: topic(Output::SmokeDetections),
                    alert: topic(Output::Alert),
                    overlay: format!("{}/compressed", topic(Output::Overlay)),
                    bearings: topic(Output::Bearings),
                    fire_locations: topic(Output::FireLocations),
                    fire_fix: topic(Output::FireFix),
                }
            })
            .collect())
    }
}

/// A replay in progress: the model, the pipeline after inference, the output bag and what
/// has been counted and collected so far.
struct Replayer<'a> {
    cfg: &'a NodeConfig,
    opts: &'a ReplayOptions,
    model: smoke_seg_infer::SmokeModel,
    frames: FrameProcessor,
    out: BagWriter,
    image_topics: Vec<String>,
    /// camera_info topic -> index of its image topic.
    info_topics: BTreeMap<String, usize>,
    camera_infos: Vec<Option<CameraInfo>>,
    /// The pose topics of `pose_source` in the bag, and every pose they hold (a first pass
    /// reads them all, so an image finds the samples either side of its stamp).
    pose_topics: BTreeMap<String, PoseKind>,
    poses: PoseBuffer,
    /// Every transform of the bag's `/tf_static` and `/tf` (the cameras' mountings).
    tf: TfBuffer,
    /// The newest location of each track.
    locations: BTreeMap<(usize, u32), smoke_seg_msgs::smoke_seg_msgs::SmokeLocation>,
    /// Every confirmed world bearing, by input (for the map).
    world_bearings: Vec<Vec<smoke_seg_msgs::smoke_seg_msgs::SmokeBearing>>,
    /// One per input.
    topics: Vec<OutputTopics>,
    sheet: SheetTiles,
    timeline: Vec<TimelineRecord>,
    alert_open: Option<(f64, f64)>,
    summary: ReplaySummary,
    bar: indicatif::ProgressBar,
}

/// Frame counts after which the peak resident memory is recorded.
const RSS_MARKS: [u64; 2] = [200, 2000];

impl Replayer<'_> {
    /// One stored message of lap `lap` (stamps shifted by `shift` ns): copied into the output
    /// bag on the first lap when it is an input topic, remembered when a camera_info, run when
    /// an image.
    fn message(&mut self, m: BagMessage, lap: usize, shift: u64) -> Result<()> {
        let copy = self.image_topics.contains(&m.topic)
            || self.info_topics.contains_key(&m.topic)
            || self.pose_topics.contains_key(&m.topic);
        if copy && lap == 0 {
            if let Some((name, enc, data)) = &m.schema {
                self.out.add_topic(&m.topic, name, enc, data)?;
            }
            if self.out.has_topic(&m.topic) {
                self.out.write(&m.topic, m.log_time, m.publish_time, &m.data)?;
            }
        }
        if let Some(&i) = self.info_topics.get(&m.topic) {
            self.camera_infos[i] = smoke_seg_msgs::decode::<CameraInfo>(&m.data).ok();
            return Ok(());
        }
        let Some(input) = self.image_topics.iter().position(|t| *t == m.topic) else { return Ok(()) };
        let result = self.image(&m, input, shift);
        self.bar.inc(1);
        result
    }

    /// Counts a dropped frame by kind, with a warning naming it.
    fn drop_frame(&mut self, m: &BagMessage, kind: &str, why: &dyn std::fmt::Display) {
        *self.summary.bad_inputs.entry(kind.to_string()).or_insert(0) += 1;
        tracing::warn!("{} at {}: dropped a bad frame ({kind}): {why}", m.topic, m.log_time);
    }

    /// One image through the pipeline and its messages into the output bag. A frame that
    /// cannot be decoded or inferred is counted by kind and dropped, as the node does.
    fn image(&mut self, m: &BagMessage, input: usize, shift: u64) -> Result<()> {
        let (mut header, pixels) =
            match pixels_from_cdr(&m.type_name, &m.data, &self.cfg.startup.input_limits(), self.cfg.input_size()) {
                Ok(v) => v,
                Err(bad) => {
                    self.drop_frame(m, bad.kind(), &bad);
                    return Ok(());
                }
            };
        if shift > 0 {
            header.stamp = smoke_seg_msgs::builtin_interfaces::Time::from_nanos(header.stamp.as_nanos() + shift as i64);
        }
        let (mean, std) = (self.model.info.meta.mean, self.model.info.meta.std);
        let tensor = preprocess(&pixels, self.cfg.startup.input_height, self.cfg.startup.input_width, mean, std);
        let prob = match self.model.run(tensor.view()) {
            Ok(p) => p,
            Err(e) => {
                self.drop_frame(m, "inference", &e);
                return Ok(());
            }
        };
        let (ph, pw) = (prob.shape()[2], prob.shape()[3]);
        let prob = match prob.into_shape_with_order((ph, pw)) {
            Ok(p) => p,
            Err(e) => {
                self.drop_frame(m, "inference", &format!("unexpected model output shape: {e}"));
                return Ok(());
            }
        };
        // the poses keep the bag's stamps: looked up at the image's own
        let pose: PoseAt = self.summary.pose.is_some().then(|| {
            let mut at = header.clone();
            at.stamp = smoke_seg_msgs::builtin_interfaces::Time::from_nanos(header.stamp.as_nanos() - shift as i64);
            self.frames.pose_at(&self.poses, &at)
        });
        if let Some(p) = self.summary.pose.as_mut() {
            p.count(&pose);
        }
        if self.summary.pose.is_some() {
            let stamp = header.stamp.as_nanos() - shift as i64;
            self.frames.set_mount(input, self.tf.mount(&self.cfg.startup.body_frame, &header.frame_id, stamp));
        }
        let done = self.frames.process(input, &header, &pixels, prob.view(), self.camera_infos[input].as_ref(), &pose);
        let log_time = m.log_time + shift;
        if let Some(b) = &done.messages.bearings {
            let topics = &self.topics[input];
            self.out.write_msg(&topics.bearings, log_time, b)?;
            if self.opts.map.is_some() {
                self.world_bearings[input].extend(b.bearings.iter().filter(|b| b.confirmed).cloned());
            }
            let locations = &done.messages.locations;
            self.out.write_msg(
                &topics.fire_locations,
                log_time,
                &crate::messages::location_array(&header, locations),
            )?;
            for fix in crate::messages::fire_fixes(locations) {
                self.out.write_msg(&topics.fire_fix, log_time, &fix)?;
            }
        }
        for l in &done.messages.locations {
            self.locations.insert((input, l.track_id), l.clone());
        }
        self.out.write_msg(&self.topics[input].mask, log_time, &done.messages.mask)?;
        self.out.write_msg(&self.topics[input].detections, log_time, &done.messages.detections)?;
        self.out.write_msg(&self.topics[input].smoke_detections, log_time, &done.messages.smoke_detections)?;
        if done.publish_alert {
            self.out.write_msg(&self.topics[input].alert, log_time, &done.messages.alert)?;
        }
        self.pictures(input, &done, &header, &pixels, log_time)?;
        self.record(&m.topic, &done, &header);
        Ok(())
    }

    /// Overlays where asked: on the overlay topic, as PNG files of frames with detections, and
    /// as thumbnails for the contact sheet.
    fn pictures(
        &mut self,
        input: usize,
        done: &crate::frame::ProcessedFrame,
        header: &Header,
        pixels: &Pixels,
        t: u64,
    ) -> Result<()> {
        let n_det = done.segmentation.regions.len() as u64;
        let stamp = header.stamp.as_secs_f64();
        let opts = self.opts;
        let (sheet_det, sheet_strip) =
            if opts.contact_sheet.is_some() { self.sheet.wants(stamp, n_det, opts.ignition) } else { (false, false) };
        if !(opts.overlay || (n_det > 0 && opts.frames_dir.is_some()) || sheet_det || sheet_strip) {
            return Ok(());
        }
        let overlay = done.overlay(header, pixels);
        let size = (overlay.width, overlay.height);
        let Some(rgb) = image::RgbImage::from_raw(size.0, size.1, overlay.data) else {
            // the overlay is made at the frame's size: a mismatch is a defect, not the bag's
            tracing::error!(
                "{}: an overlay of {}x{} does not hold its pixels; not written",
                header.frame_id,
                size.0,
                size.1
            );
            return Ok(());
        };
        if sheet_det || sheet_strip {
            let thumb = image::imageops::resize(&rgb, TILE.0, TILE.1, image::imageops::FilterType::Triangle);
            let caption = SheetTiles::caption(stamp, n_det, opts.ignition);
            if sheet_det {
                self.sheet.detections.push((thumb.clone(), caption.clone()));
            }
            if sheet_strip {
                self.sheet.strip.push((thumb, caption));
            }
        }
        if opts.overlay {
            let mut jpeg = Vec::new();
            image::DynamicImage::ImageRgb8(rgb.clone())
                .write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
                .map_err(|e| ReplayError::write(&self.opts.out, e))?;
            let msg =
                CompressedImage { header: header.clone(), format: "rgb8; jpeg compressed rgb8".into(), data: jpeg };
            self.out.write_msg(&self.topics[input].overlay, t, &msg)?;
        }
        if let (Some(dir), true) = (&opts.frames_dir, n_det > 0) {
            let path = dir.join(format!("{}_{:09}.png", header.stamp.sec, header.stamp.nanosec));
            rgb.save(&path).map_err(|e| ReplayError::write(&path, e))?;
        }
        Ok(())
    }

    /// Counts, alert intervals, the timeline and memory marks of one processed frame.
    fn record(&mut self, topic: &str, done: &crate::frame::ProcessedFrame, header: &Header) {
        let n_det = done.segmentation.regions.len() as u64;
        let stamp = header.stamp.as_secs_f64();
        let s = &mut self.summary;
        s.frames += 1;
        s.view_moves += u64::from(done.view_moved);
        s.detections += n_det;
        s.frames_with_detections += u64::from(n_det > 0);
        if done.alert.active {
            self.alert_open = Some(self.alert_open.map_or((stamp, stamp), |(a, _)| (a, stamp)));
        } else if let Some(iv) = self.alert_open.take() {
            s.alert_intervals.push(iv);
        }
        {
            let detections = done
                .segmentation
                .regions
                .iter()
                .zip(&done.tracks)
                .map(|(r, t)| TimelineDetection {
                    track_id: t.track_id,
                    area_fraction: r.area_fraction,
                    score: r.score,
                    peak: r.peak,
                    confirmed: t.confirmed,
                    bbox: [r.x0, r.y0, r.x1, r.y1],
                })
                .collect();
            self.timeline.push(TimelineRecord {
                topic: topic.to_string(),
                stamp,
                stamp_ns: header.stamp.as_nanos(),
                detections,
                alert: done.alert.active,
                frame_size: [done.geometry.frame.0, done.geometry.frame.1],
                model_size: [done.geometry.model.0, done.geometry.model.1],
                view_moved: done.view_moved,
                view_shift: [done.view_shift.0, done.view_shift.1],
            });
        }
        if RSS_MARKS.contains(&s.frames) {
            if let Some(kb) = peak_rss_kb() {
                s.peak_rss_kb.push((s.frames, kb));
            }
        }
    }

    /// Closes the output bag and writes the contact sheet and the timeline.
    fn finish(mut self, source: &BagSource, started: Instant) -> Result<(ReplaySummary, Vec<TimelineRecord>)> {
        self.bar.finish_and_clear();
        if let Some(iv) = self.alert_open.take() {
            self.summary.alert_intervals.push(iv);
        }
        self.summary.damage = source.damage.iter().map(Damage::to_string).collect();
        for d in &self.summary.damage {
            tracing::warn!("{d}");
        }
        self.summary.output_counts = self.out.finish()?;
        self.summary.locations = std::mem::take(&mut self.locations).into_values().collect();
        if let Some(path) = &self.opts.map {
            let input = crate::map::MapInput {
                title: "smoke_seg replay: bearings and fires",
                sources: self.image_topics.iter().cloned().zip(std::mem::take(&mut self.world_bearings)).collect(),
                fires: self.summary.locations.clone(),
            };
            if !crate::map::write_map(path, &input).map_err(|e| ReplayError::write(path, e))? {
                tracing::warn!("no bearings or fires to map: {} not written", path.display());
            }
        }
        if let Some(path) = &self.opts.contact_sheet {
            std::mem::take(&mut self.sheet).write(path).map_err(|e| ReplayError::write(path, e))?;
        }
        if let Some(path) = &self.opts.timeline {
            let json = serde_json::to_vec_pretty(&self.timeline).map_err(|e| ReplayError::write(path, e))?;
            std::fs::write(path, json).map_err(|e| ReplayError::write(path, e))?;
        }
        self.summary.seconds = started.elapsed().as_secs_f64();
        Ok((self.summary, self.timeline))
    }
}

fn progress_bar(show: bool, total_frames: u64) -> indicatif::ProgressBar {
    let bar = if show { indicatif::ProgressBar::new(total_frames) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} replay [{bar:40}] {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Replays `opts.input` through the node's pipeline into `opts.out`: opens the model and the
/// bags, chooses the topics (a first pass counts them), then runs every lap.
pub fn replay(cfg: &NodeConfig, opts: &ReplayOptions) -> Result<ReplaySummary> {
    replay_with_timeline(cfg, opts).map(|(summary, _)| summary)
}

/// [`replay`], also returning the per-frame records (whether or not `opts.timeline` writes them).
pub fn replay_with_timeline(cfg: &NodeConfig, opts: &ReplayOptions) -> Result<(ReplaySummary, Vec<TimelineRecord>)> {
    let started = Instant::now();
    let mut source = BagSource::open(&opts.input)?;
    let model = crate::default_model::open_model(&cfg.startup, crate::default_model::SessionUse::Batch)?;
    let threshold = cfg.tunables.threshold_with(model.info.meta.threshold);
    let out = BagWriter::create(&opts.out)?;
    if let Some(dir) = &opts.frames_dir {
        std::fs::create_dir_all(dir).map_err(|e| ReplayError::write(dir, e))?;
    }
    let inventory = source.scan()?;
    let types: BTreeMap<String, String> = inventory.topics.iter().map(|(k, (t, _))| (k.clone(), t.clone())).collect();
    let mut summary = ReplaySummary { model: model.info.display_name(), threshold, ..Default::default() };
    let image_topics = choose_topics(&types, opts, &mut summary)?;
    let info_topics: BTreeMap<String, usize> = image_topics
        .iter()
        .enumerate()
        .map(|(i, t)| (crate::params::camera_info_topic(t), i))
        .filter(|(t, _)| types.get(t).is_some_and(|ty| CameraInfo::has_type_name(ty)))
        .collect();
    let total_frames: u64 = image_topics.iter().map(|t| inventory.topics.get(t).map_or(0, |(_, n)| *n)).sum::<u64>()
        * opts.loops.max(1) as u64;
    let frames = FrameProcessor::new(cfg, model.info.meta.threshold, model.info.display_name(), image_topics.len());
    let pose_topics = choose_pose_topics(cfg, &types, &mut summary);
    let image_topics_len = image_topics.len();
    let topics = OutputTopics::of_inputs(cfg, &image_topics)?;
    let (poses, tf) = read_poses(&mut source, &pose_topics, cfg, &types, &mut summary)?;
    let mut r = Replayer {
        cfg,
        opts,
        frames,
        model,
        out,
        camera_infos: vec![None; image_topics.len()],
        image_topics,
        info_topics,
        pose_topics,
        poses,
        tf,
        locations: BTreeMap::new(),
        world_bearings: vec![Vec::new(); image_topics_len],
        topics,
        sheet: SheetTiles::default(),
        timeline: Vec::new(),
        alert_open: None,
        summary,
        bar: progress_bar(opts.progress, total_frames),
    };
    let span = inventory.span.map_or(0, |(a, b)| b - a + 1_000_000_000);
    for lap in 0..opts.loops.max(1) {
        let shift = span * lap as u64;
        source.for_each(|m| r.message(m, lap, shift))??;
    }
    r.finish(&source, started)
}

/// The pose topics of `cfg`'s `pose_source` that the bag has with their type; each missing one is
/// warned of and recorded. With a `pose_source`, `summary.pose` counts from here on.
fn choose_pose_topics(
    cfg: &NodeConfig,
    types: &BTreeMap<String, String>,
    summary: &mut ReplaySummary,
) -> BTreeMap<String, PoseKind> {
    let wanted = pose_topics(cfg);
    if !wanted.is_empty() {
        summary.pose = Some(PoseStats { enabled: true, ..Default::default() });
    }
    let mut found = BTreeMap::new();
    for (topic, kind) in wanted {
        match types.get(&topic) {
            Some(ty) if *ty == kind.type_name() => {
                found.insert(topic, kind);
            }
            Some(other) => {
                tracing::warn!("pose topic {topic} has type {other}, not {}: no poses from it", kind.type_name());
                summary.skipped_topics.push(format!("{topic} ({other}: not {})", kind.type_name()));
            }
            None => {
                tracing::warn!("pose topic {topic} is not in the bag: images get no pose from it");
                summary.skipped_topics.push(format!("{topic} (pose topic not in the bag)"));
            }
        }
    }
    found
}

/// Every pose of the pose topics and every transform of `/tf_static` and `/tf` (a pass over the
/// bag); refused ones are counted in the summary.
fn read_poses(
    source: &mut BagSource,
    topics: &BTreeMap<String, PoseKind>,
    cfg: &NodeConfig,
    types: &BTreeMap<String, String>,
    summary: &mut ReplaySummary,
) -> Result<(PoseBuffer, TfBuffer)> {
    let (mut poses, mut tf) = (PoseBuffer::default(), TfBuffer::new(0.0));
    if topics.is_empty() {
        return Ok((poses, tf));
    }
    let datum = crate::locate::datum(cfg);
    let tf_topics: BTreeMap<String, bool> = if cfg.startup.body_frame.is_empty() {
        BTreeMap::new()
    } else {
        TF_TOPICS
            .into_iter()
            .map(|(t, s)| (cfg.topic(t), s))
            .filter(|(t, _)| types.get(t).is_some_and(|ty| TFMessage::has_type_name(ty)))
            .collect()
    };
    let stats = summary.pose.get_or_insert_with(PoseStats::default);
    source.for_each(|m| {
        let refused = if let Some(is_static) = tf_topics.get(&m.topic) {
            match smoke_seg_msgs::decode::<TFMessage>(&m.data) {
                Ok(msg) => tf.add_message(&msg, *is_static).err().map(|e| PoseRejected::from(e).to_string()),
                Err(e) => Some(format!("an undecodable transform message: {e}")),
            }
        } else {
            topics.get(&m.topic).and_then(|kind| poses.push_cdr(*kind, &m.data, datum).err().map(|e| e.to_string()))
        };
        if let Some(e) = refused {
            if stats.rejected == 0 {
                tracing::warn!("{} at {}: refused a pose message: {e}", m.topic, m.log_time);
            }
            stats.rejected += 1;
            stats.last_rejected = Some(format!("{}: {e}", m.topic));
        }
        Ok::<(), ReplayError>(())
    })??;
    Ok((poses, tf))
}
