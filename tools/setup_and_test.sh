#!/usr/bin/env bash
# One command: install dependencies, build, and run the whole test suite with Vulkan validation layers on.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
cd build
SPLATREL_VALIDATION=1 ctest --output-on-failure -j1 --timeout 900
