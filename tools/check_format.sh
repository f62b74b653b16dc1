#!/usr/bin/env bash
# Fails when a C++ source of the repository differs from the style of .clang-format (tools/format.sh rewrites them).
# Without clang-format it exits 77 (ctest: skipped), unless SPLATREL_REQUIRE_BROWSER=1 (the README's test command,
# which installs it) asks for every test tool.
set -euo pipefail
root="${1:-$(dirname "$0")/..}"
cd "$root"
cf="$(command -v clang-format-14 || command -v clang-format || true)"
if [ -z "$cf" ]; then
  echo "clang-format-14 is not installed (tools/install_deps.sh --browser-test installs it): format not checked"
  [ "${SPLATREL_REQUIRE_BROWSER:-}" = "1" ] && exit 1
  exit 77
fi
if git rev-parse --git-dir > /dev/null 2>&1; then files="$(git ls-files '*.cpp' '*.h' | grep -v '^tests/browser/')"
else files="$(find engine fields tools tests -name '*.cpp' -o -name '*.h' | grep -v node_modules)"; fi
# One run over every file; its warnings name each file and line that differs.
if out="$(echo "$files" | xargs "$cf" --dry-run -Werror 2>&1)"; then
  echo "format ok: $(echo "$files" | wc -l) files"
else
  echo "$out" | grep -E "^[^ ].*: (error|warning):" | cut -d: -f1 | sort -u | sed 's/^/not formatted (tools\/format.sh): /'
  exit 1
fi
