//! Camera messages to pixels: `sensor_msgs/Image` (rgb8, bgr8, mono8, rgba8, bgra8) is viewed in
//! place after its layout is checked; `sensor_msgs/CompressedImage` (JPEG, PNG) is decoded.
//! Every way a message can be bad has its own [`BadInput`] kind, which the node counts.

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
        }
    }

    pub const KINDS: [&'static str; 6] = [
        "zero_size",
        "bad_layout",
        "unknown_encoding",
        "unknown_compressed_format",
        "corrupt_compressed",
        "malformed_cdr",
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

/// Checks an Image's layout and views its pixels without copying.
pub fn pixels_from_image(msg: &Image) -> Result<Pixels<'_>, BadInput> {
    if msg.width == 0 || msg.height == 0 {
        return Err(BadInput::ZeroSize { width: msg.width, height: msg.height });
    }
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
pub fn pixels_from_image_owned(msg: Image) -> Result<Pixels<'static>, BadInput> {
    let (width, height, stride, format) = {
        let px = pixels_from_image(&msg)?;
        (px.width, px.height, px.stride, px.format)
    };
    Ok(Pixels { width, height, stride, format, data: std::borrow::Cow::Owned(msg.data) })
}

/// Decodes a CompressedImage. `format` may be `jpeg`, `png`, or the image_transport form
/// `bgr8; jpeg compressed bgr8`; the bytes' signature decides when the format is ambiguous.
pub fn pixels_from_compressed(msg: &CompressedImage) -> Result<Pixels<'static>, BadInput> {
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
    let decoded = image::load_from_memory_with_format(&msg.data, image_format).map_err(|e| corrupt(e.to_string()))?;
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
        assert!(pixels_from_image(&image(4, 2, "bgr8", 12, 24)).is_ok());
        assert!(pixels_from_image(&image(4, 2, "bgr8", 16, 32)).is_ok(), "padded rows are fine");
        let kind = |img: Image| pixels_from_image(&img).err().map(|e| e.kind());
        assert_eq!(kind(image(0, 2, "bgr8", 0, 0)), Some("zero_size"));
        assert_eq!(kind(image(4, 2, "bgr8", 12, 23)), Some("bad_layout"));
        assert_eq!(kind(image(4, 2, "bgr8", 8, 16)), Some("bad_layout"), "step shorter than a row");
        assert_eq!(kind(image(4, 2, "yuv422", 8, 16)), Some("unknown_encoding"));
        let msg = pixels_from_image(&image(4, 2, "rgb8", 12, 5)).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("24 data bytes") && msg.contains("got step 12 and 5 bytes"), "{msg}");
    }

    #[test]
    fn compressed_png_and_jpeg_decode_and_corrupt_data_is_an_error() {
        let mut png = Vec::new();
        let img = image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 50, y as u8 * 80, 9]));
        image::DynamicImage::ImageRgb8(img.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("png");
        let px =
            pixels_from_compressed(&CompressedImage { format: "png".into(), data: png.clone(), ..Default::default() })
                .expect("png");
        assert_eq!((px.width, px.height), (5, 3));
        assert_eq!(px.rgb(4, 2), [200, 160, 9]);
        let px = pixels_from_compressed(&CompressedImage { format: String::new(), data: png, ..Default::default() })
            .expect("sniffed");
        assert_eq!(px.width, 5);

        let mut jpeg = Vec::new();
        image::DynamicImage::ImageRgb8(img)
            .write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
            .expect("jpeg");
        let ok =
            CompressedImage { format: "bgr8; jpeg compressed bgr8".into(), data: jpeg.clone(), ..Default::default() };
        assert!(pixels_from_compressed(&ok).is_ok());
        let mut broken = ok.clone();
        broken.data.truncate(jpeg.len() / 3);
        assert_eq!(pixels_from_compressed(&broken).err().map(|e| e.kind()), Some("corrupt_compressed"));
        let tiff = CompressedImage { format: "tiff".into(), data: jpeg, ..Default::default() };
        assert_eq!(pixels_from_compressed(&tiff).err().map(|e| e.kind()), Some("unknown_compressed_format"));
    }
}
