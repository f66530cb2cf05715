//! The parameter table: every parameter declared once (name, field, type and range or
//! choices, default, description), the structs it makes ([`Startup`], [`Tunables`],
//! [`Builtin`]), and the checks a value passes on the command line, in a file and from
//! `ros2 param set`. A new parameter is one row here.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_yaml_ng::Value;
use smoke_seg_infer::decode::InputLimits;
use smoke_seg_infer::postprocess::PostConfig;
use smoke_seg_infer::temporal::TemporalConfig;

use super::values::{EmbeddedModel, EmbeddedPrecision, InputQos, ParamError, PoseSource, Provider};

#[derive(Clone, Copy)]
pub(super) enum Kind {
    Bool,
    Int {
        min: i64,
        max: i64,
    },
    Double {
        min: f64,
        max: f64,
    },
    Str,
    /// A string, one of these.
    Choice(&'static [&'static str]),
    StrList,
}

pub(super) struct Def {
    pub(super) name: &'static str,
    pub(super) kind: Kind,
    pub(super) default: DefaultValue,
    pub(super) doc: &'static str,
}

/// A parameter's default: YAML written in the table, or the YAML of a library's `Default`
/// (`{ expr }` in the table: the node's default is then the library's by construction).
#[derive(Clone, Copy)]
pub(super) enum DefaultValue {
    Yaml(&'static str),
    Of(fn() -> String),
}

impl DefaultValue {
    /// The default as YAML.
    pub(super) fn yaml(self) -> std::borrow::Cow<'static, str> {
        match self {
            DefaultValue::Yaml(y) => y.into(),
            DefaultValue::Of(f) => f().into(),
        }
    }
}

/// A number as the table writes it (a double keeps its decimal point: `300.0`, not `300`).
pub(super) fn yaml_of(v: impl std::fmt::Debug) -> String {
    format!("{v:?}")
}

/// A table row's default: a string literal is YAML, `{ expr }` the YAML of a value.
macro_rules! default_of {
    ($yaml:literal) => {
        DefaultValue::Yaml($yaml)
    };
    ({ $value:expr }) => {
        DefaultValue::Of(|| yaml_of($value))
    };
}

/// A parameter's field value from its checked YAML value (the table checked its type, range
/// and choices; `Null` stands for a value the table does not have, which cannot happen).
pub(super) trait FromParam: Sized {
    fn from_param(v: &Value) -> Self;
}

impl FromParam for f64 {
    fn from_param(v: &Value) -> Self {
        v.as_f64().unwrap_or_default()
    }
}

impl FromParam for f32 {
    fn from_param(v: &Value) -> Self {
        v.as_f64().unwrap_or_default() as f32
    }
}

impl FromParam for u32 {
    fn from_param(v: &Value) -> Self {
        v.as_i64().and_then(|i| u32::try_from(i).ok()).unwrap_or_default()
    }
}

impl FromParam for u64 {
    fn from_param(v: &Value) -> Self {
        v.as_i64().and_then(|i| u64::try_from(i).ok()).unwrap_or_default()
    }
}

impl FromParam for usize {
    fn from_param(v: &Value) -> Self {
        v.as_i64().and_then(|i| usize::try_from(i).ok()).unwrap_or_default()
    }
}

impl FromParam for bool {
    fn from_param(v: &Value) -> Self {
        v.as_bool().unwrap_or_default()
    }
}

impl FromParam for String {
    fn from_param(v: &Value) -> Self {
        v.as_str().unwrap_or_default().to_string()
    }
}

/// A path parameter: `''` is none.
impl FromParam for Option<PathBuf> {
    fn from_param(v: &Value) -> Self {
        v.as_str().filter(|p| !p.is_empty()).map(PathBuf::from)
    }
}

impl FromParam for Vec<String> {
    fn from_param(v: &Value) -> Self {
        v.as_sequence().map(|v| v.iter().filter_map(|x| x.as_str().map(String::from)).collect()).unwrap_or_default()
    }
}

