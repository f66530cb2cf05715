use super::*;
use crate::ros_args::parse;

fn config(cmdline: &str) -> Result<NodeConfig, ParamError> {
    NodeConfig::from_args(&parse(cmdline.split_whitespace().map(String::from)).expect("args"))
}

#[test]
fn each_choice_reads_as_its_variant() {
    let read = |name: &str| Value::String(name.into());
    assert_eq!(
        Provider::NAMES.iter().map(|n| Provider::from_param(&read(n))).collect::<Vec<_>>(),
        [Provider::Cpu, Provider::Cuda, Provider::Tensorrt]
    );
    assert_eq!(InputQos::from_param(&read("best_effort")), InputQos::SensorData);
    assert_eq!(InputQos::from_param(&read("reliable")), InputQos::Reliable);
    assert_eq!(EmbeddedPrecision::from_param(&read("fp32")), EmbeddedPrecision::Fp32);
    assert_eq!(EmbeddedModel::from_param(&read("pidnet_s")), EmbeddedModel::PidnetS);
    assert_eq!(config("").expect("defaults").startup.model, EmbeddedModel::Lite0Fpn);
    let c = config("--ros-args -p model:=pidnet_s").expect("model");
    assert_eq!((c.startup.model, c.startup.precision), (EmbeddedModel::PidnetS, EmbeddedPrecision::Fp32));
    let c = config("--ros-args -p output_qos:=best_effort -p precision:=int8").expect("config");
    assert_eq!((c.startup.output_qos, c.startup.precision), (InputQos::SensorData, EmbeddedPrecision::Int8));
}

#[test]
fn defaults_are_valid() {
    let c = config("").expect("defaults");
    assert_eq!(c.startup.threads, 2);
    assert_eq!((c.startup.input_height, c.startup.input_width), (576, 1024));
    assert_eq!(c.startup.input_qos, InputQos::SensorData);
    assert_eq!(c.tunables.threshold, None);
    assert_eq!(c.topic("~/mask"), "/smoke_seg_node/mask");
}

#[test]
fn bad_values_name_the_parameter() {
    let e = config("--ros-args -p threads:=0").expect_err("range").to_string();
    assert!(e.contains("'threads'") && e.contains("out of range"), "{e}");
    let e = config("--ros-args -p threads:=two").expect_err("type").to_string();
    assert!(e.contains("'threads'") && e.contains("must be an integer"), "{e}");
    let e = config("--ros-args -p thresold:=0.5").expect_err("unknown").to_string();
    assert!(e.contains("unknown parameter 'thresold'"), "{e}");
    let e = config("--ros-args -p input_width:=1001").expect_err("multiple").to_string();
    assert!(e.contains("'input_width'") && e.contains("multiple of 8"), "{e}");
    let e = config("--ros-args -p output_qos:=fast").expect_err("qos").to_string();
    assert!(e.contains("'output_qos'") && e.contains("sensor_data, reliable"), "{e}");
    assert_eq!(config("--ros-args -p output_qos:=sensor_data").expect("qos").startup.output_qos, InputQos::SensorData);
    let e = config("--ros-args -p confirm_k:=6").expect_err("k > n").to_string();
    assert!(e.contains("confirm_k"), "{e}");
    // Enum-valued parameters: their choices come from the table, into the error and the
    // descriptor, and every choice reads into its typed field.
    let e = config("--ros-args -p execution_provider:=gpu").expect_err("provider").to_string();
    assert!(e.contains("'execution_provider'") && e.contains("\"gpu\" is not one of cpu, cuda, tensorrt"), "{e}");
    assert_eq!(spec("precision").map(|s| s.choices), Some(&["int8", "fp32"][..]));
    assert_eq!(spec("model").map(|s| s.choices), Some(&["lite0_fpn", "pidnet_s"][..]));
    let e = config("--ros-args -p model:=pidnet").expect_err("model").to_string();
    assert!(e.contains("'model'") && e.contains("\"pidnet\" is not one of lite0_fpn, pidnet_s"), "{e}");
    assert!(spec("threads").is_some_and(|s| s.choices.is_empty()));
    let c = config("--ros-args -p execution_provider:=tensorrt -p precision:=fp32 -p input_qos:=best_effort")
        .expect("choices");
    assert_eq!(c.startup.execution_provider, Provider::Tensorrt);
    assert_eq!(c.startup.precision, EmbeddedPrecision::Fp32);
    assert_eq!(c.startup.input_qos, InputQos::SensorData);
    assert_eq!(config("--ros-args -p model_path:=").expect("empty path").startup.model_path, None);
}

