//! The pipeline's threads and their DDS entities: a receiver per input, prepare (decode and
//! pre-process), inference, output (post-process, temporal filter, messages, `/diagnostics`),
//! and [`Pipeline`], which starts and stops them. Everything the threads do to data is in
//! `smoke_seg_infer` and in [`smoke_seg_core::messages`]; this file only moves frames between DDS and
//! those functions. The DDS helpers are [`crate::dds`]'s; the node's top level is [`crate::node`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Result;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, Node, Publisher, QosProfile, Subscription};
use smoke_seg_infer::decode::{BadInput, CameraMessage};
use smoke_seg_infer::preprocess::preprocess;
use smoke_seg_infer::SmokeModel;
use smoke_seg_msgs::diagnostic_msgs::DiagnosticArray;
use smoke_seg_msgs::geometry_msgs::{PoseStamped, QuaternionStamped};
use smoke_seg_msgs::nav_msgs::Odometry;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use smoke_seg_msgs::sensor_msgs::{Imu, NavSatFix};
use smoke_seg_msgs::smoke_seg_msgs::{SmokeAlert, SmokeBearingArray, SmokeDetectionArray, SmokeLocationArray};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_msgs::tf2_msgs::TFMessage;
use smoke_seg_msgs::vision_msgs::{Detection2DArray, LabelInfo, VisionClass};

use crate::dds::{input_qos, output_qos, publisher, readers_of, subscription, POLL};
use crate::live_params::LiveParams;
use smoke_seg_core::frame::{FrameProcessor, PoseAt};
use smoke_seg_core::locate::{pose_topics, PoseBuffer, PoseKind, PoseRejected};
use smoke_seg_core::messages::{fire_fixes, location_array, Output};
use smoke_seg_core::params::{camera_info_topic, input_names, output_name, NodeConfig};
use smoke_seg_core::pipeline::{Doorbell, Inferred, Prepared, RateLimiter, Slot, StageTimes, Stats};
use smoke_seg_core::sync::LockRecovered;
use smoke_seg_core::tf::{TfBuffer, TF_TOPICS};

/// Seconds of `/tf` samples kept (tf2's listener default).
const TF_KEEP_S: f64 = 10.0;

enum InputSub {
    Image(Subscription<Image>),
    Compressed(Subscription<CompressedImage>),
}

/// A received message waiting to be decoded.
struct Received {
    raw: CameraMessage,
    camera_info: Option<CameraInfo>,
    received: Instant,
}

/// Shared by the threads.
struct Shared {
    cfg: NodeConfig,
    stats: Stats,
    stop: AtomicBool,
    /// Inactive (a managed node before `activate`): inputs are taken and dropped, nothing is
    /// published.
    active: AtomicBool,
    /// One per input, newest message wins.
    raw_slots: Vec<Slot<Received>>,
    /// Rung by the receivers when a raw slot is filled.
    doorbell: Doorbell,
    infer_slot: Slot<Prepared>,
    post_slot: Slot<Inferred>,
    mean: [f32; 3],
    std: [f32; 3],
    /// The model's recommended threshold, in use while the `threshold` parameter is unset.
    model_threshold: f32,
    warn: RateLimiter,
    /// The run-time parameters (`ros2 param set`).
    live: Arc<LiveParams>,
    /// The vehicle's poses (with a `pose_source`).
    poses: std::sync::Mutex<PoseBuffer>,
    /// `/tf_static` and `/tf` (with a `pose_source`): each camera's mounting.
    tf: std::sync::Mutex<TfBuffer>,
}

impl Shared {
    fn bad_input(&self, topic: &str, bad: &BadInput) {
        let total = self.stats.count_bad(bad);
        if self.warn.allow(bad.kind()) {
            tracing::warn!(topic, kind = bad.kind(), total, "dropped a bad input: {bad}");
        }
    }
}

