#!/usr/bin/env bash
# The benchmark by hand, small: a 4-scene suite, labels on the training scenes, a model, and the
# optimistic and LSP planners evaluated on the test scenes.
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
$NAVKIT episodes "$OUT/scenes" --split test -n 4 --seed 0 -o "$OUT/test.json.gz" --overwrite
$NAVKIT eval --planner optimistic --scenes-dir "$OUT/scenes" --episodes "$OUT/test.json.gz" -o "$OUT/results/optimistic"
$NAVKIT eval --planner lsp --model "$OUT/model.pt" --scenes-dir "$OUT/scenes" --episodes "$OUT/test.json.gz" \
  -o "$OUT/results/lsp"
$NAVKIT report "$OUT"/results/*/summary.json --model "$OUT/model.pt" -o "$OUT/results" --overwrite
