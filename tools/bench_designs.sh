#!/usr/bin/env bash
# The field designs compared (docs/fields.md, "Designs compared", issue #35): per authored scene at the main job's
# size (64 views, 192x192), one color-only fit (1500 steps), then the relationship field trained on its frozen
# geometry (`fit --init-ply --freeze-geometry --fields`) by each design for a number of field steps, each fit under
# /usr/bin/time, and scored: `eval --fields` with both relevancy rules, `graph` + `eval --graph`. Same geometry,
# same supervision, same seed: only the design and the steps differ. One JSON line per run (OUT/SCENE/DESIGN_STEPS/
# row.json); the table and the accuracy-against-seconds plot (SVG) come from those lines.
#
#   tools/bench_designs.sh --row OUT SCENE DESIGN STEPS   one run (fits the scene's color and dataset first if OUT lacks them)
#   tools/bench_designs.sh --table OUT                    the Markdown table of every row OUT holds, on stdout
#   tools/bench_designs.sh --plot OUT FILE.svg            hit@1 and IoU (vocabulary rule) against the field training's seconds
#   tools/bench_designs.sh [OUT]                          the default plan: every scene, both designs, 300 and 1500 steps,
#                                                         the conditioned design at the factorized 1500-step run's seconds
#                                                         and 4x them; 5000 steps where STEPS5000 lists the scene
#   SCENES="living_room kitchen" STEPS5000="living_room" tools/bench_designs.sh OUT
#
# OUT keeps every fit: a second run skips the rows that have a row.json.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${SPLATREL_BIN:-./build/splatrel}"
SCENES="${SCENES:-living_room kitchen office lounge}"
STEPS5000="${STEPS5000:-living_room}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"

source tools/bench_common.sh  # timed

scene_base() {  # scene_base OUT SCENE: the dataset, the teacher's store and the color-only fit, once
  local dir="$1/$2"
  [ -f "assets/scenes/$2.gltf" ] || { echo "no scene assets/scenes/$2.gltf" >&2; exit 2; }
  [ -f "$dir/color/point_cloud.ply" ] && return
  rm -rf "$dir"; mkdir -p "$dir"
  "$BIN" scene "assets/scenes/$2.gltf" -o "$dir/dataset" --views 64 --size 192x192 > "$dir/scene.log" 2>&1
  "$BIN" som "$dir/dataset" > /dev/null
  "$BIN" supervise "$dir/dataset" > "$dir/supervise.log" 2>&1
  timed "$dir/color.log" "$BIN" fit "$dir/dataset" -o "$dir/color" --steps 1500 --checkpoint-every 0 --no-eval \
    || { echo "color fit failed for $2:" >&2; tail -5 "$dir/color.log" >&2; exit 1; }
}

row() {  # row OUT SCENE DESIGN STEPS
  local out=$1 scene=$2 design=$3 steps=$4
  scene_base "$out" "$scene"
  local base="$out/$scene" run="$out/$scene/${design}_$steps"
  [ -f "$run/row.json" ] && return
  rm -rf "$run"; mkdir -p "$run"
  timed "$run/fit.log" "$BIN" fit "$base/dataset" -o "$run/fit" --init-ply "$base/color/point_cloud.ply" --freeze-geometry \
    --fields --field-design "$design" --steps "$steps" --checkpoint-every 0 --no-eval \
    || { echo "fit failed for $scene $design $steps:" >&2; tail -5 "$run/fit.log" >&2; exit 1; }
  "$BIN" eval "$run/fit" --fields --relevancy canonical > "$run/eval_canonical.log" 2>&1
  cp "$run/fit/fields_eval.json" "$run/fields_eval_canonical.json"
  "$BIN" eval "$run/fit" --fields > "$run/eval.log" 2>&1
  "$BIN" graph "$run/fit" -o "$run/graph" > "$run/graph.log" 2>&1
  "$BIN" eval "$run/fit" --graph --queries "assets/queries/$scene.json" > "$run/eval_graph.log" 2>&1
  python3 - "$run" "$scene" "$design" "$steps" > "$run/row.json.partial" <<'EOF'
import json, sys
run, scene, design, steps = sys.argv[1:]
fe = json.load(open(f"{run}/fit/fields_eval.json"))
fc = json.load(open(f"{run}/fields_eval_canonical.json"))
ge = json.load(open(f"{run}/fit/graph_eval.json"))
secs, kb = open(f"{run}/fit.log.time").read().split()
prog = [json.loads(l) for l in open(f"{run}/fit/progress.jsonl") if l.strip()]
q, qc = fe["relation_queries"]["overall"], fc["relation_queries"]["overall"]
sem = fe.get("semantic", {})
print(json.dumps({
    "scene": scene, "design": design, "steps": int(steps),
    "fit_seconds": float(secs), "train_seconds": prog[-1]["elapsed_s"], "peak_rss_mb": int(kb) // 1024,
    "ms_per_step": 1000.0 * prog[-1]["elapsed_s"] / int(steps),
    "queries": q["queries"], "chance": q["chance_hit_at_1"], "hit1": q["hit_at_1"], "iou": q["iou"], "iou_canonical": qc["iou"],
    "precision": q["precision"], "recall": q["recall"],
    "semantic": sem.get("accuracy", sem.get("top1", None)), "ari": fe["instance"]["adjusted_rand_index"],
    "pred_r3": ge["field"]["predicate_r3"], "rel_r50": ge["field"]["relationship_r50"], "edge_precision": ge["field"]["edge_precision"],
}))
EOF
  mv "$run/row.json.partial" "$run/row.json"
  echo "$scene $design $steps: $run/row.json" >&2
}

