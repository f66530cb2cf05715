//! Camera messages to pixels: `sensor_msgs/Image` (rgb8, bgr8, mono8, rgba8, bgra8) is viewed in
//! place after its layout is checked; `sensor_msgs/CompressedImage` (JPEG, PNG) is decoded.
//! Every way a message can be bad has its own [`BadInput`] kind, which the node counts. Both
//! refuse a message over the [`InputLimits`] before any allocation of its size: a compressed
//! image's size comes from its header, read first.

use smoke_seg_msgs::sensor_msgs::{CompressedImage, Image};

/// Channel layout of 8-bit pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    Rgb8,
    Bgr8,
    Mono8,
    Rgba8,
    Bgra8,
}

impl PixelFormat {
    pub fn from_encoding(encoding: &str) -> Option<Self> {
        Some(match encoding {
            "rgb8" => PixelFormat::Rgb8,
            "bgr8" => PixelFormat::Bgr8,
            "mono8" | "8UC1" => PixelFormat::Mono8,
            "rgba8" => PixelFormat::Rgba8,
            "bgra8" => PixelFormat::Bgra8,
            _ => return None,
        })
    }

    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Mono8 => 1,
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
            PixelFormat::Rgba8 | PixelFormat::Bgra8 => 4,
        }
    }

    /// Byte offsets of red, green and blue within a pixel.
    pub fn rgb_offsets(self) -> [usize; 3] {
        match self {
            PixelFormat::Rgb8 | PixelFormat::Rgba8 => [0, 1, 2],
            PixelFormat::Bgr8 | PixelFormat::Bgra8 => [2, 1, 0],
            PixelFormat::Mono8 => [0, 0, 0],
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
    #[error("unsupported encoding {0:?} (supported: rgb8, bgr8, mono8, rgba8, bgra8)")]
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
}

impl Pixels<'_> {
    /// The (r, g, b) of pixel (x, y); callers keep x < width, y < height.
    #[inline]
    pub fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = y * self.stride + x * self.format.bytes_per_pixel();
        let [r, g, b] = self.format.rgb_offsets();
        [self.data[i + r], self.data[i + g], self.data[i + b]]
    }

    /// A packed RGB8 copy (for overlays).
    pub fn to_rgb8(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.width * self.height * 3);
        for y in 0..self.height {
            for x in 0..self.width {
                out.extend_from_slice(&self.rgb(x, y));
            }
        }
        out
    }
}

/// Checks an Image's size and layout and views its pixels without copying.
pub fn pixels_from_image<'a>(msg: &'a Image, limits: &InputLimits) -> Result<Pixels<'a>, BadInput> {
    if msg.width == 0 || msg.height == 0 {
        return Err(BadInput::ZeroSize { width: msg.width, height: msg.height });
    }
    limits.check(msg.width, msg.height, msg.data.len())?;
    let format = PixelFormat::from_encoding(&msg.encoding).ok_or_else(|| BadInput::Encoding(msg.encoding.clone()))?;
    let min_step = msg.width as usize * format.bytes_per_pixel();
    let expected = msg.step as usize * msg.height as usize;
    if (msg.step as usize) < min_step || msg.data.len() != expected {
        return Err(BadInput::Layout {
            width: msg.width,
            height: msg.height,
            encoding: msg.encoding.clone(),
            step: msg.step,
            min_step,
            expected: expected.max(min_step * msg.height as usize),
            actual: msg.data.len(),
        });
    }
    Ok(Pixels {
        width: msg.width as usize,
        height: msg.height as usize,
        stride: msg.step as usize,
        format,
        data: std::borrow::Cow::Borrowed(&msg.data),
    })
}

/// Checks an Image's layout and takes its pixel buffer without copying.
pub fn pixels_from_image_owned(msg: Image, limits: &InputLimits) -> Result<Pixels<'static>, BadInput> {
    let (width, height, stride, format) = {
        let px = pixels_from_image(&msg, limits)?;
        (px.width, px.height, px.stride, px.format)
    };
    Ok(Pixels { width, height, stride, format, data: std::borrow::Cow::Owned(msg.data) })
}

/// Decodes a CompressedImage. `format` may be `jpeg`, `png`, or the image_transport form
/// `bgr8; jpeg compressed bgr8`; the bytes' signature decides when the format is ambiguous.
pub fn pixels_from_compressed(msg: &CompressedImage, limits: &InputLimits) -> Result<Pixels<'static>, BadInput> {
    let f = msg.format.to_ascii_lowercase();
    let image_format = if f.contains("jpeg") || f.contains("jpg") {
        image::ImageFormat::Jpeg
    } else if f.contains("png") {
        image::ImageFormat::Png
    } else if f.trim().is_empty() {
        image::guess_format(&msg.data).map_err(|_| BadInput::CompressedFormat(msg.format.clone()))?
    } else {
        return Err(BadInput::CompressedFormat(msg.format.clone()));
    };
    let corrupt = |message: String| BadInput::Corrupt { format: msg.format.clone(), message };
    limits.check(0, 0, msg.data.len())?;
    let reader = || image::ImageReader::with_format(std::io::Cursor::new(&msg.data), image_format);
    let (w, h) = reader().into_dimensions().map_err(|e| corrupt(e.to_string()))?;
    limits.check(w, h, msg.data.len())?;
    let decoded = reader().decode().map_err(|e| corrupt(e.to_string()))?;
    let rgb = decoded.into_rgb8();
    let (width, height) = (rgb.width() as usize, rgb.height() as usize);
    if width == 0 || height == 0 {
        return Err(BadInput::ZeroSize { width: width as u32, height: height as u32 });
    }
    Ok(Pixels {
        width,
        height,
        stride: width * 3,
        format: PixelFormat::Rgb8,
        data: std::borrow::Cow::Owned(rgb.into_raw()),
    })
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
        assert_eq!(kind(image(4, 2, "yuv422", 8, 16)), Some("unknown_encoding"));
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
        )
        .expect("png");
        assert_eq!((px.width, px.height), (5, 3));
        assert_eq!(px.rgb(4, 2), [200, 160, 9]);
        let px =
            pixels_from_compressed(&CompressedImage { format: String::new(), data: png, ..Default::default() }, &L)
                .expect("sniffed");
        assert_eq!(px.width, 5);

        let mut jpeg = Vec::new();
        image::DynamicImage::ImageRgb8(img)
            .write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
            .expect("jpeg");
        let ok =
            CompressedImage { format: "bgr8; jpeg compressed bgr8".into(), data: jpeg.clone(), ..Default::default() };
        assert!(pixels_from_compressed(&ok, &L).is_ok());
        let mut broken = ok.clone();
        broken.data.truncate(jpeg.len() / 3);
        assert_eq!(pixels_from_compressed(&broken, &L).err().map(|e| e.kind()), Some("corrupt_compressed"));
        let tiff = CompressedImage { format: "tiff".into(), data: jpeg, ..Default::default() };
        assert_eq!(pixels_from_compressed(&tiff, &L).err().map(|e| e.kind()), Some("unknown_compressed_format"));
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
            pixels_from_compressed(&CompressedImage { format: format.into(), data, ..Default::default() }, &limits)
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
        pixels_from_compressed(&CompressedImage { format: "jpeg".into(), data, ..Default::default() }, limits)
            .err()
            .map(|e| e.kind())
    }
}
