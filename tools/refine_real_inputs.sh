#!/usr/bin/env bash
# Refines pose estimators' results with a segmentation's detections and prints the table of
# docs/refining_your_data.md: per object and overall, BOP19's AR_MSSD and AR_MSPD, ADD(-S)@0.1d
# and Proj.2D@5px of the starts, of the search refiner with the detections, and of the oracle
# (the same search against silhouettes rendered from the ground truth), with seconds per image;
# with POSEFREE_POLICY (a checkpoint, or a shipped policy by name) also that policy with the
# detections, under the same never-worse rule.
#
#   tools/refine_real_inputs.sh DATASET DETECTIONS.json TARGETS.json OUT INIT.csv [INIT.csv ...]
#
# DATASET: a BOP dataset with ground truth (for the evaluation and the oracle); the refinement
# with --detections reads none of it. Extra refine options: POSEFREE_REFINE_ARGS="--steps 20".
# Example, LMO a BOP LM-O folder and REAL one holding methods' outputs on it (CosyPose's Mask
# R-CNN detections, BOP19's targets, MegaPose's and other methods' results CSVs):
#   POSEFREE_POLICY=lmo_visible tools/refine_real_inputs.sh $LMO \
#     $REAL/cosypose-maskrcnn-pbr_lmo-test_detections.json $REAL/test_targets_bop19.json out/real \
#     $REAL/*lmo-test.csv
set -euo pipefail
case "${1:-}" in -h|--help|"") sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; [[ -n "${1:-}" ]]; exit ;; esac
(($# >= 5)) || { echo "refine_real_inputs: give DATASET DETECTIONS TARGETS OUT and at least one INIT.csv" >&2; exit 2; }
dataset=$1 detections=$2 targets=$3 out=$4
shift 4
bin=${POSEFREE_BIN:-$(dirname "$0")/../build/tools/posefree}
[[ -x "$bin" ]] || { echo "refine_real_inputs: no posefree binary at $bin (tools/build.sh, or set POSEFREE_BIN)" >&2; exit 1; }
read -ra extra <<< "${POSEFREE_REFINE_ARGS:-}"
policy=${POSEFREE_POLICY:-}
mkdir -p "$out"

# quiet LOG COMMAND...: runs COMMAND with its output in LOG, shown when it fails.
quiet() { local log=$1; shift; "$@" >"$log" 2>&1 || { tail -20 "$log" >&2; exit 1; }; }

for init in "$@"; do
  name=$(basename "$init" .csv)
  echo "== $name" >&2
  quiet "$out/$name.detections.log" "$bin" refine --dataset "$dataset" --init "$init" --detections "$detections" \
    "${extra[@]}" --out "$out/$name.detections.csv" --summary "$out/$name.detections.json"
  kinds=(detections oracle)
  if [[ -n "$policy" ]]; then
    quiet "$out/$name.policy.log" "$bin" refine --dataset "$dataset" --init "$init" --detections "$detections" \
      --method policy --checkpoint "$policy" "${extra[@]}" --out "$out/$name.policy.csv" \
      --summary "$out/$name.policy.json"
    kinds+=(policy)
  fi
  quiet "$out/$name.oracle.log" "$bin" refine --dataset "$dataset" --init "$init" --target render "${extra[@]}" \
    --out "$out/$name.oracle.csv"
  for kind in "${kinds[@]}"; do
    quiet "$out/$name.$kind.eval.log" "$bin" eval --dataset "$dataset" --results "$out/$name.$kind.csv" \
      --init "$init" --targets "$targets" --out "$out/$name.$kind.eval"
  done
  python3 - "$out" "$name" "$init" "$policy" <<'PY'
import csv, os, sys
out, name, init, policy = sys.argv[1:]
def metrics(kind):
    return {(r["poses"], r["object"]): r for r in csv.DictReader(open(f"{out}/{name}.{kind}.eval/metrics.csv"))}
def seconds(path):  # the per-image times a results file states (-1: not given), read as posefree reads it
    times = {}
    with open(path, encoding="utf-8-sig", newline="") as f:  # a spreadsheet's byte-order mark, spaces
        for r in csv.DictReader(f, skipinitialspace=True):
            r = {k.strip(): (v or "").strip() for k, v in r.items() if isinstance(k, str)}
            times[(int(r["scene_id"]), int(r["im_id"]))] = float(r["time"])
    return times
det, oracle = metrics("detections"), metrics("oracle")
pol = metrics("policy") if policy else None
t0, t_det, t_oracle = seconds(init), seconds(f"{out}/{name}.detections.csv"), seconds(f"{out}/{name}.oracle.csv")
mean = lambda xs: sum(xs) / max(1, len(xs))
start_s = mean([max(0.0, t) for t in t0.values()])
start_time = f"{start_s:.1f} s/image" if any(t >= 0 for t in t0.values()) else "time not given"
added = lambda t: mean([max(0.0, t[k]) - max(0.0, t0.get(k, 0.0)) for k in t])  # -1 counts as 0
det_s = added(t_det)
oracle_s = mean(list(t_oracle.values()))
cell = lambda r: (f"{float(r['ar_mssd']):.3f} / {float(r['ar_mspd']):.3f} / {float(r['add_0.1d']):.1f} / "
                  f"{float(r['proj2d_5px']):.1f}")
print(f"\n{name}: AR_MSSD / AR_MSPD / ADD(-S)@0.1d / Proj.2D@5px\n")
pol_head = ""
if policy:
    t_pol = seconds(f"{out}/{name}.policy.csv")
    pol_s = added(t_pol)
    pol_head = f" policy {os.path.basename(policy)}, detections (+{pol_s:.2f} s/image) |"
print(f"| object | starts ({start_time}) | search refiner, detections (+{det_s:.2f} s/image) |{pol_head} "
      f"oracle: ground-truth silhouettes ({oracle_s:.2f} s/image) |")
print("|---|---|---|" + ("---|" if policy else "") + "---|")
objects = sorted({o for (_, o) in det if o != "all"}, key=int) + ["all"]
for o in objects:
    pol_cell = f" {cell(pol[('estimates', o)])} |" if policy else ""
    print(f"| {o} | {cell(det[('initial', o)])} | {cell(det[('estimates', o)])} |{pol_cell} "
          f"{cell(oracle[('estimates', o)])} |")
PY
done
