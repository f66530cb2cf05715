//! smoke_seg training: PIDNet S/M/L in tch, checkpoints, and ONNX export.
//!
//! * [`pidnet`]: the network, one file per reference file (`pidnet.py`, `model_utils.py`).
//! * [`checkpoint`]: safetensors checkpoints loaded by reference name, with a report.
//! * [`onnx`]: the inference graph written in pure Rust (BatchNorm folded, opset 17).
//! * [`bench`]: tch against ONNX Runtime on the exported graph.
//! * [`data`]: dataset readers (VOC/COCO boxes, mask folders, views and splits).
//! * [`metrics`]: the method's segmentation metrics.
//! * [`teach`]: teachers that turn boxes into pseudo-masks.
//! * [`commands`]: the `smoke_seg_train` subcommands, over the modules above.

pub mod bench;
pub mod checkpoint;
pub mod commands;
pub mod data;
pub mod metrics;
pub mod teach;
pub mod onnx;
pub mod pidnet;
