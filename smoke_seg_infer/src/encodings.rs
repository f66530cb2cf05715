//! Raw `sensor_msgs/Image` encodings, by the names of ROS 2's `sensor_msgs/image_encodings`, and
//! their conversion to the 8-bit pixels pre-processing reads. The 8-bit interleaved ones (rgb8,
//! bgr8, mono8, rgba8, bgra8, 8UC1, 8UC3, 8UC4) are viewed in place; every other one is converted
//! in one pass into packed rgb8 (mono16: mono8), the only copy of the frame before resampling.
//! Each conversion is OpenCV's, so that a frame converted here equals `cv2.cvtColor`'s within one
//! level (tests/py/opencv_check.py compares them pixel by pixel):
//!
//! * packed 4:2:2 (`yuv422_yuy2`, `yuyv`: Y0 U Y1 V; `uyvy`, `yuv422`: U Y0 V Y1) and
//!   semi-planar 4:2:0 / 4:4:4 (`nv21`: Y plane, then interleaved V U at half resolution; `nv24`:
//!   Y plane, then interleaved U V at full resolution) with OpenCV's fixed-point ITU-R BT.601
//!   limited-range coefficients (`COLOR_YUV2RGB_YUY2`, `_UYVY`, `_NV21`);
//! * Bayer mosaics (`bayer_rggb8`, `bggr8`, `gbrg8`, `grbg8` and their 16-bit forms) with
//!   OpenCV's bilinear demosaicing (`COLOR_BayerBG2RGB` for rggb, and so on: OpenCV names a
//!   pattern by its second row), the one-pixel border copied from the pixels inside it;
//! * 16-bit channels (`mono16`, `16UC1`, `rgb16`, `bgr16`, `rgba16`, `bgra16`, the Bayer 16s) to
//!   8 bits as OpenCV's `convertTo(CV_8U, 1/256)` does (rounded, ties to even), in the byte order
//!   the message's `is_bigendian` names.
//!
//! Rows: `step` is the length of one row of the first plane; a semi-planar image's chroma rows
//! follow the Y plane (`nv21`: `ceil(height / 2)` rows of `step` bytes; `nv24`: `height` rows of
//! `2 * step` bytes).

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

/// How an image's bytes are laid out, by its encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// 8-bit interleaved channels, read in place.
    View(PixelFormat),
    /// 16-bit interleaved channels, scaled to 8 bits.
    Wide(PixelFormat),
    /// Packed 4:2:2, two pixels in four bytes: the offsets of Y0, U, Y1 and V.
    Yuv422([usize; 4]),
    /// A Y plane, then one interleaved chroma plane: V before U (`nv21`) or after, and
    /// subsampled 2x2 (`nv21`) or not (`nv24`).
    SemiPlanar { v_first: bool, subsampled: bool },
    /// A colour-filter mosaic: the (x, y) parity of its red sites; 16-bit samples when `wide`.
    Bayer { red: (usize, usize), wide: bool },
}

