#!/usr/bin/env bash
# Builds the interface packages with colcon and ROS 2 Jazzy's build tools from PyPI (see
# ../shared/docs/ros2.md, "Building interface packages"), as an operator's colcon workspace would:
#
#   .cache/colcon-venv/       cmake, colcon and the ros-jazzy-* build wheels (scripts/requirements-colcon.txt)
#   .cache/colcon/install/    smoke_seg_msgs (this repository's package), a test-only vision_msgs
#                             (tests/colcon/vision_msgs with smoke_seg_msgs/interfaces/vision_msgs/msg),
#                             and, where scripts/setup.sh installed the ros2 command line from
#                             ../shared/peers, its tf2_msgs and composition_interfaces (`ros2 launch`)
#
# Called by scripts/setup.sh; idempotent (a stamp of the inputs skips a rebuild). The tests load the
# generated Python classes from .cache/colcon/install (tests/src/lib.rs, `colcon_env`).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cache="$root/.cache"
PY="${PYTHON:-python3}"
log() { printf '[setup] %s\n' "$*" >&2; }

venv="$cache/colcon-venv"
req="$root/scripts/requirements-colcon.txt"
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  log "creating the colcon environment $venv"
  [ -x "$venv/bin/python" ] || "$PY" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  # The wheels' CMake exports name the include folders of the machine that built them
  # (/opt/python/cp311-cp311/...): point them at this Python's and this venv's numpy.
  pyinc="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  npinc="$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')"
  { grep -rl --include='*.cmake' '/opt/python/cp311-cp311' "$venv/share" || true; } | while read -r f; do
    sed -i "s#/opt/python/cp311-cp311/include/python3.11#$pyinc#g; s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$npinc#g" "$f"
  done
  echo "$want" > "$stamp"
fi

ws="$cache/colcon"
src="$ws/src"
# the packages without a PyPI wheel that ../shared/peers' tools carry as sources
tools_src="$cache/venv/ros2-jazzy-tools/interfaces"
extra=()
for p in tf2_msgs composition_interfaces; do
  [ -f "$tools_src/$p/package.xml" ] && extra+=("$tools_src/$p")
done
inputs="$(cat "$req" "$root"/smoke_seg_msgs/{package.xml,CMakeLists.txt} "$root"/smoke_seg_msgs/msg/*.msg \
  "$root"/tests/colcon/vision_msgs/* "$root"/smoke_seg_msgs/interfaces/vision_msgs/msg/*.msg | sha256sum | cut -d' ' -f1) ${extra[*]:-}"
if [ -f "$ws/.inputs.sha256" ] && [ "$(cat "$ws/.inputs.sha256")" = "$inputs" ] && [ -d "$ws/install/smoke_seg_msgs" ]; then
  exit 0
fi
log "colcon-building smoke_seg_msgs, the test-only vision_msgs and ${extra[*]:-(no ros2 tools interfaces)} into $ws/install"
rm -rf "$ws"
mkdir -p "$src/vision_msgs/msg"
# A colcon crawl of a workspace holding this repository must not find the copies below.
touch "$cache/COLCON_IGNORE"
cp "$root"/tests/colcon/vision_msgs/{package.xml,CMakeLists.txt} "$src/vision_msgs/"
cp "$root"/smoke_seg_msgs/interfaces/vision_msgs/msg/*.msg "$src/vision_msgs/msg/"
(
  cd "$ws"
  export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv" PATH="$venv/bin:$PATH"
  unset PYTHONPATH
  if ! "$venv/bin/colcon" --log-base "$ws/log" build --paths "$root/smoke_seg_msgs" "$src/vision_msgs" ${extra[@]+"${extra[@]}"} \
      --build-base "$ws/build" --install-base "$ws/install" \
      --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF >"$ws/build.log" 2>&1; then
    tail -n 40 "$ws/build.log" >&2
    log "colcon build failed: the whole log is $ws/build.log"
    exit 1
  fi
)
echo "$inputs" > "$ws/.inputs.sha256"
