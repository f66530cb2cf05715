//! `smoke_seg play`: a bag onto DDS, at its own pace scaled by a rate, with its time on `/clock`
//! when asked.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use ros2_client::qos::{History, WhenFull};
use ros2_client::{Node, Publisher, QosProfile};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::rosgraph_msgs::Clock;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use smoke_seg_msgs::RosMessage;

use smoke_seg_core::bag::BagSource;

use crate::dds::publisher_resolved;

enum AnyPublisher {
    Image(Publisher<Image>),
    Compressed(Publisher<CompressedImage>),
    Info(Publisher<CameraInfo>),
}

pub struct PlayOptions {
    pub input: PathBuf,
    pub rate: f64,
    pub loop_forever: bool,
    pub topics: Vec<String>,
    /// Wait up to this long for a subscriber on every topic before starting.
    pub wait_for_subscribers: Duration,
    /// Publish the bag's time on `/clock` this often (Hz), as `ros2 bag play --clock` does.
    pub clock_hz: Option<f64>,
}

/// `/clock` while playing: the bag time of the message due next, and ticks between messages.
struct ClockOut {
    publisher: Publisher<Clock>,
    period: Duration,
}

impl ClockOut {
    fn open(node: &mut Node, hz: f64) -> Result<Self> {
        if !hz.is_finite() || hz <= 0.0 || hz > 10_000.0 {
            bail!("--clock must be a rate in Hz above 0 and up to 10000, got {hz}");
        }
        // rclcpp's ClockQoS: keep last 1; reliable, which best-effort readers match too
        let qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .history(History::KeepLast { depth: 1 });
        Ok(ClockOut {
            publisher: publisher_resolved::<Clock>(node, "/clock", &qos)?,
            period: Duration::from_secs_f64(1.0 / hz),
        })
    }

    fn publish(&self, bag_nanos: u64) {
        let clock = Time::from_nanos(i64::try_from(bag_nanos).unwrap_or(i64::MAX));
        let _ = self.publisher.publish(Clock { clock });
    }

    /// Sleeps `wait` (the playback's wait before the message at bag time `due`), publishing the
    /// bag time every period on the way: `due - wait x rate`, rising to `due`.
    fn sleep_ticking(&self, wait: Duration, due: u64, rate: f64) {
        let end = Instant::now() + wait;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            let behind = (left.as_secs_f64() * rate * 1e9) as u64;
            self.publish(due.saturating_sub(behind));
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(self.period));
        }
    }
}

/// How long a secured `play` waits after its readers match before it publishes.
const SECURED_SETTLE: Duration = Duration::from_secs(2);

/// Publishes the bag's image and camera_info messages; returns how many were published.
pub fn play(opts: &PlayOptions, stop: &std::sync::atomic::AtomicBool) -> Result<u64> {
    if opts.rate.is_nan() || opts.rate <= 0.0 {
        bail!("--rate must be positive");
    }
    let mut source = BagSource::open(&opts.input)?;
    let types: std::collections::BTreeMap<String, String> =
        source.scan()?.topics.into_iter().map(|(k, (t, _))| (k, t)).collect();
    let mut ros = crate::dds::start_node(
        "/",
        &format!("smoke_seg_play_{}", std::process::id()),
        ros2_client::NodeOptions::new().enable_rosout(false),
    )?;
    let pubs = publishers(&mut ros.node, &types, &opts.topics)?;
    if pubs.is_empty() {
        bail!("{} has no Image, CompressedImage or CameraInfo topic to play", opts.input.display());
    }
    let clock = opts.clock_hz.map(|hz| ClockOut::open(&mut ros.node, hz)).transpose()?;
    wait_for_readers(&ros.context, &pubs, opts.wait_for_subscribers);
    if ros.secured {
        // Secured endpoints exchange their keys just after they match: a sample written before
        // the keys arrive cannot be encrypted for that reader.
        std::thread::sleep(SECURED_SETTLE);
    }
    let mut published = 0u64;
    loop {
        let start = Instant::now();
        let mut first: Option<u64> = None;
        let r = source.for_each(|m| -> Result<()> {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                bail!("stopped");
            }
            let Some(p) = pubs.get(&m.topic) else { return Ok(()) };
            let t0 = *first.get_or_insert(m.log_time);
            let due = Duration::from_nanos(((m.log_time.saturating_sub(t0)) as f64 / opts.rate) as u64);
            match (due.checked_sub(start.elapsed()), &clock) {
                (Some(wait), Some(c)) => c.sleep_ticking(wait, m.log_time, opts.rate),
                (Some(wait), None) => std::thread::sleep(wait),
                (None, Some(c)) => c.publish(m.log_time),
                (None, None) => {}
            }
            let ok = match p {
                AnyPublisher::Image(p) => smoke_seg_msgs::decode::<Image>(&m.data).map(|msg| p.publish(msg).is_ok()),
                AnyPublisher::Compressed(p) => {
                    smoke_seg_msgs::decode::<CompressedImage>(&m.data).map(|msg| p.publish(msg).is_ok())
                }
                AnyPublisher::Info(p) => {
                    smoke_seg_msgs::decode::<CameraInfo>(&m.data).map(|msg| p.publish(msg).is_ok())
                }
            };
            match ok {
                Ok(true) => published += 1,
                Ok(false) => eprintln!("play: {}: a message could not be sent", m.topic),
                Err(e) => eprintln!("play: {}: skipped a malformed message: {e}", m.topic),
            }
            Ok(())
        })?;
        for d in &source.damage {
            eprintln!("play: WARNING: {d}");
        }
        source.damage.clear();
        if r.is_err() || !opts.loop_forever {
            break;
        }
    }
    // let reliable delivery finish before the participant goes away
    std::thread::sleep(Duration::from_millis(500));
    drop(pubs);
    ros.close();
    Ok(published)
}

/// A publisher of each topic of `types` to play (all, or those of `only`) whose type `play`
/// knows; the others are skipped with a word.
fn publishers(
    node: &mut ros2_client::Node,
    types: &std::collections::BTreeMap<String, String>,
    only: &[String],
) -> Result<std::collections::BTreeMap<String, AnyPublisher>> {
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(200)))
        .history(History::KeepLast { depth: 10 });
    let mut pubs = std::collections::BTreeMap::new();
    for (topic, ty) in types {
        if !only.is_empty() && !only.contains(topic) {
            continue;
        }
        let ty = ty.as_str();
        let p = if Image::has_type_name(ty) {
            AnyPublisher::Image(publisher_resolved::<Image>(node, topic, &qos)?)
        } else if CompressedImage::has_type_name(ty) {
            AnyPublisher::Compressed(publisher_resolved::<CompressedImage>(node, topic, &qos)?)
        } else if CameraInfo::has_type_name(ty) {
            AnyPublisher::Info(publisher_resolved::<CameraInfo>(node, topic, &qos)?)
        } else {
            eprintln!("play: skipping topic {topic} of unsupported type {ty}");
            continue;
        };
        pubs.insert(topic.clone(), p);
    }
    Ok(pubs)
}

/// Waits up to `wait` for every image topic's first reader.
fn wait_for_readers(
    context: &ros2_client::Context,
    pubs: &std::collections::BTreeMap<String, AnyPublisher>,
    wait: Duration,
) {
    let deadline = Instant::now() + wait;
    while Instant::now() < deadline {
        let all = pubs.iter().all(|(topic, p)| match p {
            AnyPublisher::Image(_) | AnyPublisher::Compressed(_) => crate::dds::readers_of(context, topic) > 0,
            AnyPublisher::Info(_) => true,
        });
        if all {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
