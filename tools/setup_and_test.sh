#!/usr/bin/env bash
# One command: install dependencies, build, and run the whole test suite with Vulkan validation layers on.
set -euo pipefail
cd "$(dirname "$0")/.."
stage() { echo "== setup_and_test: $1 at ${SECONDS} s"; }  # where CI's time goes (docs/perf.md, "CI")
stage "dependencies"
./tools/install_deps.sh
# The viewer's browser test: Debian's Chromium, Node.js, and puppeteer-core pinned by tests/browser/package-lock.json.
./tools/install_deps.sh --browser-test
(cd tests/browser && npm ci --no-audit --no-fund --loglevel=error)
export SPLATREL_REQUIRE_BROWSER=1  # the browser test fails instead of skipping when any of that is missing
stage "build"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
stage "tests"
# Two at a time: a test is partly single-threaded (pipeline compiles, host losses) and lavapipe takes both cores for
# the rest, so two interleave (docs/perf.md, "CI").
(cd build && SPLATREL_VALIDATION=1 ctest --output-on-failure -j2 --timeout 900)
stage "sanitizer build and tests"
# The host-only tests (the readers and their fuzz replay, checkpoints, options, the LLM answer parser and text
# encoders) again under AddressSanitizer + UndefinedBehaviorSanitizer: a few files, not the whole engine
# (tests/fuzz/README.md). OpenImageIO keeps error strings it never frees: suppressed.
# -g1: line tables are enough for the sanitizers' stack traces and compile much faster than full debug info; -O1, as
# the sanitizers' documentation suggests, compiles faster than -O2 and replays as fast (docs/perf.md, "CI").
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DSPLATREL_SANITIZE=ON > /dev/null
cmake --build build-asan -j2 --target splatrel_sanitized_tests
ASAN_OPTIONS=detect_leaks=1:max_allocation_size_mb=1024 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  LSAN_OPTIONS=suppressions="$PWD/tests/fuzz/lsan.supp" ./build-asan/splatrel_sanitized_tests
stage "done"
