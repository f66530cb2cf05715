//! Mask folders: one PNG per image, named after it. Values 0/255, 0/1, or a palette where any
//! non-zero index is smoke, all read as a 0/1 mask. A teacher that has probabilities
//! (`teach --soft`) also writes them beside its masks, in [`SOFT_DIR`]: 8-bit grey PNGs of
//! probability x 255.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum MaskError {
    #[error("cannot read mask {}: {message}", path.display())]
    Read { path: PathBuf, message: String },
}

/// A binary mask: 1 = smoke, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Mask {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl Mask {
    pub fn positives(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}

/// Reads a mask PNG (grey, 0/255 or 0/1; palette or RGB: any non-zero value is smoke).
pub fn read_mask(path: &Path) -> Result<Mask, MaskError> {
    let err = |message: String| MaskError::Read { path: path.into(), message };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    // Decode without palette expansion: index 0 is background in every palette mask we know.
    let img = image::load_from_memory(&bytes).map_err(|e| err(e.to_string()))?;
    let luma = match &img {
        image::DynamicImage::ImageLuma8(g) => g.clone(),
        other => {
            let rgb = other.to_rgb8();
            image::GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
                let p = rgb.get_pixel(x, y).0;
                image::Luma([u8::from(p.iter().any(|&c| c != 0))])
            })
        }
    };
    let (width, height) = luma.dimensions();
    let data = luma.into_raw().into_iter().map(|v| u8::from(v != 0)).collect();
    Ok(Mask { width, height, data })
}

/// Writes a 0/1 mask as a 0/255 PNG, atomically.
pub fn write_mask(path: &Path, mask: &Mask) -> Result<(), MaskError> {
    let err = |message: String| MaskError::Read { path: path.into(), message };
    let img = image::GrayImage::from_raw(
        mask.width,
        mask.height,
        mask.data.iter().map(|&v| if v != 0 { 255 } else { 0 }).collect(),
    )
    .ok_or_else(|| err("mask size does not match its data".into()))?;
    save_grey_atomically(path, &img)
}

/// Saves a grey image as PNG beside `path` and renames it there, so that a reader (or a resumed
/// `teach`) never sees half a file.
fn save_grey_atomically(path: &Path, img: &image::GrayImage) -> Result<(), MaskError> {
    let err = |message: String| MaskError::Read { path: path.into(), message };
    smoke_seg_infer::files::write_atomic(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png).map_err(std::io::Error::other)
    })
    .map_err(|e| err(e.to_string()))
}

/// Sub-folder of a mask folder with the teacher's probability maps (`teach --soft`).
pub const SOFT_DIR: &str = "soft";

/// Where the probability map of image `name` lies in mask folder `dir`.
pub fn soft_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(SOFT_DIR).join(format!("{name}.png"))
}

/// Reads a probability map (8-bit grey PNG, probability x 255); other pixel formats are refused.
pub fn read_soft(path: &Path) -> Result<image::GrayImage, MaskError> {
    let err = |message: String| MaskError::Read { path: path.into(), message };
    match image::open(path).map_err(|e| err(e.to_string()))? {
        image::DynamicImage::ImageLuma8(g) => Ok(g),
        other => Err(err(format!("a probability map is 8-bit grey, this is {:?}", other.color()))),
    }
}

/// Writes a probability map atomically.
pub fn write_soft(path: &Path, soft: &image::GrayImage) -> Result<(), MaskError> {
    save_grey_atomically(path, soft)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_255_and_zero_one_masks_read_the_same() {
        let dir = std::env::temp_dir().join(format!("masks_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let m = Mask { width: 3, height: 2, data: vec![0, 1, 0, 1, 1, 0] };
        write_mask(&dir.join("a.png"), &m).expect("write");
        assert_eq!(read_mask(&dir.join("a.png")).expect("read"), m);
        image::GrayImage::from_raw(3, 2, vec![0, 1, 0, 1, 1, 0]).expect("img").save(dir.join("b.png")).expect("save");
        assert_eq!(read_mask(&dir.join("b.png")).expect("read 0/1"), m);
        std::fs::write(dir.join("c.png"), b"not a png").expect("write");
        assert!(read_mask(&dir.join("c.png")).expect_err("corrupt").to_string().contains("c.png"));
    }

    #[test]
    fn probability_maps_round_trip_and_refuse_colour() {
        let dir = std::env::temp_dir().join(format!("soft_{}", std::process::id()));
        std::fs::create_dir_all(dir.join(SOFT_DIR)).expect("dir");
        let p = image::GrayImage::from_raw(3, 1, vec![0, 128, 255]).expect("img");
        write_soft(&soft_path(&dir, "a"), &p).expect("write");
        assert_eq!(read_soft(&soft_path(&dir, "a")).expect("read"), p);
        image::RgbImage::new(2, 2).save(soft_path(&dir, "rgb")).expect("save");
        let e = read_soft(&soft_path(&dir, "rgb")).expect_err("colour").to_string();
        assert!(e.contains("rgb.png") && e.contains("8-bit grey"), "{e}");
    }
}
