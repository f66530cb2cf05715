//! The smoke_seg ROS 2 node.
//!
//! * [`ros_args`]: the ROS command line, raw.
//! * [`logging`]: ROS 2 log levels (`--log-level`) as `tracing` filters.
//! * [`live_params`]: the parameters on the ROS graph (`ros2 param`), set at run time.
//! * [`param_services`]: the six `rcl_interfaces` parameter services, descriptions and ranges.
//! * [`params`]: every parameter, validated into a [`params::NodeConfig`].
//! * [`pipeline`]: latest-wins slots between stages, frames, counters for `/diagnostics`.
//! * [`health`]: the `/diagnostics` levels from a recent window (STALE inputs, ERROR, WARN).
//! * [`default_model`]: the shipped model, embedded in the binary.
//! * [`frame`]: one frame after inference to its messages (node and replay share it).
//! * [`messages`]: output messages from one processed frame.
//! * [`tf`]: `/tf_static` and `/tf`, and each camera's mounting from them.
//! * [`bag`]: rosbag2/MCAP bags, read and written.
//! * [`clock`]: the node's time: the system clock, or `/clock` with `use_sim_time`.
//! * [`dds`]: the DDS helpers (participant and node, QoS, publishers, subscriptions, services, `/clock`).
//! * [`ros`]: the pipeline's threads that move frames between DDS and `smoke_seg_infer`.
//! * [`managed`]: the lifecycle services ([`lifecycle`]: the state machine without DDS).
//! * [`node`]: the top level, plain or managed, until SIGINT/SIGTERM.
//!
//! Files that know DDS: `dds`, `ros`, `managed`, `param_services`, `live_params`, `logging`
//! (rosout), `security` and `bag_tools` (`play`); the rest (parameters, frames, messages, bags,
//! replay) run without a participant.

pub mod alert_eval;
pub mod bag;
pub mod bag_tools;
pub mod clock;
pub mod dds;
pub mod default_model;
pub mod frame;
pub mod fuse;
pub mod fuse_node;
pub mod health;
pub mod lifecycle;
pub mod live_params;
pub mod locate;
pub mod logging;
pub mod managed;
pub mod map;
pub mod messages;
pub mod node;
pub mod param_services;
pub mod params;
pub mod pipeline;
pub mod replay;
pub mod ros;
pub mod ros_args;
pub mod security;
pub mod sync;
pub mod tf;
