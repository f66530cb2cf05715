//! `smoke_seg bag from-images`: an image folder into a rosbag2 bag (raw bgr8 or compressed,
//! stamped at a rate or from FIgLib's `<epoch>_<offset>` names, optionally centre-cropped).

use std::path::{Path, PathBuf};

use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::sensor_msgs::{CompressedImage, Image};
use smoke_seg_msgs::std_msgs::Header;

use crate::bag::{BagError, BagWriter};

/// Why a folder could not become a bag.
#[derive(Debug, thiserror::Error)]
pub enum FromImagesError {
    /// The flags do not go together.
    #[error("{0}")]
    Usage(String),
    /// An image (or the folder) could not be used.
    #[error("{path}: {message}")]
    Image { path: PathBuf, message: String },
    #[error(transparent)]
    Bag(#[from] BagError),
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
pub fn parse_size(text: &str) -> Result<(u32, u32), FromImagesError> {
    let parse = |s: &str| s.trim().parse::<u32>().ok().filter(|v| *v > 0);
    text.split_once(['x', 'X'])
        .and_then(|(w, h)| Some((parse(w)?, parse(h)?)))
        .ok_or_else(|| FromImagesError::Usage(format!("--crop {text:?}: give WIDTHxHEIGHT, e.g. 1920x1080")))
}

/// The centre `crop` of `img`; an image smaller than the crop is an error naming the file.
fn centre_crop(
    img: image::DynamicImage,
    crop: (u32, u32),
    file: &Path,
) -> Result<image::DynamicImage, FromImagesError> {
    let (w, h) = (img.width(), img.height());
    if crop.0 > w || crop.1 > h {
        return Err(FromImagesError::Image {
            path: file.into(),
            message: format!("{w}x{h} is smaller than --crop {}x{}", crop.0, crop.1),
        });
    }
    Ok(img.crop_imm((w - crop.0) / 2, (h - crop.1) / 2, crop.0, crop.1))
}

/// A cropped frame's bytes in its file's format.
fn encode_as(img: &image::DynamicImage, png: bool) -> Result<Vec<u8>, image::ImageError> {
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

/// The frames' rate (`--fps`), or `None` to stamp them from their names.
fn frame_rate(opts: &FromImagesOptions) -> Result<Option<f64>, FromImagesError> {
    let usage = |m: &str| Err(FromImagesError::Usage(m.into()));
    match (opts.fps, opts.stamps_from_names) {
        (Some(f), false) if f > 0.0 => Ok(Some(f)),
        (None, true) => Ok(None),
        (None, false) => usage("give --fps F or --stamps-from-names"),
        _ => usage("--fps must be positive and cannot be combined with --stamps-from-names"),
    }
}

/// Turns an image folder into a bag; returns the number of frames written.
pub fn from_images(opts: &FromImagesOptions) -> Result<u64, FromImagesError> {
    let read = |path: &Path, e: std::io::Error| FromImagesError::Image { path: path.into(), message: e.to_string() };
    let files = smoke_seg_infer::files::image_files(&opts.dir).map_err(|e| read(&opts.dir, e))?;
    if files.is_empty() {
        return Err(FromImagesError::Image {
            path: opts.dir.clone(),
            message: "holds no .jpg, .jpeg or .png image".into(),
        });
    }
    let fps = frame_rate(opts)?;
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
                    let message = "does not start with an epoch timestamp (<epoch>_...); use --fps instead".into();
                    return Err(FromImagesError::Image { path: f.clone(), message });
                }
            },
        };
        let header = Header { stamp: Time::from_nanos(stamp_ns), frame_id: opts.frame_id.clone() };
        let bytes = std::fs::read(f).map_err(|e| read(f, e))?;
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
            let data = match opts.crop {
                Some(_) => encode_as(&img, png)
                    .map_err(|e| FromImagesError::Image { path: f.clone(), message: e.to_string() })?,
                None => bytes,
            };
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
