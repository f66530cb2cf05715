//! Fuzz targets: every decoder that bytes from the network or from a file go through, each a
//! function of one input that must return, whatever the bytes, without a panic, an abort or
//! memory beyond the limits it sets. `make fuzz` runs each under libFuzzer (cargo-fuzz, `fuzz/`,
//! coverage-guided, nightly); `make test` runs a short deterministic slice of each
//! (`tests/slice.rs`: the [`seeds`] and [`Mutator`]'s variations of them).
//!
//! | target | what the bytes are |
//! |---|---|
//! | `image_cdr` | a `sensor_msgs/Image` (CDR), decoded and its pixels pre-processed |
//! | `compressed_cdr` | a `sensor_msgs/CompressedImage` (CDR), its PNG or JPEG decoded, DCT-scaled or whole |
//! | `camera_info_cdr` | a `sensor_msgs/CameraInfo` (CDR), its camera model and bearings, raw and rectified |
//! | `raw_image` | an image of any width, height, step, encoding and byte order (a small header, then the pixels) |
//! | `compressed_bytes` | PNG or JPEG bytes, the format named or sniffed |
//! | `params_yaml` | the node's `--params-file` |
//! | `bag` | a rosbag2 bag: its `.mcap` file, alone or with a `metadata.yaml`, replayed as `smoke_seg replay` reads it |
//! | `pose_cdr` | a pose message (the first byte picks which: `sensor_msgs/NavSatFix`, `Imu`, `geometry_msgs/QuaternionStamped`, `nav_msgs/Odometry`, `geometry_msgs/PoseStamped`) into the pose buffer and an image's lookup, or a `smoke_seg_msgs/SmokeBearingArray` into the fuse node's fuser |
//! | `service_requests_cdr` | a request to one of the node's services (the first byte picks which: the six `rcl_interfaces` parameter services, `lifecycle_msgs` ChangeState, GetState), CDR as RustDDS decodes it; a `set_parameters` request's values then go through the parameter table's checks |

use std::path::PathBuf;

use smoke_seg_infer::camera::CameraModel;
use smoke_seg_infer::decode::{
    pixels_from_bytes, pixels_from_compressed, pixels_from_image_owned, InputLimits, Pixels,
};
use smoke_seg_infer::encodings::ENCODINGS;
use smoke_seg_infer::preprocess::{preprocess, IMAGENET_MEAN, IMAGENET_STD};
use smoke_seg_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};

mod seeds;
pub use seeds::seeds;

/// The limits every target decodes under: a 1024x1024 frame and 8 MiB, so that a case never
/// needs more than a few tens of MiB whatever its header claims.
pub const LIMITS: InputLimits = InputLimits { max_pixels: 1 << 20, max_bytes: 8 << 20 };