/// The encodings accepted, each with its layout, in the order the refusal of another one lists
/// them: the one table of encodings (a new encoding is a row here, and its conversion in
/// [`convert`] if it is not a view). `8UC3` and `16UC3` are taken as OpenCV's channel order
/// (BGR), as cv_bridge does.
pub const ENCODINGS: [(&str, Layout); 30] = {
    use PixelFormat::*;
    [
        ("rgb8", Layout::View(Rgb8)),
        ("bgr8", Layout::View(Bgr8)),
        ("mono8", Layout::View(Mono8)),
        ("rgba8", Layout::View(Rgba8)),
        ("bgra8", Layout::View(Bgra8)),
        ("8UC1", Layout::View(Mono8)),
        ("8UC3", Layout::View(Bgr8)),
        ("8UC4", Layout::View(Bgra8)),
        ("mono16", Layout::Wide(Mono8)),
        ("16UC1", Layout::Wide(Mono8)),
        ("rgb16", Layout::Wide(Rgb8)),
        ("bgr16", Layout::Wide(Bgr8)),
        ("rgba16", Layout::Wide(Rgba8)),
        ("bgra16", Layout::Wide(Bgra8)),
        ("yuv422_yuy2", Layout::Yuv422([0, 1, 2, 3])),
        ("yuyv", Layout::Yuv422([0, 1, 2, 3])),
        ("uyvy", Layout::Yuv422([1, 0, 3, 2])),
        ("yuv422", Layout::Yuv422([1, 0, 3, 2])),
        ("nv21", Layout::SemiPlanar { v_first: true, subsampled: true }),
        ("nv24", Layout::SemiPlanar { v_first: false, subsampled: false }),
        ("bayer_rggb8", Layout::Bayer { red: (0, 0), wide: false }),
        ("bayer_bggr8", Layout::Bayer { red: (1, 1), wide: false }),
        ("bayer_gbrg8", Layout::Bayer { red: (0, 1), wide: false }),
        ("bayer_grbg8", Layout::Bayer { red: (1, 0), wide: false }),
        ("bayer_rggb16", Layout::Bayer { red: (0, 0), wide: true }),
        ("bayer_bggr16", Layout::Bayer { red: (1, 1), wide: true }),
        ("bayer_gbrg16", Layout::Bayer { red: (0, 1), wide: true }),
        ("bayer_grbg16", Layout::Bayer { red: (1, 0), wide: true }),
        ("16UC3", Layout::Wide(Bgr8)),
        ("16UC4", Layout::Wide(Bgra8)),
    ]
};

/// The names of [`ENCODINGS`], in order, joined by `", "` (for the refusal's message).
pub fn encoding_names() -> String {
    ENCODINGS.iter().map(|(name, _)| *name).collect::<Vec<_>>().join(", ")
}

impl Layout {
    /// The layout of a ROS 2 encoding name (a row of [`ENCODINGS`]); `None` for one not accepted.
    pub fn of(encoding: &str) -> Option<Self> {
        ENCODINGS.iter().find(|(name, _)| *name == encoding).map(|&(_, layout)| layout)
    }

    /// The fewest bytes a row of the first plane takes at `width` pixels.
    pub fn min_step(self, width: usize) -> usize {
        match self {
            Layout::View(f) => width * f.bytes_per_pixel(),
            Layout::Wide(f) => width * f.bytes_per_pixel() * 2,
            Layout::Yuv422(_) => width.div_ceil(2) * 4,
            Layout::SemiPlanar { subsampled: true, .. } => width.div_ceil(2) * 2,
            Layout::SemiPlanar { subsampled: false, .. } => width,
            Layout::Bayer { wide, .. } => width * if wide { 2 } else { 1 },
        }
    }

    /// The data bytes an image of `height` rows of `step` bytes has (saturating: a size no
    /// message can have is refused, never wrapped).
    pub fn data_len(self, step: usize, height: usize) -> usize {
        let rows = match self {
            Layout::SemiPlanar { subsampled: true, .. } => height.saturating_add(height.div_ceil(2)),
            Layout::SemiPlanar { subsampled: false, .. } => height.saturating_mul(3),
            _ => height,
        };
        step.saturating_mul(rows)
    }

    /// The 8-bit format the image is read in: its own for a view, else what [`convert`] makes.
    pub fn pixel_format(self) -> PixelFormat {
        match self {
            Layout::View(f) => f,
            Layout::Wide(PixelFormat::Mono8) => PixelFormat::Mono8,
            _ => PixelFormat::Rgb8,
        }
    }
}

/// A raw image whose layout the caller has checked (`data` holds [`Layout::data_len`] bytes of
/// rows at least [`Layout::min_step`] long).
#[derive(Clone, Copy, Debug)]
pub struct Raw<'a> {
    pub width: usize,
    pub height: usize,
    pub step: usize,
    pub big_endian: bool,
    pub data: &'a [u8],
}

