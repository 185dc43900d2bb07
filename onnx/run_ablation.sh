#!/usr/bin/env bash
# Tables II and III on a short schedule common to every cell (after train_default.sh):
#   onnx/run_ablation.sh [DATA_DIR] [VENV_DIR]
# Every cell starts from the headline run's pre_vision/pre_touch encoders and a
# randomly initialised audio encoder (as the reference implementation starts from
# ImageNet ResNets), then gets the same stage-1 CE schedule (1 epoch, batch 32, on
# a stratified 6,000-sample subset of train) and the same triplet schedule
# (5 epochs x 2,048 anchors). The gallery is always the full train split.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
DATA="${1:-/root/.cache/vat-cmr/data/default}"
VENV="${2:-/root/.cache/vat-cmr/venv}"
PY="$VENV/bin/python"
EPOCHS="${VATCMR_EPOCHS:-2}"
HEAD="${VATCMR_RUN:-robot_default}"
RUNS="${VATCMR_RUNS:-/root/.cache/vat-cmr/runs}"
cd "$here"
T="$PY -m vatcmr_train.train --data $DATA --preset robot --batch 32 --pre-epochs $EPOCHS --init-from $HEAD \
  --max-train 6000 --ce-epochs 1 --triplet-epochs 5 --triplet-anchors 2048"
# Table II: dominant audio / vision / touch / joint (attention fusion)
$T --run t2_audio --dominant audio & $T --run t2_vision --dominant vision & $T --run t2_touch --dominant touch &
$T --run t2_joint --dominant joint & wait
# Table III, concatenation rows: the dominant cells reuse the Table II encoders (the
# fusion does not enter the dominant CE loss); joint+concat retrains the joint CE.
for d in audio vision touch; do
  mkdir -p "$RUNS/t3c_$d"
  cp -n "$RUNS/t2_$d/ce_$d.pt" "$RUNS/t2_$d/features_shared.npz" "$RUNS/t3c_$d/"
done
$T --run t3c_audio --dominant audio --fusion concat & $T --run t3c_vision --dominant vision --fusion concat &
$T --run t3c_touch --dominant touch --fusion concat & $T --run t3c_joint --dominant joint --fusion concat & wait
