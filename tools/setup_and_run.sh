#!/usr/bin/env bash
# One command: install dependencies, build, render the project's default scene (assets/scenes/living_room.gltf)
# into a posed dataset with ground truth and a simulated 2D teacher, build its Set-of-Mark images and
# relationship store, fit colors and the relationship field, score the relation queries on held-out views, and
# answer a few of them as pictures. Everything lands in runs/default/.
# Optional: DATA=folder to fit another dataset instead (Blender, nerfstudio or COLMAP; the fields are trained when
# it has DATA/relations/store.bin, from `splatrel supervise`); STEPS=N.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target splatrel
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
OUT=runs/default
mkdir -p "$OUT"
if [ -z "${DATA:-}" ]; then
  DATA="$OUT/dataset"
  ./build/splatrel scene assets/scenes/living_room.gltf -o "$DATA" --views 64 --size 192x192
  ./build/splatrel som "$DATA" > /dev/null
  ./build/splatrel supervise "$DATA"
fi
FIELDS=""
[ -f "$DATA/relations/store.bin" ] && FIELDS="--fields"
./build/splatrel fit "$DATA" -o "$OUT/fit" --overwrite --steps "${STEPS:-1500}" $FIELDS
./build/splatrel render "$OUT/fit" --camera 0 -o "$OUT/renders"
if [ -n "$FIELDS" ] && [ -f "$DATA/relationships.json" ]; then
  echo "relation queries on the held-out views (hit@1: the top instance is a true answer; chance: a random pick):"
  ./build/splatrel eval "$OUT/fit" --fields
  ./build/splatrel query "$OUT/fit" --view 3 --click-object table --relation "standing on" --relation "close by" -o "$OUT/queries/table"
  ./build/splatrel query "$OUT/fit" --view 3 --click-object table --relation "standing on" --role object -o "$OUT/queries/on_table"
  ./build/splatrel graph "$OUT/fit" -o "$OUT/graph" | sed -n 1p
  echo "the scene graph against the ground truth (3DSSG recalls; the 2D-only baselines from the same teacher answers):"
  ./build/splatrel eval "$OUT/fit" --graph --queries assets/queries/living_room.json | sed -n -e "/^graph (same/,+3p" -e "/^segmentation (/p"
  ./build/splatrel segment "$OUT/fit" "the cup standing on the table" --view 3 -o "$OUT/segment" | sed -n 1p
  ./build/splatrel report "$OUT/fit" -o "$OUT/report.html" --include "$OUT/queries/table" --include "$OUT/queries/on_table" \
    --include "$OUT/graph" --include "$OUT/segment" --include docs/figures
fi
[ -n "$FIELDS" ] && echo "open the viewer (click an object, ask a relation): ./build/splatrel serve $OUT/fit   then http://127.0.0.1:8080/"
echo "done: $OUT/fit/point_cloud.ply (3DGS PLY with feat_* latents), $OUT/fit/eval.json, $OUT/renders/"
[ -n "$FIELDS" ] && echo "      $OUT/fit/fields.bin (decoders), $OUT/fit/fields_eval.json, $OUT/queries/*/ (render | heat map | ground truth: *_compare.png)"
[ -n "$FIELDS" ] && [ -d "$OUT/graph" ] && echo "      $OUT/graph/ (scene_graph.json, relationships.json, scene_graph.svg, gaussians.ply with instance_id), $OUT/fit/graph_eval.json, $OUT/segment/, $OUT/report.html (open it in a browser)"
[ "$DATA" = "$OUT/dataset" ] && echo "      $DATA/scene_graph.svg (ground truth), $DATA/som/ (Set-of-Mark), $DATA/relations/store.bin"
exit 0
