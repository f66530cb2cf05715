# ROS 2 launch file (YAML frontend): `ros2 launch launch_yaml/smoke_seg_node.launch.yaml`
# with the node binary on PATH (cargo install --path smoke_seg_node, or the target/ folder added to PATH).
# Arguments: namespace (with or without its leading slash), params_file, camera (the image topic the
# node's image_raw, relative to its namespace, is remapped to), model_path ('' = a model embedded in the binary), model
# (the embedded network: lite0_fpn or pidnet_s); model_path and model are passed after the params
# file, so they win over those in it. tests/integration/launch.rs expands this file and runs the
# command with its defaults and with each argument.
launch:
  - arg: {name: namespace, default: ''}
  - arg: {name: params_file, default: "$(dirname)/smoke_seg_node.params.yaml"}
  - arg: {name: camera, default: image_raw}
  - arg: {name: model_path, default: ''}
  - arg: {name: model, default: lite0_fpn}
  - executable:
      cmd: smoke_seg_node --ros-args -r __node:=smoke_seg_node -r __ns:=/$(var namespace) --params-file $(var params_file) -p model_path:=$(var model_path) -p model:=$(var model) -r image_raw:=$(var camera)
      name: smoke_seg_node
      output: screen
      # Fast DDS peers need bigger UDP receive buffers for images (see README, "Fast DDS").
      env:
        - {name: FASTRTPS_DEFAULT_PROFILES_FILE, value: "$(dirname)/fastdds_profile.xml"}
