//! `smoke_seg_node` built with DDS-Security (`--features security`) under a name of its own, so
//! that a secured build shares the workspace's target directory without replacing the default
//! `smoke_seg_node` there (the tests run both).

#[path = "../main.rs"]
mod node;

fn main() -> std::process::ExitCode {
    node::main()
}