/// Receives one input into its raw slot (the newest message of each burst wins) with its
/// camera_info; the prepare thread decodes it.
fn receive_loop(
    shared: Arc<Shared>,
    index: usize,
    topic: String,
    mut sub: InputSub,
    mut info_sub: Option<Subscription<CameraInfo>>,
) {
    let mut poll = match Poll::new() {
        Ok(p) => p,
        Err(e) => {
            tracing::error!(topic, "cannot create a poller: {e}");
            return;
        }
    };
    let reg = match &mut sub {
        InputSub::Image(s) => poll.registry().register(s, Token(0), Interest::READABLE),
        InputSub::Compressed(s) => poll.registry().register(s, Token(0), Interest::READABLE),
    };
    if let Err(e) = reg {
        tracing::error!(topic, "cannot poll the subscription: {e}");
        return;
    }
    if let Some(s) = info_sub.as_mut() {
        if let Err(e) = poll.registry().register(s, Token(1), Interest::READABLE) {
            tracing::warn!(topic, "camera_info will not be used: {e}");
            info_sub = None;
        }
    }
    let mut camera_info: Option<CameraInfo> = None;
    let mut events = Events::with_capacity(8);
    while !shared.stop.load(Ordering::Relaxed) {
        if poll.poll(&mut events, Some(POLL)).is_err() {
            continue;
        }
        if let Some(s) = &info_sub {
            let info_topic = || camera_info_topic(&topic);
            crate::dds::drain(
                || s.take(),
                |m| match m {
                    Ok((info, _)) => camera_info = Some(info),
                    Err(e) => shared.bad_input(&info_topic(), &BadInput::Cdr(format!("{e:?}"))),
                },
            );
        }
        // Drain: the newest message wins, older ones of the burst are dropped.
        let mut latest: Option<(CameraMessage, Instant)> = None;
        let mut n = 0u64;
        let take = || match &sub {
            InputSub::Image(s) => s.take().map(|o| o.map(|(m, _)| CameraMessage::Image(m))),
            InputSub::Compressed(s) => s.take().map(|o| o.map(|(m, _)| CameraMessage::Compressed(m))),
        };
        crate::dds::drain(take, |taken| match taken {
            Ok(raw) => {
                n += 1;
                latest = Some((raw, Instant::now()));
            }
            Err(e) => {
                shared.stats.count_received(index, 1);
                shared.bad_input(&topic, &BadInput::Cdr(format!("{e:?}")));
            }
        });
        if n == 0 {
            continue;
        }
        if !shared.active.load(Ordering::Relaxed) {
            shared.stats.note_alive(index, n);
            continue;
        }
        shared.stats.count_received(index, n);
        shared.stats.count_dropped(n - 1);
        let Some((raw, received)) = latest else { continue };
        if shared.raw_slots[index].put(Received { raw, camera_info: camera_info.clone(), received }) {
            shared.stats.count_dropped(1);
        }
        shared.doorbell.ring();
    }
}

/// A pose topic's subscription.
enum PoseSub {
    NavSat(Subscription<NavSatFix>),
    Imu(Subscription<Imu>),
    Quaternion(Subscription<QuaternionStamped>),
    Odometry(Subscription<Odometry>),
    PoseStamped(Subscription<PoseStamped>),
    /// `/tf` (false) or `/tf_static` (true).
    Tf(Subscription<TFMessage>, bool),
}

/// Takes every waiting message of `sub` into `push`; returns the refusals (undecodable ones
/// as CDR errors).
fn drain<M>(sub: &Subscription<M>, mut push: impl FnMut(&M) -> Result<(), PoseRejected>) -> Vec<String>
where
    M: 'static + serde::de::DeserializeOwned,
{
    let mut refused = Vec::new();
    crate::dds::drain(
        || sub.take(),
        |m| match m {
            Ok((m, _)) => {
                if let Err(e) = push(&m) {
                    refused.push(e.to_string());
                }
            }
            Err(e) => refused.push(format!("undecodable: {e:?}")),
        },
    );
    refused
}

