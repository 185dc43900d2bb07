#!/usr/bin/env bash
# The whole test suite. Build outputs and the Python virtual environment live
# in a cache directory outside the clone (VAT_CMR_CACHE, default
# ~/.cache/vat-cmr), so repeated runs are incremental and a cold run still works.
set -euo pipefail
cd "$(dirname "$0")/.."
export VAT_CMR_CACHE="${VAT_CMR_CACHE:-$HOME/.cache/vat-cmr}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$VAT_CMR_CACHE/target}"
mkdir -p "$VAT_CMR_CACHE"

echo "== Rust: unit and integration tests (release profile: the renderers are slow unoptimised)"
cargo test --release --locked
