//! The node's clock, as rclcpp's `ROS_TIME` clock behaves: the system clock, or, while the
//! built-in `use_sim_time` parameter is true, the newest `/clock` message (`rosgraph_msgs/Clock`,
//! what `ros2 bag play --clock`, `smoke_seg play --clock` and simulators publish), zero before
//! the first one. Every stamp the node makes (diagnostics, `~/label_info`, lifecycle events,
//! `/rosout`) is [`now`]; the stamps of the outputs are the input image's. One clock per process
//! (one node per process), so the log layer reads it too.
//!
//! ros2-client's spinner also subscribes to `/clock`, typed `builtin_interfaces/msg/Time`, which
//! a real `/clock` publisher never matches (docs/ros2.md); its store only holds `use_sim_time`.

use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};

use smoke_seg_msgs::builtin_interfaces::Time;

/// Whether `/clock` is the time, and its newest value (nanoseconds).
struct Clock {
    sim: AtomicBool,
    sim_nanos: AtomicI64,
}

static CLOCK: Clock = Clock { sim: AtomicBool::new(false), sim_nanos: AtomicI64::new(0) };

/// The node's time now.
pub fn now() -> Time {
    if CLOCK.sim.load(Ordering::SeqCst) {
        Time::from_nanos(CLOCK.sim_nanos.load(Ordering::SeqCst))
    } else {
        system_now()
    }
}

/// The system clock, whatever `use_sim_time` says.
pub fn system_now() -> Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// Follows the `use_sim_time` parameter (logged when it changes).
pub fn use_sim_time(on: bool) {
    if CLOCK.sim.swap(on, Ordering::SeqCst) != on {
        tracing::info!(use_sim_time = on, "clock: {}", if on { "/clock (simulated time)" } else { "system time" });
    }
}

/// Whether the node's time is `/clock`'s.
pub fn is_sim_time() -> bool {
    CLOCK.sim.load(Ordering::SeqCst)
}

/// Records a `/clock` message. A clock that goes back (a bag replayed from its start again) is
/// followed, as rclcpp's time source does.
pub fn tick(t: Time) {
    CLOCK.sim_nanos.store(t.as_nanos(), Ordering::SeqCst);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_is_the_newest_clock_message_and_system_time_otherwise() {
        use_sim_time(false);
        let before = system_now().as_nanos();
        assert!(now().as_nanos() >= before, "system time");
        tick(Time { sec: 42, nanosec: 5 });
        assert!(now().as_nanos() >= before, "a /clock message is not the time while use_sim_time is false");
        use_sim_time(true);
        assert!(is_sim_time());
        assert_eq!(now(), Time { sec: 42, nanosec: 5 });
        tick(Time { sec: 7, nanosec: 0 });
        assert_eq!(now(), Time { sec: 7, nanosec: 0 }, "a clock that goes back is followed");
        use_sim_time(false);
        assert!(now().as_nanos() >= before);
    }
}
