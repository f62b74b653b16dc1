#!/usr/bin/env bash
# The scene-graph benchmark (docs/graphs.md, "Measured"): every authored scene at the main job's size (64 views,
# 192x192, 1500 steps) and at a room's (100 views, 256x256, 3000 steps): scene, som, supervise, fit --fields,
# then graph and eval --graph --queries assets/queries/SCENE.json, each under /usr/bin/time. One row per scene and
# size: Gaussians, instances (x the observable objects), objects matched, the field's object R@5 / predicate R@3 /
# relationship R@50, the baselines' relationship R@50 (one view, vote), kept edges (x the ground truth) and their
# precision, segmentation accuracy / IoU, and graph / eval seconds and peak RSS.
#   tools/bench_graphs.sh [OUT]   (OUT keeps the fits: a second run with the same OUT re-scores them only)
#   SCENES="kitchen lounge" SIZES="main room" tools/bench_graphs.sh OUT
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-$(mktemp -d)}"
mkdir -p "$OUT"
BIN="${SPLATREL_BIN:-./build/splatrel}"  # another binary: SPLATREL_BIN=PATH
[ -x "$BIN" ] || { echo "build first: cmake -S . -B build -G Ninja && cmake --build build -j2" >&2; exit 1; }
command -v python3 > /dev/null || { echo "bench_graphs.sh reads the JSON results with python3 (apt-get install python3)" >&2; exit 1; }
SCENES="${SCENES:-living_room kitchen office lounge}"
SIZES="${SIZES:-main room}"
timed() {  # timed LOG COMMAND...: runs it, keeps its output in LOG, appends "seconds peak-KB" to LOG.time
  local log=$1; shift
  if [ -x /usr/bin/time ]; then /usr/bin/time -f "%e %M" -o "$log.time" "$@" > "$log" 2>&1
  else local t0=$SECONDS; "$@" > "$log" 2>&1; echo "$((SECONDS - t0)) 0" > "$log.time"; fi
}
printf "| scene | size | Gaussians | instances | matched | obj R@5 | pred R@3 | rel R@50 | one view / vote | edges kept (x GT) | edge precision | segmentation | graph s / MB | eval s / MB |\n"
printf "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
for scene in $SCENES; do
  for size in $SIZES; do
    case $size in
      main) views=64; px=192x192; steps=1500 ;;
      room) views=100; px=256x256; steps=3000 ;;
      *) echo "unknown size '$size' (main or room)" >&2; exit 1 ;;
    esac
    run="$OUT/${scene}_$size"
    if [ ! -f "$run/fit/fields.bin" ]; then
      rm -rf "$run"; mkdir -p "$run"
      "$BIN" scene "assets/scenes/$scene.gltf" -o "$run/dataset" --views $views --size $px > "$run/scene.log" 2>&1
      "$BIN" som "$run/dataset" > /dev/null
      "$BIN" supervise "$run/dataset" > "$run/supervise.log" 2>&1
      "$BIN" fit "$run/dataset" -o "$run/fit" --steps $steps --fields --checkpoint-every 0 > "$run/fit.log" 2>&1 \
        || { echo "fit failed for $scene $size:"; tail -5 "$run/fit.log"; exit 1; }
    fi
    rm -rf "$run/graph"
    timed "$run/graph.log" "$BIN" graph "$run/fit" -o "$run/graph"
    timed "$run/eval.log" "$BIN" eval "$run/fit" --graph --queries "assets/queries/$scene.json"
    python3 - "$run" "$scene" "$size" <<'EOF'
import json, sys
run, scene, size = sys.argv[1:]
ev = json.load(open(f"{run}/fit/graph_eval.json"))
gr = json.load(open(f"{run}/graph/graph.json"))
t = lambda name: open(f"{run}/{name}.log.time").read().split()
g, e = t("graph"), t("eval")
f, one, vote = ev["field"], ev["baseline_single_view"], ev["baseline_vote"]
seg = ev.get("segmentation") or {}
print(f"| {scene} | {size} | {gr['gaussians']} | {ev['instances']} ({ev['instance_ratio']:.2f}x) | {ev['objects']['matched']}/{ev['objects']['observable']} "
      f"| {f['object_r5']:.3f} | {f['predicate_r3']:.3f} | {f['relationship_r50']:.3f} | {one['relationship_r50']:.3f} / {vote['relationship_r50']:.3f} "
      f"| {ev['edges']['kept']} ({ev['edges']['ratio']:.2f}x) | {ev['edges']['precision']:.3f} "
      f"| {seg.get('accuracy', 0):.3f} / {seg.get('mean_iou', 0):.3f} | {float(g[0]):.1f} / {int(g[1]) // 1024} | {float(e[0]):.1f} / {int(e[1]) // 1024} |")
EOF
  done
done
