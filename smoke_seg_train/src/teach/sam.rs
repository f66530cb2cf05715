//! The `sam` teacher: a box-prompted Segment Anything model run through ONNX Runtime from
//! user-supplied ONNX files in the common SAM export layout:
//!
//! * image encoder: input `image` float32 `[1, 3, 1024, 1024]` (RGB resized so its longest side
//!   is 1024, normalised with SAM's pixel mean and std on the 0-255 scale, zero-padded at the
//!   bottom and right), output `image_embeddings` `[1, 256, 64, 64]`;
//! * prompt decoder (segment-anything's `export_onnx_model.py`): inputs `image_embeddings`,
//!   `point_coords` `[1, N, 2]` (in the 1024-resized frame), `point_labels` `[1, N]`,
//!   `mask_input` `[1, 1, 256, 256]`, `has_mask_input` `[1]`, `orig_im_size` `[2]` (H, W);
//!   outputs `masks` `[1, M, H, W]` (logits at the original size), `iou_predictions` `[1, M]`.
//!
//! A box is two corner points labelled 2 and 3. Every box of an image is prompted (the method's
//! code used only the first), each mask is clipped to a margin around its box, and the masks
//! are united. With jitter, each box is prompted several times with randomly shifted corners
//! and pixels take the majority vote.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ndarray::{Array1, Array2, Array3, Array4};
use ort::session::Session;
use ort::value::TensorRef;
use rand::{Rng, SeedableRng};

use crate::data::masks::Mask;
use crate::data::{BBox, Labelled};

/// SAM's encoder input side.
pub const SAM_SIDE: usize = 1024;
const PIXEL_MEAN: [f32; 3] = [123.675, 116.28, 103.53];
const PIXEL_STD: [f32; 3] = [58.395, 57.12, 57.375];
const DECODER_INPUTS: [&str; 6] =
    ["image_embeddings", "point_coords", "point_labels", "mask_input", "has_mask_input", "orig_im_size"];

#[derive(Debug, thiserror::Error)]
pub enum SamError {
    #[error(
        "{path} is not a SAM {role} in the expected ONNX layout: {message}. The sam teacher needs an image encoder \
         (input `image` [1,3,1024,1024] -> `image_embeddings`) and segment-anything's prompt decoder export \
         (inputs {DECODER_INPUTS:?} -> `masks`, `iou_predictions`); README section \"SAM teacher\" shows how to export them"
    )]
    Signature { path: PathBuf, role: &'static str, message: String },
    #[error("cannot load {path}: {message}")]
    Load { path: PathBuf, message: String },
    #[error("SAM inference failed on {path}: {message}")]
    Run { path: PathBuf, message: String },
}

/// Settings of the SAM teacher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamConfig {
    /// Margin around a box, as a share of its width and height, that its mask is clipped to.
    pub margin: f32,
    /// Prompts per box (1: no jitter).
    pub prompts: usize,
    /// Largest corner shift of a jittered prompt, as a share of the box's width and height.
    pub jitter: f32,
    pub seed: u64,
}

impl Default for SamConfig {
    fn default() -> Self {
        SamConfig { margin: 0.1, prompts: 1, jitter: 0.1, seed: 0 }
    }
}

/// A loaded encoder and decoder pair.
pub struct SamTeacher {
    encoder: Session,
    decoder: Session,
    encoder_path: PathBuf,
    decoder_path: PathBuf,
    pub cfg: SamConfig,
}

fn describe(session: &Session) -> String {
    let io = |v: Vec<(String, String)>| v.into_iter().map(|(n, t)| format!("{n} {t}")).collect::<Vec<_>>().join(", ");
    let ins = session
        .inputs()
        .iter()
        .map(|o| (o.name().to_string(), format!("{:?}", o.dtype().tensor_shape().map(|s| s.to_vec()))))
        .collect();
    let outs = session
        .outputs()
        .iter()
        .map(|o| (o.name().to_string(), format!("{:?}", o.dtype().tensor_shape().map(|s| s.to_vec()))))
        .collect();
    format!("found inputs [{}] and outputs [{}]", io(ins), io(outs))
}

fn open(path: &Path, ort_path: Option<&Path>) -> Result<Session, SamError> {
    let load = |message: String| SamError::Load { path: path.into(), message };
    let runtime = smoke_seg_infer::runtime::init_runtime(ort_path).map_err(|e| load(e.to_string()))?;
    if !path.is_file() {
        return Err(load("no such file".into()));
    }
    Session::builder(&runtime.env)
        .map_err(|e| load(e.to_string()))?
        .commit_from_file(path)
        .map_err(|e| load(e.to_string()))
}

