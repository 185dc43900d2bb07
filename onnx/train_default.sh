#!/usr/bin/env bash
# Reproduce the shipped robot-preset bundles (onnx/models/robot_{vt,va,ta}) and results.
#   onnx/train_default.sh [DATA_DIR] [VENV_DIR]
# Resumable: rerun after an interruption and finished stages are skipped.
# The three CE stages and the three triplet stages each run as parallel
# single-threaded processes (measured faster than one multi-threaded process on
# the shared 2-core machine, see README).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
DATA="${1:-/root/.cache/vat-cmr/data/default}"
VENV="${2:-/root/.cache/vat-cmr/venv}"
PY="$VENV/bin/python"
RUN="${VATCMR_RUN:-robot_default}"            # the paper's triplet schedule
SHIP="${VATCMR_SHIP_RUN:-robot_hard30}"      # the shipped bundles: same encoders, batch-hard triplets
RUNS="${VATCMR_RUNS:-/root/.cache/vat-cmr/runs}"
EPOCHS="${VATCMR_EPOCHS:-2}"
TRIPLET_EPOCHS="${VATCMR_TRIPLET_EPOCHS:-5}"
cd "$here"
T="$PY -m vatcmr_train.train --data $DATA --run $RUN --preset robot --dominant audio --batch 32 \
  --pre-epochs $EPOCHS --ce-epochs $EPOCHS --triplet-epochs $TRIPLET_EPOCHS --triplet-anchors 4096"
$T --only cache                       # decode the dataset into the tensor cache once
$T --only pre_vision & $T --only pre_touch & $T --only ce_audio & wait
$T --only features
$T --bundles vt & $T --bundles va & $T --bundles ta & wait
$T                                     # merge: everything is cached, writes result.json
# Shipped: the same encoders and features; the triplet stage with the batch's hardest
# negatives, 30 epochs over every train anchor (Table I compares both).
mkdir -p "$RUNS/$SHIP"
cp -n "$RUNS/$RUN/ce_audio.pt" "$RUNS/$RUN/encoders_shared.pt" "$RUNS/$RUN/features_shared.npz" "$RUNS/$SHIP/"
S="$PY -m vatcmr_train.train --data $DATA --run $SHIP --init-from $RUN --preset robot --dominant audio --batch 32 \
  --pre-epochs $EPOCHS --ce-epochs $EPOCHS --triplet-epochs 30 --triplet-anchors 0 --triplet-mining batch-hard"
$S --bundles vt & $S --bundles va & $S --bundles ta & wait
$S
$PY -m vatcmr_train.export --run "$SHIP" --data "$DATA" --out "${VATCMR_MODELS_OUT:-$here/models}" --bench
$PY -m vatcmr_train.baselines --data "$DATA" --out "${VATCMR_RESULTS_OUT:-$here/results}/baselines.json" --which cca
$PY -m vatcmr_train.baselines --data "$DATA" --out "${VATCMR_RESULTS_OUT:-$here/results}/baselines.json" --which objectfolder --features-run "$RUN"
$PY -m vatcmr_train.results --head "$SHIP" --faithful "$RUN" --baselines "${VATCMR_RESULTS_OUT:-$here/results}/baselines.json" --out "${VATCMR_RESULTS_OUT:-$here/results}"
