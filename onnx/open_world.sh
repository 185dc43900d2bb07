#!/usr/bin/env bash
# The open-world benchmark end to end (onnx/README.md: the open-world protocol,
# amendments 1 and 2), resumable: rerun after an interruption and finished
# stages are skipped (every stage checkpoints under the runs root).
#   onnx/open_world.sh            # training and validation data, encoders, heads, selection, validation-object results, report
#   onnx/open_world.sh test       # the same, then renders and scores the test objects (once per method, at the end)
#   onnx/open_world.sh report     # only the figures and tables, from the saved results and cached features
#   onnx/open_world.sh ship       # the shipped method (amendments 12-13), its best seed, to onnx/models (calibrated)
# Writes onnx/results/open_world.{md,json}, open_world_tsne_{val,test}.png and open_world_conditions.png.
# Stage times go to $RUNS/open_world.times.
set -euo pipefail
. "$(dirname "$0")/env.sh"
D="$DATA_ROOT/protocol"
mkdir -p "$RUNS" "$D"
TIMES="$RUNS/open_world.times"
cd "$here"
B="$PY -m vatcmr_train ow_bench"
figures_and_report() {   # the t-SNE figures (validation objects; test objects once the shipped models are scored there), then the tables
  $B tsne --split val --threads 2
  $B tsne --split test --threads 2
  $B report
}
if [ "${1:-}" = "report" ]; then figures_and_report; exit; fi

stamp "start (nproc $(nproc))"
# the catalogues of ow_bench's VAT_CMR_OW_TAG (default gc150, amendment 12's frozen one): amendment 4's coupled
# ones (c100), amendment 5's graded ones without siblings (g100), amendment 6's
# graded sizes (gs150, gs300: 150 or 300 training objects), amendment 7's
# side contacts on top (gt150, gt300), amendment 10's camera height band (gc150),
# amendment 11's press depth (gd150), or 1.0.0 (empty)
TAG="${VAT_CMR_OW_TAG-gc150}"
case "$TAG" in
  c100) C="--catalogue procedural --coupling 1" ;;
  g100) C="--catalogue procedural --coupling 1 --siblings 0 --graded" ;;
  # amendment 6's graded sizes, with 150 or 300 training objects (the same 25,500 samples)
  gs150|gs300) C="--catalogue procedural --coupling 1 --siblings 0 --graded --graded-size" ;;
  # amendment 7: the same with every touch a grasp on the side (under every preset too);
  # amendment 10: and the camera in a height band (encoders at 10 passes); amendment 11: and the press depth held
  gt150|gt300|gc150|gd150) C="--catalogue procedural --coupling 1 --siblings 0 --graded --graded-size --condition touch.contact_elevation_deg=20"
    case "$TAG" in gc*|gd*) C="$C --condition camera.elevation_deg=20:40" ;; esac
    case "$TAG" in gd*) C="$C --condition touch.depth_mm=1.0:1.5" ;; esac ;;
  "") C="--catalogue procedural" ;;
  *) echo "VAT_CMR_OW_TAG=$TAG: no catalogue of that name (c100, g100, gs150, gs300, gt150, gt300, gc150, gd150 or empty)" >&2; exit 2 ;;
esac
NTRAIN=150; case "$TAG" in *300) NTRAIN=300 ;; esac
# the encoders' passes over the training objects: amendment 2's 5, doubled by amendment 10
PASSES=5; case "$TAG" in gc*|gd*) PASSES=10 ;; esac
P="${TAG:+${TAG}_}"
# the encoders' preset (amendment 9: robot-spectral); its runs carry its name (config.OpenWorld.run_prefix)
PRESET="${VAT_CMR_OW_PRESET:-robot}"; export VAT_CMR_OW_PRESET="$PRESET" VAT_CMR_OW_TAG="$TAG"
R="$($PY -c 'from vatcmr_train import config; print(config.load().ow.run_prefix)')"
if [ "${1:-}" = "ship" ]; then
  # amendment 12: the best method on validation objects and its best seed become onnx/models,
  # their unknown-object thresholds calibrated on the validation objects (the paper bundles stay in models/paper)
  read -r M S SCORE SPACE <<<"$($PY -c 'from vatcmr_train import config, ow_report as r; ow = config.load().ow; m, s, _ = r.shipped_choice(); print(m, s, r.rejection_choice(m, s)[0], m in ow.joint_space)')"
  # the node rejects by the nearest distance (bundle.json unknown_rejection): a margin chosen on validation is not wired
  [ "$SCORE" = nearest ] || { echo "the rejection score chosen on validation objects is $SCORE; the node's rule is the nearest distance" >&2; exit 2; }
  # only the one-space methods (config.OpenWorld.joint_space: InfoNCE and SupCon) have an export
  [ "$SPACE" = True ] || { echo "the shipped method is $M; only the one-space exports are wired (vatcmr_train export --joint-space)" >&2; exit 2; }
  $PY -m vatcmr_train export --joint-space --run "${R}ow_${M}_seed$S" --data "$D/${P}train_seed0" --out "$here/models" --bench
  (cd "$here/.." && cargo run --release -q -- eval --data "$D/${P}val_seed1" --models onnx/models --unknown-objects 10 --calibrate)
  stamp "shipped $M seed $S to $here/models"
  exit