/// An enum-valued parameter's names, once: `NAMES` (the table row's `Kind::Choice`, in
/// `describe_parameters`' constraints) and the value each name reads as.
macro_rules! choices {
    ($ty:ident { $($name:literal => $variant:ident),+ $(,)? }) => {
        impl $ty {
            pub const NAMES: &'static [&'static str] = &[$($name),+];
        }

        impl FromParam for $ty {
            /// The table checked the name is one of `NAMES`; the first variant otherwise.
            fn from_param(v: &Value) -> Self {
                const VALUES: &[$ty] = &[$($ty::$variant),+];
                let i = v.as_str().and_then(|s| Self::NAMES.iter().position(|n| *n == s)).unwrap_or(0);
                VALUES[i]
            }
        }
    };
}

choices!(Provider { "cpu" => Cpu, "cuda" => Cuda, "tensorrt" => Tensorrt });
// `best_effort` is another name of `sensor_data`.
choices!(InputQos { "sensor_data" => SensorData, "reliable" => Reliable, "best_effort" => SensorData });
choices!(EmbeddedModel { "lite0_fpn" => Lite0Fpn, "pidnet_s" => PidnetS });
choices!(EmbeddedPrecision { "int8" => Int8, "fp32" => Fp32 });
choices!(PoseSource {
    "none" => None,
    "navsat_imu" => NavsatImu,
    "navsat_quaternion" => NavsatQuaternion,
    "odometry" => Odometry,
    "pose_stamped" => PoseStamped,
});

/// `threshold`: a negative value on the graph or the command line is "the model's" (`None`);
/// the one place that reads that convention.
impl FromParam for Option<f32> {
    fn from_param(v: &Value) -> Self {
        v.as_f64().filter(|f| *f >= 0.0).map(|f| f as f32)
    }
}

/// A struct with a field per parameter, named as it is, and the parameters' rows of the
/// parameter table (`$defs`), from one declaration per parameter: its name, its field's type,
/// and its row (type and range or choices, default, documentation).
macro_rules! parameters {
    ($(#[$meta:meta])* $vis:vis struct $s:ident, $defs:ident {
        $($name:ident: $ty:ty = ($kind:expr, $default:tt, $doc:literal)),* $(,)?
    }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize)]
        $vis struct $s {
            $(#[doc = $doc] pub $name: $ty,)*
        }

        pub(super) const $defs: &[Def] = &[$(Def { name: stringify!($name), kind: $kind, default: default_of!($default), doc: $doc }),*];

        impl $s {
            /// The fields from checked values (`values` holds every parameter).
            pub(super) fn from_values(values: &BTreeMap<&'static str, Value>) -> Self {
                $s { $($name: FromParam::from_param(values.get(stringify!($name)).unwrap_or(&Value::Null)),)* }
            }
        }
    };
}

/// Declares the run-time parameters once: [`Tunables`] (a field each), their rows of the
/// parameter table ([`RUNTIME_DEFS`]), [`RUNTIME_PARAMETERS`], and the code that sets a field by
/// name.
macro_rules! tunables {
    ($($name:ident: $ty:ty = ($kind:expr, $default:tt, $doc:literal)),* $(,)?) => {
        parameters! {
            /// The post-processing settings the run-time parameters change, a field per
            /// parameter, named as it is.
            pub struct Tunables, RUNTIME_DEFS { $($name: $ty = ($kind, $default, $doc)),* }
        }

        /// The parameters that `ros2 param set` may change while the node runs (from the next
        /// frame); every other one is read-only after start-up.
        pub const RUNTIME_PARAMETERS: &[&str] = &[$(stringify!($name)),*];

        impl Tunables {
            /// Sets the field of run-time parameter `name` from its checked value.
            pub(super) fn assign(&mut self, name: &str, v: &Value) {
                match name {
                    $(stringify!($name) => self.$name = FromParam::from_param(v),)*
                    _ => {}
                }
            }
        }
    };
}

