//! `smoke_seg` built with DDS-Security (`--features security`) under a name of its own, so that a
//! secured build shares the workspace's target directory without replacing the default
//! `smoke_seg` there (the tests run both).

#[path = "smoke_seg.rs"]
mod bag;

fn main() -> std::process::ExitCode {
    bag::main()
}