fi
gen ${P}train_seed0 $C --object-seed 0 --objects $NTRAIN --train 25500 --val 4500 --test 4500
gen ${P}val_seed1 $C --object-seed 1 --objects 50 --train 250 --val 0 --test 2250
stamp "data done"
for s in 0 1 2; do   # the sep encoder sets: three single-threaded processes
  T="$PY -m vatcmr_train train --data $D/${P}train_seed0 --run ${R}ow_sep_seed$s --preset $PRESET --dominant audio \
     --batch 32 --pre-epochs $PASSES --ce-epochs $PASSES --select-on $D/${P}val_seed1 --threads 1 --seed $s"
  $T --only pre_vision & $T --only pre_touch & $T --only ce_audio & wait
done
stamp "sep encoders done"
I="$PY -m vatcmr_train infonce --preset $PRESET --data $D/${P}train_seed0 --select-on $D/${P}val_seed1 --epochs $PASSES --batch 128 --threads 1"
$I --run ${R}ow_infonce_seed0 --seed 0 & $I --run ${R}ow_infonce_seed1 --seed 1 & wait
$I --run ${R}ow_infonce_seed2 --seed 2
stamp "infonce encoders done"
# amendment 13: the runtime candidate, InfoNCE with the patch3 image backbone (same schedule), three seeds side by side
I3="${I/--preset $PRESET/--preset robot-patch3}"
$I3 --run ${R}ow_infonce_patch3_seed0 --seed 0 & $I3 --run ${R}ow_infonce_patch3_seed1 --seed 1 &
$I3 --run ${R}ow_infonce_patch3_seed2 --seed 2 & wait
stamp "infonce_patch3 encoders done"
# amendment 14: the joint-loss row; per seed, one joint cross-entropy model per query modality (the bundle of the
# two others), from that seed's sep image encoders, the dominant stage's passes; three single-threaded processes
for s in 0 1 2; do
  J="$PY -m vatcmr_train train --data $D/${P}train_seed0 --run ${R}ow_joint_seed$s --init-from ${R}ow_sep_seed$s \
     --preset $PRESET --dominant joint --fusion attention --batch 32 --pre-epochs $PASSES --ce-epochs $PASSES \
     --select-on $D/${P}val_seed1 --threads 1 --seed $s --only joint"
  $J --bundles vt & $J --bundles va & $J --bundles ta & wait
done
stamp "joint encoders done"
# amendment 15: infonce_patch3's model and schedule with the supervised contrastive loss, three seeds side by side
I3S="$I3 --supervised"
$I3S --run ${R}ow_supcon_patch3_seed0 --seed 0 & $I3S --run ${R}ow_supcon_patch3_seed1 --seed 1 &
$I3S --run ${R}ow_supcon_patch3_seed2 --seed 2 & wait
stamp "supcon_patch3 encoders done"
$B features --split val --threads 2
# seed 0: every setting of the tuning budget, then the selection on validation objects
$B heads --seeds 0 --methods vatcmr_single --threads 1 &
$B heads --seeds 0 --methods objectfolder_own,knn_ce,cca,infonce,attributes,joint --threads 1 & wait
$B select --methods vatcmr_single,objectfolder_own,knn_ce,cca,infonce,attributes,infonce_patch3,joint,supcon_patch3
# the dominant modality VAT-CMR chose is used by its variants and the shared-encoder baseline
$B heads --seeds 0 --methods vatcmr_tokens --threads 1 &
$B heads --seeds 0 --methods concat,objectfolder_shared --threads 1 & wait
$B select --methods vatcmr_tokens,concat,objectfolder_shared
$B heads --seeds 1 --threads 1 & $B heads --seeds 2 --threads 1 & wait
stamp "heads done"
$B evaluate --split val --threads 2
stamp "validation evaluated"
if [ "${1:-}" = "test" ]; then
  # the test objects (amendment 12): rendered here and nowhere else, scored once per method
  for c in nominal robot harsh; do
    name=${P}test_seed2; [ $c = nominal ] || name=${P}test_seed2_$c
    gen $name $C --object-seed 2 --objects 50 --train 250 --val 0 --test 2250 --conditions $c
  done
  stamp "test data done"
  $B evaluate --split test --threads 2
  stamp "test objects evaluated"
fi
figures_and_report
stamp "done"
