//! Camera messages to pixels: a `sensor_msgs/Image`'s layout is checked, then its pixels are
//! viewed in place (8-bit interleaved encodings) or converted once to rgb8 (YUV, Bayer, 16-bit:
//! [`crate::encodings`]); a `sensor_msgs/CompressedImage` (JPEG, PNG) is decoded.
//! A JPEG at least twice the model input on both axes decodes with libjpeg-turbo, scaled down
//! in the DCT domain by 1/2, 1/4 or 1/8 as far as the model input allows, so that a frame much
//! larger than the model input is never decoded whole: a 3840x2160 frame for the default
//! 1024x576 input decodes at 1/2, 1920x1080; a 1920x1080 frame for a 960x540 input at 1/2.
//! The other eighths (5/8, 3/4, ...) are not used: measured here (`decode_bench`, 1920x1080),
//! they cost as much as the whole frame or more (7.6 ms at 5/8 against 6.9 ms whole), where
//! 1/2 saves (5.0 ms). Whole frames decode with the `image` crate, as every figure of the
//! shipped models was measured with (libjpeg-turbo's whole-frame decode is no faster here,
//! 6.9 against 7.5 ms, and differs in the last bit of some pixels).
//! Every way a message can be bad has its own [`BadInput`] kind, which the node counts. Both
//! refuse a message over the [`InputLimits`] before any allocation of its size: a compressed
//! image's size comes from its header, read first.

use smoke_seg_msgs::sensor_msgs::{CompressedImage, Image};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_msgs::RosMessage;

pub use crate::encodings::PixelFormat;
use crate::encodings::{convert, encoding_names, Layout, Raw};

/// A camera frame as it arrives, raw or compressed: the one place where the decoder is picked
/// by the message's kind (the node's subscriptions, replay's bag records, the fuzz targets).
#[derive(Clone, Debug)]
pub enum CameraMessage {
    Image(Image),
    Compressed(CompressedImage),
}

impl CameraMessage {
    /// A stored frame (CDR bytes) of type `type_name`: an `Image`, else a `CompressedImage`.
    pub fn from_cdr(type_name: &str, data: &[u8]) -> Result<Self, BadInput> {
        let cdr = |e: smoke_seg_msgs::CdrError| BadInput::Cdr(e.to_string());
        Ok(if Image::has_type_name(type_name) {
            CameraMessage::Image(smoke_seg_msgs::decode(data).map_err(cdr)?)
        } else {
            CameraMessage::Compressed(smoke_seg_msgs::decode(data).map_err(cdr)?)
        })
    }

    /// The frame's header and pixels; a JPEG decodes at the smallest DCT scale that covers
    /// `at_least` (width, height: the model input).
    pub fn into_pixels(
        self,
        limits: &InputLimits,
        at_least: (usize, usize),
    ) -> Result<(Header, Pixels<'static>), BadInput> {
        match self {
            CameraMessage::Image(m) => {
                let header = m.header.clone();
                Ok((header, pixels_from_image_owned(m, limits)?))
            }
            CameraMessage::Compressed(m) => Ok((m.header.clone(), pixels_from_compressed(&m, limits, Some(at_least))?)),
        }
    }
}

/// The largest input accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InputLimits {
    /// Width x height.
    pub max_pixels: u64,
    /// Bytes of a message's pixel data (raw or compressed).
    pub max_bytes: usize,
}

/// The node's `max_input_pixels` and `max_message_bytes` parameters take their defaults from here.
impl Default for InputLimits {
    /// A 4096x3072 camera, and 64 MiB (its rgba8 frame with room to spare).
    fn default() -> Self {
        InputLimits { max_pixels: 4096 * 3072, max_bytes: 64 << 20 }
    }
}

impl InputLimits {
    fn check(&self, width: u32, height: u32, bytes: usize) -> Result<(), BadInput> {
        let pixels = width as u64 * height as u64;
        if pixels > self.max_pixels || bytes > self.max_bytes {
            return Err(BadInput::TooLarge {
                width,
                height,
                bytes,
                max_pixels: self.max_pixels,
                max_bytes: self.max_bytes,
            });
        }
        Ok(())
    }
}