/// A target: its name and its function.
pub type Target = (&'static str, fn(&[u8]));

/// Every target, by the name `make fuzz` and `fuzz/fuzz_targets/` use.
pub const TARGETS: [Target; 9] = [
    ("image_cdr", image_cdr),
    ("compressed_cdr", compressed_cdr),
    ("camera_info_cdr", camera_info_cdr),
    ("raw_image", raw_image),
    ("compressed_bytes", compressed_bytes),
    ("params_yaml", params_yaml),
    ("bag", bag),
    ("service_requests_cdr", service_requests_cdr),
    ("pose_cdr", pose_cdr),
];

/// The pixels decoded, carried through pre-processing and the overlay's copy, as the node does.
fn exercise(px: &Pixels<'_>) {
    let t = preprocess(px, 24, 32, IMAGENET_MEAN, IMAGENET_STD);
    assert!(t.iter().all(|v| v.is_finite()), "pre-processing gave a non-finite value");
    let rgb = px.to_rgb8();
    assert_eq!(rgb.len(), px.frame_size.0 * px.frame_size.1 * 3);
}

pub fn image_cdr(data: &[u8]) {
    if let Ok(img) = smoke_seg_msgs::decode::<Image>(data) {
        if let Ok(px) = pixels_from_image_owned(img, &LIMITS) {
            exercise(&px);
        }
    }
}

pub fn compressed_cdr(data: &[u8]) {
    if let Ok(msg) = smoke_seg_msgs::decode::<CompressedImage>(data) {
        let at_least = (msg.header.stamp.sec & 1 == 1).then_some((16, 16));
        if let Ok(px) = pixels_from_compressed(&msg, &LIMITS, at_least) {
            exercise(&px);
        }
    }
}

pub fn camera_info_cdr(data: &[u8]) {
    if let Ok(info) = smoke_seg_msgs::decode::<CameraInfo>(data) {
        for rectified in [false, true] {
            if let Ok(m) = CameraModel::from_camera_info(&info, 640, 480, rectified) {
                for (u, v) in [(0.0, 0.0), (319.5, 239.5), (639.0, 479.0)] {
                    let _ = m.bearing(u, v);
                }
            }
        }
    }
}

/// `raw_image`'s header: width and height (2 bytes each, little-endian), step padding, the
/// encoding (an index into [`ENCODINGS`], or a name in the bytes that follow), byte order, and
/// a byte of flags (bit 0: the pixels as given rather than repeated to the layout's length;
/// bit 1: sides up to 1100 rather than 260); then the pixels.
pub fn raw_image(data: &[u8]) {
    let Some((head, rest)) = data.split_first_chunk::<8>() else { return };
    // mostly small frames (fast cases); with bit 1 of the last header byte up to 1100 on a side,
    // past the pixel limit
    let side = if head[7] & 2 == 0 { 260 } else { 1100 };
    let width = u32::from(u16::from_le_bytes([head[0], head[1]]) % side);
    let height = u32::from(u16::from_le_bytes([head[2], head[3]]) % side);
    let (encoding, pixels) = match ENCODINGS.get(usize::from(head[5])) {
        Some((e, _)) => ((*e).to_string(), rest),
        None => {
            let n = usize::from(head[5] % 16).min(rest.len());
            (String::from_utf8_lossy(&rest[..n]).into_owned(), &rest[n..])
        }
    };
    let layout = smoke_seg_infer::encodings::Layout::of(&encoding);
    let min_step = layout.map_or(width as usize, |l| l.min_step(width as usize));
    let step = min_step + usize::from(head[4] % 8);
    let mut bytes = pixels.to_vec();
    if head[7] & 1 == 0 {
        let want = layout.map_or(step * height as usize, |l| l.data_len(step, height as usize));
        if want <= LIMITS.max_bytes && !bytes.is_empty() {
            bytes = bytes.iter().copied().cycle().take(want).collect();
        }
    }
    let img = Image {
        width,
        height,
        encoding,
        is_bigendian: head[6] & 1,
        step: u32::try_from(step).unwrap_or(u32::MAX),
        data: bytes,
        ..Default::default()
    };
    if let Ok(px) = pixels_from_image_owned(img, &LIMITS) {
        exercise(&px);
    }
}

/// `compressed_bytes`: the first byte names the format (sniffed, jpeg, png, image_transport's
/// form) and the DCT scale asked for; then the encoded image.
pub fn compressed_bytes(data: &[u8]) {
    let Some((&head, rest)) = data.split_first() else { return };
    let format = ["", "jpeg", "png", "bgr8; jpeg compressed bgr8"][usize::from(head & 3)];
    let at_least = [None, Some((8, 8)), Some((64, 48)), Some((4096, 4096))][usize::from((head >> 2) & 3)];
    if let Ok(px) = pixels_from_bytes(rest, format, &LIMITS, at_least) {
        exercise(&px);
    }
}

/// A scratch file of this process and thread, for the targets that read files.
fn scratch(name: &str) -> PathBuf {
    let thread = format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_alphanumeric(), "");
    std::env::temp_dir().join(format!("smoke_seg_fuzz_{}_{thread}_{name}", std::process::id()))
}

