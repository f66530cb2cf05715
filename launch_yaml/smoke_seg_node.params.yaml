# smoke_seg_node parameters: every parameter with its default.
# Use with: smoke_seg_node --ros-args --params-file launch_yaml/smoke_seg_node.params.yaml
# `/**` applies to any node name; an entry named after the node (e.g. /uav1/smoke_seg_node)
# applies after it and wins. While the node runs, `ros2 param set` changes threshold,
# min_area_fraction, confirm_k, confirm_n, track_min_overlap, alert_clear_after, alert_min_score,
# scenery_window, scenery_habit, alert_min_novelty, alert_min_growth, nominal_hfov_deg, camera_rectified, publish_overlay and the geolocation
# ones from pose_tolerance to location_max_bearings (from the next frame); the others are
# read-only then.
/**:
  ros__parameters:
    # A lifecycle (managed) node: starts unconfigured; configure loads the model, activate starts
    # publishing (lifecycle_msgs services ~/change_state, ~/get_state, ...; ~/transition_event).
    managed: false
    # Exported smoke_seg ONNX model; '' = a model embedded in the binary (see model and precision).
    model_path: ''
    # The embedded network run when model_path is '': lite0_fpn (the default, EfficientNet-Lite0 +
    # FPN, models/lite0_fpn_smoke*.onnx) or pidnet_s (the method's PIDNet-S,
    # models/pidnet_s_smoke.onnx: weaker, see models/pidnet_s_smoke.md; fp32 only).
    model: lite0_fpn
    # The build of the embedded network: fp32 (models/<model>_smoke.onnx, the default) or int8
    # (models/lite0_fpn_smoke.int8.onnx: static int8, 7-bit weights, 1.5x fp32's speed on a CPU
    # without VNNI, the same validation mIoU, but detections on scenery that differ from fp32's
    # by camera view, more on some, fewer on others: docs/alerts.md).
    precision: fp32
    # libonnxruntime.so.1.31.1; '' = ORT_DYLIB_PATH, then the copy scripts/setup.sh installs.
    onnxruntime_path: ''
    # cpu, cuda or tensorrt (cuda/tensorrt need smoke_seg_node built with --features cuda / tensorrt).
    execution_provider: cpu
    # ONNX Runtime intra-op threads.
    threads: 2
    # Model input size: multiples of 8 and of the model's smoke_seg.size_multiple (32 for the shipped
    # Lite0 model; another size is refused at start with the nearest valid ones). Frames are resized
    # to it; outputs are at the input's size.
    input_height: 576
    input_width: 1024
    # sensor_msgs/Image inputs (docs/cameras.md lists the encodings). Relative names resolve under
    # the node's namespace (image_raw is /uav1/image_raw with -r __ns:=/uav1).
    image_topics: ['image_raw']
    # sensor_msgs/CompressedImage inputs (JPEG, PNG), e.g. image_raw/compressed. Set while
    # image_topics keeps its default, they replace it (a camera is one input, raw or compressed);
    # a camera listed in both is refused.
    compressed_topics: []
    # With more than one input, each input's outputs go under ~/<name>/ (~/<name>/alert,
    # ~/<name>/mask, ...): these names, in the order image_topics then compressed_topics; [] =
    # from each topic, its last segment that is not an image stream's (front for
    # /uav1/front/image_raw). One input: ~/alert etc.
    input_names: []
    # Subscribe to <camera>/camera_info beside each input (bearings from its intrinsics).
    use_camera_info: true
    # sensor_data (best effort, volatile) or reliable; and the keep-last depth.
    input_qos: sensor_data
    input_depth: 5
    # Input limits: a larger image (a compressed one's header says so) is dropped as too_large
    # before it is decoded. Default: a 4096x3072 camera; 64 MiB of pixel data.
    max_input_pixels: 12582912
    max_message_bytes: 67108864
    # The outputs: reliable (the default) or sensor_data (best effort); and the keep-last depth.
    # ~/label_info is always reliable and transient local (late subscribers get it).
    output_qos: reliable
    output_depth: 5
    # Smoke probability threshold; negative = the model's recommended one (its metadata).
    threshold: -1.0
    # Smallest region reported, as a fraction of the image.
    min_area_fraction: 0.0001
    # Temporal filter: a region is confirmed when seen in confirm_k of the last confirm_n frames,
    # following it by box overlap of at least track_min_overlap (the boxes each dilated by a quarter
    # of their larger side; intersection over the smaller box). A plume that grows or splits keeps
    # its track; a region that touches two tracks merges them.
    confirm_k: 3
    confirm_n: 5
    track_min_overlap: 0.1
    # The alert: a confirmed track raises it when its score (the mean of its peak probabilities
    # over its last confirm_n sightings) reaches alert_min_score, confirm_k of those sightings
    # were novel (at least alert_min_novelty of their cells, 16 model-input pixels a side, outside
    # the input's habitual places) and its box has reached alert_min_growth cells beyond its first
    # sighting's (one cell of margin; 0 = no growth needed). The scenery memory keeps, per input,
    # the share of its frames (decayed with time constant scenery_window seconds of message time;
    # 0 = no memory) in which a detection covered each cell or its neighbours; a cell is habitual
    # from scenery_habit. What is in view when the memory starts, or after the camera moved,
    # counts as scenery until it grows out of its cells. Once raised the alert holds until alert_clear_after seconds pass
    # without a detection continuing the track, or with the track on habitual cells only.
    # Defaults: docs/alerts.md.
    alert_clear_after: 300.0
    alert_min_score: 0.85
    scenery_window: 1800.0
    scenery_habit: 0.5
    alert_min_novelty: 0.5
    alert_min_growth: 1
    # ~/alert goes out when it changes (raised, cleared, another track) and every alert_period
    # seconds of message time otherwise (0 = with every frame).
    alert_period: 1.0
    # Horizontal field of view (degrees) for bearings when no camera_info is known.
    nominal_hfov_deg: 60.0
    # Rectified input images (image_proc's image_rect): bearings from camera_info's P and R;
    # raw images (false) use K and undo the distortion D (plumb_bob, rational_polynomial, equidistant).
    camera_rectified: false
    # Publish ~/overlay (computed only while someone subscribes).
    publish_overlay: true
    # Seconds between /diagnostics messages.
    diagnostics_period: 1.0
    # The /diagnostics levels come from the last diagnostics_window seconds (ERROR while an
    # inference failed within it, WARN while a bad input was dropped within it); an input with no
    # message for stale_after seconds is STALE; with expected_input_rate (Hz, 0 = not checked) an
    # input more than 10 % slower is WARN.
    diagnostics_window: 10.0
    stale_after: 5.0
    expected_input_rate: 0.0
    # Geolocation (docs/geolocation.md): the vehicle's pose for the plume bases' world bearings
    # (~/bearings) and each confirmed track's location (~/fire_locations, ~/fire_fix, and in ~/alert).
    # pose_source: none, navsat_imu (navsat_topic sensor_msgs/NavSatFix + orientation_topic
    # sensor_msgs/Imu), navsat_quaternion (orientation_topic geometry_msgs/QuaternionStamped),
    # odometry (local_pose_topic nav_msgs/Odometry) or pose_stamped (geometry_msgs/PoseStamped),
    # the local ones in ENU at the datum. Orientations: of the vehicle body (FLU) in ENU (REP-145).
    pose_source: none
    navsat_topic: 'fix'
    orientation_topic: 'imu/data'
    local_pose_topic: 'odom'
    # The vehicle body's frame (REP-105, FLU): each camera's mounting is the pose of its images'
    # header.frame_id in it, from /tf_static and /tf (robot_state_publisher's URDF); without a
    # path between them, the mount_* parameters below; '' = the parameters always.
    body_frame: 'base_link'
    datum_latitude: 0.0
    datum_longitude: 0.0
    datum_altitude: 0.0
    # An image's pose is interpolated from samples within pose_tolerance seconds of its stamp;
    # none that near: no bearing or location for it, and /diagnostics says so.
    pose_tolerance: 0.1
    # The camera's mounting on the body: roll, pitch (positive looks down), yaw (positive left),
    # degrees; its position on the body (forward, left, up), metres.
    mount_roll_deg: 0.0
    mount_pitch_deg: 0.0
    mount_yaw_deg: 0.0
    mount_x: 0.0
    mount_y: 0.0
    mount_z: 0.0
    # Standard deviations the locations' covariances are propagated from: the plume base's pixel,
    # the attitude (roll and pitch; heading), the position (horizontal; vertical).
    pixel_sigma: 2.0
    tilt_sigma_deg: 0.5
    heading_sigma_deg: 2.0
    position_sigma_horizontal: 3.0
    position_sigma_vertical: 5.0
    # The terrain (flat, WGS84 ellipsoid altitude) one view's ray meets, and the prior of a
    # triangulated track's height; its standard deviation.
    ground_altitude: 0.0
    ground_sigma: 20.0
    # Bearings kept per track (the newest) for its location.
    location_max_bearings: 200
    # ROS 2's built-in parameter: stamp what the node makes (/diagnostics, ~/label_info, lifecycle
    # events, /rosout) with the /clock topic (rosgraph_msgs/Clock: `ros2 bag play --clock`,
    # `smoke_seg play --clock`, a simulator) instead of the system clock; settable while it runs.
    use_sim_time: false
