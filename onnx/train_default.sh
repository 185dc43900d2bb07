#!/usr/bin/env bash
# Reproduce the paper-catalogue robot-preset bundles (onnx/models/paper/robot_{vt,va,ta}) and results.
#   onnx/train_default.sh [DATA_DIR] [VENV_DIR]
# Resumable: rerun after an interruption and finished stages are skipped.
# Part 1 (the shipped models): tensor cache, the three CE stages, features, the
# batch-hard triplet stage of the three bundles, export with parity check.
# Part 2 (the comparison columns of onnx/results): the paper's triplet schedule
# (random negatives) on the same features, CCA and ObjectFolder-style baselines,
# the tables. Stage times go to $RUNS/train_default.times.
# CE and triplet stages each run as three parallel single-threaded processes
# (measured faster than one multi-threaded process on the 2-core machine).
set -euo pipefail
. "$(dirname "$0")/env.sh"
DATA="${1:-$CACHE/data/default}"
PY="${2:-$VENV}/bin/python"
RUN="${VAT_CMR_RUN:-robot_default}"            # encoders + the paper's triplet schedule
SHIP="${VAT_CMR_SHIP_RUN:-robot_hard30}"      # the shipped bundles: same encoders, batch-hard triplets
MODELS_OUT="${VAT_CMR_MODELS_OUT:-$here/models/paper}"   # the paper-catalogue bundles (the open-world default: open_world.sh ship)
RESULTS_OUT="${VAT_CMR_RESULTS_OUT:-$here/results}"
EPOCHS="${VAT_CMR_EPOCHS:-2}"
TRIPLET_EPOCHS="${VAT_CMR_TRIPLET_EPOCHS:-5}"
mkdir -p "$RUNS" "$RESULTS_OUT"
TIMES="$RUNS/train_default.times"
cd "$here"
T="$PY -m vatcmr_train train --data $DATA --run $RUN --preset robot --dominant audio --batch 32 \
  --pre-epochs $EPOCHS --ce-epochs $EPOCHS --triplet-epochs $TRIPLET_EPOCHS --triplet-anchors 4096"
S="$PY -m vatcmr_train train --data $DATA --run $SHIP --init-from $RUN --preset robot --dominant audio --batch 32 \
  --pre-epochs $EPOCHS --ce-epochs $EPOCHS --triplet-epochs 30 --triplet-anchors 0 --triplet-mining batch-hard"

stamp "start (nproc $(nproc))"
$T --only cache; stamp "tensor cache done"    # decode the dataset into the tensor cache once
$T --only pre_vision & $T --only pre_touch & $T --only ce_audio & wait
stamp "CE stages done"
$T --only features; stamp "features done"
# Shipped: the encoders and features above; the triplet stage with the batch's hardest
# negatives, 30 epochs over every train anchor.
mkdir -p "$RUNS/$SHIP"
cp -n "$RUNS/$RUN/ce_audio.pt" "$RUNS/$RUN/encoders_shared.pt" "$RUNS/$RUN/features_shared.npz" "$RUNS/$SHIP/"
$S --bundles vt & $S --bundles va & $S --bundles ta & wait
$S; stamp "batch-hard triplet stages done"
$PY -m vatcmr_train export --run "$SHIP" --data "$DATA" --out "$MODELS_OUT" --bench
# The unknown-object thresholds (bundle.json unknown_rejection), on validation
# objects only: procedural object seed 1, 40 enrolled (K = 5), 10 unknown.
VAT_CMR="${VAT_CMR_BIN:-cargo run --release --quiet --manifest-path $here/../Cargo.toml --}"
CAL="$CACHE/data/val_seed1_calibration"
[ -f "$CAL/manifest.json" ] || $VAT_CMR dataset generate --out "$CAL" --catalogue procedural --object-seed 1 \
  --objects 50 --train 250 --val 0 --test 1000 --force
$VAT_CMR eval --data "$CAL" --models "$MODELS_OUT" --unknown-objects 10 --calibrate
stamp "part 1 done: shipped models exported to $MODELS_OUT and calibrated"

# Part 2: Table I's other columns.
$T --bundles vt & $T --bundles va & $T --bundles ta & wait
$T; stamp "paper-schedule triplet stages done"
$PY -m vatcmr_train baselines --data "$DATA" --out "$RESULTS_OUT/baselines.json" --which cca
$PY -m vatcmr_train baselines --data "$DATA" --out "$RESULTS_OUT/baselines.json" --which objectfolder --features-run "$RUN"
stamp "baselines done"
$PY -m vatcmr_train paired --data "$DATA" --head "$SHIP" --features-run "$RUN" --out "$RESULTS_OUT/paired.json"
$PY -m vatcmr_train results --head "$SHIP" --faithful "$RUN" --baselines "$RESULTS_OUT/baselines.json" \
  --paired "$RESULTS_OUT/paired.json" --out "$RESULTS_OUT"
stamp "part 2 done: tables in $RESULTS_OUT"
