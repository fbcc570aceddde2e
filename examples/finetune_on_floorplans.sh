#!/usr/bin/env bash
# Fine-tune a model on real floor plans and compare it with optimism on floors it never saw.
#
#   examples/finetune_on_floorplans.sh PLANS_DIR [OUT]
#
# PLANS_DIR holds map_server plans (NAME.yaml, NAME.png, NAME.labels.png and labels.json), named
# BUILDING-FLOOR. They are split by building (no building in two splits) and labelled with the
# optimistic planner's trials. The model INIT (by default the generated-only model the default
# one was fine-tuned from; INIT=navkit/data/model.pt fine-tunes the shipped model further) is
# trained on the training floors for one epoch, with the label datasets EXTRA_TRAIN names (paths
# or a glob, e.g. 'gen/data/*.zarr') if any. LSP's decision settings are tuned on the validation
# floors' episodes, and both planners run on the test floors with the oracle map. The defaults
# are the run docs/results.md reports on 41 university floors (about 2.5 h on 2 cores), which made
# the real-floors model (the default before the present one); with EXTRA_TRAIN set to the labels
# of 24 generated buildings (docs/results.md has the commands) the same run makes the default
# model's weights. Smaller settings, e.g. SPLIT=1:1:1 TRIALS=1 VAL_TRIALS=1 EPISODES=2
# VAL_EPISODES=2, try it in minutes.
# PS_BIAS, MAX_DETOUR, FALLBACK_AFTER and REPLAN_EVERY are the lists navkit tune crosses; the
# settings the default model keeps came from PS_BIAS=3 MAX_DETOUR=0.5,1 FALLBACK_AFTER=2,3 (four
# candidates), and its decision every second step from REPLAN_EVERY=2 (one candidate, for speed).
set -euo pipefail
PLANS=${1:?usage: finetune_on_floorplans.sh PLANS_DIR [OUT]}
OUT=${2:-out/floorplans-ft}
NAVKIT=${NAVKIT:-navkit}
# The default model files lie in the repository this script is part of, wherever it is run from.
INIT=${INIT:-$(cd "$(dirname "$0")/.." && pwd)/navkit/data/model-apartments-offices.pt}
[ -f "$INIT" ] || { echo "finetune_on_floorplans.sh: INIT=$INIT is not a file; give a model checkpoint" >&2; exit 2; }
SPLIT=${SPLIT:-29:4:8}
TRIALS=${TRIALS:-8}
VAL_TRIALS=${VAL_TRIALS:-4}
EPISODES=${EPISODES:-10}
VAL_EPISODES=${VAL_EPISODES:-8}
WORKERS=${WORKERS:-2}
PS_BIAS=${PS_BIAS:-0,3}
MAX_DETOUR=${MAX_DETOUR:-1}
FALLBACK_AFTER=${FALLBACK_AFTER:-3}
REPLAN_EVERY=${REPLAN_EVERY:-none}
EXTRA_TRAIN=${EXTRA_TRAIN:-}

# A rerun keeps the suite and resumes the labels where they stopped.
[ -e "$OUT/scenes/test.txt" ] ||
  $NAVKIT scene import-floorplan "$PLANS"/*.yaml --split-by-building "$SPLIT" --seed 0 -o "$OUT/scenes"
for scene in $(cat "$OUT/scenes/train.txt"); do
  $NAVKIT label "$OUT/scenes/$scene" --trials "$TRIALS" --workers "$WORKERS" -o "$OUT/data/train/$scene.zarr"
done
val_args=()
for scene in $(cat "$OUT/scenes/val.txt"); do
  $NAVKIT label "$OUT/scenes/$scene" --trials "$VAL_TRIALS" --seed 1 --workers "$WORKERS" -o "$OUT/data/val/$scene.zarr"
  val_args+=(--val "$OUT/data/val/$scene.zarr")
done
# shellcheck disable=SC2086  # EXTRA_TRAIN is a glob or a list of paths: let the shell expand it
$NAVKIT train "$OUT"/data/train/*.zarr $EXTRA_TRAIN "${val_args[@]}" --init "$INIT" --epochs 1 --lr 3e-4 \
  -o "$OUT/model.pt" --overwrite
# The model's decision settings, chosen on the validation floors' episodes (not the test ones).
$NAVKIT episodes "$OUT/scenes" --split val -n "$VAL_EPISODES" --seed 1 -o "$OUT/val.json.gz" --overwrite
$NAVKIT tune "$OUT/model.pt" --scenes-dir "$OUT/scenes" --episodes "$OUT/val.json.gz" --oracle-map \
  --ps-bias "$PS_BIAS" --max-re 20 --max-detour "$MAX_DETOUR" --fallback-after "$FALLBACK_AFTER" \
  --replan-every "$REPLAN_EVERY" --workers "$WORKERS" -o "$OUT/model-tuned.pt" --overwrite
$NAVKIT episodes "$OUT/scenes" --split test -n "$EPISODES" --seed 0 -o "$OUT/test.json.gz" --overwrite
$NAVKIT eval --planner optimistic --oracle-map --scenes-dir "$OUT/scenes" --episodes "$OUT/test.json.gz" \
  -o "$OUT/results/optimistic-oracle" --workers "$WORKERS" --replace-stale
$NAVKIT eval --planner lsp --oracle-map --model "$OUT/model-tuned.pt" --scenes-dir "$OUT/scenes" \
  --episodes "$OUT/test.json.gz" -o "$OUT/results/lsp-oracle" --workers "$WORKERS" --replace-stale
$NAVKIT report "$OUT"/results/*/summary.json --model "$OUT/model-tuned.pt" -o "$OUT/results" --overwrite
