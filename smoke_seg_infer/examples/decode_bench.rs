//! A camera frame's CPU work before inference, three ways, side by side in one run: the `image`
//! crate's whole-frame JPEG decode, libjpeg-turbo's whole-frame decode, and what the node does
//! (libjpeg-turbo's DCT-scaled decode where the frame is at least twice the model input, else
//! the first) — each followed by the pre-processing to the model input. `cargo run --release -p smoke_seg_infer --example decode_bench -- JPEG H W ROUNDS`
//! prints one JSON line per way: median milliseconds of decode and of pre-processing.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use smoke_seg_infer::decode::{pixels_from_bytes, InputLimits, Pixels};
use smoke_seg_infer::preprocess::{preprocess, IMAGENET_MEAN, IMAGENET_STD};

type Decoder = fn(&[u8], (usize, usize)) -> Result<Pixels<'static>, Box<dyn std::error::Error>>;

fn image_crate(data: &[u8], _: (usize, usize)) -> Result<Pixels<'static>, Box<dyn std::error::Error>> {
    let rgb = image::load_from_memory_with_format(data, image::ImageFormat::Jpeg)?.into_rgb8();
    Ok(Pixels::rgb8(rgb.width() as usize, rgb.height() as usize, rgb.into_raw()))
}

fn turbo_whole(data: &[u8], _: (usize, usize)) -> Result<Pixels<'static>, Box<dyn std::error::Error>> {
    let img = turbojpeg::decompress(data, turbojpeg::PixelFormat::RGB)?;
    Ok(Pixels::rgb8(img.width, img.height, img.pixels))
}

fn node(data: &[u8], at_least: (usize, usize)) -> Result<Pixels<'static>, Box<dyn std::error::Error>> {
    Ok(pixels_from_bytes(data, "jpeg", &InputLimits::default(), Some(at_least))?)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() != 4 {
        return Err("usage: decode_bench JPEG HEIGHT WIDTH ROUNDS".into());
    }
    let data = std::fs::read(&a[0])?;
    let (h, w, rounds): (usize, usize, usize) = (a[1].parse()?, a[2].parse()?, a[3].parse()?);
    let ways: [(&str, Decoder); 3] =
        [("image_crate_whole", image_crate), ("turbojpeg_whole", turbo_whole), ("node", node)];
    let mut times: Vec<(Vec<f64>, Vec<f64>)> = ways.iter().map(|_| (Vec::new(), Vec::new())).collect();
    let mut decoded = Vec::new();
    // Alternate the ways within each round so that they share the machine's state alike.
    for round in 0..=rounds {
        for (i, (_, decode)) in ways.iter().enumerate() {
            let t0 = Instant::now();
            let px = decode(&data, (w, h))?;
            let t1 = Instant::now();
            let x = preprocess(&px, h, w, IMAGENET_MEAN, IMAGENET_STD);
            let t2 = Instant::now();
            if round > 0 {
                times[i].0.push((t1 - t0).as_secs_f64() * 1e3);
                times[i].1.push((t2 - t1).as_secs_f64() * 1e3);
            } else {
                decoded.push(((px.width, px.height), x));
            }
        }
    }
    for (i, (name, _)) in ways.iter().enumerate() {
        let ((dw, dh), x) = &decoded[i];
        // How far the model input moves from the image crate's whole-frame path (mean |Δ| in
        // normalised units; 1 unit is about 57 grey levels).
        let diff = (x - &decoded[0].1).mapv(f32::abs).mean().unwrap_or(f32::NAN);
        let (dec, pre) = (median(times[i].0.clone()), median(times[i].1.clone()));
        println!(
            "{{\"way\": \"{name}\", \"decoded\": \"{dw}x{dh}\", \"decode_ms\": {dec:.2}, \"preprocess_ms\": {pre:.2}, \
             \"total_ms\": {:.2}, \"input_mean_abs_diff\": {diff:.4}}}",
            dec + pre
        );
    }
    Ok(())
}
