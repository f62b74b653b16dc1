#!/usr/bin/env bash
# The real-capture benchmark (docs/perf.md, "Real capture"): fits ../shared/data/beer-colmap (or DATA) at downscale 4
# for 2900 steps with the same 62 training / 9 held-out views (every 8th by name) under each option set, and prints
# one row per set: held-out PSNR / SSIM from fit's evaluation, training wall time, peak resident memory.
#   tools/bench_real_capture.sh [DATA] [--quick]   (--quick: only the classic set and the default)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA="${1:-../shared/data/beer-colmap}"
[ "${1:-}" = "--quick" ] && DATA=../shared/data/beer-colmap
QUICK=0; for a in "$@"; do [ "$a" = "--quick" ] && QUICK=1; done
if [ ! -d "$DATA/sparse" ]; then echo "skipped: no COLMAP capture at $DATA (../shared/data/beer-colmap is third-party data, see its README)"; exit 0; fi
BIN="${SPLATREL_BIN:-./build/splatrel}"  # another binary: SPLATREL_BIN=PATH
[ -x "$BIN" ] || { echo "build first: cmake -S . -B build -G Ninja && cmake --build build -j2" >&2; exit 1; }
# Every set but the last starts from the classic preset (the old defaults), so each row is its own flags alone; the
# last is the command with no flags: the capture preset that photos get now (engine/train/fit_preset.h).
C="--preset classic"
MCMC="$C --strategy mcmc --max-gaussians 100000 --mcmc-growth 0.2 --sh-interval 500"
SETS=("classic|$C" "random background|$C --random-background" "appearance|$C --appearance affine" "3D filter|$C --filter-3d"
      "mcmc|$MCMC" "random background + appearance|$C --random-background --appearance affine"
      "mcmc + random background + appearance|$MCMC --random-background --appearance affine"
      "mcmc + random background + appearance + 3D filter|$MCMC --random-background --appearance affine --filter-3d"
      "learned background|$C --learn-background" "mcmc + learned background|$MCMC --learn-background"
      "no flags (the capture preset)|")
[ $QUICK = 1 ] && SETS=("${SETS[0]}" "${SETS[10]}")
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
printf "| %-50s | %-18s | %-10s | %-9s | %-8s |\n" "options" "test PSNR / SSIM" "Gaussians" "train s" "peak RSS"
printf "|%s|%s|%s|%s|%s|\n" "$(printf -- '-%.0s' {1..52})" "--------------------" "------------" "-----------" "----------"
for set in "${SETS[@]}"; do
  name=${set%%|*}; flags=${set#*|}
  echo 0 > "$OUT/rss"
  rm -rf "$OUT/run"  # a fresh RUN each (fit refuses a non-empty one)
  TIME=(); [ -x /usr/bin/time ] && TIME=(/usr/bin/time -f "%M" -o "$OUT/rss")  # peak RSS (Debian package "time")
  # shellcheck disable=SC2086
  "${TIME[@]}" "$BIN" fit "$DATA" -o "$OUT/run" --downscale 4 --steps 2900 --checkpoint-every 0 $flags > "$OUT/log" 2>&1 \
    || { echo "fit failed for '$name':"; tail -5 "$OUT/log"; exit 1; }
  psnr=$(awk '/^mean/ {print $2 " / " $3}' "$OUT/log")
  gauss=$(sed -n 's/.*(\([0-9]*\) Gaussians) after \([0-9.]*\) s.*/\1/p' "$OUT/log")
  secs=$(sed -n 's/.*Gaussians) after \([0-9.]*\) s.*/\1/p' "$OUT/log")
  printf "| %-50s | %-18s | %-10s | %-9s | %5d MB |\n" "$name" "$psnr" "$gauss" "$secs" $(( $(cat "$OUT/rss") / 1024 ))
  rm -rf "$OUT/run"
done