/// Takes every waiting message of a pose topic's subscription into the pose buffer.
fn drain_pose(sub: &PoseSub, b: &mut PoseBuffer, datum: smoke_seg_geo::Geodetic) -> Vec<String> {
    match sub {
        PoseSub::NavSat(s) => drain(s, |m| b.push_navsat(m)),
        PoseSub::Imu(s) => drain(s, |m| b.push_imu(m)),
        PoseSub::Quaternion(s) => drain(s, |m| b.push_attitude(&m.header, &m.quaternion)),
        PoseSub::Odometry(s) => drain(s, |m| b.push_odometry(m, datum)),
        PoseSub::PoseStamped(s) => drain(s, |m| b.push_pose_stamped(m, datum)),
        PoseSub::Tf(..) => Vec::new(),
    }
}

/// Receives the pose topics into the pose buffer (and `/tf`, `/tf_static` into the transforms); refused messages are counted and logged
/// (rate-limited), never used.
fn pose_loop(shared: Arc<Shared>, mut subs: Vec<(String, PoseSub)>) {
    let mut poll = match Poll::new() {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("cannot create a poller for the pose topics: {e}");
            return;
        }
    };
    for (i, (topic, sub)) in subs.iter_mut().enumerate() {
        let r = match sub {
            PoseSub::NavSat(s) => poll.registry().register(s, Token(i), Interest::READABLE),
            PoseSub::Imu(s) => poll.registry().register(s, Token(i), Interest::READABLE),
            PoseSub::Quaternion(s) => poll.registry().register(s, Token(i), Interest::READABLE),
            PoseSub::Odometry(s) => poll.registry().register(s, Token(i), Interest::READABLE),
            PoseSub::PoseStamped(s) => poll.registry().register(s, Token(i), Interest::READABLE),
            PoseSub::Tf(s, _) => poll.registry().register(s, Token(i), Interest::READABLE),
        };
        if let Err(e) = r {
            tracing::error!(topic, "cannot poll the pose subscription: {e}");
        }
    }
    let datum = smoke_seg_core::locate::datum(&shared.cfg);
    let mut events = Events::with_capacity(8);
    while !shared.stop.load(Ordering::Relaxed) {
        if poll.poll(&mut events, Some(POLL)).is_err() {
            continue;
        }
        for (topic, sub) in &subs {
            let refused = match sub {
                PoseSub::Tf(s, is_static) => drain(s, |m| {
                    let mut tf = shared.tf.locked();
                    tf.add_message(m, *is_static).map_err(PoseRejected::from)
                }),
                _ => drain_pose(sub, &mut shared.poses.locked(), datum),
            };
            if let Some(last) = refused.last() {
                let total = {
                    let mut p = shared.stats.pose.locked();
                    p.rejected += refused.len() as u64;
                    p.last_rejected = Some(format!("{topic}: {last}"));
                    p.rejected
                };
                if shared.warn.allow("pose") {
                    tracing::warn!(topic, total, "refused a pose message: {last}");
                }
            }
        }
    }
}

/// The subscriptions of the pose topics of `pose_source`.
fn open_pose_inputs(node: &mut Node, cfg: &NodeConfig) -> Result<Vec<(String, PoseSub)>> {
    let qos = QosProfile::subscription_default().history(History::KeepLast { depth: 50 });
    let mut subs = Vec::new();
    for (topic, kind) in pose_topics(cfg) {
        let sub = match kind {
            PoseKind::NavSatFix => PoseSub::NavSat(subscription(node, &topic, &qos)?),
            PoseKind::Imu => PoseSub::Imu(subscription(node, &topic, &qos)?),
            PoseKind::QuaternionStamped => PoseSub::Quaternion(subscription(node, &topic, &qos)?),
            PoseKind::Odometry => PoseSub::Odometry(subscription(node, &topic, &qos)?),
            PoseKind::PoseStamped => PoseSub::PoseStamped(subscription(node, &topic, &qos)?),
        };
        tracing::info!(topic = %topic, kind = ?kind, "pose input");
        subs.push((topic, sub));
    }
    if !subs.is_empty() && !cfg.startup.body_frame.is_empty() {
        // tf2's QoS: /tf_static reliable and transient local (late joiners get the URDF's),
        // /tf reliable, keep last 100
        let tf_qos = QosProfile::subscription_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .history(History::KeepLast { depth: 100 });
        let static_qos = tf_qos.clone().durability(Durability::TransientLocal);
        for (name, is_static) in TF_TOPICS {
            let (topic, qos) = (cfg.topic(name), if is_static { &static_qos } else { &tf_qos });
            subs.push((topic.clone(), PoseSub::Tf(subscription(node, &topic, qos)?, is_static)));
        }
    }
    Ok(subs)
}