/// Checks the encoder's and decoder's inputs and outputs against the SAM export layout.
fn check_signature(encoder: &Session, enc_path: &Path, decoder: &Session, dec_path: &Path) -> Result<(), SamError> {
    let enc_err = |m: String| SamError::Signature { path: enc_path.into(), role: "image encoder", message: m };
    let ins = encoder.inputs();
    let ok_input = ins.len() == 1
        && ins[0].name() == "image"
        && ins[0].dtype().tensor_shape().is_some_and(|s| {
            let s = s.to_vec();
            s.len() == 4
                && s[0..2].iter().zip([1, 3]).all(|(&d, w)| d == w || d == -1)
                && s[2..].iter().all(|&d| d == SAM_SIDE as i64 || d == -1)
        });
    if !ok_input || !encoder.outputs().iter().any(|o| o.name() == "image_embeddings") {
        return Err(enc_err(describe(encoder)));
    }
    let dec_err = |m: String| SamError::Signature { path: dec_path.into(), role: "prompt decoder", message: m };
    let names: Vec<&str> = decoder.inputs().iter().map(|o| o.name()).collect();
    let outs: Vec<&str> = decoder.outputs().iter().map(|o| o.name()).collect();
    if !DECODER_INPUTS.iter().all(|n| names.contains(n))
        || !outs.contains(&"masks")
        || !outs.contains(&"iou_predictions")
    {
        return Err(dec_err(describe(decoder)));
    }
    Ok(())
}

/// The encoder's input for an RGB image: longest side resized to 1024 (bilinear), normalised,
/// zero-padded. Returns the tensor and the resize scale.
pub fn encoder_input(rgb: &image::RgbImage) -> (Array4<f32>, f32) {
    let (w, h) = rgb.dimensions();
    let scale = SAM_SIDE as f32 / w.max(h) as f32;
    let (nw, nh) = (((w as f32 * scale) + 0.5) as u32, ((h as f32 * scale) + 0.5) as u32);
    let resized = image::imageops::resize(
        rgb,
        nw.min(SAM_SIDE as u32),
        nh.min(SAM_SIDE as u32),
        image::imageops::FilterType::Triangle,
    );
    let mut x = Array4::<f32>::zeros((1, 3, SAM_SIDE, SAM_SIDE));
    for (px, py, p) in resized.enumerate_pixels() {
        for c in 0..3 {
            x[[0, c, py as usize, px as usize]] = (p.0[c] as f32 - PIXEL_MEAN[c]) / PIXEL_STD[c];
        }
    }
    (x, scale)
}

/// A box shifted by up to `jitter` of its size at each corner (the first prompt is unshifted).
fn jittered(b: &BBox, jitter: f32, rng: &mut impl Rng) -> BBox {
    let (bw, bh) = (b.x1 - b.x0, b.y1 - b.y0);
    let mut d = |s: f32| rng.random_range(-jitter..=jitter) * s;
    let (x0, y0, x1, y1) = (b.x0 + d(bw), b.y0 + d(bh), b.x1 + d(bw), b.y1 + d(bh));
    BBox { x0: x0.min(x1 - 1.0), y0: y0.min(y1 - 1.0), x1: x1.max(x0 + 1.0), y1: y1.max(y0 + 1.0) }
}

impl SamTeacher {
    /// Opens both ONNX files and checks they have SAM's signature.
    pub fn load(
        encoder_path: &Path,
        decoder_path: &Path,
        ort_path: Option<&Path>,
        cfg: SamConfig,
    ) -> Result<Self, SamError> {
        let encoder = open(encoder_path, ort_path)?;
        let decoder = open(decoder_path, ort_path)?;
        check_signature(&encoder, encoder_path, &decoder, decoder_path)?;
        Ok(SamTeacher { encoder, decoder, encoder_path: encoder_path.into(), decoder_path: decoder_path.into(), cfg })
    }

    fn embed(&mut self, rgb: &image::RgbImage) -> Result<(ndarray::ArrayD<f32>, f32), SamError> {
        let run = |m: String| SamError::Run { path: self.encoder_path.clone(), message: m };
        let (x, scale) = encoder_input(rgb);
        let input = TensorRef::from_array_view(x.view()).map_err(|e| run(e.to_string()))?;
        let out = self.encoder.run(ort::inputs!["image" => input]).map_err(|e| run(e.to_string()))?;
        let emb = out["image_embeddings"].try_extract_array::<f32>().map_err(|e| run(e.to_string()))?.to_owned();
        Ok((emb, scale))
    }