/// Why an input message was dropped. `kind()` is the counter name in diagnostics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BadInput {
    #[error("zero-size image ({width}x{height})")]
    ZeroSize { width: u32, height: u32 },
    #[error("image layout disagrees: {width}x{height} {encoding} needs step >= {min_step} and {expected} data bytes, got step {step} and {actual} bytes")]
    Layout { width: u32, height: u32, encoding: String, step: u32, min_step: usize, expected: usize, actual: usize },
    #[error("unsupported encoding {0:?} (supported: {list})", list = encoding_names())]
    Encoding(String),
    #[error("unsupported compressed format {0:?} (supported: jpeg, png)")]
    CompressedFormat(String),
    #[error("corrupt compressed image ({format}): {message}")]
    Corrupt { format: String, message: String },
    #[error("malformed CDR: {0}")]
    Cdr(String),
    #[error("image too large: {width}x{height}, {bytes} bytes (limits: {max_pixels} pixels, {max_bytes} bytes; parameters max_input_pixels, max_message_bytes)")]
    TooLarge { width: u32, height: u32, bytes: usize, max_pixels: u64, max_bytes: usize },
}

impl BadInput {
    /// Short, stable name for counting by kind.
    pub fn kind(&self) -> &'static str {
        match self {
            BadInput::ZeroSize { .. } => "zero_size",
            BadInput::Layout { .. } => "bad_layout",
            BadInput::Encoding(_) => "unknown_encoding",
            BadInput::CompressedFormat(_) => "unknown_compressed_format",
            BadInput::Corrupt { .. } => "corrupt_compressed",
            BadInput::Cdr(_) => "malformed_cdr",
            BadInput::TooLarge { .. } => "too_large",
        }
    }

    pub const KINDS: [&'static str; 7] = [
        "zero_size",
        "bad_layout",
        "unknown_encoding",
        "unknown_compressed_format",
        "corrupt_compressed",
        "malformed_cdr",
        "too_large",
    ];
}

/// 8-bit pixels with a row stride, borrowed or owned.
#[derive(Clone, Debug)]
pub struct Pixels<'a> {
    pub width: usize,
    pub height: usize,
    pub stride: usize,
    pub format: PixelFormat,
    pub data: std::borrow::Cow<'a, [u8]>,
    /// The camera frame's own (width, height): the masks and boxes published are of this size.
    /// It is (`width`, `height`) unless a JPEG was decoded at a reduced DCT scale.
    pub frame_size: (usize, usize),
}

impl Pixels<'_> {
    /// The (r, g, b) of pixel (x, y); callers keep x < width, y < height.
    #[inline]
    pub fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = y * self.stride + x * self.format.bytes_per_pixel();
        let [r, g, b] = self.format.rgb_offsets();
        [self.data[i + r], self.data[i + g], self.data[i + b]]
    }

    /// A packed RGB8 copy at the frame's size (for overlays); pixels decoded at a reduced
    /// scale are enlarged to it by their nearest pixel.
    pub fn to_rgb8(&self) -> Vec<u8> {
        let (fw, fh) = self.frame_size;
        let xs: Vec<usize> = (0..fw).map(|x| (x * self.width / fw.max(1)).min(self.width - 1)).collect();
        let mut out = Vec::with_capacity(fw * fh * 3);
        for y in 0..fh {
            let sy = (y * self.height / fh.max(1)).min(self.height - 1);
            for &sx in &xs {
                out.extend_from_slice(&self.rgb(sx, sy));
            }
        }
        out
    }

    /// Packed RGB8 pixels (`width * 3` bytes a row, no padding) of a frame of their own size.
    pub fn rgb8(width: usize, height: usize, data: Vec<u8>) -> Pixels<'static> {
        Pixels {
            width,
            height,
            stride: width * 3,
            format: PixelFormat::Rgb8,
            data: std::borrow::Cow::Owned(data),
            frame_size: (width, height),
        }
    }
}