// The run-time parameters, each declared once: its name (also the field of [`Tunables`]), its
// type there, and its row of the parameter table (type and range, default, documentation).
tunables! {
    threshold: Option<f32> = (Kind::Double { min: -1.0, max: 1.0 }, "-1.0", "smoke probability threshold; negative = the model's recommended one"),
    min_area_fraction: f32 = (Kind::Double { min: 0.0, max: 1.0 }, { PostConfig::default().min_area_fraction }, "smallest region reported, as a fraction of the image"),
    confirm_k: u32 = (Kind::Int { min: 1, max: 64 }, { TemporalConfig::default().k }, "a track is confirmed when seen in confirm_k of the last confirm_n frames"),
    confirm_n: u32 = (Kind::Int { min: 1, max: 64 }, { TemporalConfig::default().n }, "window of the temporal filter, in processed frames"),
    track_min_overlap: f32 = (Kind::Double { min: 0.0, max: 1.0 }, { TemporalConfig::default().min_overlap }, "overlap of the boxes, each dilated by a quarter of its larger side (intersection / smaller box), that continues a track"),
    alert_clear_after: f64 = (Kind::Double { min: 0.0, max: 86400.0 }, { TemporalConfig::default().clear_after_s }, "seconds of message time without a detection continuing the alerting track after which a raised alert clears"),
    alert_min_score: f32 = (Kind::Double { min: 0.0, max: 1.0 }, { TemporalConfig::default().min_score }, "a confirmed track raises the alert only when the mean of its peak probabilities over its last confirm_n sightings reaches this"),
    scenery_window: f64 = (Kind::Double { min: 0.0, max: 604800.0 }, { TemporalConfig::default().scenery_window_s }, "time constant (seconds of message time) of each input's scenery memory, the decayed record of where its detections occur; 0 = no memory (every sighting novel)"),
    scenery_habit: f32 = (Kind::Double { min: 0.0, max: 1.0 }, { TemporalConfig::default().habit }, "share of the memory's recent frames in which a place held a detection (with a one-cell margin) from which it is habitual"),
    alert_min_novelty: f32 = (Kind::Double { min: 0.0, max: 1.0 }, { TemporalConfig::default().min_novelty }, "a sighting is novel when at least this share of its cells lies outside the habitual places; a track raises the alert only when confirm_k of its last confirm_n sightings were novel"),
    alert_min_growth: u32 = (Kind::Int { min: 0, max: 1000 }, { TemporalConfig::default().min_growth }, "cells (16 model-input pixels a side) a track's box must reach beyond its first sighting's, with a one-cell margin, before it may raise the alert; 0 = no growth needed"),
    alert_period: f64 = (Kind::Double { min: 0.0, max: 3600.0 }, "1.0", "seconds of message time between ~/alert messages while the alert does not change; a change (raised, cleared, another track) is published at once; 0 = one per frame"),
    nominal_hfov_deg: f64 = (Kind::Double { min: 1.0, max: 179.0 }, "60.0", "horizontal field of view for bearings when no camera_info is known"),
    camera_rectified: bool = (Kind::Bool, "false", "the input images are rectified (image_proc's image_rect): bearings use camera_info's P and R instead of K and the distortion D"),
    publish_overlay: bool = (Kind::Bool, "true", "publish ~/overlay (only computed while someone subscribes)"),
    pose_tolerance: f64 = (Kind::Double { min: 0.0, max: 10.0 }, "0.1", "seconds between an image's stamp and the pose samples it is interpolated from; farther: no pose (stale in /diagnostics), no bearing or location"),
    mount_roll_deg: f64 = (Kind::Double { min: -180.0, max: 180.0 }, "0.0", "camera mounting on the vehicle body (FLU): roll about the optical axis, degrees"),
    mount_pitch_deg: f64 = (Kind::Double { min: -90.0, max: 90.0 }, "0.0", "camera mounting: pitch, degrees, positive looks down"),
    mount_yaw_deg: f64 = (Kind::Double { min: -180.0, max: 180.0 }, "0.0", "camera mounting: yaw from the body's x axis, degrees, positive to the left"),
    mount_x: f64 = (Kind::Double { min: -100.0, max: 100.0 }, "0.0", "camera position on the body, forward, metres"),
    mount_y: f64 = (Kind::Double { min: -100.0, max: 100.0 }, "0.0", "camera position on the body, left, metres"),
    mount_z: f64 = (Kind::Double { min: -100.0, max: 100.0 }, "0.0", "camera position on the body, up, metres"),
    pixel_sigma: f64 = (Kind::Double { min: 0.0, max: 100.0 }, "2.0", "standard deviation of the plume base's pixel (each axis), for the bearing's uncertainty"),
    tilt_sigma_deg: f64 = (Kind::Double { min: 0.0, max: 45.0 }, "0.5", "standard deviation of the vehicle's roll and pitch, degrees"),
    heading_sigma_deg: f64 = (Kind::Double { min: 0.0, max: 180.0 }, "2.0", "standard deviation of the vehicle's heading, degrees"),
    position_sigma_horizontal: f64 = (Kind::Double { min: 0.0, max: 10000.0 }, "3.0", "standard deviation of the vehicle's horizontal position, metres"),
    position_sigma_vertical: f64 = (Kind::Double { min: 0.0, max: 10000.0 }, "5.0", "standard deviation of the vehicle's altitude, metres"),
    ground_altitude: f64 = (Kind::Double { min: -1000.0, max: 9000.0 }, "0.0", "the terrain's altitude (WGS84 ellipsoid, metres): one view's ray meets this flat ground, and it is the prior of a track's triangulated height"),
    ground_sigma: f64 = (Kind::Double { min: 0.01, max: 10000.0 }, "20.0", "standard deviation of ground_altitude, metres"),
    location_max_bearings: usize = (Kind::Int { min: 2, max: 10000 }, "200", "bearings kept per track for its location (the newest)"),
}

