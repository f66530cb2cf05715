//! ONNX export of the networks' inference paths, written in pure Rust with `onnx-protobuf`, and
//! static int8 quantization of those exports (`quantize`, calibrated by `calibrate`).

pub mod calibrate;
pub mod export;
pub mod quantize;

pub use crate::graph::{OnnxError, OnnxResult, Precision};
pub use export::{
    export_classifier, export_net, export_pidnet, write_model, ExportOptions, INPUT_NAME, MEAN, OUTPUT_NAME, STD,
};