/// Checks an Image's size and layout, then views its pixels without copying (8-bit interleaved
/// encodings) or converts them once to packed 8-bit pixels (the others).
pub fn pixels_from_image<'a>(msg: &'a Image, limits: &InputLimits) -> Result<Pixels<'a>, BadInput> {
    let layout = checked_layout(msg, limits)?;
    let (width, height) = (msg.width as usize, msg.height as usize);
    let data = match layout {
        Layout::View(_) => std::borrow::Cow::Borrowed(msg.data.as_slice()),
        _ => std::borrow::Cow::Owned(convert(&raw_of(msg), layout)),
    };
    Ok(Pixels {
        width,
        height,
        stride: stride_of(msg, layout),
        format: layout.pixel_format(),
        data,
        frame_size: (width, height),
    })
}

/// [`pixels_from_image`] taking the message: an 8-bit interleaved image keeps its buffer.
pub fn pixels_from_image_owned(msg: Image, limits: &InputLimits) -> Result<Pixels<'static>, BadInput> {
    let layout = checked_layout(&msg, limits)?;
    let (width, height) = (msg.width as usize, msg.height as usize);
    let stride = stride_of(&msg, layout);
    let data = match layout {
        Layout::View(_) => msg.data,
        _ => convert(&raw_of(&msg), layout),
    };
    let data = std::borrow::Cow::Owned(data);
    Ok(Pixels { width, height, stride, format: layout.pixel_format(), data, frame_size: (width, height) })
}

/// The message's layout once its size, encoding, step and data length agree.
fn checked_layout(msg: &Image, limits: &InputLimits) -> Result<Layout, BadInput> {
    if msg.width == 0 || msg.height == 0 {
        return Err(BadInput::ZeroSize { width: msg.width, height: msg.height });
    }
    limits.check(msg.width, msg.height, msg.data.len())?;
    let layout = Layout::of(&msg.encoding).ok_or_else(|| BadInput::Encoding(msg.encoding.clone()))?;
    let (width, height, step) = (msg.width as usize, msg.height as usize, msg.step as usize);
    let min_step = layout.min_step(width);
    let expected = layout.data_len(step, height);
    if step < min_step || msg.data.len() != expected {
        return Err(BadInput::Layout {
            width: msg.width,
            height: msg.height,
            encoding: msg.encoding.clone(),
            step: msg.step,
            min_step,
            expected: expected.max(layout.data_len(min_step, height)),
            actual: msg.data.len(),
        });
    }
    Ok(layout)
}

/// The row stride of the pixels read: the message's own for a view, packed after a conversion.
fn stride_of(msg: &Image, layout: Layout) -> usize {
    match layout {
        Layout::View(_) => msg.step as usize,
        _ => msg.width as usize * layout.pixel_format().bytes_per_pixel(),
    }
}

fn raw_of(msg: &Image) -> Raw<'_> {
    Raw {
        width: msg.width as usize,
        height: msg.height as usize,
        step: msg.step as usize,
        big_endian: msg.is_bigendian != 0,
        data: &msg.data,
    }
}

/// Decodes a CompressedImage. `format` may be `jpeg`, `png`, or the image_transport form
/// `bgr8; jpeg compressed bgr8`; the bytes' signature decides when the format is ambiguous.
/// `at_least` (width, height), the model input, lets a JPEG decode at the smallest DCT scale
/// that still covers it (`None`: the whole frame); PNGs always decode whole.
pub fn pixels_from_compressed(
    msg: &CompressedImage,
    limits: &InputLimits,
    at_least: Option<(usize, usize)>,
) -> Result<Pixels<'static>, BadInput> {
    pixels_from_bytes(&msg.data, &msg.format, limits, at_least)
}

