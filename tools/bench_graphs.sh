#!/usr/bin/env bash
# The scene-graph benchmark (docs/graphs.md, "Measured"): every authored scene at the main job's size (64 views,
# 192x192, 1500 steps) and at a room's (100 views, 256x256, 3000 steps): scene, som, supervise, fit --fields,
# then graph and eval --graph --queries assets/queries/SCENE.json, each under /usr/bin/time. One row per scene and
# size: Gaussians, instances (x the observable objects), objects matched, the field's object R@5 / predicate R@3 /
# relationship R@50 (predicate R@3 also with the views fused, as the kept edges score), the baselines' relationship R@50 (one view, vote), kept edges (x the ground truth) and their
# precision, segmentation accuracy / IoU (and the accuracy over the queries whose answers all have an instance, and how many of the file's queries without a true answer got one), and graph / eval seconds and peak RSS. The studio (third-party models,
# `make-scenes DIR --studio`) joins the scenes where ../shared/data/gltf (SPLATREL_MODELS) is present.
#
#   tools/bench_graphs.sh [--jobs N] [--docs] [OUT]   every row (N at a time), then the table on stdout; --docs also
#                                                     writes it into docs/graphs.md (between its bench_graphs marks)
#   tools/bench_graphs.sh --manifest                  the rows, one "SCENE SIZE" line each
#   tools/bench_graphs.sh --row OUT SCENE SIZE        one row: its own process and folder (OUT/SCENE_SIZE, row.md)
#   tools/bench_graphs.sh --table OUT                 the table from the rows OUT holds
#   SCENES="kitchen lounge" SIZES="main" tools/bench_graphs.sh OUT
#
# OUT keeps the fits: a second run with the same OUT re-scores them (graph and eval) only. The rows are
# independent, so the manifest also runs under GNU parallel or a Slurm array, e.g.
#   tools/bench_graphs.sh --manifest | xargs -P 4 -L 1 tools/bench_graphs.sh --row OUT && tools/bench_graphs.sh --table OUT
#   sbatch --array=1-8 --wrap 'tools/bench_graphs.sh --row OUT $(tools/bench_graphs.sh --manifest | sed -n ${SLURM_ARRAY_TASK_ID}p)'
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${SPLATREL_BIN:-./build/splatrel}"  # another binary: SPLATREL_BIN=PATH
MODELS="${SPLATREL_MODELS:-../shared/data/gltf}"  # the studio's third-party models (make-scenes --studio)
SCENES="${SCENES:-living_room kitchen office lounge$([ -d "$MODELS" ] && echo " studio")}"
SIZES="${SIZES:-main room}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"

manifest() {
  for scene in $SCENES; do for size in $SIZES; do echo "$scene $size"; done; done
}

header() {
  printf "| scene | size | Gaussians | instances | matched | obj R@5 | pred R@3 (fused) | rel R@50 | one view / vote | edges kept (x GT) | edge precision | segmentation (of the queries whose answers have an instance; false answers) | graph s / MB | eval s / MB |\n"
  printf "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
}

source tools/bench_common.sh  # timed

row() {  # row OUT SCENE SIZE: fits (unless OUT holds the fit), scores, writes OUT/SCENE_SIZE/row.md
  local out=$1 scene=$2 size=$3 views px steps
  case $size in
    main) views=64; px=192x192; steps=1500 ;;
    room) views=100; px=256x256; steps=3000 ;;
    *) echo "unknown size '$size' (main or room)" >&2; exit 2 ;;
  esac
  local run="$out/${scene}_$size" gltf="assets/scenes/$scene.gltf"
  if [ "$scene" = studio ]; then gltf="$run/studio/studio.gltf"  # third-party models: written into the run, never assets/
  else [ -f "$gltf" ] || { echo "no scene $gltf" >&2; exit 2; }; fi
  if [ ! -f "$run/fit/fields.bin" ]; then
    rm -rf "$run"; mkdir -p "$run"
    if [ "$scene" = studio ]; then
      [ -d "$MODELS" ] || { echo "the studio needs the Khronos sample models at $MODELS (SPLATREL_MODELS=DIR)" >&2; exit 2; }
      "$BIN" make-scenes "$run/studio" --studio "$MODELS" > /dev/null
    fi
    "$BIN" scene "$gltf" -o "$run/dataset" --views $views --size $px > "$run/scene.log" 2>&1
    "$BIN" som "$run/dataset" > /dev/null
    "$BIN" supervise "$run/dataset" > "$run/supervise.log" 2>&1
    "$BIN" fit "$run/dataset" -o "$run/fit" --steps $steps --fields --checkpoint-every 0 > "$run/fit.log" 2>&1 \
      || { echo "fit failed for $scene $size:" >&2; tail -5 "$run/fit.log" >&2; exit 1; }
  fi
  rm -rf "$run/graph" "$run/row.md"
  timed "$run/graph.log" "$BIN" graph "$run/fit" -o "$run/graph"
  timed "$run/eval.log" "$BIN" eval "$run/fit" --graph --queries "assets/queries/$scene.json"
  python3 - "$run" "$scene" "$size" > "$run/row.md.partial" <<'EOF'