impl Tunables {
    /// Sets one run-time parameter after checking it as the command line does (its table row,
    /// then [`Tunables::check`]). On error nothing changes.
    pub fn set(&mut self, name: &str, v: &Value) -> Result<(), ParamError> {
        if !RUNTIME_PARAMETERS.contains(&name) {
            return Err(ParamError::Invalid {
                name: name.into(),
                message: "read-only while the node runs: set it at start-up (-p or --params-file)".into(),
            });
        }
        let def =
            def(name).ok_or_else(|| ParamError::Invalid { name: name.into(), message: "no such parameter".into() })?;
        let v = check(def, v, "ros2 param set")?;
        let mut next = self.clone();
        next.assign(name, &v);
        next.check()?;
        *self = next;
        Ok(())
    }

    /// The checks across run-time parameters: `confirm_k <= confirm_n`.
    pub fn check(&self) -> Result<(), ParamError> {
        if self.confirm_k > self.confirm_n {
            return Err(ParamError::Invalid {
                name: "confirm_k".into(),
                message: format!("confirm_k ({}) must not exceed confirm_n ({})", self.confirm_k, self.confirm_n),
            });
        }
        Ok(())
    }

    /// The threshold in use with a model whose recommended one is `model_threshold`: the
    /// parameter's, or (none set) the model's.
    pub fn threshold_with(&self, model_threshold: f32) -> f32 {
        self.threshold.unwrap_or(model_threshold)
    }
}

