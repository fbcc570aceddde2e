#!/usr/bin/env bash
# The benchmark by hand, small: a 4-scene suite, labels on the training scenes, a model, its LSP
# settings tuned on the validation scene, and the optimistic and LSP planners on the test scenes.
set -euo pipefail
OUT=${1:-out/example-lsp}
NAVKIT=${NAVKIT:-navkit}
$NAVKIT scene generate --count 4 --split 2:1:1 --seed 3 --style mixed -o "$OUT/scenes" --overwrite
for scene in $(cat "$OUT/scenes/train.txt"); do
  $NAVKIT label "$OUT/scenes/$scene" --trials 4 --max-steps 300 -o "$OUT/data/$scene.zarr"
done
val=$(head -n 1 "$OUT/scenes/val.txt")
$NAVKIT label "$OUT/scenes/$val" --trials 2 --max-steps 300 -o "$OUT/val/$val.zarr"
$NAVKIT train "$OUT"/data/*.zarr --val "$OUT/val/$val.zarr" --epochs 2 -o "$OUT/model.pt" --overwrite
# LSP's decision settings, chosen by SPL on the validation scene's episodes (not the test ones).
$NAVKIT episodes "$OUT/scenes" --split val -n 4 --seed 1 -o "$OUT/val.json.gz" --overwrite
$NAVKIT tune "$OUT/model.pt" --scenes-dir "$OUT/scenes" --episodes "$OUT/val.json.gz" --ps-bias none,1,3 \
  -o "$OUT/model-tuned.pt" --overwrite
$NAVKIT episodes "$OUT/scenes" --split test -n 4 --seed 0 -o "$OUT/test.json.gz" --overwrite
# A rerun resumes each run where its inputs are unchanged, and starts over where they changed
# (the model is retrained above).
$NAVKIT eval --planner optimistic --scenes-dir "$OUT/scenes" --episodes "$OUT/test.json.gz" \
  -o "$OUT/results/optimistic" --replace-stale
$NAVKIT eval --planner lsp --model "$OUT/model-tuned.pt" --scenes-dir "$OUT/scenes" --episodes "$OUT/test.json.gz" \
  -o "$OUT/results/lsp" --replace-stale
$NAVKIT report "$OUT"/results/*/summary.json --model "$OUT/model-tuned.pt" -o "$OUT/results" --overwrite