#[test]
fn an_empty_value_is_the_empty_string_as_in_ros2() {
    // What the launch file passes with its default arguments: the embedded model.
    let c = config("--ros-args -p model_path:=").expect("empty model_path");
    assert_eq!(c.startup.model_path, None);
    let e = config("--ros-args -p threshold:=").expect_err("empty number").to_string();
    assert!(e.contains("'threshold'"), "{e}");
}

#[test]
fn run_time_settings_are_checked_and_refused_whole() {
    let c = config("--ros-args -p threshold:=0.6").expect("cfg");
    let mut t = c.tunables.clone();
    assert_eq!(t.threshold, Some(0.6));
    t.set("confirm_k", &Value::from(2)).expect("confirm_k 2");
    assert_eq!(t.confirm_k, 2);
    let before = t.clone();
    let e = t.set("threshold", &Value::from(7.0)).expect_err("out of range").to_string();
    assert!(e.contains("'threshold'") && e.contains("out of range"), "{e}");
    let e = t.set("confirm_k", &Value::from(9)).expect_err("k > n").to_string();
    assert!(e.contains("confirm_k"), "{e}");
    let e = t.set("threads", &Value::from(4)).expect_err("read-only").to_string();
    assert!(e.contains("read-only"), "{e}");
    assert_eq!(t, before, "a refused value changes nothing");
    t.set("threshold", &Value::from(-1.0)).expect("model's threshold");
    assert_eq!((t.threshold, t.threshold_with(0.45)), (None, 0.45), "negative: the model's");
    t.set("threshold", &Value::from(0.3)).expect("a threshold");
    assert_eq!(t.threshold_with(0.45), 0.3);
    assert_eq!(RUNTIME_DEFS.len(), RUNTIME_PARAMETERS.len());
    assert!(RUNTIME_PARAMETERS.iter().all(|p| spec(p).is_some_and(|s| !s.read_only)));
    assert!(spec("threads").is_some_and(|s| s.read_only));
    assert_eq!(c.values.get("threshold").and_then(Value::as_f64), Some(0.6));
    assert_eq!(c.values.len(), parameter_table().len(), "every parameter has its value");
}

