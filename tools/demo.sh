#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine, end to end (set-up included):
#   1. install the dependencies and build;
#   2. profile the batched renderer on the built-in toy figure (out/bench_render/);
#   3. make a synthetic BOP dataset of the toy figure (out/demo/data);
#   4. train a refinement policy on it (out/demo/run: checkpoint, metrics.jsonl, curves);
#   5. refine noisy initial poses with the policy and with the search refiner, evaluate both
#      (out/demo/eval_*), draw contours (out/demo/viz), and write out/demo/REPORT.md.
# About ten minutes on 2 cores after the build.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
bin=build/tools/posefree
mkdir -p out/demo
$bin bench render --out out/bench_render --res 128 --batch 1 256 \
  --min-time 0.5
$bin synth --out out/demo/data --images 80 --overwrite
$bin train --config assets/demo_train.toml --dataset out/demo/data --out out/demo/run
for method in policy search; do
  extra=()
  # The policy's state shows the target mask, so its best-overlapping pose can be returned.
  [ "$method" = policy ] && extra=(--checkpoint out/demo/run/policy.pt --keep best-iou)
  # --heldout-of: only the images the training run held out, for both methods.
  $bin refine --method $method "${extra[@]}" --dataset out/demo/data --heldout-of out/demo/run/checkpoint.pt \
    --init noise --seed 7 --steps 20 --out out/demo/$method.csv --trajectory-dir out/demo/steps_$method \
    --summary out/demo/summary_$method.json
  $bin eval --dataset out/demo/data --split train --results out/demo/$method.csv \
    --init out/demo/steps_$method/step_000.csv --steps-dir out/demo/steps_$method --out out/demo/eval_$method
done
$bin viz --dataset out/demo/data --split train --results out/demo/search.csv \
  --init out/demo/steps_search/step_000.csv --out out/demo/viz --frames 8
python3 - <<'PY'
import json
lines = ["# posefree demo report", "",
         "Synthetic BOP dataset of the toy figure (out/demo/data); the images the training run held out "
         "(none of them trained on); initial poses = ground truth + the paper's noise (seed 7), 20 "
         "refinement steps. Accuracies in percent; cost per pose per refinement step on this machine.", "",
         "| poses | n | ADD(-S)@0.1d | Proj.2D@5px | Proj.2D@10px | rotation error (deg) | translation error (mm) "
         "| renders / pose / step | ms / pose / step |",
         "|---|---|---|---|---|---|---|---|---|"]
for method in ("policy", "search"):
    m = json.load(open(f"out/demo/eval_{method}/metrics.json"))
    cost = json.load(open(f"out/demo/summary_{method}.json"))["all"]
    for name, part in ((f"initial", m["initial"]["all"]), (f"{method} refined", m["all"])):
        if name == "initial" and method == "search":
            continue
        spent = (f"{cost['renders_per_pose_per_step']:.1f} | {cost['ms_per_pose_per_step']:.2f}"
                 if name != "initial" else "- | -")
        lines.append(f"| {name} | {part['n']} | {part['add_0.1d']:.1f} | {part['proj2d_5px']:.1f} | "
                     f"{part['proj2d_10px']:.1f} | {part['rotation_error_deg']:.1f} | {part['translation_error_mm']:.1f} "
                     f"| {spent} |")
lines += ["", "Pictures: out/demo/run/curves.png (training), out/demo/run/heldout.png (held-out accuracy), "
          "out/demo/eval_*/accuracy_vs_steps.png, out/demo/viz/contours_grid.png (green refined, red initial).", ""]
open("out/demo/REPORT.md", "w").write("\n".join(lines))
print("\n".join(lines))
PY