// The start-up parameters, each declared once: its name (also the field of [`Startup`]), its
// type there, and its row of the parameter table (type and range or choices, default,
// documentation). `launch_yaml/smoke_seg_node.params.yaml` lists the same, and a test keeps them
// equal.
parameters! {
    /// The start-up parameters' values (read-only while the node runs), a field per parameter,
    /// named as it is.
    pub struct Startup, STARTUP_DEFS {
        managed: bool = (Kind::Bool, "false", "a lifecycle node: start unconfigured and follow configure/activate/deactivate/cleanup/shutdown"),
        model_path: Option<PathBuf> = (Kind::Str, "''", "exported smoke_seg ONNX model; '' = a model embedded in the binary (see model and precision)"),
        model: EmbeddedModel = (Kind::Choice(EmbeddedModel::NAMES), "lite0_fpn", "the embedded network run when model_path is '': lite0_fpn (the default, models/lite0_fpn_smoke*.onnx) or pidnet_s (the method's PIDNet-S, models/pidnet_s_smoke.onnx, weaker: see its card; fp32 only)"),
        precision: EmbeddedPrecision = (Kind::Choice(EmbeddedPrecision::NAMES), "fp32", "the build of the embedded model run when model_path is '': fp32 (models/<model>_smoke.onnx) or int8 (models/lite0_fpn_smoke.int8.onnx: faster, but its detections on scenery differ from fp32's by camera view, docs/alerts.md; pidnet_s has no int8 build and runs fp32); a model_path file carries its own"),
        onnxruntime_path: Option<PathBuf> = (Kind::Str, "''", "libonnxruntime.so.1.31.1; '' = ORT_DYLIB_PATH, then the setup's copy"),
        execution_provider: Provider = (Kind::Choice(Provider::NAMES), "cpu", "cpu, cuda or tensorrt (the last two need the cargo features of the same name)"),
        threads: usize = (Kind::Int { min: 1, max: 256 }, "2", "ONNX Runtime intra-op threads"),
        input_height: usize = (Kind::Int { min: 64, max: 4096 }, "576", "model input height, a multiple of 8 and of the model's smoke_seg.size_multiple (32 for the shipped Lite0 model)"),
        input_width: usize = (Kind::Int { min: 64, max: 4096 }, "1024", "model input width, a multiple of 8 and of the model's smoke_seg.size_multiple (32 for the shipped Lite0 model)"),
        image_topics: Vec<String> = (Kind::StrList, "['image_raw']", "sensor_msgs/Image inputs (relative names resolve under the node's namespace: image_raw is /uav1/image_raw with __ns:=/uav1); left unset while compressed_topics is set, none: a camera is one input, raw or compressed"),
        compressed_topics: Vec<String> = (Kind::StrList, "[]", "sensor_msgs/CompressedImage inputs (JPEG, PNG), e.g. image_raw/compressed; given alone, they replace the raw default; a camera in both lists is refused"),
        input_names: Vec<String> = (Kind::StrList, "[]", "with more than one input, each input's outputs go under ~/<name>/ (~/<name>/alert, ~/<name>/mask, ...), names in the order image_topics then compressed_topics; [] = from each topic, its last segment that is not image_raw, image_rect, image_color, image or compressed (front for /uav1/front/image_raw); one input: ~/alert etc."),
        use_camera_info: bool = (Kind::Bool, "true", "subscribe to <camera>/camera_info beside each input for bearings"),
        input_qos: InputQos = (Kind::Choice(InputQos::NAMES), "sensor_data", "sensor_data (best effort) or reliable"),
        input_depth: usize = (Kind::Int { min: 1, max: 100 }, "5", "input history depth (keep last)"),
        max_input_pixels: u64 = (Kind::Int { min: 1, max: 1 << 34 }, { InputLimits::default().max_pixels }, "largest input (width x height) decoded; a larger one (a compressed image's header says so) is dropped as too_large; default 4096x3072"),
        max_message_bytes: usize = (Kind::Int { min: 1024, max: 1 << 32 }, { InputLimits::default().max_bytes }, "largest pixel data (raw or compressed) of an input message, in bytes; a larger one is dropped as too_large"),
        output_qos: InputQos = (Kind::Choice(InputQos::NAMES), "reliable", "reliable (keep last output_depth) or sensor_data (best effort) for the outputs; ~/label_info stays reliable, transient local"),
        output_depth: usize = (Kind::Int { min: 1, max: 100 }, "5", "output history depth (keep last)"),
        diagnostics_period: f64 = (Kind::Double { min: 0.1, max: 60.0 }, "1.0", "seconds between /diagnostics messages (reliable, whatever output_qos says; published in every lifecycle state)"),
        diagnostics_window: f64 = (Kind::Double { min: 1.0, max: 3600.0 }, "10.0", "seconds of recent events the /diagnostics levels come from: ERROR while an inference failed within it, WARN while a bad input was dropped within it; rates are over it"),
        stale_after: f64 = (Kind::Double { min: 0.1, max: 3600.0 }, "5.0", "an input with no message for this many seconds is STALE in /diagnostics"),
        expected_input_rate: f64 = (Kind::Double { min: 0.0, max: 1000.0 }, "0.0", "each input's expected rate, Hz: a window's rate more than 10 % below it is WARN in /diagnostics; 0 = not checked"),
        pose_source: PoseSource = (Kind::Choice(PoseSource::NAMES), "none", "the vehicle's pose for geolocation: none, navsat_imu (navsat_topic + orientation_topic as sensor_msgs/Imu), navsat_quaternion (orientation_topic as geometry_msgs/QuaternionStamped), odometry or pose_stamped (local_pose_topic in ENU at the datum)"),
        navsat_topic: String = (Kind::Str, "'fix'", "sensor_msgs/NavSatFix of the vehicle"),
        orientation_topic: String = (Kind::Str, "'imu/data'", "the vehicle body's orientation in ENU (REP-145): sensor_msgs/Imu or geometry_msgs/QuaternionStamped"),
        local_pose_topic: String = (Kind::Str, "'odom'", "nav_msgs/Odometry or geometry_msgs/PoseStamped of the vehicle body in a local ENU frame whose origin is the datum"),
        body_frame: String = (Kind::Str, "'base_link'", "the vehicle body's frame (REP-105, FLU): with a pose_source, each camera's mounting is the pose of its images' header.frame_id in this frame from /tf_static and /tf (as robot_state_publisher publishes a URDF's); without a path between them, the mount_* parameters; '' = the parameters always"),
        datum_latitude: f64 = (Kind::Double { min: -90.0, max: 90.0 }, "0.0", "WGS84 latitude of the local pose frame's origin, degrees"),
        datum_longitude: f64 = (Kind::Double { min: -180.0, max: 180.0 }, "0.0", "WGS84 longitude of the local pose frame's origin, degrees"),
        datum_altitude: f64 = (Kind::Double { min: -1000.0, max: 10000.0 }, "0.0", "altitude (WGS84 ellipsoid) of the local pose frame's origin, metres"),
    }
}