/// [`pixels_from_compressed`] of encoded bytes and their format name (empty: sniffed), for
/// image files (evaluation and calibration decode as the node does).
pub fn pixels_from_bytes(
    data: &[u8],
    format: &str,
    limits: &InputLimits,
    at_least: Option<(usize, usize)>,
) -> Result<Pixels<'static>, BadInput> {
    let f = format.to_ascii_lowercase();
    let image_format = if f.contains("jpeg") || f.contains("jpg") {
        image::ImageFormat::Jpeg
    } else if f.contains("png") {
        image::ImageFormat::Png
    } else if f.trim().is_empty() {
        image::guess_format(data).map_err(|_| BadInput::CompressedFormat(format.to_string()))?
    } else {
        return Err(BadInput::CompressedFormat(format.to_string()));
    };
    let corrupt = |message: String| BadInput::Corrupt { format: format.to_string(), message };
    limits.check(0, 0, data.len())?;
    let reader = || image::ImageReader::with_format(std::io::Cursor::new(data), image_format);
    let (w, h) = reader().into_dimensions().map_err(|e| corrupt(e.to_string()))?;
    limits.check(w, h, data.len())?;
    let factor = jpeg_scale((w as usize, h as usize), at_least);
    if image_format == image::ImageFormat::Jpeg && factor != turbojpeg::ScalingFactor::ONE {
        return decode_jpeg_scaled(data, (w as usize, h as usize), factor).map_err(|e| corrupt(e.to_string()));
    }
    let decoded = reader().decode().map_err(|e| corrupt(e.to_string()))?;
    let rgb = decoded.into_rgb8();
    let (width, height) = (rgb.width() as usize, rgb.height() as usize);
    if width == 0 || height == 0 {
        return Err(BadInput::ZeroSize { width: width as u32, height: height as u32 });
    }
    Ok(Pixels::rgb8(width, height, rgb.into_raw()))
}

/// A `frame` (width, height) JPEG, its size read and checked by the caller, decoded by
/// libjpeg-turbo at a reduced DCT scale. libjpeg-turbo's warnings (a truncated or damaged
/// stream) count as errors: the frame is dropped rather than run half-grey.
fn decode_jpeg_scaled(
    data: &[u8],
    frame: (usize, usize),
    factor: turbojpeg::ScalingFactor,
) -> Result<Pixels<'static>, turbojpeg::Error> {
    let mut d = turbojpeg::Decompressor::new()?;
    d.set_scaling_factor(factor)?;
    let (width, height) = (factor.scale(frame.0), factor.scale(frame.1));
    let mut out = turbojpeg::Image {
        pixels: vec![0u8; width * height * 3],
        width,
        pitch: width * 3,
        height,
        format: turbojpeg::PixelFormat::RGB,
    };
    // (`decompress` checks the stream's own header against this output size.)
    d.decompress(data, out.as_deref_mut())?;
    let mut px = Pixels::rgb8(width, height, out.pixels);
    px.frame_size = frame;
    Ok(px)
}

/// The scaling factors decoding may use: those libjpeg-turbo computes with its fast reduced
/// transforms (see the module notes).
const JPEG_SCALES: [turbojpeg::ScalingFactor; 4] = [
    turbojpeg::ScalingFactor::ONE_EIGHTH,
    turbojpeg::ScalingFactor::ONE_QUARTER,
    turbojpeg::ScalingFactor::ONE_HALF,
    turbojpeg::ScalingFactor::ONE,
];

/// The smallest of [`JPEG_SCALES`] that keeps a `(width, height)` frame at least `at_least` on
/// both axes (1 when the frame is already smaller, or without a target).
pub fn jpeg_scale((width, height): (usize, usize), at_least: Option<(usize, usize)>) -> turbojpeg::ScalingFactor {
    let Some((min_w, min_h)) = at_least else { return turbojpeg::ScalingFactor::ONE };
    JPEG_SCALES
        .into_iter()
        .find(|f| f.scale(width) >= min_w && f.scale(height) >= min_h)
        .unwrap_or(turbojpeg::ScalingFactor::ONE)
}

#[cfg(test)]
mod tests {
    use smoke_seg_msgs::sensor_msgs::{CompressedImage, Image};

