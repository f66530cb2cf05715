//! Writes each fuzz target's seeds into `DIR/<target>/seed-<n>` (the corpus `make fuzz` starts
//! from), or lists the targets with `--list`.

use std::path::PathBuf;

fn main() -> std::io::Result<()> {
    let arg = std::env::args().nth(1).unwrap_or_default();
    if arg == "--list" || arg.is_empty() {
        for (name, _) in smoke_seg_fuzz::TARGETS {
            println!("{name}");
        }
        return Ok(());
    }
    let dir = PathBuf::from(arg);
    for (name, _) in smoke_seg_fuzz::TARGETS {
        let d = dir.join(name);
        std::fs::create_dir_all(&d)?;
        for (i, s) in smoke_seg_fuzz::seeds(name).iter().enumerate() {
            std::fs::write(d.join(format!("seed-{i:03}")), s)?;
        }
    }
    Ok(())
}
