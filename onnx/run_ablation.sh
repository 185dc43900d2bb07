#!/usr/bin/env bash
# Tables II and III on a short schedule common to every cell (after train_default.sh, or alone):
#   onnx/run_ablation.sh [DATA_DIR] [VENV_DIR]
# Every cell starts from the headline run's pre_vision/pre_touch encoders and a
# randomly initialised audio encoder (as the reference implementation starts from
# ImageNet ResNets), then gets the same stage-1 CE schedule (1 epoch, batch 32, on
# a stratified 6,000-sample subset of train) and the same triplet schedule
# (the paper's random negatives, Adam 1e-4, 5 epochs x 2,048 anchors). The gallery
# is always the full train split. Resumable; at most VAT_CMR_JOBS (2) single-threaded
# cells run at once.
set -euo pipefail
. "$(dirname "$0")/env.sh"
DATA="${1:-$CACHE/data/default}"
PY="${2:-$VENV}/bin/python"
EPOCHS="${VAT_CMR_EPOCHS:-2}"
HEAD="${VAT_CMR_RUN:-robot_default}"
JOBS="${VAT_CMR_JOBS:-2}"
cd "$here"
cell() {  # cell RUN DOMINANT FUSION
  "$PY" -m vatcmr_train train --data "$DATA" --preset robot --batch 32 --pre-epochs "$EPOCHS" \
    --init-from "$HEAD" --max-train 6000 --ce-epochs 1 --triplet-epochs 5 --triplet-anchors 2048 \
    --run "$1" --dominant "$2" --fusion "$3" > "$RUNS/$1.out" 2>&1 \
    && echo "$(date -u +%T) $1 done" || { echo "$(date -u +%T) $1 FAILED (see $RUNS/$1.out)"; return 1; }
}
export -f cell; export PY DATA EPOCHS HEAD RUNS
# The cells' image encoders: the headline run's pre_vision/pre_touch, trained here with
# train_default.sh's arguments when that script has not run (finished stages are loaded).
mkdir -p "$RUNS"
"$PY" -m vatcmr_train train --data "$DATA" --run "$HEAD" --preset robot --only cache > "$RUNS/${HEAD}_cache.out" 2>&1
pids=()
for m in vision touch; do
  "$PY" -m vatcmr_train train --data "$DATA" --run "$HEAD" --preset robot --dominant audio --batch 32 \
    --pre-epochs "$EPOCHS" --ce-epochs "$EPOCHS" --only "pre_$m" > "$RUNS/${HEAD}_pre_$m.out" 2>&1 & pids+=($!)
done
for p in "${pids[@]}"; do wait "$p" || { echo "$HEAD pre stage FAILED (see $RUNS/${HEAD}_pre_*.out)"; exit 1; }; done
echo "$(date -u +%T) $HEAD pre_vision, pre_touch ready"
# Table II: dominant audio / vision / touch / joint (attention fusion); the joint cell
# (three joint CE models) is the longest, so it starts first.
printf '%s\n' "t2_joint joint attention" "t2_audio audio attention" "t2_vision vision attention" \
  "t2_touch touch attention" | xargs -P "$JOBS" -L 1 bash -c 'cell "$0" "$1" "$2"'
# Table III, concatenation rows: the dominant cells reuse the Table II encoders and
# features (the fusion does not enter the dominant CE loss); joint+concat retrains
# the joint CE with the concatenation fusion.
for d in audio vision touch; do
  mkdir -p "$RUNS/t3c_$d"
  cp -n "$RUNS/t2_$d/ce_$d.pt" "$RUNS/t2_$d/encoders_shared.pt" "$RUNS/t2_$d/features_shared.npz" "$RUNS/t3c_$d/"
done
printf '%s\n' "t3c_joint joint concat" "t3c_audio audio concat" "t3c_vision vision concat" \
  "t3c_touch touch concat" | xargs -P "$JOBS" -L 1 bash -c 'cell "$0" "$1" "$2"'
# Tables II-III with their notes, and Table I when train_default.sh's shipped run is here
# (train_default.sh's part 2 writes Table I alone and leaves II/III as they are)
RESULTS_OUT="${VAT_CMR_RESULTS_OUT:-$here/results}"
SHIP="${VAT_CMR_SHIP_RUN:-robot_hard30}"
T1=()
[ -f "$RUNS/$SHIP/result.json" ] && T1=(--head "$SHIP" --faithful "$HEAD" --baselines "$RESULTS_OUT/baselines.json" \
  --paired "$RESULTS_OUT/paired.json")
"$PY" -m vatcmr_train results "${T1[@]}" --t2 audio=t2_audio,vision=t2_vision,touch=t2_touch,joint=t2_joint \
  --t3-concat audio=t3c_audio,vision=t3c_vision,touch=t3c_touch,joint=t3c_joint --out "$RESULTS_OUT"
