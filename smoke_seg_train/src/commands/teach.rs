//! `teach` (boxes to pseudo-masks with a chosen teacher) and `teacher-report` (a teacher's masks
//! against the human masks): their flags and their bodies, checks included.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct TeachArgs {
    /// box (filled boxes), boxsup (a box-supervised PIDNet-M/L: --checkpoint) or sam
    /// (box-prompted Segment Anything in ONNX: --sam-encoder, --sam-decoder).
    #[arg(long, default_value = "box")]
    teacher: String,
    /// Folder of Pascal VOC XML files.
    #[arg(long)]
    boxes: PathBuf,
    /// Folder of the images the boxes refer to.
    #[arg(long)]
    images: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// boxsup: the trained teacher (best.safetensors of `train --boxes`).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// boxsup: share of a box the network must fill, else the box is used.
    #[arg(long, default_value_t = crate::teach::boxsup::BoxSupConfig::default().min_fill)]
    min_fill: f32,
    /// boxsup: probability above which a pixel is smoke.
    #[arg(long, default_value_t = crate::teach::boxsup::BoxSupConfig::default().threshold)]
    boxsup_threshold: f32,
    /// boxsup: smallest side of the window the network sees around each box (whole frames:
    /// at least the image's larger side).
    #[arg(long, default_value_t = crate::teach::boxsup::BoxSupConfig::default().min_window)]
    window: u32,
    /// sam: the image encoder and prompt decoder ONNX files.
    #[arg(long)]
    sam_encoder: Option<PathBuf>,
    #[arg(long)]
    sam_decoder: Option<PathBuf>,
    /// sam: margin around each box (share of its size) its mask is clipped to.
    #[arg(long, default_value_t = crate::teach::sam::SamConfig::default().margin)]
    margin: f32,
    /// sam: prompts per box; above 1, corners are jittered and pixels take the majority vote.
    #[arg(long, default_value_t = crate::teach::sam::SamConfig::default().prompts)]
    prompts: usize,
    /// sam: largest corner shift of a jittered prompt (share of the box size).
    #[arg(long, default_value_t = crate::teach::sam::SamConfig::default().jitter)]
    jitter: f32,
    /// libonnxruntime.so.1.31.1 to load (default: ORT_DYLIB_PATH, then the setup's copy).
    #[arg(long)]
    ort_path: Option<PathBuf>,
    /// boxsup: also write the network's probabilities inside the boxes to --out/soft/ (for
    /// `train --soft-targets`).
    #[arg(long)]
    soft: bool,
    /// boxsup: test-time augmentation, the mean probability over the window, its mirror image
    /// and both at 1.5 times the size (four passes).
    #[arg(long)]
    tta: bool,
    /// boxsup: weight of a colour model per box (smoke and background colour histograms of the
    /// window) added to the network's log-odds inside the box; 0 turns it off.
    #[arg(long, default_value_t = crate::teach::boxsup::BoxSupConfig::default().colour)]
    colour: f32,
    /// boxsup: weight of a local CRF per box (mean-field steps tying like-coloured neighbours'
    /// labels) on the network's log-odds inside the box, after --colour; 0 turns it off.
    #[arg(long, default_value_t = crate::teach::boxsup::BoxSupConfig::default().crf)]
    crf: f32,
    /// boxsup: where the network runs (sam runs in ONNX Runtime on the CPU).
    #[arg(long, value_enum, default_value_t)]
    device: crate::device::DeviceChoice,
}

#[derive(clap::Args)]
pub struct TeacherReportArgs {
    #[arg(long)]
    masks_dir: PathBuf,
    /// Human masks: a folder with masks/ and index.csv (image, source, view).
    #[arg(long)]
    human: PathBuf,
    /// Only the validation views of a training run (its split.json), with views.csv.
    #[arg(long, requires = "views")]
    split: Option<PathBuf>,
    #[arg(long)]
    views: Option<PathBuf>,
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overlay gallery PNG (teacher mask red, human outline green).
    #[arg(long)]
    gallery: Option<PathBuf>,
    /// Image folders for the gallery (default: <human>/images and ../afm/images beside it).
    #[arg(long)]
    images: Vec<PathBuf>,
}

pub fn teach(args: TeachArgs) -> Result<()> {
    let TeachArgs {
        teacher,
        boxes,
        images,
        out,
        checkpoint,
        min_fill,
        boxsup_threshold,
        window,
        sam_encoder,
        sam_decoder,
        margin,
        prompts,
        jitter,
        ort_path,
        soft,
        tta,
        colour,
        crf,
        device,
    } = args;
    let device = device.resolve()?;
    if soft && teacher != "boxsup" {
        anyhow::bail!("--soft writes a network's probabilities: it takes --teacher boxsup, not {teacher}");
    }
    use crate::teach;
    let (labelled, skipped) = crate::data::boxes::read_voc_dir(&boxes, &images, "smoke")?;
    for s in &skipped {
        eprintln!("warning: {s}");
    }
    let s = match teacher.as_str() {
        "box" => teach::teach(&labelled, &out, |l| Ok(teach::box_mask(l).into()), false, true)?,
        "boxsup" => {
            let ck = checkpoint.context(
                "--teacher boxsup needs --checkpoint (best.safetensors of `smoke_seg_train train --boxes ...`)",
            )?;
            let t = teach::boxsup::BoxSupTeacher::load(
                &ck,
                teach::boxsup::BoxSupConfig {
                    min_fill,
                    threshold: boxsup_threshold,
                    min_window: window,
                    tta,
                    colour,
                    crf,
                },
                device,
            )?;
            teach::teach(&labelled, &out, |l| t.mask_and_probs(l), soft, true)?
        }
        "sam" => {
            let (Some(enc), Some(dec)) = (sam_encoder, sam_decoder) else {
                anyhow::bail!("--teacher sam needs --sam-encoder and --sam-decoder (README: SAM teacher)");
            };
            let cfg = teach::sam::SamConfig { margin, prompts, jitter, seed: 0 };
            let mut t = teach::sam::SamTeacher::load(&enc, &dec, ort_path.as_deref(), cfg)?;
            teach::teach(&labelled, &out, |l| t.mask(l).map(Into::into), false, true)?
        }
        other => anyhow::bail!("unknown teacher {other:?} (available: box, boxsup, sam)"),
    };
    for sk in &s.skipped {
        eprintln!("warning: {sk}");
    }
    println!(
        "teach ({teacher}): {} masks written, {} already there, {} label files and {} images skipped; masks in {}",
        s.written,
        s.kept,
        skipped.len(),
        s.skipped.len(),
        out.display()
    );
    Ok(())
}

pub fn teacher_report(args: TeacherReportArgs) -> Result<()> {
    let TeacherReportArgs { masks_dir, human, split, views, json, gallery, images } = args;
    let only = match (&split, &views) {
        (Some(s), Some(v)) => Some(crate::teach::validation_names(s, v)?),
        _ => None,
    };
    let mut r = crate::teach::report(&masks_dir, &human, only.as_ref())?;
    if let Some(s) = &split {
        r["split"] = serde_json::json!({ "split_file": s, "validation_images": only.as_ref().map(|o| o.len()) });
    }
    let text = serde_json::to_string_pretty(&r)?;
    println!("{text}");
    if let Some(p) = json {
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(g) = gallery {
        let dirs = if images.is_empty() { vec![human.join("images"), human.join("../afm/images")] } else { images };
        let n = crate::teach::report_gallery(&masks_dir, &human, &dirs, only.as_ref(), 24, &g)?;
        eprintln!("wrote {} ({n} images)", g.display());
    }
    Ok(())
}
