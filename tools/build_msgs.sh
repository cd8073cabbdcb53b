#!/usr/bin/env bash
# Build msg_defs (the hosm_msgs interface package) with the ROS 2 wheels' rosidl toolchain
# and install it into the virtual environment PREFIX, the way colcon would install it into
# a workspace. Usage: tools/build_msgs.sh PREFIX [BUILD_DIR]
set -euo pipefail
prefix=$(cd "$1" && pwd)
root=$(cd "$(dirname "$0")/.." && pwd)
build=${2:-$root/build/hosm_msgs}
cmake_bin=$(command -v cmake || true)
if [ -z "$cmake_bin" ]; then
  "$prefix/bin/python" -m pip install -q "cmake==3.31.6"
  cmake_bin="$prefix/bin/cmake"
fi
export PATH="$prefix/bin:$PATH" AMENT_PREFIX_PATH="$prefix" CMAKE_PREFIX_PATH="$prefix"
mkdir -p "$build"
"$cmake_bin" -S "$root/msg_defs" -B "$build" -DCMAKE_INSTALL_PREFIX="$prefix" \
  -DCMAKE_PREFIX_PATH="$prefix" -DPython3_EXECUTABLE="$prefix/bin/python" \
  -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > "$build/configure.log" 2>&1 \
  || { tail -40 "$build/configure.log"; exit 1; }
"$cmake_bin" --build "$build" -j "$(nproc)" > "$build/build.log" 2>&1 || { tail -40 "$build/build.log"; exit 1; }
"$cmake_bin" --install "$build" > "$build/install.log" 2>&1 || { tail -40 "$build/install.log"; exit 1; }
echo "hosm_msgs installed into $prefix"
