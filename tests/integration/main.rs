//! Integration tests: smoke_seg against real ROS 2 tools and recorded data.
//! Shared helpers live in `smoke_seg_tests` (tests/src/lib.rs); Python peers in tests/py/.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code). A test is as long as the
// story it checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

mod bags;
mod cameras;
mod geolocation;
mod golden_cdr;
mod launch;
mod node_dds;
mod node_params;
mod ros2_cli;
mod security;