pub fn params_yaml(data: &[u8]) {
    let path = scratch("params.yaml");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let args = ["--ros-args", "--params-file"].map(String::from).into_iter().chain([path.display().to_string()]);
    if let Ok(args) = smoke_seg_core::ros_args::parse(args) {
        let _ = smoke_seg_core::params::NodeConfig::from_args(&args);
    }
    let _ = std::fs::remove_file(&path);
}

/// `bag`: with the first byte odd, a bag folder whose `metadata.yaml` is the text up to the
/// first NUL and whose one file, `fuzz_0.mcap`, the rest; else a bare `.mcap` file. Every
/// message is decoded as replay decodes it.
pub fn bag(data: &[u8]) {
    let Some((&head, rest)) = data.split_first() else { return };
    let dir = scratch("bag");
    let _ = std::fs::remove_dir_all(&dir);
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = if head & 1 == 1 {
        let split = rest.iter().position(|&b| b == 0).unwrap_or(rest.len());
        let (meta, mcap) = (&rest[..split], rest.get(split + 1..).unwrap_or_default());
        let ok = std::fs::write(dir.join("metadata.yaml"), meta).and(std::fs::write(dir.join("fuzz_0.mcap"), mcap));
        ok.map(|()| dir.clone())
    } else {
        std::fs::write(dir.join("fuzz.mcap"), rest).map(|()| dir.join("fuzz.mcap"))
    };
    if let Ok(path) = path {
        read_bag(&path);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn read_bag(path: &std::path::Path) {
    let Ok(mut source) = smoke_seg_core::bag::BagSource::open(path) else { return };
    // 16 MiB records: what the seeds hold many times over, and a case that claims the default
    // 256 MiB would spend its time zeroing the buffer
    source.record_limit = 16 << 20;
    let _ = source.scan();
    let _ = source.for_each(|m| -> Result<(), ()> {
        if smoke_seg_core::replay::is_image_type(&m.type_name) {
            if let Ok((_, px)) = smoke_seg_core::replay::pixels_from_cdr(&m.type_name, &m.data, &LIMITS, (16, 16)) {
                exercise(&px);
            }
        }
        Ok(())
    });
}

/// Decodes CDR (its encapsulation header, then the body) as the service servers do.
fn cdr<T: serde::de::DeserializeOwned>(data: &[u8]) -> Option<T> {
    let (head, body) = data.split_first_chunk::<4>()?;
    let decoded = match head[1] {
        1 => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        _ => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
    };
    decoded.ok().map(|(v, _)| v)
}

pub fn service_requests_cdr(data: &[u8]) {
    use ros2_client::rcl_interfaces as rcl;
    let Some((&which, rest)) = data.split_first() else { return };
    match which % 7 {
        0 => drop(cdr::<rcl::GetParametersRequest>(rest)),
        1 => drop(cdr::<rcl::GetParameterTypesRequest>(rest)),
        2 => {
            let args = smoke_seg_core::ros_args::parse(Vec::<String>::new());
            let cfg = args.ok().and_then(|a| smoke_seg_core::params::NodeConfig::from_args(&a).ok());
            if let (Some(req), Some(cfg)) = (cdr::<rcl::SetParametersRequest>(rest), cfg) {
                let live = smoke_seg_node::live_params::LiveParams::new(cfg.tunables);
                live.mark_started();
                for p in req.parameter {
                    let _ = live.apply(&p.name, &ros2_client::parameters::ParameterValue::from(p.value));
                }
            }
        }
        3 => drop(cdr::<rcl::ListParametersRequest>(rest)),
        4 => drop(cdr::<rcl::DescribeParametersRequest>(rest)),
        5 => drop(smoke_seg_msgs::decode::<smoke_seg_msgs::lifecycle_msgs::ChangeStateRequest>(rest)),
        _ => drop(smoke_seg_msgs::decode::<smoke_seg_msgs::lifecycle_msgs::EmptyRequest>(rest)),
    }
}

/// Deterministic variations of seed inputs (xorshift64*): bit flips, bytes and 32-bit words set
/// to boundary values, cuts, insertions, repeats and splices of another seed. The slice `make
/// test` runs is the same on every machine.
pub struct Mutator {
    state: u64,
}

impl Mutator {
    pub fn new(seed: u64) -> Self {
        Mutator { state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1 }
    }

    fn next(&mut self) -> u64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        self.state.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }

    /// A variation of `input` (`other`: a second seed, for splices): one to eight edits.
    pub fn mutate(&mut self, input: &[u8], other: &[u8]) -> Vec<u8> {
        let mut v = input.to_vec();
        for _ in 0..1 + self.below(8) {
            self.edit(&mut v, other);
        }
        v
    }

    fn edit(&mut self, v: &mut Vec<u8>, other: &[u8]) {
        const BYTES: [u8; 6] = [0, 1, 0x7f, 0x80, 0xfe, 0xff];
        const WORDS: [u32; 7] = [0, 1, 2, 0x7fff_ffff, 0x8000_0000, 0xffff_fffe, 0xffff_ffff];
        let at = self.below(v.len());
        match self.below(8) {
            0 if !v.is_empty() => v[at] ^= 1 << self.below(8),
            1 if !v.is_empty() => v[at] = BYTES[self.below(BYTES.len())],
            2 if v.len() >= 4 => {
                let at = self.below(v.len() - 3);
                v[at..at + 4].copy_from_slice(&WORDS[self.below(WORDS.len())].to_le_bytes());
            }
            3 => v.truncate(at),
            4 => {
                let n = 1 + self.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| self.next() as u8).collect();
                v.splice(at..at, bytes);
            }
            5 if !v.is_empty() => {
                let len = 1 + self.below((v.len() - at).min(64));
                let chunk = v[at..at + len].to_vec();
                v.splice(at..at, chunk);
            }
            6 if !other.is_empty() => {
                let from = self.below(other.len());
                v.truncate(at);
                v.extend_from_slice(&other[from..]);
            }
            _ if !v.is_empty() => {
                let end = (at + 1 + self.below(32)).min(v.len());
                v.drain(at..end);
            }
            _ => v.push(self.next() as u8),
        }
    }
}

