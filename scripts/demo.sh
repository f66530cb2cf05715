#!/usr/bin/env bash
# The README's main job. It grows with the project: today it builds the workspace in release
# mode and runs what exists.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo build --release --workspace
./target/release/smoke_seg_node