    /// The decoder's best mask (by predicted IoU) for one box prompt, as 0/1 at the image size.
    fn prompt(
        &mut self,
        emb: &ndarray::ArrayD<f32>,
        scale: f32,
        b: &BBox,
        (w, h): (u32, u32),
    ) -> Result<Vec<u8>, SamError> {
        let path = self.decoder_path.clone();
        let run = |m: String| SamError::Run { path: path.clone(), message: m };
        let coords = Array3::from_shape_vec((1, 2, 2), vec![b.x0 * scale, b.y0 * scale, b.x1 * scale, b.y1 * scale])
            .map_err(|e| run(e.to_string()))?;
        let labels = Array2::from_shape_vec((1, 2), vec![2f32, 3f32]).map_err(|e| run(e.to_string()))?;
        let mask_input = Array4::<f32>::zeros((1, 1, 256, 256));
        let has_mask = Array1::from_vec(vec![0f32]);
        let size = Array1::from_vec(vec![h as f32, w as f32]);
        let t = |e: ort::Error| run(e.to_string());
        let outputs = self
            .decoder
            .run(ort::inputs![
                "image_embeddings" => TensorRef::from_array_view(emb.view()).map_err(t)?,
                "point_coords" => TensorRef::from_array_view(coords.view()).map_err(t)?,
                "point_labels" => TensorRef::from_array_view(labels.view()).map_err(t)?,
                "mask_input" => TensorRef::from_array_view(mask_input.view()).map_err(t)?,
                "has_mask_input" => TensorRef::from_array_view(has_mask.view()).map_err(t)?,
                "orig_im_size" => TensorRef::from_array_view(size.view()).map_err(t)?,
            ])
            .map_err(t)?;
        let masks = outputs["masks"].try_extract_array::<f32>().map_err(t)?;
        let iou = outputs["iou_predictions"].try_extract_array::<f32>().map_err(t)?;
        let shape = masks.shape().to_vec();
        if shape.len() != 4 || shape[2] != h as usize || shape[3] != w as usize || shape[1] == 0 {
            return Err(run(format!("masks has shape {shape:?}, expected [1, M, {h}, {w}]")));
        }
        let best =
            iou.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i).unwrap_or(0).min(shape[1] - 1);
        let plane = masks.index_axis(ndarray::Axis(0), 0);
        let m = plane.index_axis(ndarray::Axis(0), best);
        Ok(m.iter().map(|&v| u8::from(v > 0.0)).collect())
    }

    /// The teacher's mask for one labelled image.
    pub fn mask(&mut self, l: &Labelled) -> Result<Mask> {
        let rgb =
            image::open(&l.image).with_context(|| format!("cannot decode image {}", l.image.display()))?.to_rgb8();
        let (w, h) = rgb.dimensions();
        let (emb, scale) = self.embed(&rgb)?;
        let mut seed = self.cfg.seed;
        for b in l.name.bytes() {
            seed = seed.wrapping_mul(31).wrapping_add(b as u64);
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut out = vec![0u8; (w * h) as usize];
        let k = self.cfg.prompts.max(1);
        for b in &l.boxes {
            let mut votes = vec![0u16; out.len()];
            for i in 0..k {
                let pb = if i == 0 { *b } else { jittered(b, self.cfg.jitter, &mut rng) };
                for (v, m) in votes.iter_mut().zip(self.prompt(&emb, scale, &pb, (w, h))?) {
                    *v += m as u16;
                }
            }
            let (mx, my) = (self.cfg.margin * (b.x1 - b.x0), self.cfg.margin * (b.y1 - b.y0));
            let (x0, y0) = ((b.x0 - mx).floor().max(0.0) as u32, (b.y0 - my).floor().max(0.0) as u32);
            let (x1, y1) = (((b.x1 + mx).ceil() as u32).min(w), ((b.y1 + my).ceil() as u32).min(h));
            for y in y0..y1 {
                for x in x0..x1 {
                    let i = (y * w + x) as usize;
                    if 2 * votes[i] as usize > k {
                        out[i] = 1;
                    }
                }
            }
        }
        Ok(Mask { width: w, height: h, data: out })
    }
}
