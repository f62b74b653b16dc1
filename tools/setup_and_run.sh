#!/usr/bin/env bash
# One command: install dependencies, build, and fit the default scene (lego-200 while the project's own glTF
# scenes are being built; see docs/). Output in runs/default/.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target splatrel
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
DATA="${1:-../shared/data/lego-200}"
if [ ! -d "$DATA" ]; then
  echo "no dataset at $DATA: pass a folder with transforms_train.json, transforms.json or sparse/0" >&2
  exit 1
fi
./build/splatrel fit "$DATA" -o runs/default --steps "${STEPS:-2000}" --init-points 20000 --max-gaussians 100000
./build/splatrel render runs/default --camera 0 -o runs/default/renders
