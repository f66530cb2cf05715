//! A checkpoint's predictions on the same images in inference mode (running BatchNorm
//! statistics) and in training mode (each batch's own statistics), and its BatchNorm statistics:
//! where a network that learns shows nothing at validation, this tells a train/eval difference
//! from a network that predicts nothing in training too.
//!
//! `cargo run --example bn_probe -- CHECKPOINT IMAGE...` (images at their own size, one batch);
//! with `BN_PROBE_PNG=DIR`, each image beside its inference-mode probability (grey) goes to
//! `DIR/probe_<i>.png`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use smoke_seg_train::commands::load_network;
use tch::{Kind, Tensor};

fn main() -> Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let Some((ckpt, images)) = args.split_first() else { bail!("usage: bn_probe CHECKPOINT IMAGE...") };
    let (vs, net, _) = load_network(ckpt, None, false)?;
    let mut data = Vec::new();
    let mut size = None;
    for p in images {
        let img = image::open(p).with_context(|| format!("reading {}", p.display()))?.to_rgb8();
        let (w, h) = img.dimensions();
        if size.is_some_and(|s| s != (w, h)) {
            bail!("{}: every image must have the first one's size", p.display());
        }
        size = Some((w, h));
        smoke_seg_infer::preprocess::normalise_rgb_into(img.as_raw(), w as usize, h as usize, &mut data);
    }
    let (w, h) = size.context("no image")?;
    let x = Tensor::from_slice(&data).view([images.len() as i64, 3, i64::from(h), i64::from(w)]);
    let report = |what: &str, train: bool| {
        let p = tch::no_grad(|| net.forward(&x, train).logit.sigmoid());
        let above = p.gt(0.5).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        println!(
            "{what}: probability max {:.4} mean {:.4}, share above 0.5 {:.5}",
            p.max().double_value(&[]),
            p.mean(Kind::Float).double_value(&[]),
            above
        );
    };
    report("inference mode (running statistics)", false);
    if let Some(dir) = std::env::var_os("BN_PROBE_PNG").map(PathBuf::from) {
        write_pictures(&dir, images, &tch::no_grad(|| net.forward(&x, false).logit.sigmoid()), (w, h))?;
    }
    // the BatchNorms' running statistics, before the training-mode pass moves them
    let mut stats: Vec<(String, f64, f64)> = vs
        .variables()
        .into_iter()
        .filter(|(n, _)| n.ends_with(".running_var"))
        .map(|(n, v)| {
            let mean =
                vs.variables().get(&n.replace("running_var", "running_mean")).map(|m| m.abs().max().double_value(&[]));
            (n, v.min().double_value(&[]), mean.unwrap_or(f64::NAN))
        })
        .collect();
    stats.sort_by(|a, b| a.1.total_cmp(&b.1));
    for (n, var_min, mean_max) in stats.iter().take(8) {
        println!("  smallest running_var {var_min:.3e} (|running_mean| max {mean_max:.3e}): {n}");
    }
    report("training mode (batch statistics)", true);
    Ok(())
}

/// Each image beside its probability map (upsampled to the image's size, 0..1 as black..white).
fn write_pictures(dir: &std::path::Path, images: &[PathBuf], prob: &Tensor, (w, h): (u32, u32)) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let up = prob.upsample_bilinear2d([i64::from(h), i64::from(w)], false, None, None);
    for (i, p) in images.iter().enumerate() {
        let img = image::open(p)?.to_rgb8();
        let map: Vec<f32> = Vec::<f32>::try_from(up.get(i as i64).flatten(0, -1))?;
        let mut out = image::RgbImage::new(w * 2, h);
        image::imageops::replace(&mut out, &img, 0, 0);
        for (k, v) in map.iter().enumerate() {
            let g = (v.clamp(0.0, 1.0) * 255.0) as u8;
            out.put_pixel(w + (k as u32 % w), k as u32 / w, image::Rgb([g, g, g]));
        }
        let path = dir.join(format!("probe_{i}.png"));
        out.save(&path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