// ROS 2's built-in parameters, which every node has. ros2-client's parameter store keeps and
// checks them itself (`ros2 param set use_sim_time true` takes effect at once, [`crate::clock`]),
// so they are neither start-up nor [`RUNTIME_PARAMETERS`]; the table gives their command line,
// parameter files and descriptions.
parameters! {
    /// ROS 2's built-in parameters' values at start-up.
    pub struct Builtin, BUILTIN_DEFS {
        use_sim_time: bool = (Kind::Bool, "false", "stamp every message the node makes (diagnostics, label_info, lifecycle events, /rosout) with the /clock topic's time (rosgraph_msgs/Clock: ros2 bag play --clock, smoke_seg play --clock, a simulator) instead of the system clock; zero until the first /clock message; settable while the node runs"),
    }
}

impl Startup {
    /// The checks across start-up parameters: input sizes in multiples of 8, at least one input.
    pub(super) fn check(&self) -> Result<(), ParamError> {
        let invalid = |name: &str, message: String| ParamError::Invalid { name: name.into(), message };
        for (n, v) in [("input_height", self.input_height), ("input_width", self.input_width)] {
            if v % 8 != 0 {
                return Err(invalid(n, format!("{v} is not a multiple of 8")));
            }
        }
        if self.image_topics.is_empty() && self.compressed_topics.is_empty() {
            return Err(invalid("image_topics", "no input: set image_topics or compressed_topics".into()));
        }
        let local = matches!(self.pose_source, PoseSource::Odometry | PoseSource::PoseStamped);
        let navsat = matches!(self.pose_source, PoseSource::NavsatImu | PoseSource::NavsatQuaternion);
        for (n, used, v) in [
            ("navsat_topic", navsat, &self.navsat_topic),
            ("orientation_topic", navsat, &self.orientation_topic),
            ("local_pose_topic", local, &self.local_pose_topic),
        ] {
            if used && v.is_empty() {
                return Err(invalid(n, format!("pose_source {:?} needs this topic", self.pose_source)));
            }
        }
        Ok(())
    }

    /// The window and limits of the `/diagnostics` levels.
    pub fn health(&self) -> crate::health::HealthConfig {
        crate::health::HealthConfig {
            window: std::time::Duration::from_secs_f64(self.diagnostics_window),
            stale_after: std::time::Duration::from_secs_f64(self.stale_after),
            expected_rate: self.expected_input_rate,
        }
    }

    /// Inputs over these are refused before decoding.
    pub fn input_limits(&self) -> InputLimits {
        InputLimits { max_pixels: self.max_input_pixels, max_bytes: self.max_message_bytes }
    }
}

/// Every row of the parameter table: the start-up parameters, the run-time ones, then ROS 2's
/// built-in ones.
pub(super) fn defs() -> impl Iterator<Item = &'static Def> {
    STARTUP_DEFS.iter().chain(RUNTIME_DEFS).chain(BUILTIN_DEFS)
}

/// Whether `name` is one of ROS 2's built-in parameters (`use_sim_time`), which ros2-client's
/// store sets itself.
pub fn is_builtin(name: &str) -> bool {
    BUILTIN_DEFS.iter().any(|d| d.name == name)
}

