#!/usr/bin/env bash
# Generate a scene, render a turn-in-place at a navigable point, map it, extract frontiers, draw it all.
set -euo pipefail
OUT=${1:-out/example-map}
NAVKIT=${NAVKIT:-navkit}
mkdir -p "$OUT"
$NAVKIT scene generate --style apartment --seed 0 -o "$OUT/scene" --overwrite
$NAVKIT show "$OUT/scene" -o "$OUT/scene.png" --overwrite
# A start pose from a sampled episode: twelve 30-degree turns in place.
$NAVKIT episodes "$OUT/scene" -n 1 --seed 0 -o "$OUT/one.json.gz" --overwrite
python3 - "$OUT" <<'PY'
import gzip, json, math, sys
out = sys.argv[1]
start = json.load(gzip.open(f"{out}/one.json.gz"))["episodes"][0]["start_position"]
json.dump([{"position": start, "yaw": k * math.pi / 6} for k in range(12)], open(f"{out}/poses.json", "w"))
PY
$NAVKIT render "$OUT/scene" --poses "$OUT/poses.json" -o "$OUT/frames.zarr" --overwrite
$NAVKIT map "$OUT/frames.zarr" -o "$OUT/maps.zarr" --overwrite
$NAVKIT frontiers "$OUT/maps.zarr" -o "$OUT/frontiers.zarr" --overwrite
$NAVKIT show "$OUT/frames.zarr" -o "$OUT/frames.png" --overwrite
$NAVKIT show "$OUT/maps.zarr" --frontiers "$OUT/frontiers.zarr" -o "$OUT/map.png" --overwrite
$NAVKIT inspect "$OUT/frontiers.zarr"
