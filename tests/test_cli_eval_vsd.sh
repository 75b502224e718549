#!/usr/bin/env bash
# BOP19's VSD end to end on a synthetic dataset with depth maps (posefree synth writes them):
# `posefree eval` renders both poses on the GPU and reports AR_VSD beside AR_MSSD and AR_MSPD;
# the ground truth scores 1, poses wrong only in depth by 0.3 of the diameter fail the small taus
# almost everywhere, --vsd off and data without depth maps leave it null. With BOP's test targets
# the recalls are over the target instances, a missing estimate counting as missed.
# Usage: test_cli_eval_vsd.sh POSEFREE_BINARY TOY_MESH
set -euo pipefail
bin=$1
mesh=$2
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run, two_object_scenes

two_object_scenes "$bin" "$mesh" 4 6 "$out/data"
[ -s "$out/data/train/000001/depth/000000.png" ] || fail "synth wrote no depth map"

# The ground truth itself, and the same poses 0.3 diameters farther along the optical axis.
python3 - "$out/data" "$out" <<'PY'
import json, sys
data, out = sys.argv[1], sys.argv[2]
gt = json.load(open(f"{data}/train/000001/scene_gt.json"))
diameter = {int(k): v["diameter"] for k, v in json.load(open(f"{data}/models/models_info.json")).items()}
for name, shift in (("gt", 0.0), ("deeper", 0.3)):
    with open(f"{out}/{name}.csv", "w") as f:
        f.write("scene_id,im_id,obj_id,score,R,t,time\n")
        for im, annotations in gt.items():
            for a in annotations:
                R = " ".join(f"{v:.9f}" for v in a["cam_R_m2c"])
                x, y, z = a["cam_t_m2c"]
                z += shift * diameter[a["obj_id"]]
                f.write(f"1,{im},{a['obj_id']},1,{R},{x} {y} {z},-1\n")
PY
run "$bin" eval --dataset "$out/data" --split train --results "$out/gt.csv" --out "$out/gt"
grep -q "AR_VSD" "$out/log" || { cat "$out/log"; fail "eval printed no AR_VSD"; }
run "$bin" eval --dataset "$out/data" --split train --results "$out/deeper.csv" --out "$out/deeper"
python3 - "$out" <<'PY' || fail "AR_VSD of the ground truth and of poses wrong in depth"
import csv, json, sys
out = sys.argv[1]
def read(name):
    return json.load(open(f"{out}/{name}/metrics.json"))["all"], list(csv.DictReader(open(f"{out}/{name}/errors.csv")))
(gt, gt_rows), (deeper, deeper_rows) = read("gt"), read("deeper")
assert gt["n"] == 8 and gt["ar_vsd"] == 1 and gt["ar"] == 1, gt
assert all(len(r["vsd"].split()) == 10 and all(float(v) == 0 for v in r["vsd"].split()) for r in gt_rows), gt_rows
# MSSD of a pure translation by 0.3 d is 0.3 d: correct at the thresholds 0.35-0.50, 4 of 10.
assert abs(deeper["ar_mssd"] - 0.4) < 1e-9, deeper
# VSD: the visible surface is about 0.3 d off everywhere (the point seen along a ray shifts
# too), so the smallest tau fails almost every pixel, and each larger tau fails fewer; what the
# largest still count is the silhouette the farther, smaller pose no longer covers.
for r in deeper_rows:
    e = [float(v) for v in r["vsd"].split()]
    assert e[0] > 0.95 and all(a >= b for a, b in zip(e, e[1:])) and e[-1] < 0.7, r
assert 0.05 < deeper["ar_vsd"] < deeper["ar_mssd"], deeper
assert abs(deeper["ar"] - (deeper["ar_vsd"] + deeper["ar_mssd"] + deeper["ar_mspd"]) / 3) < 1e-9, deeper
PY

# BOP's test targets: every instance is one; with one estimate taken out the recalls are over the
# 8 targets (7 / 8), where without targets they are over the 7 estimates (1).
python3 - "$out/data" "$out" <<'PY'
import json, sys
data, out = sys.argv[1], sys.argv[2]
gt = json.load(open(f"{data}/train/000001/scene_gt.json"))
targets = [{"scene_id": 1, "im_id": int(im), "obj_id": a["obj_id"], "inst_count": 1} for im, l in gt.items() for a in l]
json.dump(targets, open(f"{out}/targets.json", "w"))
lines = open(f"{out}/gt.csv").read().splitlines()
open(f"{out}/seven.csv", "w").write("\n".join(lines[:1] + lines[2:]) + "\n")
PY
run "$bin" eval --dataset "$out/data" --split train --results "$out/seven.csv" --targets "$out/targets.json" --out "$out/t"
grep -q "over 8 test targets" "$out/log" || { cat "$out/log"; fail "eval should say the recalls are over the targets"; }
run "$bin" eval --dataset "$out/data" --split train --results "$out/seven.csv" --out "$out/t_none"
python3 - "$out" <<'PY' || fail "recalls over BOP's test targets"
import json, sys
t = json.load(open(f"{sys.argv[1]}/t/metrics.json"))["all"]
assert t["n"] == 7 and t["targets"] == 8, t
for key in ("ar_vsd", "ar_mssd", "ar_mspd", "ar"):
    assert abs(t[key] - 7 / 8) < 1e-12, (key, t)
assert t["add_0.1d"] == 100, t  # PFRL's accuracies stay over the estimates
none = json.load(open(f"{sys.argv[1]}/t_none/metrics.json"))["all"]
assert none["targets"] == 7 and none["ar"] == 1, none
PY

run "$bin" eval --dataset "$out/data" --split train --results "$out/gt.csv" --vsd off --out "$out/off"
python3 -c "import json,sys; a = json.load(open(sys.argv[1]))['all']; assert a['ar_vsd'] is None and a['ar'] == 1, a" \
  "$out/off/metrics.json" || fail "--vsd off"
rm -r "$out/data/train/000001/depth"
run "$bin" eval --dataset "$out/data" --split train --results "$out/gt.csv" --out "$out/nodepth"
grep -q "AR_VSD not computed" "$out/log" || { cat "$out/log"; fail "without depth maps eval should say so"; }
if "$bin" eval --dataset "$out/data" --split train --results "$out/gt.csv" --vsd on --out "$out/x" >"$out/log" 2>&1; then
  fail "--vsd on without depth maps should fail"
fi
grep -q "depth map" "$out/log" || { cat "$out/log"; fail "--vsd on: the message should name the depth maps"; }
echo "eval with VSD: OK"
