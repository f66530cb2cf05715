//! Inference shared by everything that runs a smoke model: the ROS node, bag replay and
//! evaluation. No DDS and no libtorch here; each stage is a plain function, testable on its own.
//!
//! * [`runtime`]: finds and loads ONNX Runtime 1.31 (`libonnxruntime.so.1.31.1`) at run time.
//! * [`contract`]: the model contract: I/O names and every `smoke_seg.*` metadata key, checked.
//! * [`model`]: an exported model (PIDNet or EfficientNet-Lite + FPN; `image` -> `smoke_prob`)
//!   with its metadata.
//! * [`camera`]: camera models (intrinsics, distortion, rectification) for bearings.
//! * [`decode`]: camera messages (Image, CompressedImage) to pixels, bad input by kind.
//! * [`encodings`]: raw image encodings (YUV, Bayer, 16-bit) converted as OpenCV does.
//! * [`files`]: atomic writes, image files, FIgLib frame names (shared by every crate above).
//! * [`preprocess`]: pixels to the normalised model input.
//! * [`postprocess`]: probabilities to mask, regions and plume base.
//! * [`scenery`]: where a camera's detections habitually are, and when its view moved.
//! * [`temporal`]: tracks of regions across frames, k-of-n confirmation, novelty and the alert.
//! * [`overlay`]: the mask tinted over the image, boxes drawn.
//! * [`sheet`]: contact sheets (tiles with captions) and bitmap text.

pub mod camera;
pub mod contract;
pub mod decode;
pub mod encodings;
pub mod files;
pub mod model;
pub mod overlay;
pub mod postprocess;
pub mod preprocess;
pub mod runtime;
pub mod scenery;
pub mod sheet;
pub mod temporal;

pub use model::{ModelError, ModelInfo, SmokeModel};
pub use runtime::{init_runtime, ExecutionProvider, Runtime, RuntimeError, SessionConfig};
