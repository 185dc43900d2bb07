#!/usr/bin/env bash
# The difficulty pilot of amendment 6 (onnx/README.md): one candidate
# catalogue's kNN on cross-entropy features (validation objects, K = 5) at a
# small budget, so that candidate generator rules can be screened before one of
# them is rendered and measured at the protocol's size. Resumable like
# open_world.sh: finished renders and encoder stages are skipped.
#   onnx/difficulty_pilot.sh NAME GENERATOR-ARGS...
#   onnx/difficulty_pilot.sh pA --catalogue procedural --coupling 1 --siblings 0 --graded
# Renders NAME_train_seed0 (150 objects, 60 / 10 / 10 samples each; PILOT_OBJECTS=300:
# 300 objects, 30 / 5 / 5) and
# NAME_val_seed1 (the protocol's 50 validation objects, 5 + 45 samples each),
# trains the seed-0 `sep` encoders at amendment 2's budget (5 passes over the
# smaller training split), and prints and writes the pilot's line to
# $RUNS/difficulty_pilot.jsonl. The test objects are never rendered here.
# VAT_CMR_OW_PRESET names the encoders' preset (default robot; another one's runs
# carry its name, NAME_spectral_ow_sep_seed0, so one pilot's catalogues serve both);
# PILOT_PASSES the encoders' passes (default 5, amendment 2's budget); PILOT_DATA_FROM=OTHER
# trains on pilot OTHER's catalogues (linked, not rendered again; same GENERATOR-ARGS).
set -euo pipefail
. "$(dirname "$0")/env.sh"
[ $# -ge 2 ] || { sed -n 2,18p "$0" >&2; exit 2; }
NAME="$1"; shift
case "$NAME" in *[!A-Za-z0-9]*|"") echo "pilot name '$NAME': letters and digits only" >&2; exit 2 ;; esac
D="$DATA_ROOT/protocol"
mkdir -p "$RUNS" "$D"
PRESET="${VAT_CMR_OW_PRESET:-robot}"; export VAT_CMR_OW_PRESET="$PRESET"
R="$(VAT_CMR_OW_TAG="$NAME" $PY -c 'from vatcmr_train import config; print(config.load().ow.run_prefix)')"   # run names
start=$(date +%s)
if [ -n "${PILOT_DATA_FROM:-}" ]; then   # pilot OTHER's catalogues (same generator arguments), linked
  for c in train_seed0 val_seed1; do
    [ -f "$D/${PILOT_DATA_FROM}_$c/manifest.json" ] || { echo "PILOT_DATA_FROM=$PILOT_DATA_FROM: no $D/${PILOT_DATA_FROM}_$c" >&2; exit 2; }
    [ -e "$D/${NAME}_$c" ] || ln -s "${PILOT_DATA_FROM}_$c" "$D/${NAME}_$c"
  done
fi
PASSES="${PILOT_PASSES:-5}"
gen "${NAME}_train_seed0" "$@" --object-seed 0 --objects "${PILOT_OBJECTS:-150}" --train 9000 --val 1500 --test 1500
gen "${NAME}_val_seed1" "$@" --object-seed 1 --objects 50 --train 250 --val 0 --test 2250
cd "$here"
T="$PY -m vatcmr_train train --data $D/${NAME}_train_seed0 --run ${R}ow_sep_seed0 --preset $PRESET --dominant audio \
   --batch 32 --pre-epochs $PASSES --ce-epochs $PASSES --select-on $D/${NAME}_val_seed1 --threads 1 --seed 0"
$T --only pre_vision & $T --only pre_touch & $T --only ce_audio & wait
VAT_CMR_OW_TAG="$NAME" $PY -m vatcmr_train ow_bench select --methods knn_ce --threads 2
VAT_CMR_OW_TAG="$NAME" $PY - "$NAME" "$(( $(date +%s) - start ))" "$*" "$PASSES" <<'PY' | tee -a "$RUNS/difficulty_pilot.jsonl"
import ast, json, sys
from vatcmr_train import config, ow_bench
ow = config.load().ow
name, seconds, args, passes = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
knn = json.loads(config.selection_path().read_text())["scores"]["knn_ce"][0]
log = (ow_bench.encoder_run("sep", 0) / "train.log").read_text().splitlines()
same = {}   # the kept epoch's same-modality kNN MAP@5 on the validation objects
for m, stage in (("vision", "pre_vision"), ("touch", "pre_touch"), ("audio", "ce_audio")):
    epochs = [ast.literal_eval(l.split(": ", 1)[1]) for l in log if f" {stage} epoch " in l]
    same[m] = round(max(e["val_objects_map5"] for e in epochs), 4)
print(json.dumps({"pilot": name, "generator": args, "preset": ow.preset.name, "passes": passes, "training_objects": len(json.loads((ow.data / ow.catalogues["train"] / "manifest.json").read_text())["objects"]), "knn_ce_val_map_at_5": round(knn["val_map_at_5_mean"], 4),
                  "same_modality_val_map_at_5": same,
                  "per_configuration": {k: round(v, 4) for k, v in knn["val_map_at_5"].items()},
                  "seconds": seconds}))
PY
