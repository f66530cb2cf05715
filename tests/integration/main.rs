//! Integration tests: smoke_seg against real ROS 2 tools and recorded data.
//! Shared helpers live in `smoke_seg_tests` (tests/src/lib.rs); Python peers in tests/py/.

mod bags;
mod golden_cdr;
mod launch;
mod node_dds;
mod node_params;
mod security;
