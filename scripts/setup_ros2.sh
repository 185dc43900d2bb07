#!/usr/bin/env bash
# Creates or updates a ROS 2 environment from PyPI's ros-jazzy-* (or
# ros-kilted-*) wheels, rclpy on Fast DDS (rmw_fastrtps_cpp), with vat_cmr_msgs
# built from msg/ by rosidl, for driving the node from rclpy and for the rclpy
# interop test; the Jazzy list also pins colcon and colcon-ros-cargo (the
# colcon test).
#   scripts/setup_ros2.sh [PREFIX]   (default: $VAT_CMR_CACHE/ros2-$DISTRO,
#                                     VAT_CMR_CACHE defaults to ~/.cache/vat-cmr)
#   VAT_CMR_ROS2_DISTRO=jazzy (default) or kilted
# PREFIX/venv          the wheels (scripts/requirements-ros2-$DISTRO.txt)
# PREFIX/vat_cmr_msgs  the built interface package (cmake + make install)
# PREFIX/env.sh        source it to use them: `. PREFIX/env.sh && python3 ...`
# Idempotent: each part carries a stamp of its inputs and an up-to-date part is
# left as it is, so a warm run only checks hashes.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$(pwd)"
cache="${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}"
distro="${VAT_CMR_ROS2_DISTRO:-jazzy}"
reqs="$repo/scripts/requirements-ros2-$distro.txt"
die() { echo "scripts/setup_ros2.sh: $*" >&2; exit 1; }
[ -f "$reqs" ] || die "no $reqs: VAT_CMR_ROS2_DISTRO is jazzy or kilted"
prefix="${1:-$cache/ros2-$distro}"
mkdir -p "$prefix"
prefix="$(cd "$prefix" && pwd)"
venv="$prefix/venv"
msgs="$prefix/vat_cmr_msgs"
build="$prefix/build/vat_cmr_msgs"
py="${PYTHON:-python3}"

# 1. The wheels, in a venv of their own (they pin numpy, cmake, empy, ...).
want_venv="$(sha256sum "$reqs" | cut -d' ' -f1)"
venv_stamp="$venv/.vatcmr-ros2-requirements.sha256"
if [ -f "$venv_stamp" ] && [ "$(cat "$venv_stamp")" = "$want_venv" ]; then
  echo "ROS 2 $distro wheels in $venv are up to date"
else
  "$py" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
    || die "the ros-$distro-* wheels are built for CPython 3.11 (cp311); $py is $("$py" -V 2>&1): set PYTHON=python3.11"
  [ -x "$venv/bin/python" ] || "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$reqs"
  echo "$want_venv" > "$venv_stamp"
  echo "ROS 2 $distro wheels installed in $venv"
fi
vpy="$venv/bin/python"

# 2. vat_cmr_msgs, rebuilt from scratch whenever msg/, the wheels or this
# script change (a clean install: a removed .msg leaves no stale type behind).
want_msgs="$( { echo "$want_venv"; find msg scripts/setup_ros2.sh -type f | LC_ALL=C sort | xargs sha256sum; } | sha256sum | cut -d' ' -f1)"
msgs_stamp="$msgs/.vatcmr-msgs.sha256"
if [ -f "$msgs_stamp" ] && [ "$(cat "$msgs_stamp")" = "$want_msgs" ]; then
  echo "vat_cmr_msgs in $msgs is up to date"
else
  for tool in make cc c++; do
    command -v "$tool" >/dev/null || die "building msg/ needs $tool (Debian: apt-get install build-essential)"
  done
  # The wheels' CMake targets name the include directories of the machine
  # that built them (manylinux's CPython and its numpy). Point those paths at
  # this interpreter's and the venv's numpy; a real directory there is kept.
  py_inc="$("$vpy" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$("$vpy" -c 'import numpy; print(numpy.get_include())')"
  [ -f "$py_inc/Python.h" ] || die "no Python.h in $py_inc: the Python headers are needed to build msg/"
  link() { # link PATH TARGET
    if [ -e "$1" ] && [ ! -L "$1" ]; then return; fi
    mkdir -p "$(dirname "$1")" && ln -sfn "$2" "$1" \
      || die "cannot link $1 -> $2 (the wheels' CMake files name that path; run as root or create the link)"
  }
  link /opt/python/cp311-cp311/include/python3.11 "$py_inc"
  link /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include "$np_inc"
  rm -rf "$build" "$msgs"
  mkdir -p "$build"
  (
    export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv" PATH="$venv/bin:$PATH"
    export LD_LIBRARY_PATH="$venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    cmake -S msg -B "$build" -Wno-dev -Wno-deprecated -DCMAKE_INSTALL_PREFIX="$msgs" \
      -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$vpy" >"$build/cmake.log" 2>&1 \
      || { tail -40 "$build/cmake.log" >&2; die "cmake of msg/ failed (log: $build/cmake.log)"; }
    make -C "$build" -j"${VAT_CMR_JOBS:-$(nproc)}" install >"$build/make.log" 2>&1 \
      || { tail -40 "$build/make.log" >&2; die "building msg/ failed (log: $build/make.log)"; }
  )
  echo "$want_msgs" > "$msgs_stamp"
  echo "vat_cmr_msgs built into $msgs"
fi

# 3. The environment to source (rewritten each run: it only names paths).
cat > "$prefix/env.sh.tmp" <<EOF
# ROS 2 $distro (PyPI wheels, Fast DDS) with vat_cmr_msgs; written by scripts/setup_ros2.sh.
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin\${PATH:+:\$PATH}"
export AMENT_PREFIX_PATH="$msgs:$venv\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
export PYTHONPATH="$msgs/lib/python3.11/site-packages\${PYTHONPATH:+:\$PYTHONPATH}"
export LD_LIBRARY_PATH="$msgs/lib:$venv/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_DISTRO=$distro
EOF
mv "$prefix/env.sh.tmp" "$prefix/env.sh"
# A cheap check that the environment loads (imports only: no DDS traffic).
(. "$prefix/env.sh" && python3 -c 'import rclpy, sensor_msgs.msg, vat_cmr_msgs.msg, vat_cmr_msgs.srv') \
  || die "rclpy or vat_cmr_msgs does not import from $prefix/env.sh"
echo "ROS 2 $distro environment ready: . $prefix/env.sh"
