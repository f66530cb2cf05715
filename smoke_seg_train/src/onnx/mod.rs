//! ONNX export of PIDNet's inference path, written in pure Rust with `onnx-protobuf`.

pub mod export;
pub mod graph;

pub use export::{export_pidnet, write_model, ExportOptions, INPUT_NAME, OUTPUT_NAME};
pub use graph::{OnnxError, OnnxResult, Precision};
