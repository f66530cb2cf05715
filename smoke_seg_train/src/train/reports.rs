//! What a run writes for people after each epoch: metrics.csv, per_view.csv, thresholds.csv,
//! timing.csv and curves.png; and `--show-augment`'s grid.

use std::path::Path;

use anyhow::{Context, Result};
use rand::SeedableRng;

use super::augment::{self, Op};
use super::config::TrainConfig;
use super::rows::{csv_header, csv_line, has_sweep, per_view_csv, thresholds_csv, write_atomic, EpochRow};
use super::run_data::load_data;
use super::samples::{draw_sample, CropConfig};
use super::trainer::Trainer;
use crate::pictures::{line_chart, save_png, Series};

impl Trainer {
    pub(super) fn write_reports(&self, timing: &[(usize, f64, f64)]) -> Result<()> {
        let Some(first) = self.rows.first() else { return Ok(()) };
        let sweep = has_sweep(&self.rows);
        let mut text = csv_header(first, sweep) + "\n";
        for r in &self.rows {
            text += &(csv_line(r, sweep) + "\n");
        }
        write_atomic(&self.cfg.out.join("metrics.csv"), &text)?;
        write_atomic(&self.cfg.out.join("per_view.csv"), &per_view_csv(&self.rows))?;
        if sweep {
            write_atomic(&self.cfg.out.join("thresholds.csv"), &thresholds_csv(&self.rows))?;
        }
        let timing_path = self.cfg.out.join("timing.csv");
        // an unreadable history is an error, never replaced by an empty one
        let mut t = if timing_path.is_file() {
            std::fs::read_to_string(&timing_path)
                .with_context(|| format!("reading {} (move it aside to start a new one)", timing_path.display()))?
        } else {
            "epoch,seconds,images_per_second\n".into()
        };
        for (e, s, ips) in timing {
            t += &format!("{e},{s:.1},{ips:.2}\n");
        }
        write_atomic(&timing_path, &t)?;
        let x = |f: &dyn Fn(&EpochRow) -> Option<f64>| {
            self.rows.iter().filter_map(|r| f(r).map(|v| (r.epoch as f64, v))).collect::<Vec<_>>()
        };
        let losses = line_chart(
            "loss",
            "epoch",
            &[
                Series { name: "train", points: x(&|r| Some(r.train_loss)) },
                Series { name: "validation", points: x(&|r| Some(r.val_loss)) },
            ],
            640,
            300,
        );
        let miou = line_chart(
            "validation mIoU",
            "epoch",
            &[
                Series { name: "vs teacher masks", points: x(&|r| Some(r.val_teacher.miou)) },
                Series { name: "vs human masks", points: x(&|r| r.val_human.as_ref().map(|h| h.miou)) },
            ],
            640,
            300,
        );
        let mut sheet = image::RgbImage::from_pixel(640, 600, image::Rgb([255, 255, 255]));
        image::imageops::replace(&mut sheet, &losses, 0, 0);
        image::imageops::replace(&mut sheet, &miou, 0, 300);
        save_png(&sheet, &self.cfg.out.join("curves.png"))
    }
}

/// `--show-augment N`: a grid of N augmented training samples (mask red, boundary green).
pub fn show_augment(cfg: &TrainConfig, n: usize, out: &Path) -> Result<()> {
    let data = load_data(cfg)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let crop = CropConfig { size: cfg.crop, anchored: cfg.anchored };
    let ops: &[Op] = if cfg.is_boxsup() { &Op::BOX_SAFE } else { &Op::ALL };
    let mut tiles = Vec::new();
    for i in 0..n {
        let item = &data.train[i % data.train.len()];
        let s = draw_sample(item, &crop, &[], false, &mut rng);
        let (s, op) = augment::augment(s, ops, &mut rng);
        let mut img = crate::pictures::overlay(&s.image, Some(s.mask.as_raw()), None);
        for (p, b) in img.pixels_mut().zip(s.boundary.pixels()) {
            if b.0[0] != 0 {
                p.0 = [0, 255, 0];
            }
        }
        tiles.push((img, op.map(|o| format!("{o:?}")).unwrap_or_default().to_string()));
    }
    let (w, h) = tiles.first().map(|t| t.0.dimensions()).unwrap_or((64, 64));
    let scale = (240.0 / w.max(h) as f32).min(1.0);
    let sheet = crate::pictures::gallery(&tiles, 6, (w as f32 * scale) as u32, (h as f32 * scale) as u32);
    save_png(&sheet, out)
}