    use super::*;

    fn image(w: u32, h: u32, encoding: &str, step: u32, len: usize) -> Image {
        Image { width: w, height: h, encoding: encoding.into(), step, data: vec![7; len], ..Default::default() }
    }

    #[test]
    fn each_bad_image_has_its_kind() {
        assert!(pixels_from_image(&image(4, 2, "bgr8", 12, 24), &InputLimits::default()).is_ok());
        assert!(
            pixels_from_image(&image(4, 2, "bgr8", 16, 32), &InputLimits::default()).is_ok(),
            "padded rows are fine"
        );
        let kind = |img: Image| pixels_from_image(&img, &InputLimits::default()).err().map(|e| e.kind());
        assert_eq!(kind(image(0, 2, "bgr8", 0, 0)), Some("zero_size"));
        assert_eq!(kind(image(4, 2, "bgr8", 12, 23)), Some("bad_layout"));
        assert_eq!(kind(image(4, 2, "bgr8", 8, 16)), Some("bad_layout"), "step shorter than a row");
        assert_eq!(kind(image(4, 2, "yuv411", 8, 16)), Some("unknown_encoding"));
        // the layouts of the converted encodings: 4:2:2 two bytes a pixel, nv21 1.5 rows a row,
        // nv24 three, 16-bit samples two bytes each
        assert!(pixels_from_image(&image(4, 2, "yuv422", 8, 16), &InputLimits::default()).is_ok());
        assert_eq!(kind(image(4, 2, "yuyv", 6, 12)), Some("bad_layout"));
        assert!(pixels_from_image(&image(4, 2, "nv21", 4, 12), &InputLimits::default()).is_ok());
        assert_eq!(kind(image(4, 2, "nv21", 4, 8)), Some("bad_layout"), "the chroma plane is missing");
        assert!(pixels_from_image(&image(4, 2, "nv24", 4, 24), &InputLimits::default()).is_ok());
        assert_eq!(kind(image(4, 2, "rgb16", 12, 24)), Some("bad_layout"));
        let bayer = image(4, 2, "bayer_gbrg16", 8, 16);
        let px = pixels_from_image(&bayer, &InputLimits::default()).expect("bayer16");
        assert_eq!((px.format, px.stride, px.data.len()), (PixelFormat::Rgb8, 12, 24), "converted to packed rgb8");
        assert_eq!(kind(image(3, 1 << 30, "nv24", u32::MAX, 5)), Some("too_large"));
        let huge = InputLimits { max_pixels: u64::MAX, max_bytes: usize::MAX };
        let e = pixels_from_image(&image(1, 1 << 31, "nv24", u32::MAX, 5), &huge).err().map(|e| e.kind());
        assert_eq!(e, Some("bad_layout"), "a step and height whose data size overflows");
        let msg = pixels_from_image(&image(4, 2, "rgb8", 12, 5), &InputLimits::default())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(msg.contains("24 data bytes") && msg.contains("got step 12 and 5 bytes"), "{msg}");
    }

