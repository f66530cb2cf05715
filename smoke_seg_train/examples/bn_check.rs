//! Diagnostic: a checkpoint's smoke probability inside and outside teacher masks, with batch
//! statistics (train mode) and running statistics (eval mode).
use smoke_seg_train::commands::load_network;
use smoke_seg_train::train::samples::{batch, load_distillation};
use tch::Kind;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let (_vs, net, _) = load_network(std::path::Path::new(&a[1]), None, true)?;
    let names: Vec<String> = std::fs::read_to_string(&a[2])?.lines().skip(1).map(|l| l.split(',').next().unwrap_or_default().to_string()).take(8).collect();
    let (items, _) = load_distillation(&names, std::path::Path::new(&a[3]), std::path::Path::new(&a[4]));
    let samples: Vec<_> = items.iter().map(|i| i.sample.clone()).collect();
    let b = batch(&samples, false);
    for train in [true, false] {
        let out = tch::no_grad(|| net.forward(&b.images, train));
        let s = b.images.size();
        let p = out.logit.upsample_bilinear2d([s[2], s[3]], false, None, None).sigmoid();
        let inside = (&p * &b.masks).sum(Kind::Float).double_value(&[]) / b.masks.sum(Kind::Float).double_value(&[]);
        let neg: tch::Tensor = 1.0 - &b.masks;
        let outside = (&p * &neg).sum(Kind::Float).double_value(&[]) / neg.sum(Kind::Float).double_value(&[]);
        println!("train-mode BN {train}: mean prob inside masks {inside:.4}, outside {outside:.4}, logit mean {:.3} std {:.3}", out.logit.mean(Kind::Float).double_value(&[]), out.logit.std(true).double_value(&[]));
    }
    Ok(())
}
