#!/usr/bin/env bash
# Protocol v2 (onnx/PROTOCOL.md, "Protocol v2" and its amendments) end to end, resumable:
# rerun after an interruption and finished stages are skipped (every run checkpoints
# under the runs root, every evaluation is a file there).
#   onnx/protocol_v2.sh [SEEDS]        # data, the methods' encoders at SEEDS (default "0 1 2"), validation results, report
#   onnx/protocol_v2.sh test           # the test objects: rendered (nominal, robot, harsh), scored once per method, report
#   onnx/protocol_v2.sh aug [SEED]     # amendment 5's half-robot catalogue and supcon_patch3_aug (default seed 0), then validation
#   onnx/protocol_v2.sh study [SEED]   # amendments 4, 6: both methods at SEED (default 0) continued to 30 passes, then validation
#   onnx/protocol_v2.sh wide ["SEEDS"]  # amendment 7: the 510-object catalogue, supcon_patch3_wide at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh wider ["SEEDS"] # amendment 8: the 1,020-object catalogue, supcon_patch3_wider at SEEDS (default 0), 10 passes
#   onnx/protocol_v2.sh wider30 ["SEEDS"] # amendment 9: the same catalogue, supcon_patch3_wider at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh wideraug ["SEEDS"] # amendment 10: half-robot samples of the 1,020 objects, supcon_patch3_wider_aug at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh widest ["SEEDS"] # amendment 12: 2,550 objects x 10 samples, supcon_patch3_widest at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh widestaug ["SEEDS"] # amendment 14: half-robot samples of the 2,550 objects, supcon_patch3_widest_aug at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh widestbal ["SEEDS"] # amendment 16: amendment 12's catalogue in batches of 64 objects x 2 samples, supcon_patch3_widest_bal at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh widest20bal ["SEEDS"] # amendment 19: 2,550 objects x 20 samples in balanced batches, supcon_patch3_widest20_bal at SEEDS (default "0 1"), 15 passes (the one budget)
#   onnx/protocol_v2.sh widest20infonce ["SEEDS"] # amendment 20: InfoNCE at amendment 19's budget (2,550 objects x 20 samples), infonce_patch3_widest20_e15 at SEEDS (default "0 1"), 15 passes
#   onnx/protocol_v2.sh widest20e30 ["SEEDS"] # amendment 21: amendments 19 and 20's runs at SEEDS (default "0 1") continued to 30 passes (twice the one budget), the candidate's pair first
#   onnx/protocol_v2.sh wideinfonce ["SEEDS"] # amendment 17: InfoNCE at the shipped budget (510 objects x 50 samples), infonce_patch3_wide at SEEDS (default "0 1"), 10 then 30 passes
#   onnx/protocol_v2.sh baselines ["SEEDS"] # amendment 11: supcon_patch3 and the baselines at v2's frozen budget, SEEDS (default "0 1"), then validation
#   onnx/protocol_v2.sh ship           # amendments 3, 10, 13: the passing run, calibrated on both validation views, to onnx/models if it passes the gates
#   onnx/protocol_v2.sh pooled         # amendment 15: onnx/models' thresholds on the nominal view and pooled over both, in copies, and their verdicts
#   onnx/protocol_v2.sh profile        # amendment 18: onnx/models' robot sensing profile, read on the robot view of the validation objects, and its verdicts
#   onnx/protocol_v2.sh robust         # amendment 10: a candidate that did not ship, to onnx/models/robust where it beats that set
#   onnx/protocol_v2.sh demogate A DIR_A B DIR_B # amendment 20: the demo gate, model set A (in DIR_A, the candidate) against B, `vat-cmr demo` on ten groups of validation objects
#   onnx/protocol_v2.sh report         # only onnx/results/protocol_v2.{md,json}, from the saved results
# VAT_CMR_V2_MODELS=DIR puts DIR (a copy of onnx/models) where ship and robust read and replace the bundles.
# Stage times go to $RUNS/protocol_v2.times.
set -euo pipefail
. "$(dirname "$0")/env.sh"
D="$DATA_ROOT/protocol"
mkdir -p "$RUNS" "$D"
TIMES="$RUNS/protocol_v2.times"
cd "$here"
V="$PY -m vatcmr_train v2"
# the bundles the shipped rows score and ship and robust replace: onnx/models, or a copy for a dry run
export VAT_CMR_V2_MODELS="${VAT_CMR_V2_MODELS:-$here/models}"
MODELS="$VAT_CMR_V2_MODELS"
rust_eval() {   # amendment 3's Rust check: vat-cmr eval of the shipped bundles on the v2 catalogue $1
  local out="$RUNS/v2/shipped/${1}_rust.json"
  mkdir -p "$RUNS/v2/shipped"
  [ -f "$out" ] || (cd "$here/.." && cargo run --release -q -- eval --data "$D/graded_${1}_seed$([ $1 = val ] && echo 11 || echo 12)" \
    --models "$MODELS" --unknown-objects 10 --out "$out" > /dev/null)
}
cache_tensors() {   # cache_tensors CATALOGUE...: their tensor caches, once, before side-by-side runs would each decode them
  for c in "$@"; do
    $PY -c "import sys; from vatcmr.constants import PRESETS; from vatcmr_train.tensors import load_tensors; load_tensors(sys.argv[1], PRESETS['robot-patch3'])" "$D/$c"
  done
}
passes() {   # passes N CATALOGUE RUN SEEDS...: supcon_patch3's schedule at SEEDS side by side; N = 30 continues v2_RUN${FROM}_seedS's
             # state (FROM unset: the 10-pass run; amendment 21's _e15: the 15-pass run), copied once, as v2_RUN_e30_seedS
             # (PASS_ARGS: further arguments of every run, e.g. amendment 16's --balanced 2;
             # LABELS: the supervision, --supervised unless set, empty for amendment 17's label-free InfoNCE)
  local n=$1 cat=$2 run=v2_$3; shift 3
  for s in "$@"; do
    local r=${run}_seed$s
    if [ "$n" = 30 ]; then
      r=${run}_e30_seed$s
      if [ ! -d "$RUNS/$r" ]; then
        local from="$RUNS/${run}${FROM:-}_seed$s"
        [ -d "$from" ] || { echo "protocol_v2.sh: $r continues $from, which is absent (a fresh runs root?): run the stage that trains it first" >&2; return 1; }
        cp -a "$from" "$RUNS/$r.tmp" && mv "$RUNS/$r.tmp" "$RUNS/$r"
      fi
    fi
    $PY -m vatcmr_train infonce --preset robot-patch3 ${LABELS---supervised} --data $D/$cat --select-on $D/graded_val_seed11 \
      --batch 128 --threads 1 --epochs $n --run $r --seed $s ${PASS_ARGS:-} &
  done
  wait
}
budget10() {   # budget10 METHOD SEED [ARGS...]: v2's one budget (supcon_patch3's schedule, 10 passes on the 150 objects) as v2_METHOD_seedSEED
  local m=$1 s=$2; shift 2
  $PY -m vatcmr_train infonce --preset robot-patch3 --data $D/graded_train_seed0 --select-on $D/graded_val_seed11 \
    --epochs 10 --batch 128 --threads 1 --run v2_${m}_seed$s --seed $s "$@"
}
ten_then_thirty() {   # ten_then_thirty CATALOGUE RUN NAME SEEDS...: amendment 7's schedule, 10 passes then continued to 30, stamped as NAME
  local cat=$1 run=$2 name=$3; shift 3
  passes 10 $cat $run "$@"
  stamp "$name at 10 passes done"
  passes 30 $cat $run "$@"
  stamp "$name at 30 passes done"
}
thirty_then_val() {   # thirty_then_val CATALOGUE RUN NAME SEEDS...: a rendered training catalogue's 30-pass run, then
                      # the validation results and the report (val_results)
  local cat=$1 run=$2 name=$3; shift 3
  gen_val graded_val_seed11
  cache_tensors $cat graded_val_seed11
  stamp "$name catalogues done"
  ten_then_thirty $cat $run "$name" "$@"
  val_results
}
fifteen_then_val() {   # fifteen_then_val RUN NAME SEEDS...: amendment 19's catalogue (2,550 objects x 20 samples), RUN's 15 passes
                       # (the one budget), then the validation results and the report
  local run=$1 name=$2; shift 2
  gen graded_train_seed0_widest20 --world graded --object-seed 0 --objects 2550 --train 51000 --val 0 --test 0
  gen_val graded_val_seed11
  cache_tensors graded_train_seed0_widest20 graded_val_seed11
  stamp "$name catalogues done"
  passes 15 graded_train_seed0_widest20 $run "$@"
  stamp "$name at 15 passes done"
  val_results
}
val_results() {   # the validation results (with what evaluate reads beside them: the 150 objects' new samples, the robot
                  # view of the validation objects) and the report
  gen_train150
  gen_val graded_val_seed11_robot --conditions robot
  $V evaluate --split val --threads 2
  $V report
}
score() {   # score MODELS CATALOGUE OUT [--calibrate]: vat-cmr eval of MODELS on the v2 catalogue, both rankings, to OUT
  (cd "$here/.." && cargo run --release -q -- eval --data "$D/$2" --models "$1" --unknown-objects 10 \
    --evidence both --out "$3" ${4:-} > /dev/null)
}
two_view() {   # two_view MODELS OUT [ARGS]: amendment 13's calibration of MODELS (the every-sense weights on the nominal
               # validation objects and their robot view, the threshold on the nominal view, or as ARGS say), its results to OUT
  score "$1" graded_val_seed11 "$2" "--calibrate --calibrate-also $D/graded_val_seed11_robot ${3:-}"
}
robot_profile() {   # robot_profile OUT: amendment 18: in OUT, a staging copy of onnx/models with the robot sensing profile (thresholds read on the robot
                    # view of the validation objects, under the stored weights), and what the nominal thresholds and the profile
                    # decide on the robot views of the validation and test objects; then onnx/models takes the copy's bundle.json files
  local out="$1"; rm -rf "$out"; mkdir -p "$out/models"
  cp -a "$MODELS"/robot_* "$out/models/"
  score "$out/models" graded_val_seed11_robot "$out/calibrate_robot.json" "--calibrate --profile robot"
  for c in graded_val_seed11_robot graded_test_seed12_robot; do
    score "$out/models" $c "$out/nominal_$c.json"
    score "$out/models" $c "$out/robot_profile_$c.json" "--profile robot"
  done
  $V verdicts --dir "$out" --rankings all,cross_modal
  for b in "$out"/models/robot_*; do cp "$b/bundle.json" "$MODELS/$(basename "$b")/bundle.json"; done
  stamp "amendment 18's robot sensing profile in $MODELS"
}
demo_gate() {   # demo_gate OUT A DIR_A B DIR_B: amendment 20: `vat-cmr demo` as a user runs it on ten groups of ten validation
               # objects (seed 11, objects 0-99) and once on the demo's own seed 9 (reported only), by model sets A (DIR_A,
               # the candidate) and B, interleaved by group; the transcripts in OUT/NAME/, then the gate (fails where it does)
  # (called in `if`, where set -e does not stop: each step returns its failure itself)
  local out="$1" g
  # one binary for every run, copied out of the build folder that later builds replace
  (cd "$here/.." && cargo build --release -q) && mkdir -p "$out/bin" \
    && cp "${CARGO_TARGET_DIR:-$here/../target}/release/vat-cmr" "$out/bin/vat-cmr" || return 1
  demo() {   # demo NAME DIR SEED FIRST: one demo's transcript, once
    local f="$out/$1/seed${3}_first$4.txt"; mkdir -p "$out/$1"
    [ -f "$f" ] || { (cd "$here/.." && "$out/bin/vat-cmr" demo --models "$2" --object-seed $3 --first $4) > "$f.part" \
                     && mv "$f.part" "$f"; } || { echo "amendment 20: the demo of $1 failed ($f.part)" >&2; return 1; }
  }
  for g in 0 1 2 3 4 5 6 7 8 9; do
    if [ $((g % 2)) = 0 ]; then demo "$2" "$3" 11 $((10 * g)) && demo "$4" "$5" 11 $((10 * g)) || return 1
    else demo "$4" "$5" 11 $((10 * g)) && demo "$2" "$3" 11 $((10 * g)) || return 1; fi
    stamp "amendment 20's demo gate ($2 against $4), group $g done"
  done
  demo "$2" "$3" 9 0 && demo "$4" "$5" 9 0 && $V demo-gate --dir "$out" --candidate "$2" --incumbent "$4"
}
# the catalogues several stages render, each from one argument list
gen_val() {   # gen_val NAME ARGS...: the validation objects (object seed 11), nominal or under ARGS' conditions
  gen "$1" --world graded --object-seed 11 --objects 50 --train 250 --val 0 --test 2250 "${@:2}"
}
gen_wide() {   # amendment 7's training catalogue: 510 objects x 50 samples (the shipped bundles' budget)
  gen graded_train_seed0_wide --world graded --object-seed 0 --objects 510 --train 25500 --val 4590 --test 4590
}
gen_train150() {   # v2's first training catalogue: 150 objects, whose test split is the 150 objects' new samples
  gen graded_train_seed0 --world graded --object-seed 0 --objects 150 --train 25500 --val 4500 --test 4500
}
case "${1:-}" in
  report) $V report; exit ;;
  aug)   # amendment 5: the half-robot training catalogue, the robot view of the validation objects, supcon_patch3_aug at seed ${2:-0}
    gen_val graded_val_seed11_robot --conditions robot
    gen graded_train_seed0_robot50 --world graded --object-seed 0 --objects 150 --train 25500 --val 0 --test 0 \
      --conditions robot --condition share=0.5
    stamp "amendment 5 catalogues done"
    $PY -m vatcmr_train infonce --preset robot-patch3 --supervised --data $D/graded_train_seed0_robot50 \
      --select-on $D/graded_val_seed11 --epochs 10 --batch 128 --threads ${VAT_CMR_THREADS:-1} --run v2_supcon_patch3_aug_seed${2:-0} --seed ${2:-0}
    stamp "amendment 5 seed ${2:-0} done"
    $V evaluate --split val --threads 2
    $V report; exit ;;
  study)   # amendments 4 and 6: both methods at seed ${2:-0} continued from their 10-pass state to 30 passes
    s=${2:-0}
    declare -A EXTRA=([supcon_patch3]="" [supcon_attr_bal]="--attributes 0.5 --balanced 4")
    for m in supcon_patch3 supcon_attr_bal; do
      [ -d "$RUNS/v2_${m}_e30_seed$s" ] || cp -a "$RUNS/v2_${m}_seed$s" "$RUNS/v2_${m}_e30_seed$s"
      $PY -m vatcmr_train infonce --preset robot-patch3 --supervised --data $D/graded_train_seed0 \
        --select-on $D/graded_val_seed11 --epochs 30 --batch 128 --threads 1 --run v2_${m}_e30_seed$s --seed $s ${EXTRA[$m]} &
    done
    wait
    stamp "30 passes at seed $s done"
    $V evaluate --split val --threads 2
    $V report; exit ;;
  wide)   # amendment 7: the 510-object training catalogue; supcon_patch3_wide at SEEDS (default "0 1"), 10 passes, then 30
    gen_wide
    cache_tensors graded_train_seed0_wide
    stamp "amendment 7 catalogue done"
    passes 10 graded_train_seed0_wide supcon_patch3_wide ${2:-0 1}
    stamp "amendment 7 at 10 passes done"
    $V evaluate --split val --threads 2
    passes 30 graded_train_seed0_wide supcon_patch3_wide ${2:-0 1}
    stamp "amendment 7 at 30 passes done"
    $V evaluate --split val --threads 2
    $V report; exit ;;
  wider)   # amendment 8: the 1,020-object training catalogue; supcon_patch3_wider at SEEDS (default 0), a 10-pass screen
    gen graded_train_seed0_wider --world graded --object-seed 0 --objects 1020 --train 25500 --val 5100 --test 5100
    cache_tensors graded_train_seed0_wider
    passes 10 graded_train_seed0_wider supcon_patch3_wider ${2:-0}
    stamp "amendment 8 at 10 passes done"
    $V evaluate --split val --threads 2
    $V report; exit ;;
  wider30)   # amendment 9: amendment 8's catalogue, supcon_patch3_wider at SEEDS (default "0 1"), 10 passes, then 30
    gen graded_train_seed0_wider --world graded --object-seed 0 --objects 1020 --train 25500 --val 5100 --test 5100
    gen_val graded_val_seed11
    cache_tensors graded_train_seed0_wider graded_val_seed11
    stamp "amendment 9 catalogues done"
    ten_then_thirty graded_train_seed0_wider supcon_patch3_wider "amendment 9" ${2:-0 1}
    $V evaluate --split val --threads 2
    $V report; exit ;;
  wideraug)   # amendment 10: amendment 9's objects and keys, half under robot; supcon_patch3_wider_aug at SEEDS (default "0 1"), 10 passes, then 30
    gen graded_train_seed0_wider_robot50 --world graded --object-seed 0 --objects 1020 --train 25500 --val 0 --test 0 \
      --conditions robot --condition share=0.5
    thirty_then_val graded_train_seed0_wider_robot50 supcon_patch3_wider_aug "amendment 10" ${2:-0 1}; exit ;;
  widest)   # amendment 12: 2,550 objects x 10 samples, nominal; supcon_patch3_widest at SEEDS (default "0 1"), 10 passes, then 30
    gen graded_train_seed0_widest --world graded --object-seed 0 --objects 2550 --train 25500 --val 0 --test 0
    thirty_then_val graded_train_seed0_widest supcon_patch3_widest "amendment 12" ${2:-0 1}; exit ;;
  widestaug)   # amendment 14: amendment 12's objects and keys, half under robot; supcon_patch3_widest_aug at SEEDS (default "0 1"), 10 passes, then 30
    gen graded_train_seed0_widest_robot50 --world graded --object-seed 0 --objects 2550 --train 25500 --val 0 --test 0 \
      --conditions robot --condition share=0.5
    thirty_then_val graded_train_seed0_widest_robot50 supcon_patch3_widest_aug "amendment 14" ${2:-0 1}; exit ;;
  widestbal)   # amendment 16: amendment 12's catalogue, class-balanced batches (64 objects x 2 samples); supcon_patch3_widest_bal
               # at SEEDS (default "0 1"), 10 passes, then 30
    PASS_ARGS="--balanced 2" thirty_then_val graded_train_seed0_widest supcon_patch3_widest_bal "amendment 16" ${2:-0 1}; exit ;;
  widest20bal)   # amendment 19: 2,550 objects x 20 samples (51,000: the one budget is 15 passes), nominal, class-balanced
                 # batches (64 objects x 2 samples); supcon_patch3_widest20_bal_e15 at SEEDS (default "0 1"), then validation
    PASS_ARGS="--balanced 2" fifteen_then_val supcon_patch3_widest20_bal_e15 "amendment 19" ${2:-0 1}; exit ;;
  widest20infonce)   # amendment 20: InfoNCE (label-free, random batches) at amendment 19's budget: its catalogue, 15 passes,
                     # infonce_patch3_widest20_e15 at SEEDS (default "0 1"); then the validation results
    LABELS= fifteen_then_val infonce_patch3_widest20_e15 "amendment 20" ${2:-0 1}; exit ;;
  widest20e30)   # amendment 21: the candidate supcon_patch3_widest20_bal_e30 (amendment 19's runs) and the baseline
                 # infonce_patch3_widest20_e30 (amendment 20's) at SEEDS (default "0 1"), each pair continued to 30 passes
                 # side by side, the candidate's first; then the validation results
    cache_tensors graded_train_seed0_widest20 graded_val_seed11
    FROM=_e15 PASS_ARGS="--balanced 2" passes 30 graded_train_seed0_widest20 supcon_patch3_widest20_bal ${2:-0 1}
    stamp "amendment 21 candidate at 30 passes done"
    FROM=_e15 LABELS= passes 30 graded_train_seed0_widest20 infonce_patch3_widest20 ${2:-0 1}
    stamp "amendment 21 baseline at 30 passes done"
    val_results; exit ;;
  wideinfonce)   # amendment 17: InfoNCE (label-free) at the shipped bundles' budget: amendment 7's catalogue rendered again,
                 # infonce_patch3_wide at SEEDS (default "0 1"), 10 passes, then 30; then the validation results
    gen_wide
    LABELS= thirty_then_val graded_train_seed0_wide infonce_patch3_wide "amendment 17" ${2:-0 1}; exit ;;
  baselines)   # amendment 11: the incumbent retrained and the baselines (InfoNCE; v1's benchmark on v2's catalogues for the
               # paper-literal VAT-CMR and the ObjectFolder-style model) at v2's one budget, seeds ${2:-0 1}, then validation
    gen_train150
    gen_val graded_val_seed11
    gen_val graded_val_seed11_robot --conditions robot
    cache_tensors graded_train_seed0 graded_val_seed11 graded_val_seed11_robot
    OW="env VAT_CMR_OW_TAG=graded VAT_CMR_OW_PRESET=robot-patch3"
    B="$OW $PY -m vatcmr_train ow_bench"
    SEP="$($OW $PY -c 'from vatcmr_train import config; print(config.load().ow.run_prefix)')ow_sep"
    for s in ${2:-0 1}; do
      budget10 supcon_patch3 $s --supervised & budget10 infonce_patch3 $s & wait
      # v1's sep set: each sense's cross-entropy encoder, 10 passes, three single-threaded processes
      T="$PY -m vatcmr_train train --data $D/graded_train_seed0 --run ${SEP}_seed$s --preset robot-patch3 --dominant audio \
         --batch 32 --pre-epochs 10 --ce-epochs 10 --select-on $D/graded_val_seed11 --threads 1 --seed $s"
      $T --only pre_vision & $T --only pre_touch & $T --only ce_audio & wait
      stamp "amendment 11 seed $s encoders done"
    done
    $B features --seeds "$(echo ${2:-0 1} | tr ' ' ,)" --threads 2   # once, before the side-by-side heads read them
    # the heads: every setting at seed 0, the choice on its validation objects, then the chosen one at the other seeds
    $B heads --seeds 0 --methods vatcmr_single --threads 1 & $B heads --seeds 0 --methods objectfolder_own --threads 1 & wait
    $B select --methods vatcmr_single,objectfolder_own
    for s in ${2:-0 1}; do [ $s = 0 ] || $B heads --seeds $s --methods vatcmr_single,objectfolder_own --threads 1; done
    stamp "amendment 11 heads done"
    $V evaluate --split val --threads 2
    $V report; exit ;;
  demogate)   # amendment 20: the demo gate of model set A (DIR_A, the candidate) against B, transcripts in $RUNS/v2/demo_gate
    [ $# -eq 5 ] || { echo "usage: onnx/protocol_v2.sh demogate A DIR_A B DIR_B" >&2; exit 2; }
    demo_gate "$RUNS/v2/demo_gate" "$2" "$3" "$4" "$5"; exit ;;
  ship)   # amendment 3's shipping rule, amendment 10's gates, amendment 13's calibration: the passing v2 method's best
          # validation seed and a copy of the shipped bundles, each calibrated on both validation views in a staging
          # directory; the candidate replaces onnx/models if it passes the gates and amendment 20's demo gate, else the
          # recalibrated copy does;
          # then what onnx/models holds, once on the test objects (a shipped candidate with amendment 18's robot profile)
    choice="$($V ship-choice)"   # an assignment, so that set -e stops here where none passes (read would not)
    read -r M S RUN CAT <<<"$choice"
    stage="$RUNS/v2/candidate/$M"; now="$RUNS/v2/recalibrated"; gates="$RUNS/v2/gates/${M}_two_view"
    rm -rf "$stage" "$now"; mkdir -p "$stage" "$now" "$gates"
    $PY -m vatcmr_train export --joint-space --run "$RUN" --data "$CAT" --out "$stage" --prefix robot --bench
    cp -a "$MODELS"/robot_* "$now/"
    for who in candidate shipped; do   # amendment 13: the every-sense weights fitted on both validation views
      dir=$([ $who = candidate ] && echo "$stage" || echo "$now")
      two_view "$dir" "$gates/calibrate_$who.json"
      for c in graded_val_seed11 graded_val_seed11_robot; do score "$dir" $c "$gates/${who}_$c.json"; done
    done
    # amendment 20: the demo gate, read only where amendment 10's gates pass (its transcripts are of these bundles only)
    rm -rf "$gates/demo_gate"
    if $V gates --dir "$gates" && demo_gate "$gates/demo_gate" candidate "$stage" shipped "$now"; then
      rm -rf "$MODELS"/robot_*; cp -a "$stage"/robot_* "$MODELS/"
      stamp "shipped $M seed $S ($RUN) to $MODELS, calibrated on both validation views"
      robot_profile "$gates/robot_profile"   # amendment 18: new encoders, so the robot profile is read again (the recalibrated copy keeps its own)
    else
      rm -rf "$MODELS"/robot_*; cp -a "$now"/robot_* "$MODELS/"
      stamp "$M seed $S ($RUN) did not pass amendment 10's gates or amendment 20's demo gate: $MODELS keeps its encoders, calibrated on both validation views"
    fi
    for c in graded_test_seed12 graded_test_seed12_robot; do score "$MODELS" $c "$gates/onnx_models_$c.json"; done
    stamp "onnx/models on the test objects"
    exit ;;
  pooled)   # amendment 15 and the decision after its status: staging copies of onnx/models (encoders unchanged) calibrated
            # on both validation views with the threshold on the nominal view (as shipped) and pooled over both, and what
            # each copy's stored thresholds decide on the validation and test views; onnx/models is not replaced
    out="$RUNS/v2/pooled_threshold"; rm -rf "$out"; mkdir -p "$out"
    for how in nominal pooled; do
      mkdir "$out/$how"; cp -a "$MODELS"/robot_* "$out/$how/"
      two_view "$out/$how" "$out/calibrate_$how.json" "$([ $how = pooled ] && echo --pooled-threshold || true)"
      for c in graded_val_seed11 graded_val_seed11_robot graded_test_seed12 graded_test_seed12_robot; do
        score "$out/$how" $c "$out/${how}_$c.json"
      done
    done
    $PY -m vatcmr_train v2 verdicts --dir "$out"
    stamp "amendment 15's thresholds measured"
    exit ;;
  profile)   # amendment 18: onnx/models' robot sensing profile (robot_profile above)
    robot_profile "$RUNS/v2/robot_profile"
    exit ;;
  robust)   # amendment 10's robust set: the candidate that did not ship (v2.ROBUST), where it beats the method that set
            # holds (v2.ROBUST_NOW) on both validation views, to onnx/models/robust, calibrated on their robot view
    choice="$($V robust-choice)"
    read -r M S RUN CAT <<<"$choice"
    $PY -m vatcmr_train export --joint-space --run "$RUN" --data "$CAT" --out "$MODELS/robust" --prefix robust --bench
    mkdir -p "$RUNS/v2/robust"
    score "$MODELS/robust" graded_val_seed11_robot "$RUNS/v2/robust/calibrate.json" --calibrate
    stamp "$M seed $S ($RUN) to $MODELS/robust"; exit ;;
  test)
    for c in nominal robot harsh; do
      name=graded_test_seed12; [ $c = nominal ] || name=graded_test_seed12_$c
      gen $name --world graded --object-seed 12 --objects 50 --train 250 --val 0 --test 2250 --conditions $c
    done
    stamp "test data done"
    $V evaluate --split test --threads 2
    rust_eval test
    $V report; stamp "test objects evaluated"; exit ;;
esac
SEEDS="${1:-0 1 2}"
gen_train150
gen_val graded_val_seed11
stamp "data done (nproc $(nproc))"
# the tensor caches once, before the side-by-side runs would each decode them
for c in graded_train_seed0 graded_val_seed11; do
  $PY -c "import sys; from vatcmr.constants import PRESETS; from vatcmr_train.tensors import load_tensors; load_tensors(sys.argv[1], PRESETS['robot-patch3'])" "$D/$c"
done
# the one budget (protocol v2): supcon_patch3's schedule, 10 passes; each method's extra arguments
declare -A EXTRA=([supcon_patch3]="" [supcon_attr]="--attributes 0.5" [supcon_attr_bal]="--attributes 0.5 --balanced 4")
# the methods run (amendment 1 to v2: supcon_attr deferred)
METHODS="${VAT_CMR_V2_METHODS:-supcon_patch3 supcon_attr_bal}"
for s in $SEEDS; do   # the methods of one seed side by side, single-threaded
  for m in $METHODS; do
    budget10 $m $s --supervised ${EXTRA[$m]} &
  done
  wait
  stamp "seed $s encoders done"
done
$V evaluate --split val --threads 2
rust_eval val
$V report
stamp "validation evaluated"
