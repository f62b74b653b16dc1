#!/usr/bin/env bash
# Installs the Debian 12 packages splatrel builds and runs with (as root, non-interactive; sudo otherwise).
# --browser-test: what the test suite needs beyond the build instead (Chromium for the viewer's browser test, Node.js
# and npm where no node is on PATH, clang-format-14 for the format check).
set -euo pipefail
PKGS="cmake ninja-build g++ pkg-config mesa-vulkan-drivers libvulkan-dev vulkan-validationlayers glslang-tools
      glslang-dev spirv-tools libglm-dev libtinygltf-dev libstb-dev libopenimageio-dev openimageio-tools
      nlohmann-json3-dev catch2 libcurl4-openssl-dev libeigen3-dev fonts-dejavu-core
      wordnet-base"  # fonts-dejavu-core: the Set-of-Mark numbers; wordnet-base: the `wordnet` text encoder and class matching
if [ "${1:-}" = "--browser-test" ]; then
  PKGS="chromium clang-format-14"
  command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 || PKGS="$PKGS nodejs npm"
fi
missing=""
for p in $PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "installing:$missing"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $missing
fi
