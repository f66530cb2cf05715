//! Inference shared by everything that runs a smoke model: the ROS node, bag replay and
//! evaluation. No DDS and no libtorch here.
//!
//! * [`runtime`]: finds and loads ONNX Runtime 1.31 (`libonnxruntime.so.1.31.1`) at run time.
//! * [`model`]: an exported PIDNet (`image` -> `smoke_prob`) with its metadata.

pub mod model;
pub mod runtime;

pub use model::{ModelError, ModelInfo, SmokeModel};
pub use runtime::{init_runtime, Runtime, RuntimeError, SessionConfig};
