//! The smoke_seg ROS 2 node: the DDS side over [`smoke_seg_core`], which holds everything that
//! runs without a participant (parameters, frames, messages, bags, replay).
//!
//! * [`logging`]: ROS 2 log levels (`--log-level`) as `tracing` filters, and `/rosout`.
//! * [`security`]: DDS-Security from an SROS2 keystore.
//! * [`dds`]: the DDS helpers (participant and node, QoS, publishers, subscriptions, services, `/clock`).
//! * [`live_params`]: the parameters on the ROS graph (`ros2 param`), set at run time.
//! * [`param_services`]: the six `rcl_interfaces` parameter services, descriptions and ranges.
//! * [`ros`]: the pipeline's threads that move frames between DDS and `smoke_seg_infer`.
//! * [`managed`]: the lifecycle services ([`smoke_seg_core::lifecycle`]: the state machine).
//! * [`node`]: the top level, plain or managed, until SIGINT/SIGTERM.
//! * [`fuse_node`]: `smoke_seg_fuse`, several vehicles' bearings into fires.
//! * [`play`]: `smoke_seg play`, a bag onto DDS.

pub mod dds;
pub mod fuse_node;
pub mod live_params;
pub mod logging;
pub mod managed;
pub mod node;
pub mod param_services;
pub mod play;
pub mod ros;
pub mod security;
