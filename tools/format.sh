#!/usr/bin/env bash
# Rewrites every C++ source of the repository in the style of .clang-format (clang-format 14, as Debian 12 ships it).
set -euo pipefail
cd "$(dirname "$0")/.."
cf="$(command -v clang-format-14 || command -v clang-format || true)"
[ -n "$cf" ] || { echo "clang-format-14 is not installed (tools/install_deps.sh --browser-test installs it)" >&2; exit 1; }
git ls-files '*.cpp' '*.h' | grep -v '^tests/browser/' | xargs "$cf" -i
echo "formatted $(git ls-files '*.cpp' '*.h' | grep -vc '^tests/browser/') files with $("$cf" --version | head -1)"
