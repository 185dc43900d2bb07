#!/usr/bin/env bash
# bag eval throughput on a 10-minute simulated recording (the sim's defaults:
# 640x480 rgb8 camera at 30 Hz, 320x240 tactile at 30 Hz, 44.1 kHz audio;
# 20 objects in turn, 3 s each), then a read+decode-only pass for the
# "decoded x real time" figure. Needs about 6 GB of disk under OUT.
#   scripts/bench_bag_eval.sh [OUT_DIR] [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}/bench-bag}"
secs="${2:-600}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}/target}"
cargo build --release --locked --quiet
bin="$CARGO_TARGET_DIR/release/vat-cmr"
mkdir -p "$out"
bag="$out/sim_${secs}s"
objects="ceramic_mug ceramic_bowl ceramic_plate ceramic_vase glass_cup glass_bottle glass_bowl wood_bowl wood_box wood_plate plastic_bottle plastic_box plastic_cup iron_pan iron_pot steel_pan steel_can steel_mug polycarbonate_bottle polycarbonate_box"
[ -d "$bag" ] || /usr/bin/time -f "record-sim: %e s wall, %M KB max RSS" "$bin" bag record-sim "$bag" --duration-s "$secs" --objects $objects
du -sh "$bag"
/usr/bin/time -f "bag eval --trigger onset: %e s wall, %M KB max RSS" "$bin" bag eval "$bag" --trigger onset --out "$out/results.jsonl"
/usr/bin/time -f "bag eval --decode-only: %e s wall, %M KB max RSS" "$bin" bag eval "$bag" --decode-only