    #[test]
    fn compressed_png_and_jpeg_decode_and_corrupt_data_is_an_error() {
        const L: InputLimits = InputLimits { max_pixels: 1 << 20, max_bytes: 1 << 20 };
        let mut png = Vec::new();
        let img = image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 50, y as u8 * 80, 9]));
        image::DynamicImage::ImageRgb8(img.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("png");
        let px = pixels_from_compressed(
            &CompressedImage { format: "png".into(), data: png.clone(), ..Default::default() },
            &L,
            None,
        )
        .expect("png");
        assert_eq!((px.width, px.height), (5, 3));
        assert_eq!(px.rgb(4, 2), [200, 160, 9]);
        let px = pixels_from_compressed(
            &CompressedImage { format: String::new(), data: png, ..Default::default() },
            &L,
            None,
        )
        .expect("sniffed");
        assert_eq!(px.width, 5);

        let mut jpeg = Vec::new();
        image::DynamicImage::ImageRgb8(img)
            .write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
            .expect("jpeg");
        let ok =
            CompressedImage { format: "bgr8; jpeg compressed bgr8".into(), data: jpeg.clone(), ..Default::default() };
        assert!(pixels_from_compressed(&ok, &L, None).is_ok());
        let mut broken = ok.clone();
        broken.data.truncate(jpeg.len() / 3);
        assert_eq!(pixels_from_compressed(&broken, &L, None).err().map(|e| e.kind()), Some("corrupt_compressed"));
        let tiff = CompressedImage { format: "tiff".into(), data: jpeg, ..Default::default() };
        assert_eq!(pixels_from_compressed(&tiff, &L, None).err().map(|e| e.kind()), Some("unknown_compressed_format"));
    }

    /// A PNG that declares `w`x`h`: its header and the first rows (up to 64 KiB) of zeros, compressed
    /// (a few hundred bytes), as a decompression bomb starts.
    fn png_header(w: u32, h: u32) -> Vec<u8> {
        use std::io::Write as _;
        let out = Sink::default();
        let mut enc = png::Encoder::new(out.clone(), w, h);
        enc.set_color(png::ColorType::Rgb);
        let mut writer = enc.write_header().expect("header");
        let mut stream = writer.stream_writer_with_size(1 << 12).expect("stream");
        let row = w as usize * 3;
        let n = row * ((1usize << 16) / row).clamp(1, h as usize / 2);
        stream.write_all(&vec![0u8; n]).expect("rows");
        stream.flush().expect("flush");
        // never finished: the rest of the image never comes
        std::mem::forget(stream);
        std::mem::forget(writer);
        let bytes = out.0.borrow().clone();
        bytes
    }

    #[derive(Clone, Default)]
    struct Sink(std::rc::Rc<std::cell::RefCell<Vec<u8>>>);

    impl std::io::Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.borrow_mut().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// A 16x16 JPEG whose frame header (SOF0) is patched to declare `w`x`h`: a small file of a
    /// huge image.
    fn jpeg_header(w: u16, h: u16) -> Vec<u8> {
        let mut j = Vec::new();
        image::DynamicImage::ImageRgb8(image::RgbImage::new(16, 16))
            .write_to(&mut std::io::Cursor::new(&mut j), image::ImageFormat::Jpeg)
            .expect("jpeg");
        let sof = j.windows(2).position(|m| m == [0xFF, 0xC0]).expect("SOF0");
        j[sof + 5..sof + 7].copy_from_slice(&h.to_be_bytes());
        j[sof + 7..sof + 9].copy_from_slice(&w.to_be_bytes());
        j
    }

    #[test]
    fn image_bombs_are_refused_from_their_header_before_any_decoding() {
        let limits = InputLimits::default();
        let bomb = |format: &str, data: Vec<u8>| {
            pixels_from_compressed(
                &CompressedImage { format: format.into(), data, ..Default::default() },
                &limits,
                None,
            )
        };
        // a PNG declaring 12000x12000 (432 MB of RGB) in a few hundred bytes, a JPEG declaring 60000x60000
        let e = bomb("png", png_header(12000, 12000)).expect_err("png bomb");
        assert_eq!(e.kind(), "too_large", "{e}");
        assert!(e.to_string().contains("12000x12000"), "{e}");
        assert_eq!(bomb("jpeg", jpeg_header(60000, 60000)).err().map(|e| e.kind()), Some("too_large"));
        // under the limits the same headers are only truncated files
        assert_eq!(bomb("png", png_header(64, 64)).err().map(|e| e.kind()), Some("corrupt_compressed"));
        // a raw Image over the pixel limit, and a message over the byte limit
        let raw = image(5000, 4000, "mono8", 5000, 5000 * 4000);
        assert_eq!(pixels_from_image(&raw, &limits).err().map(|e| e.kind()), Some("too_large"));
        let small = InputLimits { max_pixels: 1 << 30, max_bytes: 1000 };
        assert_eq!(bomb_with(&small, vec![0u8; 1001]), Some("too_large"));
    }

    fn bomb_with(limits: &InputLimits, data: Vec<u8>) -> Option<&'static str> {
        pixels_from_compressed(&CompressedImage { format: "jpeg".into(), data, ..Default::default() }, limits, None)
            .err()
            .map(|e| e.kind())
    }

    #[test]
    fn jpeg_scale_is_the_smallest_power_of_two_that_still_covers_the_model_input() {
        let f = |frame, at| {
            let s = jpeg_scale(frame, at);
            (s.num() * 8 / s.denom(), s.scale(frame.0), s.scale(frame.1))
        };
        assert_eq!(f((3840, 2160), Some((1024, 576))), (4, 1920, 1080), "a 4K camera, the default input");
        assert_eq!(f((1920, 1080), Some((1024, 576))), (8, 1920, 1080), "5/8 would do, but is slower");
        assert_eq!(f((1920, 1080), Some((960, 540))), (4, 960, 540));
        assert_eq!(f((1920, 1080), Some((480, 270))), (2, 480, 270));
        assert_eq!(f((1920, 1080), Some((200, 100))), (1, 240, 135));
        assert_eq!(f((1920, 1080), Some((1920, 1080))), (8, 1920, 1080));
        assert_eq!(f((640, 480), Some((1024, 576))), (8, 640, 480), "never above 1");
        assert_eq!(f((1920, 1080), None), (8, 1920, 1080));
    }

    fn jpeg_of(img: image::DynamicImage) -> Vec<u8> {
        let mut j = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut j), image::ImageFormat::Jpeg).expect("jpeg");
        j
    }

    #[test]
    fn a_scaled_jpeg_decode_keeps_the_frame_size_and_the_picture() {
        let img =
            image::RgbImage::from_fn(320, 192, |x, y| image::Rgb([(x * 255 / 319) as u8, (y * 255 / 191) as u8, 128]));
        let msg = CompressedImage { format: "jpeg".into(), data: jpeg_of(img.clone().into()), ..Default::default() };
        let whole = pixels_from_compressed(&msg, &InputLimits::default(), None).expect("whole");
        assert_eq!((whole.width, whole.height, whole.frame_size), (320, 192, (320, 192)));
        let scaled = pixels_from_compressed(&msg, &InputLimits::default(), Some((100, 60))).expect("scaled");
        assert_eq!((scaled.width, scaled.height, scaled.frame_size), (160, 96, (320, 192)), "1/2");
        // Each scaled pixel is the frame's colour at the same place (smooth ramps: a few levels).
        let mut worst = 0i32;
        for (x, y) in [(0, 0), (80, 48), (159, 95), (30, 70)] {
            let (fx, fy) = (2 * x, 2 * y);
            let (a, b) = (scaled.rgb(x, y), whole.rgb(fx.min(319), fy.min(191)));
            worst = worst.max((0..3).map(|c| (a[c] as i32 - b[c] as i32).abs()).max().unwrap_or(0));
        }
        assert!(worst <= 8, "scaled decode differs by {worst} levels");
        assert_eq!(scaled.to_rgb8().len(), 320 * 192 * 3, "overlays are drawn at the frame's size");
        let mut cut = msg.clone();
        cut.data.truncate(msg.data.len() / 2);
        let e = pixels_from_compressed(&cut, &InputLimits::default(), Some((100, 60))).err();
        assert_eq!(e.map(|e| e.kind()), Some("corrupt_compressed"), "a truncated JPEG, scaled");
        // A greyscale JPEG decodes to RGB too.
        let grey = image::GrayImage::from_fn(64, 48, |x, _| image::Luma([(x * 4) as u8]));
        let msg = CompressedImage { format: "jpeg".into(), data: jpeg_of(grey.into()), ..Default::default() };
        let px = pixels_from_compressed(&msg, &InputLimits::default(), None).expect("grey");
        let p = px.rgb(40, 10);
        assert!(p[0] == p[1] && p[1] == p[2] && (p[0] as i32 - 160).abs() <= 4, "{p:?}");
    }
}
