#!/usr/bin/env bash
# The committed tables, rendered again from their committed JSON alone and compared byte for byte:
#   onnx/render_tables.sh [OUT_DIR]     # default: a fresh temporary directory
# Tables I-III (results/table{1,2,3}.md from table{1,2,3}.json: `vatcmr_train results --from-json`) and the
# open-world report (results/open_world_gc150.md and its conditions figure from open_world_gc150.json:
# `vatcmr_train ow_report --from-json`) go through the renderers the full pipelines use; no run, data or
# training is needed (a few seconds). Exit status 1, with the differences, if any file differs from the
# committed one. What the JSON files are computed from (lost runs) is in results/README.md.
set -euo pipefail
. "$(dirname "$0")/env.sh"
OUT="${1:-$(mktemp -d)}"
mkdir -p "$OUT"
cd "$here"
"$PY" -m vatcmr_train results --from-json results --out "$OUT"
VAT_CMR_OW_TAG=gc150 VAT_CMR_OW_PRESET=robot "$PY" -m vatcmr_train ow_report --from-json --out "$OUT"
status=0
for f in table1.md table2.md table3.md open_world_gc150.md open_world_gc150_conditions.png; do
  if cmp "$OUT/$f" "results/$f"; then
    echo "identical: results/$f"
  else
    status=1
    case "$f" in *.md) diff -u "results/$f" "$OUT/$f" || true ;; esac
  fi
done
[ "$status" = 0 ] && echo "every rendered file is byte for byte the committed one ($OUT)"
exit "$status"
