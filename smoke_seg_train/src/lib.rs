//! smoke_seg training: PIDNet S/M/L in tch, checkpoints, and ONNX export.
//!
//! * [`pidnet`]: the network, one file per reference file (`pidnet.py`, `model_utils.py`).
//! * [`checkpoint`]: safetensors checkpoints loaded by reference name, with a report.
//! * [`onnx`]: the inference graph written in pure Rust (BatchNorm folded, opset 17).
//! * [`bench`]: tch against ONNX Runtime on the exported graph.
//! * [`commands`]: the `smoke_seg_train` subcommands, over the modules above.

pub mod bench;
pub mod checkpoint;
pub mod commands;
pub mod onnx;
pub mod pidnet;