/// Converts a raw image of a converted layout (not [`Layout::View`]) to packed 8-bit pixels of
/// [`Layout::pixel_format`].
pub fn convert(raw: &Raw<'_>, layout: Layout) -> Vec<u8> {
    match layout {
        Layout::View(f) => pack(raw, f.bytes_per_pixel()),
        Layout::Wide(f) => narrow(raw, f),
        Layout::Yuv422(offsets) => yuv422(raw, offsets),
        Layout::SemiPlanar { v_first, subsampled } => semi_planar(raw, v_first, subsampled),
        Layout::Bayer { red, wide } => demosaic(raw, red, wide),
    }
}

/// The rows without their padding.
fn pack(raw: &Raw<'_>, bpp: usize) -> Vec<u8> {
    let row = raw.width * bpp;
    (0..raw.height).flat_map(|y| raw.data[y * raw.step..y * raw.step + row].iter().copied()).collect()
}

/// The 16-bit sample at byte offset `i`.
#[inline]
fn sample16(data: &[u8], i: usize, big_endian: bool) -> u16 {
    let b = [data[i], data[i + 1]];
    if big_endian {
        u16::from_be_bytes(b)
    } else {
        u16::from_le_bytes(b)
    }
}

/// A 16-bit value to 8 bits: `v / 256` rounded, ties to even (OpenCV's `cvRound`).
#[inline]
fn to_u8(v: u32) -> u8 {
    let (q, r) = (v >> 8, v & 255);
    let q = if r > 128 || (r == 128 && q & 1 == 1) { q + 1 } else { q };
    q.min(255) as u8
}

/// 16-bit channels to packed 8-bit RGB (mono: one channel), alpha dropped.
fn narrow(raw: &Raw<'_>, format: PixelFormat) -> Vec<u8> {
    let channels = format.bytes_per_pixel();
    let offsets = format.rgb_offsets();
    let keep: &[usize] = if format == PixelFormat::Mono8 { &offsets[..1] } else { &offsets };
    let mut out = Vec::with_capacity(raw.width * raw.height * keep.len());
    for y in 0..raw.height {
        let row = &raw.data[y * raw.step..y * raw.step + raw.width * channels * 2];
        for px in row.chunks_exact(channels * 2) {
            out.extend(keep.iter().map(|&c| to_u8(u32::from(sample16(px, 2 * c, raw.big_endian)))));
        }
    }
    out
}

// OpenCV's ITU-R BT.601 limited-range YUV to RGB, fixed point with 20 fraction bits
// (imgproc's color_yuv: R = 1.164 (Y - 16) + 1.596 (V - 128), and so on).
const CY: i32 = 1_220_542;
const CUB: i32 = 2_116_026;
const CUG: i32 = -409_993;
const CVG: i32 = -852_492;
const CVR: i32 = 1_673_527;
const SHIFT: i32 = 20;

/// The chroma terms of one (U, V) pair, rounding included.
#[inline]
fn chroma(u: u8, v: u8) -> [i32; 3] {
    let (u, v) = (i32::from(u) - 128, i32::from(v) - 128);
    let half = 1 << (SHIFT - 1);
    [half + CVR * v, half + CVG * v + CUG * u, half + CUB * u]
}

/// One pixel's RGB from its Y and its pair's chroma terms.
#[inline]
fn yuv_pixel(y: u8, c: [i32; 3], out: &mut Vec<u8>) {
    let y = (i32::from(y) - 16).max(0) * CY;
    out.extend(c.map(|t| ((y + t) >> SHIFT).clamp(0, 255) as u8));
}

fn yuv422(raw: &Raw<'_>, [y0, u, y1, v]: [usize; 4]) -> Vec<u8> {
    let mut out = Vec::with_capacity(raw.width * raw.height * 3);
    for y in 0..raw.height {
        let row = &raw.data[y * raw.step..y * raw.step + raw.width.div_ceil(2) * 4];
        for (pair, q) in row.chunks_exact(4).enumerate() {
            let c = chroma(q[u], q[v]);
            yuv_pixel(q[y0], c, &mut out);
            if 2 * pair + 1 < raw.width {
                yuv_pixel(q[y1], c, &mut out);
            }
        }
    }
    out
}