#[test]
fn use_sim_time_is_read_from_the_command_line_and_files() {
    assert!(!config("").expect("defaults").builtin.use_sim_time);
    assert!(config("--ros-args -p use_sim_time:=true").expect("-p").builtin.use_sim_time);
    let dir = std::env::temp_dir().join(format!("smoke_seg_sim_time_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("p.yaml");
    std::fs::write(&file, "/**:\n  ros__parameters:\n    use_sim_time: true\n").expect("write");
    let c = config(&format!("--ros-args --params-file {}", file.display())).expect("file");
    assert!(c.builtin.use_sim_time);
    let _ = std::fs::remove_dir_all(&dir);
    let e = config("--ros-args -p use_sim_time:=1").expect_err("type").to_string();
    assert!(e.contains("'use_sim_time'") && e.contains("a bool"), "{e}");
    let s = spec("use_sim_time").expect("described");
    assert!(!s.read_only && s.ros_type == 1 && s.description.contains("/clock"), "{s:?}");
    assert!(is_builtin("use_sim_time") && !is_builtin("threshold"));
}

#[test]
fn the_temporal_defaults_are_the_filters() {
    let c = config("").expect("defaults");
    let t = crate::frame::temporal_config(&c.tunables);
    assert_eq!(t, smoke_seg_infer::temporal::TemporalConfig::default());
}

#[test]
fn names_remaps_and_camera_info() {
    let c =
        config("--ros-args -r __ns:=/uav1 -r __node:=det -r ~/mask:=/smoke/mask -r image:=/cam0/image").expect("cfg");
    assert_eq!(c.topic("~/mask"), "/smoke/mask");
    assert_eq!(c.topic("~/alert"), "/uav1/det/alert");
    assert_eq!(c.topic("image"), "/cam0/image");
    for ns in ["uav1", "/uav1", "//uav1/"] {
        assert_eq!(config(&format!("--ros-args -r __ns:={ns}")).expect("ns").namespace, "/uav1");
    }
    assert_eq!(config("--ros-args -r __ns:=/").expect("root").topic("~/mask"), "/smoke_seg_node/mask");
    assert_eq!(camera_info_topic("/cam/image_raw/compressed"), "/cam/camera_info");
    assert_eq!(camera_info_topic("/cam/image_raw"), "/cam/camera_info");
}

#[test]
fn several_inputs_each_get_their_own_outputs() {
    let t = |v: &[&str]| v.iter().map(|s| (*s).to_string()).collect::<Vec<_>>();
    let names = input_names(&t(&["/uav1/front/image_raw", "/uav1/down/image_rect/compressed"]), &[]).expect("n");
    assert_eq!(names, t(&["front", "down"]));
    assert_eq!(output_name(&names, 1, "alert"), "~/down/alert");
    assert_eq!(output_name(&names[..1], 0, "alert"), "~/alert", "one input: the plain names");
    assert_eq!(input_names(&t(&["/a/image_raw", "/b/a/image_raw"]), &[]).expect("clash"), t(&["input0", "input1"]));
    assert_eq!(input_names(&t(&["image_raw", "image"]), &[]).expect("none"), t(&["input0", "input1"]));
    let e = input_names(&t(&["/a/image_raw", "/b/image_raw"]), &t(&["x"])).expect_err("count").to_string();
    assert!(e.contains("'input_names'") && e.contains("1 names for 2 inputs"), "{e}");
    assert!(input_names(&t(&["/a/image_raw", "/b/image_raw"]), &t(&["x", "x"])).is_err(), "repeated");
    assert!(input_names(&t(&["/a/image_raw"]), &t(&["no/slash"])).is_err(), "a token");
    let c = config("--ros-args -r __ns:=/uav1 -p image_topics:=[front/image_raw,rear/image_raw]").expect("two");
    let names = input_names(&c.input_topics(), &c.startup.input_names).expect("names");
    assert_eq!(c.output_topic(&names, 1, "alert"), "/uav1/smoke_seg_node/rear/alert");
    assert!(config("--ros-args -p image_topics:=[a/image_raw,b/image_raw] -p input_names:=[x]").is_err());
}

#[test]
fn default_inputs_are_relative_and_a_camera_is_one_input() {
    let inputs = |c: &NodeConfig| {
        let s = &c.startup;
        (s.image_topics.iter().map(|t| c.topic(t)).collect::<Vec<_>>(), s.compressed_topics.clone())
    };
    let c = config("--ros-args -r __ns:=/uav1").expect("ns");
    assert_eq!(inputs(&c), (vec!["/uav1/image_raw".to_string()], vec![]));
    assert_eq!(c.topic(&c.startup.navsat_topic), "/uav1/fix");
    assert_eq!(c.topic(&c.startup.orientation_topic), "/uav1/imu/data");
    assert_eq!(c.topic(&c.startup.local_pose_topic), "/uav1/odom");
    assert_eq!(camera_info_topic(&c.topic("image_raw")), "/uav1/camera_info");
    // compressed alone: the raw default goes, on the graph too
    let c = config("--ros-args -p compressed_topics:=[image_raw/compressed]").expect("compressed");
    assert_eq!(inputs(&c), (vec![], vec!["image_raw/compressed".to_string()]));
    assert_eq!(c.values.get("image_topics"), Some(&Value::Sequence(vec![])));
    // a file listing the defaults (launch_yaml's) leaves them defaults
    let dir = std::env::temp_dir().join(format!("smoke_seg_inputs_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("p.yaml");
    std::fs::write(&file, "/**:\n  ros__parameters:\n    image_topics: ['image_raw']\n").expect("write");
    let c = config(&format!("--ros-args --params-file {} -p compressed_topics:=[c/compressed]", file.display()))
        .expect("file");
    assert_eq!(inputs(&c).0, Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
    // two cameras, one raw and one compressed, when both are named
    let c = config("--ros-args -p image_topics:=[a/image_raw] -p compressed_topics:=[b/image_raw/compressed]")
        .expect("two");
    assert_eq!((inputs(&c).0.len(), inputs(&c).1.len()), (1, 1));
    let e = config("--ros-args -p image_topics:=[image_raw] -p compressed_topics:=[image_raw/compressed]")
        .expect_err("one camera twice")
        .to_string();
    assert!(e.contains("'compressed_topics'") && e.contains("not both"), "{e}");
}
