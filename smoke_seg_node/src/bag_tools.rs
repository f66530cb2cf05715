//! `smoke_seg play` (a bag onto DDS, at its own pace scaled by a rate, with its time on `/clock`
//! when asked) and
//! `smoke_seg bag from-images` (an image folder into a bag).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use ros2_client::qos::{History, WhenFull};
use ros2_client::{Name, Node, Publisher, QosProfile};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::rosgraph_msgs::Clock;
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_msgs::RosMessage;

use crate::bag::{BagSource, BagWriter};

enum AnyPublisher {
    Image(Publisher<Image>),
    Compressed(Publisher<CompressedImage>),
    Info(Publisher<CameraInfo>),
}

/// A publisher of `M` on the topic `name`.
fn publisher_of<M: RosMessage>(node: &mut Node, name: &Name, qos: &QosProfile) -> Result<Publisher<M>> {
    let topic = node.create_topic(name, crate::dds::type_name::<M>(), qos)?;
    Ok(node.create_publisher(&topic, None)?)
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
        let name = Name::parse("/clock").map_err(|e| anyhow::anyhow!("/clock: {e:?}"))?;
        Ok(ClockOut { publisher: publisher_of::<Clock>(node, &name, &qos)?, period: Duration::from_secs_f64(1.0 / hz) })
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
        let name = Name::parse(topic).map_err(|e| anyhow::anyhow!("topic {topic}: {e:?}"))?;
        let ty = ty.as_str();
        let p = if Image::has_type_name(ty) {
            AnyPublisher::Image(publisher_of::<Image>(node, &name, &qos)?)
        } else if CompressedImage::has_type_name(ty) {
            AnyPublisher::Compressed(publisher_of::<CompressedImage>(node, &name, &qos)?)
        } else if CameraInfo::has_type_name(ty) {
            AnyPublisher::Info(publisher_of::<CameraInfo>(node, &name, &qos)?)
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

pub struct FromImagesOptions {
    pub dir: PathBuf,
    pub out: PathBuf,
    pub topic: Option<String>,
    pub compressed: bool,
    pub fps: Option<f64>,
    pub stamps_from_names: bool,
    pub frame_id: String,
    /// Keep each image's centre of this (width, height) (a compressed one is re-encoded: JPEG at
    /// quality [`CROP_JPEG_QUALITY`], PNG losslessly).
    pub crop: Option<(u32, u32)>,
}

/// The JPEG quality of a cropped compressed frame.
pub const CROP_JPEG_QUALITY: u8 = 95;

/// `WxH` (as `--crop` takes it) to (width, height).
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let parse = |s: &str| s.trim().parse::<u32>().ok().filter(|v| *v > 0);
    match text.split_once(['x', 'X']).and_then(|(w, h)| Some((parse(w)?, parse(h)?))) {
        Some(size) => Ok(size),
        None => bail!("--crop {text:?}: give WIDTHxHEIGHT, e.g. 1920x1080"),
    }
}

/// The centre `crop` of `img`; an image smaller than the crop is an error naming the file.
fn centre_crop(img: image::DynamicImage, crop: (u32, u32), file: &Path) -> Result<image::DynamicImage> {
    let (w, h) = (img.width(), img.height());
    if crop.0 > w || crop.1 > h {
        bail!("{}: {w}x{h} is smaller than --crop {}x{}", file.display(), crop.0, crop.1);
    }
    Ok(img.crop_imm((w - crop.0) / 2, (h - crop.1) / 2, crop.0, crop.1))
}

/// A cropped frame's bytes in its file's format.
fn encode_as(img: &image::DynamicImage, png: bool) -> Result<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    if png {
        img.write_to(&mut out, image::ImageFormat::Png)?;
    } else {
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, CROP_JPEG_QUALITY).encode_image(&img.to_rgb8())?;
    }
    Ok(out.into_inner())
}

/// Seconds since the epoch from a FIgLib-style name `<epoch>_<offset>.jpg`.
pub fn stamp_from_name(path: &Path) -> Option<i64> {
    path.file_stem()?.to_str()?.split(['_', '.']).next()?.parse().ok()
}

/// Turns an image folder into a bag; returns the number of frames written.
pub fn from_images(opts: &FromImagesOptions) -> Result<u64> {
    let files = smoke_seg_infer::files::image_files(&opts.dir).with_context(|| format!("reading {}", opts.dir.display()))?;
    if files.is_empty() {
        bail!("{} holds no .jpg, .jpeg or .png image", opts.dir.display());
    }
    let fps = match (opts.fps, opts.stamps_from_names) {
        (Some(f), false) if f > 0.0 => Some(f),
        (None, true) => None,
        (None, false) => bail!("give --fps F or --stamps-from-names"),
        _ => bail!("--fps must be positive and cannot be combined with --stamps-from-names"),
    };
    let topic = opts.topic.clone().unwrap_or_else(|| {
        if opts.compressed {
            "/camera/image_raw/compressed".into()
        } else {
            "/camera/image_raw".into()
        }
    });
    let start_ns =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
    let mut out = BagWriter::create(&opts.out)?;
    let mut n = 0u64;
    let mut skipped = 0u64;
    for (i, f) in files.iter().enumerate() {
        let stamp_ns = match fps {
            Some(fps) => start_ns + (i as f64 * 1e9 / fps) as i64,
            None => match stamp_from_name(f) {
                Some(s) => s * 1_000_000_000,
                None => {
                    bail!("{} does not start with an epoch timestamp (<epoch>_...); use --fps instead", f.display())
                }
            },
        };
        let header = Header { stamp: Time::from_nanos(stamp_ns), frame_id: opts.frame_id.clone() };
        let bytes = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
        let format = image::guess_format(&bytes).ok();
        let decoded = image::load_from_memory(&bytes);
        let img = match decoded {
            Ok(img) => img,
            Err(e) => {
                eprintln!("from-images: skipping {}: not a readable image ({e})", f.display());
                skipped += 1;
                continue;
            }
        };
        let img = match opts.crop {
            Some(c) => centre_crop(img, c, f)?,
            None => img,
        };
        let t = stamp_ns.max(0) as u64;
        if opts.compressed {
            let png = format == Some(image::ImageFormat::Png);
            let data = if opts.crop.is_some() { encode_as(&img, png)? } else { bytes };
            let fmt = if png { "png" } else { "jpeg" };
            out.write_msg(&topic, t, &CompressedImage { header, format: fmt.into(), data })?;
        } else {
            let rgb = img.into_rgb8();
            let (w, h) = rgb.dimensions();
            let mut data = rgb.into_raw();
            data.chunks_exact_mut(3).for_each(|p| p.swap(0, 2));
            out.write_msg(
                &topic,
                t,
                &Image { header, height: h, width: w, encoding: "bgr8".into(), is_bigendian: 0, step: w * 3, data },
            )?;
        }
        n += 1;
    }
    out.finish()?;
    if skipped > 0 {
        eprintln!("from-images: {skipped} unreadable files skipped");
    }
    Ok(n)
}
