//! ONNX export of the networks' inference paths, written in pure Rust with `onnx-protobuf`.

pub mod export;
pub mod graph;

pub use export::{
    export_classifier, export_net, export_pidnet, write_model, ExportOptions, INPUT_NAME, MEAN, OUTPUT_NAME, STD,
};
pub use graph::{OnnxError, OnnxResult, Precision};