/// Decodes and pre-processes one frame whenever inference has taken the previous one: the
/// oldest waiting input first, so several cameras share the model fairly.
fn prepare_loop(shared: Arc<Shared>, topics: Vec<String>) {
    let mut next = 0usize;
    while !shared.stop.load(Ordering::Relaxed) {
        if !shared.infer_slot.wait_empty(POLL) {
            continue;
        }
        let n = shared.raw_slots.len();
        let seen = shared.doorbell.count();
        let taken = (0..n).find_map(|k| {
            let i = (next + k) % n;
            shared.raw_slots[i].take(Duration::ZERO).map(|r| (i, r))
        });
        let Some((index, Received { raw, camera_info, received })) = taken else {
            shared.doorbell.wait_after(seen, POLL);
            continue;
        };
        next = index + 1;
        let mut times = StageTimes::default();
        times.set(0, received);
        let decode_start = Instant::now();
        let decoded = raw.into_pixels(&shared.cfg.startup.input_limits(), shared.cfg.input_size());
        let (header, pixels) = match decoded {
            Ok(p) => p,
            Err(bad) => {
                shared.bad_input(&topics[index], &bad);
                continue;
            }
        };
        times.set(1, decode_start);
        let pre_start = Instant::now();
        let tensor = preprocess(
            &pixels,
            shared.cfg.startup.input_height,
            shared.cfg.startup.input_width,
            shared.mean,
            shared.std,
        );
        times.set(2, pre_start);
        let frame = Prepared { input: index, header, pixels, tensor, camera_info, received, times };
        if shared.infer_slot.put(frame) {
            shared.stats.count_dropped(1);
        }
    }
}

fn inference_loop(shared: Arc<Shared>, mut model: SmokeModel) {
    while !shared.stop.load(Ordering::Relaxed) {
        let Some(mut frame) = shared.infer_slot.take(POLL) else { continue };
        let start = Instant::now();
        let result = model.run(frame.tensor.view());
        frame.times.set(3, start);
        match result {
            Ok(prob) => {
                let (h, w) = (prob.shape()[2], prob.shape()[3]);
                let prob = prob.into_shape_with_order((h, w));
                match prob {
                    Ok(prob) => {
                        if shared.post_slot.put(Inferred { frame, prob }) {
                            shared.stats.count_dropped(1);
                        }
                    }
                    Err(e) => tracing::error!("unexpected model output shape: {e}"),
                }
            }
            Err(e) => {
                shared.stats.count_inference_error();
                if shared.warn.allow("inference") {
                    tracing::error!("inference failed, frame dropped: {e}");
                }
            }
        }
    }
}

/// One input's publishers of what a pose adds.
struct Located {
    bearings: Publisher<SmokeBearingArray>,
    locations: Publisher<SmokeLocationArray>,
    fixes: Publisher<NavSatFix>,
}

/// One input's publishers: `~/mask` etc. with one input, `~/<input name>/mask` with several.
struct InputOutputs {
    mask: Publisher<Image>,
    detections: Publisher<Detection2DArray>,
    smoke: Publisher<SmokeDetectionArray>,
    alert: Publisher<SmokeAlert>,
    /// The publisher and its resolved topic (created always: `publish_overlay` may change).
    overlay: (Publisher<Image>, String),
    /// With a `pose_source`: `~/bearings`, `~/fire_locations` and `~/fire_fix`.
    located: Option<Located>,
}