/// The table's row of parameter `name`.
pub(super) fn def(name: &str) -> Option<&'static Def> {
    defs().find(|d| d.name == name)
}

/// What `describe_parameters` says of one parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// `rcl_interfaces/msg/ParameterType`: 1 bool, 2 integer, 3 double, 4 string, 9 string array.
    pub ros_type: u8,
    pub description: &'static str,
    pub integer_range: Option<(i64, i64)>,
    pub floating_point_range: Option<(f64, f64)>,
    /// The values a string parameter takes (empty: any).
    pub choices: &'static [&'static str],
    /// A start-up parameter (neither one of the [`RUNTIME_PARAMETERS`] nor a built-in one).
    pub read_only: bool,
}

/// The description, type and range of parameter `name`, from the one parameter table.
pub fn spec(name: &str) -> Option<ParamSpec> {
    let def = def(name)?;
    let (ros_type, integer_range, floating_point_range) = match def.kind {
        Kind::Bool => (1, None, None),
        Kind::Int { min, max } => (2, Some((min, max)), None),
        Kind::Double { min, max } => (3, None, Some((min, max))),
        Kind::Str | Kind::Choice(_) => (4, None, None),
        Kind::StrList => (9, None, None),
    };
    Some(ParamSpec {
        ros_type,
        description: def.doc,
        integer_range,
        floating_point_range,
        choices: if let Kind::Choice(c) = def.kind { c } else { &[] },
        read_only: STARTUP_DEFS.iter().any(|d| d.name == name),
    })
}

/// The parameter table as Markdown, one row per parameter (name, default, when it may be set,
/// what it does): the README's list, generated (`smoke_seg_node --params-markdown`; a test keeps
/// the README's copy equal).
pub fn markdown_table() -> String {
    let mut out = String::from("| parameter | default | set | what |\n|---|---|---|---|\n");
    for d in defs() {
        let when = if RUNTIME_PARAMETERS.contains(&d.name) || is_builtin(d.name) { "running" } else { "start-up" };
        let doc = d.doc.replace('|', "\\|");
        out.push_str(&format!("| `{}` | `{}` | {when} | {doc} |\n", d.name, d.default.yaml()));
    }
    out
}

/// `(name, default YAML, documentation)` of every parameter.
pub fn parameter_table() -> Vec<(&'static str, String, &'static str)> {
    defs().map(|d| (d.name, d.default.yaml().into_owned(), d.doc)).collect()
}

pub(super) fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("string {s:?}"),
        other => serde_yaml_ng::to_string(other).map(|s| s.trim().to_string()).unwrap_or_default(),
    }
}

pub(super) fn check(def: &Def, v: &Value, source: &str) -> Result<Value, ParamError> {
    let ty = |expected| ParamError::Type { name: def.name.into(), origin: source.into(), expected, got: describe(v) };
    let range =
        |value: String, range: String| ParamError::Range { name: def.name.into(), origin: source.into(), value, range };
    match def.kind {
        Kind::Bool => v.as_bool().map(Value::Bool).ok_or_else(|| ty("a bool")),
        Kind::Int { min, max } => {
            let i = v.as_i64().ok_or_else(|| ty("an integer"))?;
            if i < min || i > max {
                return Err(range(i.to_string(), format!("{min}..={max}")));
            }
            Ok(Value::from(i))
        }
        Kind::Double { min, max } => {
            let f = v.as_f64().ok_or_else(|| ty("a number"))?;
            if !f.is_finite() || f < min || f > max {
                return Err(range(f.to_string(), format!("{min}..={max}")));
            }
            Ok(Value::from(f))
        }
        Kind::Str => v.as_str().map(|s| Value::String(s.into())).ok_or_else(|| ty("a string")),
        Kind::Choice(choices) => {
            let s = v.as_str().ok_or_else(|| ty("a string"))?;
            if !choices.contains(&s) {
                let message = format!("{s:?} is not one of {}", choices.join(", "));
                return Err(ParamError::Invalid { name: def.name.into(), message });
            }
            Ok(Value::String(s.into()))
        }
        Kind::StrList => match v {
            Value::Sequence(items) if items.iter().all(Value::is_string) => Ok(v.clone()),
            _ => Err(ty("a list of strings")),
        },
    }
}