fn semi_planar(raw: &Raw<'_>, v_first: bool, subsampled: bool) -> Vec<u8> {
    let (uo, vo) = if v_first { (1, 0) } else { (0, 1) };
    let chroma_plane = &raw.data[raw.step * raw.height..];
    let chroma_step = if subsampled { raw.step } else { 2 * raw.step };
    let mut out = Vec::with_capacity(raw.width * raw.height * 3);
    for y in 0..raw.height {
        let luma = &raw.data[y * raw.step..y * raw.step + raw.width];
        let cy = if subsampled { y / 2 } else { y };
        let crow = &chroma_plane[cy * chroma_step..];
        for (x, &l) in luma.iter().enumerate() {
            let i = if subsampled { (x / 2) * 2 } else { x * 2 };
            yuv_pixel(l, chroma(crow[i + uo], crow[i + vo]), &mut out);
        }
    }
    out
}

/// OpenCV's bilinear demosaicing to packed RGB (its `Bayer2RGB_` at 8 and 16 bits): at a
/// red or blue site, green is the mean of the four neighbours and the other colour the mean of
/// the four diagonals; at a green site, each colour is the mean of its two neighbours; means
/// rounded half up. The border rows and columns repeat the ones inside them.
fn demosaic(raw: &Raw<'_>, red: (usize, usize), wide: bool) -> Vec<u8> {
    let (w, h) = (raw.width, raw.height);
    let s = |x: usize, y: usize| -> u32 {
        let i = y * raw.step;
        if wide {
            u32::from(sample16(raw.data, i + 2 * x, raw.big_endian))
        } else {
            u32::from(raw.data[i + x])
        }
    };
    let out8 = |v: u32| if wide { to_u8(v) } else { v.min(255) as u8 };
    if w < 3 || h < 3 {
        return demosaic_nearest(w, h, red, &s, &out8);
    }
    let mut out = vec![0u8; w * h * 3];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let rgb = bilinear_site(&s, x, y, red);
            let o = (y * w + x) * 3;
            for c in 0..3 {
                out[o + c] = out8(rgb[c]);
            }
        }
        let row = y * w * 3;
        out.copy_within(row + 3..row + 6, row);
        out.copy_within(row + (w - 2) * 3..row + (w - 1) * 3, row + (w - 1) * 3);
    }
    out.copy_within(w * 3..2 * w * 3, 0);
    out.copy_within((h - 2) * w * 3..(h - 1) * w * 3, (h - 1) * w * 3);
    out
}

/// The bilinear (R, G, B) at an inner site (x, y) of a mosaic with red at parity `red`.
#[inline]
fn bilinear_site(s: &impl Fn(usize, usize) -> u32, x: usize, y: usize, red: (usize, usize)) -> [u32; 3] {
    let (xr, yr) = ((x & 1) == red.0, (y & 1) == red.1);
    let cross = (s(x - 1, y) + s(x + 1, y) + s(x, y - 1) + s(x, y + 1) + 2) >> 2;
    let diag = (s(x - 1, y - 1) + s(x + 1, y - 1) + s(x - 1, y + 1) + s(x + 1, y + 1) + 2) >> 2;
    let horiz = (s(x - 1, y) + s(x + 1, y) + 1) >> 1;
    let vert = (s(x, y - 1) + s(x, y + 1) + 1) >> 1;
    match (xr, yr) {
        (true, true) => [s(x, y), cross, diag],   // red site
        (false, false) => [diag, cross, s(x, y)], // blue site
        (false, true) => [horiz, s(x, y), vert],  // green on a red row
        (true, false) => [vert, s(x, y), horiz],  // green on a blue row
    }
}