struct Outputs {
    /// One per input, in the inputs' order.
    inputs: Vec<InputOutputs>,
    /// Shared with the node's loop, which publishes while there is no pipeline (unconfigured).
    diagnostics: Arc<Publisher<DiagnosticArray>>,
}

fn output_loop(shared: Arc<Shared>, context: Context, out: Outputs, mut frames: FrameProcessor) {
    let cfg = &shared.cfg;
    let period = Duration::from_secs_f64(cfg.startup.diagnostics_period);
    let mut next_diag = Instant::now() + period;
    let fq = cfg.fully_qualified_name();
    let (mut seen, mut overlay_on) = (0u64, cfg.tunables.publish_overlay);
    while !shared.stop.load(Ordering::Relaxed) {
        let active = shared.active.load(Ordering::Relaxed);
        if Instant::now() >= next_diag {
            let d = shared.stats.diagnostics(
                Header { stamp: smoke_seg_core::clock::now(), frame_id: String::new() },
                &fq,
                frames.model_name(),
                active,
            );
            let _ = out.diagnostics.publish(d);
            next_diag += period;
        }
        let wait = next_diag.saturating_duration_since(Instant::now()).min(POLL);
        let Some(Inferred { mut frame, prob }) = shared.post_slot.take(wait) else { continue };
        if !active {
            continue;
        }
        let post_start = Instant::now();
        if let Some(t) = shared.live.changed_since(&mut seen) {
            frames.retune(&t);
            overlay_on = t.publish_overlay;
        }
        let Some(out) = out.inputs.get(frame.input) else { continue };
        let pose: PoseAt = out.located.as_ref().map(|_| frames.pose_at(&shared.poses.locked(), &frame.header));
        shared.stats.pose.locked().count(&pose);
        if out.located.is_some() {
            let tf = shared.tf.locked();
            frames.set_mount(
                frame.input,
                tf.mount(&cfg.startup.body_frame, &frame.header.frame_id, frame.header.stamp.as_nanos()),
            );
        }
        let done =
            frames.process(frame.input, &frame.header, &frame.pixels, prob.view(), frame.camera_info.as_ref(), &pose);
        let (overlay, topic) = &out.overlay;
        if overlay_on && readers_of(&context, topic) > 0 {
            let _ = overlay.publish(done.overlay(&frame.header, &frame.pixels));
            shared.stats.overlays.fetch_add(1, Ordering::Relaxed);
        }
        shared.stats.set_alert(frame.input, done.alert.active);
        let msgs = done.messages;
        let mut ok = [
            out.mask.publish(msgs.mask).is_ok(),
            out.detections.publish(msgs.detections).is_ok(),
            out.smoke.publish(msgs.smoke_detections).is_ok(),
            !done.publish_alert || out.alert.publish(msgs.alert).is_ok(),
        ]
        .iter()
        .all(|ok| *ok);
        if let (Some(located), Some(b)) = (&out.located, msgs.bearings) {
            ok &= located.bearings.publish(b).is_ok();
            ok &= located.locations.publish(location_array(&frame.header, &msgs.locations)).is_ok();
            for fix in fire_fixes(&msgs.locations) {
                ok &= located.fixes.publish(fix).is_ok();
            }
        }
        if !ok && shared.warn.allow("publish") {
            tracing::warn!("a publisher's send window was full; a message was not sent");
        }
        frame.times.set(4, post_start);
        shared.stats.count_processed(frame.received.elapsed(), frame.times);
    }
}

