#!/usr/bin/env bash
# Wall-clock time of the full default dataset (34,500 samples) on this machine.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-$(mktemp -d)/vat}"
cargo build --release --locked
start=$(date +%s.%N)
"${CARGO_TARGET_DIR:-target}/release/vat-cmr" dataset generate --out "$out" "${@:2}"
end=$(date +%s.%N)
echo "full dataset: $(echo "$end - $start" | bc) s wall clock, $(du -sh "$out" | cut -f1) on disk, into $out"