/// The pose kinds `pose_cdr`'s first byte picks (then, past them, a bearings message).
pub const POSE_KINDS: [smoke_seg_core::locate::PoseKind; 5] = {
    use smoke_seg_core::locate::PoseKind::*;
    [NavSatFix, Imu, QuaternionStamped, Odometry, PoseStamped]
};

pub fn pose_cdr(data: &[u8]) {
    let Some((&which, rest)) = data.split_first() else { return };
    let datum = smoke_seg_geo::Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 100.0 };
    match POSE_KINDS.get(usize::from(which % 6)) {
        Some(kind) => {
            let mut poses = smoke_seg_core::locate::PoseBuffer::default();
            if poses.push_cdr(*kind, rest, datum).is_ok() {
                for t in [0, 1, i64::MAX, i64::MIN] {
                    let _ = poses.at(t, 0.1);
                }
            }
        }
        None => {
            if let Ok(m) = smoke_seg_msgs::decode::<smoke_seg_msgs::smoke_seg_msgs::SmokeBearingArray>(rest) {
                let cfg = smoke_seg_core::fuse::FuseConfig::default();
                let mut f = smoke_seg_core::fuse::Fuser::default();
                f.add(0, &m, &cfg);
                f.add(1, &m, &cfg);
                let fires = f.fires(&cfg);
                assert!(fires.locations.iter().all(|l| l.latitude.is_finite()), "a fire at a non-finite place");
            }
        }
    }
}