/// The node's publishers (`/diagnostics`' is the node's), and the latched `~/label_info` one.
fn open_outputs(
    node: &mut Node,
    cfg: &NodeConfig,
    diagnostics: Arc<Publisher<DiagnosticArray>>,
) -> Result<(Outputs, Publisher<LabelInfo>)> {
    let qos = output_qos(cfg);
    let latched = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 });
    let names = input_names(&cfg.input_topics(), &cfg.startup.input_names)?;
    let mut inputs = Vec::new();
    for i in 0..names.len() {
        let name = |o: Output| output_name(&names, i, o.name());
        inputs.push(InputOutputs {
            mask: publisher(node, cfg, &name(Output::Mask), &qos)?,
            detections: publisher(node, cfg, &name(Output::Detections), &qos)?,
            smoke: publisher(node, cfg, &name(Output::SmokeDetections), &qos)?,
            alert: publisher(node, cfg, &name(Output::Alert), &qos)?,
            overlay: (publisher(node, cfg, &name(Output::Overlay), &qos)?, cfg.topic(&name(Output::Overlay))),
            located: if pose_topics(cfg).is_empty() {
                None
            } else {
                Some(Located {
                    bearings: publisher(node, cfg, &name(Output::Bearings), &qos)?,
                    locations: publisher(node, cfg, &name(Output::FireLocations), &qos)?,
                    fixes: publisher(node, cfg, &name(Output::FireFix), &qos)?,
                })
            },
        });
    }
    Ok((Outputs { inputs, diagnostics }, publisher(node, cfg, "~/label_info", &latched)?))
}

/// One input: its resolved topic, its image subscription and, when used, its camera_info one.
type Input = (String, InputSub, Option<Subscription<CameraInfo>>);

/// The subscriptions of every image and compressed topic (and their camera_info).
fn open_inputs(node: &mut Node, cfg: &NodeConfig) -> Result<Vec<Input>> {
    let in_qos = input_qos(cfg);
    let mut inputs: Vec<Input> = Vec::new();
    let info_qos = QosProfile::subscription_default().history(History::KeepLast { depth: 1 });
    for (name, compressed) in cfg
        .startup
        .image_topics
        .iter()
        .map(|t| (t, false))
        .chain(cfg.startup.compressed_topics.iter().map(|t| (t, true)))
    {
        let resolved = cfg.topic(name);
        let sub = if compressed {
            InputSub::Compressed(subscription::<CompressedImage>(node, &resolved, &in_qos)?)
        } else {
            InputSub::Image(subscription::<Image>(node, &resolved, &in_qos)?)
        };
        let info = if cfg.startup.use_camera_info {
            let info_topic = cfg.remap(&camera_info_topic(&resolved));
            Some(subscription::<CameraInfo>(node, &info_topic, &info_qos)?)
        } else {
            None
        };
        tracing::info!(topic = %resolved, compressed, "input");
        inputs.push((resolved, sub, info));
    }
    Ok(inputs)
}

/// Starts the pipeline's threads: a receiver per input, prepare, inference, output.
fn spawn_pipeline(
    shared: &Arc<Shared>,
    inputs: Vec<Input>,
    pose_inputs: Vec<(String, PoseSub)>,
    model: SmokeModel,
    context: Context,
    outputs: Outputs,
    frames: FrameProcessor,
) -> Result<Vec<JoinHandle<()>>> {
    let topics: Vec<String> = inputs.iter().map(|(t, _, _)| t.clone()).collect();
    let mut threads: Vec<JoinHandle<()>> = Vec::new();
    let s = shared.clone();
    threads.push(std::thread::Builder::new().name("prepare".into()).spawn(move || prepare_loop(s, topics))?);
    for (i, (topic, sub, info)) in inputs.into_iter().enumerate() {
        let s = shared.clone();
        threads.push(
            std::thread::Builder::new().name(format!("rx-{i}")).spawn(move || receive_loop(s, i, topic, sub, info))?,
        );
    }
    if !pose_inputs.is_empty() {
        let s = shared.clone();
        threads.push(std::thread::Builder::new().name("pose".into()).spawn(move || pose_loop(s, pose_inputs))?);
    }
    let s = shared.clone();
    threads.push(std::thread::Builder::new().name("inference".into()).spawn(move || inference_loop(s, model))?);
    let s = shared.clone();
    threads.push(
        std::thread::Builder::new().name("output".into()).spawn(move || output_loop(s, context, outputs, frames))?,
    );
    Ok(threads)
}

/// A configured pipeline: the model loaded, the DDS entities made, the threads running; it
/// publishes only while active.
pub(crate) struct Pipeline {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    label_info: Publisher<LabelInfo>,
}

