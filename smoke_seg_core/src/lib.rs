//! The smoke_seg node's pipeline without DDS: everything the node, replay, alert-eval and the
//! bag tools share, run and tested without a participant. Its errors are `thiserror` enums.
//!
//! * [`ros_args`]: the ROS command line, raw.
//! * [`params`]: every parameter, validated into a [`params::NodeConfig`].
//! * [`clock`]: the node's time: the system clock, or `/clock` with `use_sim_time`.
//! * [`default_model`]: the shipped models, embedded, and the configured model opened.
//! * [`sync`]: locks that outlive a panicking holder.
//! * [`pipeline`]: latest-wins slots between stages, counters for `/diagnostics`.
//! * [`health`]: the `/diagnostics` levels from a recent window (STALE inputs, ERROR, WARN).
//! * [`lifecycle`]: the managed node's state machine.
//! * [`frame`]: one frame after inference to its messages (node and replay share it).
//! * [`messages`]: the output messages of one processed frame, and the list of outputs.
//! * [`tf`]: `/tf_static` and `/tf`, and each camera's mounting from them.
//! * [`locate`]: the vehicle's pose at each image, bearings and located fires.
//! * [`fuse`]: several vehicles' bearings fused into fires.
//! * [`map`]: the map picture and GeoJSON of a geolocation.
//! * [`bag`]: rosbag2/MCAP bags, read and written.
//! * [`from_images`]: an image folder into a bag.
//! * [`replay`]: a bag through the node's pipeline into a bag.
//! * [`alert_eval`]: the alert on recorded fires, and its settings swept.

pub mod alert_eval;
pub mod bag;
pub mod clock;
pub mod default_model;
pub mod frame;
pub mod from_images;
pub mod fuse;
pub mod health;
pub mod lifecycle;
pub mod locate;
pub mod map;
pub mod messages;
pub mod params;
pub mod pipeline;
pub mod replay;
pub mod ros_args;
pub mod sync;
pub mod tf;
