//! `smoke_seg_node`: a thin binary over the `smoke_seg_node` library.

use std::process::ExitCode;

use smoke_seg_core::messages::Output;
use smoke_seg_core::params::{parameter_table, NodeConfig};
use smoke_seg_node::logging;

const HELP: &str = "smoke_seg_node: ROS 2 wildfire smoke segmentation (an exported smoke_seg model in ONNX Runtime;
embedded: EfficientNet-Lite0 + FPN, the default, fp32 or -p precision:=int8, and the method's PIDNet-S: -p model:=pidnet_s)

USAGE:
    smoke_seg_node [--print-params | --params-markdown] [--ros-args [-r from:=to] [-p name:=value] [--params-file FILE]
                   [--log-level LEVEL] [--log-level NAME:=LEVEL] ...]

Subscribes to camera images (image_topics: sensor_msgs/Image; compressed_topics:
sensor_msgs/CompressedImage) and publishes the OUTPUTS below, ~/label_info and /diagnostics; the
pose_source (NavSatFix + Imu/QuaternionStamped, or Odometry/PoseStamped) locates the fires. Default
input names are relative (image_raw under the node's namespace); with several inputs each one's
outputs are under ~/<input name>/. use_sim_time stamps with /clock.

OPTIONS:
    --print-params    print the validated parameters as JSON and exit
    --params-markdown print the parameter table as Markdown (the README's) and exit
    -h, --help        this help
    -V, --version     version

LOGS: the node's messages at INFO, its dependencies at WARN. --log-level LEVEL (debug, info, warn,
error, fatal) sets the node's; --log-level NAME:=LEVEL one logger's (rustdds, ros2_client, ort, or
the node's name). RUST_LOG, when set, replaces both.

OUTPUTS (each input's):";

/// The parameters' heading of the help.
const PARAMETERS: &str = "PARAMETERS (-p name:=value, or a --params-file in the ros__parameters format):";

pub fn main() -> ExitCode {
    let args = match logging::start(std::env::args().skip(1), "smoke_seg_node") {
        Ok(a) => a,
        Err(e) => {
            eprintln!("smoke_seg_node: {e}");
            return ExitCode::from(2);
        }
    };
    if args.help {
        println!("{HELP}");
        for o in Output::ALL {
            println!("    ~/{:<18} {} ({})", o.name(), o.type_name(), o.about());
        }
        println!("\n{PARAMETERS}");
        for (name, default, doc) in parameter_table() {
            println!("    {name:<20} (default {default}) {doc}");
        }
        return ExitCode::SUCCESS;
    }
    if args.params_markdown {
        print!("{}", smoke_seg_core::params::markdown_table());
        return ExitCode::SUCCESS;
    }
    if args.version {
        println!("smoke_seg_node {}", env!("CARGO_PKG_VERSION"));
        return ExitCode::SUCCESS;
    }
    let cfg = match NodeConfig::from_args(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("smoke_seg_node: {e}");
            return ExitCode::from(2);
        }
    };
    if args.print_params {
        match serde_json::to_string_pretty(&cfg) {
            Ok(s) => println!("{s}"),
            Err(e) => eprintln!("smoke_seg_node: {e}"),
        }
        return ExitCode::SUCCESS;
    }
    match smoke_seg_node::node::run(cfg) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smoke_seg_node: {e:#}");
            ExitCode::FAILURE
        }
    }
}
