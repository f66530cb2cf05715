//! A checkpoint's predictions on the same images in inference mode (running BatchNorm
//! statistics) and in training mode (each batch's own statistics), and its BatchNorm statistics:
//! where a network that learns shows nothing at validation, this tells a train/eval difference
//! from a network that predicts nothing in training too.
//!
//! `cargo run --example bn_probe -- CHECKPOINT IMAGE...` (images at their own size, one batch).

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
