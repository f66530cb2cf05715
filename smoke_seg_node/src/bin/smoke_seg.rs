//! `smoke_seg`: bag tools over the node's own pipeline: replay, alert-eval, play, bag from-images.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use smoke_seg_core::params::NodeConfig;

#[derive(Parser)]
#[command(
    name = "smoke_seg",
    version,
    about = "smoke_seg bag tools: replay bags through the detector, play them on DDS, build them from images"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The leave-one-scene-out grid's values; each parameter's own value is always in it.
#[derive(clap::Args, Debug)]
struct GridArgs {
    /// The grid's alert_min_score values.
    #[arg(long, value_delimiter = ',')]
    grid_min_score: Vec<f32>,
    /// The grid's alert_min_novelty values.
    #[arg(long, value_delimiter = ',')]
    grid_min_novelty: Vec<f32>,
    /// The grid's scenery_habit values.
    #[arg(long, value_delimiter = ',')]
    grid_habit: Vec<f32>,
    /// The grid's alert_min_growth values.
    #[arg(long, value_delimiter = ',')]
    grid_min_growth: Vec<u32>,
}

impl From<GridArgs> for smoke_seg_core::alert_eval::GridValues {
    fn from(g: GridArgs) -> Self {
        smoke_seg_core::alert_eval::GridValues {
            min_score: g.grid_min_score,
            min_novelty: g.grid_min_novelty,
            habit: g.grid_habit,
            min_growth: g.grid_min_growth,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run every image of a bag through the node's pipeline into a new bag (inputs + outputs).
    Replay {
        /// rosbag2 bag directory (metadata.yaml + .mcap files) or a bare .mcap file.
        input: PathBuf,
        /// Output bag directory (must not exist or be empty).
        #[arg(long)]
        out: PathBuf,
        /// Exported model (default: the node's model_path parameter).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Which build of the embedded model runs without --model: fp32 (the default) or int8
        /// (the node's precision parameter; `-p model:=pidnet_s` picks the embedded network).
        #[arg(long)]
        precision: Option<String>,
        /// Image topics to run (default: every Image and CompressedImage topic).
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// The node's parameters (same file as the node's --params-file).
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// A node parameter, NAME:=VALUE (as `--ros-args -p`), after the file; repeatable
        /// (e.g. `-p pose_source:=navsat_imu` to locate the fires from the bag's pose topics).
        #[arg(short = 'p', long = "param")]
        params: Vec<String>,
        /// Also write ~/overlay/compressed (JPEG) into the output bag.
        #[arg(long)]
        overlay: bool,
        /// Write one JSON record per frame (stamp, detections, alert) here.
        #[arg(long)]
        timeline: Option<PathBuf>,
        /// Write overlay PNGs of frames with detections into this folder.
        #[arg(long)]
        frames: Option<PathBuf>,
        /// Write a contact sheet PNG of overlays: frames with detections, and (with
        /// --ignition-stamp) the frames from 3 minutes before to 12 minutes after ignition.
        #[arg(long)]
        contact_sheet: Option<PathBuf>,
        /// With a pose_source (-p): write a map picture (PNG) of the camera's track, its
        /// bearings and the fires located here.
        #[arg(long)]
        map: Option<PathBuf>,
        /// Ignition time (stamp, seconds) for the contact sheet's strip.
        #[arg(long)]
        ignition_stamp: Option<f64>,
        /// Replay the bag this many times (soak runs; stamps advance each lap).
        #[arg(long, default_value_t = 1)]
        loops: usize,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// The alert on recorded fires: minutes from ignition to the first alert, the alert
    /// intervals, false alerts per hour and frames with a detection before ignition.
    AlertEval {
        /// Bags (replayed through the node's pipeline) or replay timelines (`--timeline` JSON:
        /// the recorded regions run through the temporal filter again, no model).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Ignition stamp (seconds) of each input, in the same order (one for all when given once).
        #[arg(long, required = true, value_delimiter = ',')]
        ignition: Vec<f64>,
        /// Exported model for bag inputs (default: the embedded one, see --precision).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Which build of the embedded model runs without --model: fp32 (the default) or int8
        /// (`-p model:=pidnet_s` picks the embedded network).
        #[arg(long)]
        precision: Option<String>,
        /// The node's parameters (same file as the node's --params-file).
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// A node parameter, NAME:=VALUE (as `--ros-args -p`), after the file; repeatable.
        #[arg(short = 'p', long = "param")]
        params: Vec<String>,
        /// Also evaluate these alert_min_score values (with the scenery memory off and on).
        #[arg(long, value_delimiter = ',')]
        sweep_min_score: Vec<f32>,
        /// Write the report (and the sweep) as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write the sweep's chart (false alerts per hour against minutes to the first alert) here.
        #[arg(long)]
        curve: Option<PathBuf>,
        /// Write each bag input's timeline here (a folder; `<bag name>.json`), for later sweeps.
        #[arg(long)]
        timelines: Option<PathBuf>,
        /// Leave-one-scene-out: for each input, the setting of the grid (--grid-*) that does best
        /// on the other inputs (fewest false alerts, then missed fires, then broken alerts, then
        /// minutes to the first alert), reported on the input left out.
        #[arg(long)]
        leave_one_out: bool,
        #[command(flatten)]
        grid: GridArgs,
    },
    /// Publish a bag's Image, CompressedImage and CameraInfo messages on DDS at their recorded spacing / rate.
    Play {
        input: PathBuf,
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        #[arg(long = "loop")]
        loop_forever: bool,
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Seconds to wait for subscribers before starting.
        #[arg(long, default_value_t = 5.0)]
        wait: f64,
        /// Also publish the bag's time on /clock (rosgraph_msgs/Clock) at this many Hz, as
        /// `ros2 bag play --clock` does, for nodes with use_sim_time:=true (`--clock` alone: 40 Hz).
        #[arg(long, num_args = 0..=1, default_missing_value = "40", value_name = "HZ")]
        clock: Option<f64>,
    },
    /// Bag building.
    Bag {
        #[command(subcommand)]
        command: BagCommand,
    },
}

#[derive(Subcommand)]
enum BagCommand {
    /// Turn an image folder (a FIgLib sequence, a dataset split) into a rosbag2 bag.
    FromImages {
        dir: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        topic: Option<String>,
        /// Store the files as CompressedImage (as they are) instead of bgr8 Image.
        #[arg(long)]
        compressed: bool,
        #[arg(long)]
        fps: Option<f64>,
        /// Stamps from `<epoch>_...` file names (FIgLib).
        #[arg(long)]
        stamps_from_names: bool,
        #[arg(long, default_value = "camera_optical_frame")]
        frame_id: String,
        /// Keep each image's centre WIDTHxHEIGHT (e.g. 1920x1080 of a FIgLib 1920x1280 frame;
        /// a compressed frame is then re-encoded).
        #[arg(long, value_name = "WxH")]
        crop: Option<String>,
    },
}

/// The node's configuration for a bag tool: its parameter file, then `--model`, `--precision` and
/// `NAME:=VALUE` overrides, checked as the node checks them.
fn node_config(
    params_file: Option<PathBuf>,
    model: Option<PathBuf>,
    precision: Option<String>,
    params: &[String],
) -> Result<NodeConfig> {
    let mut args = smoke_seg_core::ros_args::RosArgs::default();
    args.params_files.extend(params_file);
    if let Some(m) = &model {
        args.params.push(("model_path".into(), m.display().to_string()));
    }
    args.params.extend(precision.map(|p| ("precision".to_string(), p)));
    for p in params {
        let (k, v) = p.split_once(":=").with_context(|| format!("-p {p}: write NAME:=VALUE"))?;
        args.params.push((k.to_string(), v.to_string()));
    }
    Ok(NodeConfig::from_args(&args)?)
}

// One arm per subcommand, each naming its flags into its options: the list is read against
// the `Command` enum above, and splitting it would only scatter that.
#[allow(clippy::too_many_lines)]
fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Replay {
            input,
            out,
            model,
            precision,
            topics,
            params_file,
            params,
            overlay,
            timeline,
            frames,
            contact_sheet,
            map,
            ignition_stamp,
            loops,
            quiet,
        } => {
            let cfg = node_config(params_file, model, precision, &params)?;
            let opts = smoke_seg_core::replay::ReplayOptions {
                input,
                out: out.clone(),
                topics,
                overlay,
                timeline,
                frames_dir: frames,
                loops,
                progress: !quiet,
                contact_sheet,
                ignition: ignition_stamp,
                map,
            };
            let summary = smoke_seg_core::replay::replay(&cfg, &opts)?;
            smoke_seg_core::replay::print_summary(&summary, &out);
            Ok(())
        }
        Command::AlertEval {
            inputs,
            ignition,
            model,
            precision,
            params_file,
            params,
            sweep_min_score,
            json,
            curve,
            timelines,
            leave_one_out,
            grid,
        } => {
            let cfg = node_config(params_file, model, precision, &params)?;
            let opts = smoke_seg_core::alert_eval::EvalOptions {
                inputs,
                ignition,
                sweep_min_score,
                json,
                curve,
                timelines,
                leave_one_out,
                grid: grid.into(),
            };
            Ok(smoke_seg_core::alert_eval::run(&cfg, &opts)?)
        }
        Command::Play { input, rate, loop_forever, topics, wait, clock } => play(smoke_seg_node::play::PlayOptions {
            input,
            rate,
            loop_forever,
            topics,
            wait_for_subscribers: Duration::from_secs_f64(wait.max(0.0)),
            clock_hz: clock,
        }),
        Command::Bag {
            command: BagCommand::FromImages { dir, out, topic, compressed, fps, stamps_from_names, frame_id, crop },
        } => from_images(smoke_seg_core::from_images::FromImagesOptions {
            dir,
            out,
            topic,
            compressed,
            fps,
            stamps_from_names,
            frame_id,
            crop: crop.as_deref().map(smoke_seg_core::from_images::parse_size).transpose()?,
        }),
    }
}

/// `play`, until the bag ends or SIGINT.
fn play(opts: smoke_seg_node::play::PlayOptions) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, std::sync::atomic::Ordering::Relaxed)).context("signal handler")?;
    let n = smoke_seg_node::play::play(&opts, &stop)?;
    println!("published {n} messages");
    Ok(())
}

/// `bag from-images`.
fn from_images(opts: smoke_seg_core::from_images::FromImagesOptions) -> Result<()> {
    let n = smoke_seg_core::from_images::from_images(&opts)?;
    println!("wrote {n} frames to {}", opts.out.display());
    Ok(())
}

pub fn main() -> ExitCode {
    smoke_seg_node::logging::init("warn");
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smoke_seg: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