import json, sys
run, scene, size = sys.argv[1:]
ev = json.load(open(f"{run}/fit/graph_eval.json"))
gr = json.load(open(f"{run}/graph/graph.json"))
t = lambda name: open(f"{run}/{name}.log.time").read().split()
g, e = t("graph"), t("eval")
f, one, vote = ev["field"], ev["baseline_single_view"], ev["baseline_vote"]
fused = ev.get("field_fused", f)
seg = ev.get("segmentation") or {}
print(f"| {scene} | {size} | {gr['gaussians']} | {ev['instances']} ({ev['instance_ratio']:.2f}x) | {ev['objects']['matched']}/{ev['objects']['observable']} "
      f"| {f['object_r5']:.3f} | {f['predicate_r3']:.3f} ({fused['predicate_r3']:.3f}) | {f['relationship_r50']:.3f} | {one['relationship_r50']:.3f} / {vote['relationship_r50']:.3f} "
      f"| {ev['edges']['kept']} ({ev['edges']['ratio']:.2f}x) | {ev['edges']['precision']:.3f} "
      f"| {seg.get('accuracy', 0):.3f} / {seg.get('mean_iou', 0):.3f} ({(format(seg['reachable_accuracy'], '.3f') + ' of ' + str(seg['reachable']) + '/' + str(len(seg['queries']))) if 'reachable' in seg else '-'}; {seg.get('negatives_answered', 0)}/{seg.get('negatives', 0)} false) | {float(g[0]):.1f} / {int(g[1]) // 1024} | {float(e[0]):.1f} / {int(e[1]) // 1024} |")
EOF
  mv "$run/row.md.partial" "$run/row.md"
  echo "$scene $size: $run/row.md" >&2
}

table() {  # table OUT: the header and the rows OUT holds, in the manifest's order
  local out=$1
  header
  manifest | while read -r scene size; do
    if [ -f "$out/${scene}_$size/row.md" ]; then cat "$out/${scene}_$size/row.md"; else echo "missing row: $scene $size ($out)" >&2; fi
  done
}

ensure_tools() {
  command -v python3 > /dev/null || { echo "bench_graphs.sh reads the JSON results with python3 (apt-get install python3)" >&2; exit 1; }
  if [ ! -x "$BIN" ]; then  # a clean clone: build the CLI first
    cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null && cmake --build build -j2 --target splatrel
  fi
}

case "${1:-}" in
  --manifest) manifest; exit 0 ;;
  --row) [ $# -eq 4 ] || { echo "usage: tools/bench_graphs.sh --row OUT SCENE SIZE" >&2; exit 2; }
         ensure_tools; mkdir -p "$2"; row "$2" "$3" "$4"; exit 0 ;;
  --table) [ $# -eq 2 ] || { echo "usage: tools/bench_graphs.sh --table OUT" >&2; exit 2; }
           table "$2"; exit 0 ;;
esac

JOBS=1 DOCS=0 OUT=""
while [ $# -gt 0 ]; do
  case $1 in
    --jobs) JOBS=$2; shift 2 ;;
    --docs) DOCS=1; shift ;;
    -*) echo "unknown flag '$1' (see the head of tools/bench_graphs.sh)" >&2; exit 2 ;;
    *) OUT=$1; shift ;;
  esac
done
OUT="${OUT:-$(mktemp -d)}"
mkdir -p "$OUT"
ensure_tools
export SCENES SIZES BIN
manifest | xargs -P "$JOBS" -L 1 "$0" --row "$OUT"
result="$(table "$OUT")"
echo "$result"
if [ "$DOCS" -eq 1 ]; then
  doc=docs/graphs.md
  begin='<!-- bench_graphs: begin -->' end='<!-- bench_graphs: end -->'
  grep -qF "$begin" "$doc" && grep -qF "$end" "$doc" || { echo "$doc: no bench_graphs marks" >&2; exit 1; }
  commit="$(git rev-parse --short HEAD 2> /dev/null || echo unknown)"
  {
    echo "$begin"
    echo "\`tools/bench_graphs.sh --docs\` at $commit, $(date -u +%Y-%m-%d), sizes: $SIZES, $(nproc) cores:"
    echo
    echo "$result"
    echo "$end"
  } > "$OUT/table.md"
  python3 - "$doc" "$OUT/table.md" "$begin" "$end" <<'EOF'
import sys
doc, table, begin, end = sys.argv[1:]
s = open(doc).read()
a, b = s.index(begin), s.index(end) + len(end)
open(doc + ".partial", "w").write(s[:a] + open(table).read().rstrip("\n") + s[b:])
EOF
  mv "$doc.partial" "$doc"
  echo "wrote the table into $doc" >&2
fi