/// Images too small for the bilinear neighbourhood (under 3x3): each pixel takes the colours of
/// the 2x2 cell it lies in.
fn demosaic_nearest(
    w: usize,
    h: usize,
    red: (usize, usize),
    s: &impl Fn(usize, usize) -> u32,
    out8: &impl Fn(u32) -> u8,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let at = |px: usize, py: usize| {
                let (cx, cy) = ((x & !1) + px, (y & !1) + py);
                s(cx.min(w - 1), cy.min(h - 1))
            };
            let r = at(red.0, red.1);
            let b = at(1 - red.0, 1 - red.1);
            let g = at(1 - red.0, red.1);
            out.extend([out8(r), out8(g), out8(b)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(width: usize, height: usize, step: usize, data: &[u8]) -> Raw<'_> {
        Raw { width, height, step, big_endian: false, data }
    }

    #[test]
    fn every_listed_encoding_has_a_layout_and_others_none() {
        for (e, layout) in ENCODINGS {
            assert_eq!(Layout::of(e), Some(layout), "{e}");
        }
        for e in ["nv12", "bayer_rgbg8", "bayer_rggb", "yuv411", "32FC1", ""] {
            assert_eq!(Layout::of(e), None, "{e}");
        }
    }

    #[test]
    fn sixteen_bits_round_to_the_nearest_with_ties_to_even_in_either_byte_order() {
        assert_eq!([0, 127, 128, 129, 383, 384, 385, 65535].map(to_u8), [0, 0, 0, 1, 1, 2, 2, 255]);
        let le = [0x80u8, 0x01, 0xff, 0xff];
        assert_eq!(convert(&raw(2, 1, 4, &le), Layout::Wide(PixelFormat::Mono8)), vec![2, 255]);
        let be = Raw { big_endian: true, ..raw(2, 1, 4, &[0x01, 0x80, 0x00, 0x7f]) };
        assert_eq!(convert(&be, Layout::Wide(PixelFormat::Mono8)), vec![2, 0]);
        let bgr16: Vec<u8> = [1000u16, 2000, 30000].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(convert(&raw(1, 1, 6, &bgr16), Layout::Wide(PixelFormat::Bgr8)), vec![117, 8, 4]);
    }

    #[test]
    fn grey_yuv_is_grey_and_the_limited_range_is_stretched() {
        // Y 16 is black, 235 white; neutral chroma leaves R = G = B
        let yuyv = [16u8, 128, 235, 128, 126, 128, 126, 128];
        let rgb = convert(&raw(4, 1, 8, &yuyv), Layout::of("yuyv").expect("yuyv"));
        assert_eq!(rgb, vec![0, 0, 0, 255, 255, 255, 128, 128, 128, 128, 128, 128]);
        let uyvy = [128u8, 16, 128, 235];
        assert_eq!(convert(&raw(2, 1, 4, &uyvy), Layout::of("uyvy").expect("uyvy")), vec![0, 0, 0, 255, 255, 255]);
    }

    #[test]
    fn a_flat_mosaic_demosaics_to_its_colour_everywhere() {
        // red 200, green 100, blue 50 at every site of an rggb 6x4 mosaic
        let (w, h) = (6, 4);
        let m: Vec<u8> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| match (x % 2, y % 2) {
                    (0, 0) => 200,
                    (1, 1) => 50,
                    _ => 100,
                })
            })
            .collect();
        let rgb = convert(&raw(w, h, w, &m), Layout::of("bayer_rggb8").expect("rggb"));
        assert!(rgb.chunks_exact(3).all(|p| p == [200, 100, 50]), "{rgb:?}");
        let tiny = convert(
            &raw(2, 2, 2, &m[..2].iter().chain(&m[6..8]).copied().collect::<Vec<_>>()),
            Layout::of("bayer_rggb8").expect("rggb"),
        );
        assert!(tiny.chunks_exact(3).all(|p| p == [200, 100, 50]), "{tiny:?}");
    }
}