/// The configured model (or the embedded one), in a session for the live pipeline.
pub(crate) fn open_model(cfg: &NodeConfig) -> Result<SmokeModel> {
    Ok(smoke_seg_core::default_model::open_model(&cfg.startup, smoke_seg_core::default_model::SessionUse::Live)?)
}

impl Pipeline {
    /// Takes the model (its recommended threshold is the one in use while the `threshold`
    /// parameter is unset, and the declared parameter shows it), opens the outputs and inputs
    /// and starts the threads, inactive.
    pub(crate) fn start(
        cfg: &NodeConfig,
        context: &Context,
        node: &mut Node,
        live: &Arc<LiveParams>,
        model: SmokeModel,
        diagnostics: Arc<Publisher<DiagnosticArray>>,
    ) -> Result<Self> {
        let tunables = live.current();
        let model_name = model.info.display_name();
        let model_threshold = model.info.meta.threshold;
        tracing::info!(model = %model_name, threshold = %tunables.threshold_with(model_threshold), "model loaded");
        let (outputs, label_info) = open_outputs(node, cfg, diagnostics)?;
        let inputs = open_inputs(node, cfg)?;
        let pose_inputs = open_pose_inputs(node, cfg)?;
        let topics: Vec<String> = inputs.iter().map(|(t, _, _)| t.clone()).collect();
        let stats = Stats::new(cfg.startup.health(), &topics);
        stats.pose.locked().enabled = !pose_inputs.is_empty();
        let shared = Arc::new(Shared {
            mean: model.info.meta.mean,
            model_threshold,
            std: model.info.meta.std,
            cfg: cfg.clone(),
            stats,
            stop: AtomicBool::new(false),
            active: AtomicBool::new(false),
            raw_slots: (0..inputs.len()).map(|_| Slot::default()).collect(),
            doorbell: Doorbell::default(),
            infer_slot: Slot::default(),
            post_slot: Slot::default(),
            warn: RateLimiter::new(Duration::from_secs(5)),
            live: live.clone(),
            poses: std::sync::Mutex::new(PoseBuffer::default()),
            tf: std::sync::Mutex::new(TfBuffer::new(TF_KEEP_S)),
        });
        announce_threshold(cfg, node, model.info.meta.threshold);
        let frames = FrameProcessor::with_tunables(&tunables, model_threshold, model_name, inputs.len());
        let threads = spawn_pipeline(&shared, inputs, pose_inputs, model, context.clone(), outputs, frames)?;
        Ok(Pipeline { shared, threads, label_info })
    }

    /// Activates (sends the label map on the latched `~/label_info`) or deactivates.
    pub(crate) fn set_active(&self, on: bool) {
        if on {
            let _ = self.label_info.publish(LabelInfo {
                header: Header { stamp: smoke_seg_core::clock::now(), frame_id: String::new() },
                class_map: vec![
                    VisionClass { class_id: 0, class_name: "background".into() },
                    VisionClass { class_id: 255, class_name: "smoke".into() },
                ],
                threshold: self.shared.live.current().threshold_with(self.shared.model_threshold),
            });
        }
        self.shared.active.store(on, Ordering::Relaxed);
    }

    /// Stops and joins the threads; the DDS entities go with `self`.
    pub(crate) fn stop(self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        for t in self.threads {
            let _ = t.join();
        }
        let st = &self.shared.stats;
        tracing::info!(
            received = st.received.load(Ordering::Relaxed),
            processed = st.processed.load(Ordering::Relaxed),
            dropped = st.dropped.load(Ordering::Relaxed),
            "stopped"
        );
    }
}

/// With no `threshold` given, the declared parameter becomes the model's (from -1.0).
fn announce_threshold(cfg: &NodeConfig, node: &Node, model_threshold: f32) {
    if cfg.tunables.threshold.is_none() {
        let v = ros2_client::parameters::ParameterValue::Double(crate::live_params::short_f64(model_threshold));
        if let Err(e) = node.set_parameter("threshold", v) {
            tracing::warn!("cannot show the model's threshold as the parameter: {e}");
        }
    }
}
