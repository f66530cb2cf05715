# The node as an ament package: colcon builds the cargo workspace's binaries (or takes them built)
# and installs them where `ros2 run` looks (lib/smoke_seg_node/, and bin/ for the launch file's
# PATH), with the launch and parameter files where `ros2 launch smoke_seg_node <file>` looks
# (share/smoke_seg_node/launch/). No C or C++ is compiled.
#
#   colcon build --paths smoke_seg_node                   cargo build --release of the binaries
#   colcon build --paths smoke_seg_node --cmake-args -DSMOKE_SEG_BIN_DIR=$PWD/target/release
#                                                         the binaries already built there
# The binaries load ONNX Runtime at run time (ORT_DYLIB_PATH, the onnxruntime_path parameter, or
# the copy scripts/setup.sh installed: README, "Building").
cmake_minimum_required(VERSION 3.16)
project(smoke_seg_node NONE)

find_package(ament_cmake REQUIRED)

set(SMOKE_SEG_BIN_DIR "" CACHE PATH
  "folder holding smoke_seg_node, smoke_seg_fuse and smoke_seg already built; empty: cargo build --release")
set(executables smoke_seg_node smoke_seg_fuse smoke_seg)
set(workspace "${CMAKE_CURRENT_SOURCE_DIR}/..")

if(SMOKE_SEG_BIN_DIR STREQUAL "")
  find_program(CARGO cargo REQUIRED)
  set(bin_dir "${CMAKE_CURRENT_BINARY_DIR}/cargo/release")
  set(bin_args)
  foreach(exe ${executables})
    list(APPEND bin_args --bin ${exe})
  endforeach()
  add_custom_target(cargo_build ALL
    COMMAND "${CARGO}" build --release --locked -p smoke_seg_node ${bin_args}
            --target-dir "${CMAKE_CURRENT_BINARY_DIR}/cargo"
    WORKING_DIRECTORY "${workspace}"
    USES_TERMINAL
    COMMENT "cargo build --release of ${executables}")
else()
  set(bin_dir "${SMOKE_SEG_BIN_DIR}")
  foreach(exe ${executables})
    if(NOT EXISTS "${bin_dir}/${exe}")
      message(FATAL_ERROR "${bin_dir}/${exe} is missing: build it first (cargo build --workspace) or leave SMOKE_SEG_BIN_DIR empty")
    endif()
  endforeach()
endif()

foreach(exe ${executables})
  install(PROGRAMS "${bin_dir}/${exe}" DESTINATION lib/${PROJECT_NAME})
  # on PATH once the install is sourced (the launch file runs `smoke_seg_node`): a link, not a copy
  install(CODE "
    file(MAKE_DIRECTORY \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/bin\")
    file(CREATE_LINK \"../lib/${PROJECT_NAME}/${exe}\" \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/bin/${exe}\" SYMBOLIC)")
endforeach()

install(FILES
  "${workspace}/launch_yaml/smoke_seg_node.launch.yaml"
  "${workspace}/launch_yaml/smoke_seg_node.params.yaml"
  "${workspace}/launch_yaml/fastdds_profile.xml"
  DESTINATION share/${PROJECT_NAME}/launch)

ament_package()
