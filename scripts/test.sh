#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests (with the Python
# reference implementations: onnxruntime, rosbags, Cyclone DDS, and rclpy on
# Fast DDS from the ros-jazzy-* and ros-kilted-* wheels, and a throwaway
# PostgreSQL server for the shared fleet gallery), then the Python
# training/export package in onnx/.
# The virtual environments live in a cache directory outside the clone
# (VAT_CMR_CACHE, default ~/.cache/vat-cmr), so repeated runs are incremental
# and a cold run still works. The build goes where `cargo run --release`
# puts it (./target, or CARGO_TARGET_DIR when set), so a newcomer who ran the
# demo first builds the crate once; CI (.ci/run) sets CARGO_TARGET_DIR to its
# cache directory.
set -euo pipefail
cd "$(dirname "$0")/.."
export VAT_CMR_CACHE="${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}"
export VAT_CMR_VENV="${VAT_CMR_VENV:-$VAT_CMR_CACHE/venv}"
# A missing reference implementation fails the run instead of skipping tests.
export VAT_CMR_REQUIRE_PYTHON=1
mkdir -p "$VAT_CMR_CACHE"

echo "== Python environment ($VAT_CMR_VENV)"
scripts/setup.sh "$VAT_CMR_VENV"

# The rclpy peers' ROS 2 environments ($VAT_CMR_CACHE/ros2-jazzy, ros2-kilted).
for distro in jazzy kilted; do
  echo "== ROS 2 $distro environment for the rclpy peer"
  VAT_CMR_ROS2_DISTRO=$distro scripts/setup_ros2.sh
done

echo "== PostgreSQL server binaries for the fleet tests (a throwaway server per run)"
scripts/setup_postgres.sh

echo "== Structure guards: module layers, function lengths, docs/architecture.md"
python3 scripts/module_deps.py --check src
python3 scripts/fn_lengths.py
python3 scripts/architecture.py --check

echo "== Rust: unit and integration tests (release profile: the renderers are slow unoptimised)"
cargo test --release --locked

echo "== Python: onnx/ (model, metrics, smoke train -> export -> parity)"
(cd onnx && "$VAT_CMR_VENV/bin/python" -m pytest -q tests)
