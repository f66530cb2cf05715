//! The smoke_seg ROS 2 node.
//!
//! * [`ros_args`]: the ROS command line, raw.
//! * [`params`]: every parameter, validated into a [`params::NodeConfig`].
//! * [`pipeline`]: latest-wins slots between stages, frames, counters for `/diagnostics`.
//! * [`messages`]: output messages from one processed frame.
//! * [`ros`]: DDS entities and the threads that move frames (the only file that knows DDS).

pub mod messages;
pub mod params;
pub mod pipeline;
pub mod ros;
pub mod ros_args;
