//! `rosgraph_msgs`: the simulated clock that `ros2 bag play --clock` and simulators publish on
//! `/clock`.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

/// `rosgraph_msgs/msg/Clock`: the current time of a simulated (or replayed) clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
ros_message!(Clock, "rosgraph_msgs", "Clock");
