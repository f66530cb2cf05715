//! `smoke_seg_fuse`: fuses the world bearings of several smoke_seg nodes into `/fire_locations`.
//! A thin binary over `smoke_seg_node::fuse_node`.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use smoke_seg_node::fuse_node::{run, FuseNodeConfig, FUSE_PARAMETERS};
use smoke_seg_node::logging;

const HELP: &str = "smoke_seg_fuse: fuses the plume bearings of several vehicles' smoke_seg nodes into fire locations

USAGE:
    smoke_seg_fuse [--ros-args [-r __ns:=NS] [-r __node:=NAME] [-p name:=value] [--log-level LEVEL] ...]

Subscribes to each of bearing_topics (smoke_seg_msgs/SmokeBearingArray, a smoke_seg_node's
~/bearings), publishes /fire_locations (smoke_seg_msgs/SmokeLocationArray).

PARAMETERS (-p name:=value):";

fn main() -> ExitCode {
    let args = match logging::start(std::env::args().skip(1), "smoke_seg_fuse") {
        Ok(a) => a,
        Err(e) => {
            eprintln!("smoke_seg_fuse: {e}");
            return ExitCode::from(2);
        }
    };
    if args.help {
        println!("{HELP}");
        for (name, default, doc) in FUSE_PARAMETERS {
            println!("    {name:<16} (default {default}) {doc}");
        }
        return ExitCode::SUCCESS;
    }
    let cfg = match FuseNodeConfig::from_args(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("smoke_seg_fuse: {e:#}");
            return ExitCode::from(2);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)) {
        eprintln!("smoke_seg_fuse: installing the SIGINT/SIGTERM handler: {e}");
        return ExitCode::FAILURE;
    }
    match run(&cfg, &stop) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smoke_seg_fuse: {e:#}");
            ExitCode::FAILURE
        }
    }
}