rows() { cat "$1"/*/*/row.json 2> /dev/null || true; }

table() {
  rows "$1" | python3 <(cat <<'EOF'
import json, sys
rs = [json.loads(l) for l in sys.stdin if l.strip()]
order = {"living_room": 0, "kitchen": 1, "office": 2, "lounge": 3}
rs.sort(key=lambda r: (order.get(r["scene"], 9), r["design"] != "factorized", r["steps"]))
print("| scene | design | field steps | training s | ms / step | peak RSS MB | hit@1 (chance) | IoU vocabulary / canonical "
      "| precision / recall | semantic | ARI | pred R@3 | rel R@50 |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
f = lambda v: "-" if v is None else f"{v:.3f}"
for r in rs:
    print(f"| {r['scene']} | {r['design']} | {r['steps']} | {r['train_seconds']:.1f} | {r['ms_per_step']:.1f} | {r['peak_rss_mb']} "
          f"| {r['hit1']:.3f} ({r['chance']:.3f}) | {r['iou']:.3f} / {r['iou_canonical']:.3f} | {r['precision']:.3f} / {r['recall']:.3f} "
          f"| {f(r['semantic'])} | {r['ari']:.3f} | {r['pred_r3']:.3f} | {r['rel_r50']:.3f} |")
EOF
)
}

plot() {  # an SVG, one panel per scene: hit@1 (dashed) and IoU (solid) against training seconds (log), per design
  rows "$1" | python3 <(cat <<'EOF'
import json, math, sys
rs = [json.loads(l) for l in sys.stdin if l.strip()]
scenes = [s for s in ["living_room", "kitchen", "office", "lounge"] if any(r["scene"] == s for r in rs)]
W, H, M = 300, 220, 42
color = {"factorized": "#1f77b4", "conditioned": "#d62728"}
tmin = min(r["train_seconds"] for r in rs) / 1.5
tmax = max(r["train_seconds"] for r in rs) * 1.2
lx = lambda t: (math.log10(t) - math.log10(tmin)) / (math.log10(tmax) - math.log10(tmin))
out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W * len(scenes)}" height="{H + 30}" font-family="sans-serif" font-size="11">',
       '<rect width="100%" height="100%" fill="white"/>']
for i, s in enumerate(scenes):
    ox = i * W
    x = lambda t: ox + M + lx(t) * (W - M - 10)
    y = lambda v: 10 + (1 - v) * (H - M)
    out.append(f'<text x="{ox + W / 2}" y="{H + 22}" text-anchor="middle">{s}: field training seconds (log)</text>')
    out.append(f'<line x1="{ox + M}" y1="{y(0)}" x2="{ox + W - 10}" y2="{y(0)}" stroke="black"/>')
    out.append(f'<line x1="{ox + M}" y1="{y(0)}" x2="{ox + M}" y2="{y(1)}" stroke="black"/>')
    for v in (0, 0.5, 1):
        out.append(f'<text x="{ox + M - 4}" y="{y(v) + 4}" text-anchor="end">{v}</text>')
    for t in (10, 30, 100, 300, 1000, 3000):
        if tmin <= t <= tmax:
            out.append(f'<text x="{x(t):.1f}" y="{y(0) + 14}" text-anchor="middle">{t}</text>')
    for d in ("factorized", "conditioned"):
        pts = sorted((r["train_seconds"], r["hit1"], r["iou"]) for r in rs if r["scene"] == s and r["design"] == d)
        for k, dash in ((1, "4,3"), (2, "none")):
            p = " ".join(f"{x(t):.1f},{y(v[k - 1]):.1f}" for t, *v in pts)
            out.append(f'<polyline points="{p}" fill="none" stroke="{color[d]}" stroke-width="1.5" stroke-dasharray="{dash}"/>')
            for t, *v in pts:
                out.append(f'<circle cx="{x(t):.1f}" cy="{y(v[k - 1]):.1f}" r="2.5" fill="{color[d]}"/>')
out.append(f'<text x="{M + 6}" y="{H - M - 4}" fill="{color["factorized"]}">factorized</text>')
out.append(f'<text x="{M + 76}" y="{H - M - 4}" fill="{color["conditioned"]}">conditioned</text>')
out.append(f'<text x="{M + 6}" y="{H - M - 18}">solid: IoU (vocabulary rule), dashed: hit@1</text>')
out.append("</svg>")
print("\n".join(out))
EOF
) > "$2.partial" && mv "$2.partial" "$2"
}

plan() {  # the default plan: every scene's rows at 300 and 1500 steps and both budgets, then the 5000-step rows
  local out=$1
  for scene in $SCENES; do
    for steps in 300 1500; do for design in factorized conditioned; do row "$out" "$scene" "$design" "$steps"; done; done
    # Equal wall clock: the factorized 1500-step run's training seconds, and 4x, at the conditioned 300-step run's pace.
    local fsec cms
    fsec=$(jq .train_seconds "$out/$scene/factorized_1500/row.json")
    cms=$(jq .ms_per_step "$out/$scene/conditioned_300/row.json")
    for k in 1 4; do row "$out" "$scene" conditioned "$(python3 -c "print(max(1, round($k * $fsec * 1000 / $cms)))")"; done
  done
  for scene in $STEPS5000; do for design in factorized conditioned; do row "$out" "$scene" "$design" 5000; done; done
}

case "${1:-}" in
  --row) shift; row "$@" ;;
  --table) table "$2" ;;
  --plot) plot "$2" "$3" ;;
  *) out="${1:-runs/bench_designs}"; plan "$out"; table "$out" ;;
esac
