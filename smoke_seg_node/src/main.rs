//! `smoke_seg_node`: the ROS 2 smoke segmentation node (work in progress: the pipeline lands with
//! the node issue; until then this binary only describes itself).

fn main() {
    println!(
        "smoke_seg_node {}\n\nROS 2 node: subscribes to camera images, runs PIDNet-S in ONNX Runtime, publishes smoke \
         masks, detections and alerts.\n\nUSAGE:\n    smoke_seg_node [--ros-args ...]\n\nThe inference pipeline is \
         not built yet; see ARCHITECTURE.md.",
        env!("CARGO_PKG_VERSION")
    );
}
