//! smoke_seg training: PIDNet S/M/L and EfficientNet-Lite in tch, checkpoints, and ONNX export.
//!
//! * [`graph`]: the ONNX graph builder (a leaf: the networks write themselves into it).
//! * [`layers`]: convolution, BatchNorm and resize shared by every network, in tch and ONNX.
//! * [`pidnet`]: the network, one file per reference file (`pidnet.py`, `model_utils.py`).
//! * [`effnet`]: EfficientNet-Lite (`model.py`, `utils.py`) and its FPN segmenter.
//! * [`net`]: the architectures a run trains (PIDNet or EfficientNet-Lite + FPN).
//! * [`checkpoint`]: safetensors checkpoints loaded by reference name, with a report.
//! * [`onnx`]: export of the inference graph (BatchNorm folded, opset 17), int8 quantization
//!   and its calibration, over [`graph`].
//! * [`bench`]: tch against ONNX Runtime on the exported graph.
//! * [`data`]: dataset readers (VOC boxes, mask folders, views and splits).
//! * [`eval`]: exported models measured through the node's pre- and post-processing.
//! * [`metrics`]: the method's segmentation metrics.
//! * [`teach`]: teachers that turn boxes into pseudo-masks.
//! * [`train`]: the training loop (distillation and box supervision), losses, augmentation.
//! * [`pictures`]: curves, overlays and galleries as PNG.
//! * [`device`]: `--device auto|cpu|cuda`, resolved to a tch device or an ONNX Runtime provider.
//! * [`commands`]: the `smoke_seg_train` subcommands, over the modules above.

pub mod bench;
pub mod checkpoint;
pub mod commands;
pub mod data;
pub mod device;
pub mod effnet;
pub mod eval;
pub mod graph;
pub mod layers;
pub mod metrics;
pub mod net;
pub mod onnx;
pub mod pictures;
pub mod pidnet;
pub mod teach;
pub mod train;
