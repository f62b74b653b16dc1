#!/usr/bin/env bash
# One command: install dependencies, build, render the project's default scene (assets/scenes/living_room.gltf)
# into a posed dataset with ground truth and a simulated 2D teacher, build its Set-of-Mark images and
# relationship store, fit it, and render a held-out view. Everything lands in runs/default/.
# Optional: DATA=folder to fit another dataset instead (Blender, nerfstudio or COLMAP); STEPS=N.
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
./build/splatrel fit "$DATA" -o "$OUT/fit" --steps "${STEPS:-1500}"
./build/splatrel render "$OUT/fit" --camera 0 -o "$OUT/renders"
echo "done: $OUT/fit/point_cloud.ply (3DGS PLY), $OUT/fit/eval.json, $OUT/renders/"
[ "$DATA" = "$OUT/dataset" ] && echo "      $DATA/scene_graph.svg (ground truth), $DATA/som/ (Set-of-Mark), $DATA/relations/store.bin"
