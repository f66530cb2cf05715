//! The parameters' error and the types of their choices (`execution_provider`, `input_qos`,
//! `model`, `precision`, `pose_source`).

use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("unknown parameter '{name}' (from {origin}); known parameters: {known}")]
    Unknown { name: String, origin: String, known: String },
    #[error("parameter '{name}' (from {origin}) must be {expected}, got {got}")]
    Type { name: String, origin: String, expected: &'static str, got: String },
    #[error("parameter '{name}' (from {origin}) = {value} is out of range: {range}")]
    Range { name: String, origin: String, value: String, range: String },
    #[error("cannot read parameter file {path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("parameter file {path}: {message}")]
    FileFormat { path: PathBuf, message: String },
    #[error("parameter '{name}': {message}")]
    Invalid { name: String, message: String },
}

/// Execution provider for ONNX Runtime.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Provider {
    Cpu,
    Cuda,
    Tensorrt,
}

/// Reliability of the input subscriptions or of the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputQos {
    /// Best effort, volatile, keep last `input_depth` (rclcpp's SensorDataQoS with depth 5).
    SensorData,
    Reliable,
}

/// The networks embedded in the binary (`model`): the shipped default and the method's PIDNet-S.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EmbeddedModel {
    Lite0Fpn,
    PidnetS,
}

/// The two builds of each embedded network (`precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EmbeddedPrecision {
    Int8,
    Fp32,
}

/// Where the vehicle's pose comes from: none (no geolocation), a satellite fix with an
/// orientation (sensor_msgs/Imu or geometry_msgs/QuaternionStamped), or a pose in a local ENU
/// frame at the datum (nav_msgs/Odometry or geometry_msgs/PoseStamped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    None,
    NavsatImu,
    NavsatQuaternion,
    Odometry,
    PoseStamped,
}
