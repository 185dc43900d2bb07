#!/usr/bin/env bash
# The paper preset (ResNet-50 at 246 px) end to end on a tiny generated dataset:
# a few CE steps per branch, one short triplet epoch, export, onnxruntime-vs-PyTorch
# parity. It shows that the preset trains, exports and honours the bundle contract;
# training it for real is GPU work (README, "Presets").
#   onnx/paper_smoke.sh [WORK_DIR] [VENV_DIR]
set -euo pipefail
. "$(dirname "$0")/env.sh"
WORK="${1:-$CACHE/paper_smoke}"
PY="${2:-$VENV}/bin/python"
mkdir -p "$WORK"
if [ ! -f "$WORK/data/manifest.json" ]; then
  (cd "$here/.." && cargo run --release -q -- dataset generate --out "$WORK/data" \
     --train 100 --val 40 --test 40 --image-size 256)
fi
cd "$here"
/usr/bin/time -f "train: %e s wall" "$PY" -m vatcmr_train train --data "$WORK/data" --run "$WORK/run" --preset paper \
  --dominant audio --batch 5 --pre-epochs 1 --ce-epochs 1 --max-steps 4 --triplet-epochs 1 \
  --triplet-anchors 100 --bundles vt --workers 1
/usr/bin/time -f "export: %e s wall" "$PY" -m vatcmr_train export --run "$WORK/run" --data "$WORK/data" \
  --out "$WORK/models" --bundles vt --prefix paper
ls -l "$WORK/models/paper_vt"
