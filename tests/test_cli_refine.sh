#!/usr/bin/env bash
# End to end on the LM-O sample: `posefree refine` (search) writes BOP results and one results
# file per step, `posefree eval` reports them beside the initial poses and per step, `posefree viz`
# draws the contours; bad input fails with a message naming the problem.
# Usage: test_cli_refine.sh POSEFREE_BINARY LMO_DIR POLICY_DIR
set -euo pipefail
bin=$1
lmo=$2
policies=$3
# Without the sample the whole test is skipped (exit 77: ctest's SKIP_RETURN_CODE), as the
# GoogleTest tests that read it are (tests/lmo_data.h).
if [ ! -d "$lmo/models" ] || [ ! -d "$lmo/test" ]; then
  echo "SKIP: LM-O sample not found at $lmo: get it with tools/get_data.sh lmo and configure" \
    "tools/build.sh -DPOSEFREE_LMO_DIR=<path> (README)"
  exit 77
fi
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run

run "$bin" refine --dataset "$lmo" --objects 1,5 --min-visib 0.8 --max-poses 6 --steps 8 \
  --frame-width 96 --frame-height 72 --seed 3 --out "$out/results.csv" --trajectory-dir "$out/steps"
if grep -q "Vulkan validation" "$out/log"; then cat "$out/log"; fail "validation messages"; fi
[ "$(wc -l <"$out/results.csv")" = 7 ] || fail "results.csv should hold a header and 6 estimates"
head -1 "$out/results.csv" | grep -qx "scene_id,im_id,obj_id,score,R,t,time" || fail "results header"
[ -s "$out/steps/step_000.csv" ] && [ -s "$out/steps/step_008.csv" ] || fail "per-step results"

run "$bin" eval --dataset "$lmo" --min-visib 0.8 --results "$out/results.csv" \
  --init "$out/steps/step_000.csv" --steps-dir "$out/steps" --out "$out/eval"
for f in metrics.json metrics.csv errors.csv accuracy_vs_steps.png; do
  [ -s "$out/eval/$f" ] || fail "eval did not write $f"
done
python3 - "$out/eval/metrics.json" <<'PY' || fail "metrics.json content"
import json, sys
m = json.load(open(sys.argv[1]))
for part in (m["all"], m["initial"]["all"], m["objects"]["5"]):
    for key in ("n", "add_0.02d", "add_0.05d", "add_0.1d", "proj2d_2px", "proj2d_5px", "proj2d_10px",
                "rotation_error_deg", "translation_error_mm", "x_error_cm", "inplane_error_deg"):
        assert key in part, key
assert m["all"]["n"] == 6, m["all"]
# Eight greedy steps from the paper's noise: much closer than where they started.
assert m["all"]["rotation_error_deg"] < m["initial"]["all"]["rotation_error_deg"], m
assert m["all"]["translation_error_mm"] < 0.7 * m["initial"]["all"]["translation_error_mm"], m
assert [s["step"] for s in m["steps"]] == [0, 5, 8], m["steps"]
PY

run "$bin" viz --dataset "$lmo" --results "$out/results.csv" --init "$out/steps/step_000.csv" \
  --out "$out/viz" --frames 2
[ -s "$out/viz/contours_grid.png" ] || fail "viz did not write the grid"
[ "$(ls "$out/viz" | grep -c '^contour_.*png$')" = 2 ] || fail "viz: two contour pictures expected"
[ "$(ls "$out/viz" | grep -c '^mask_.*png$')" = 2 ] || fail "viz: two mask pictures expected"

# Results from elsewhere: LM-O's ground truth of objects 1 and 5 with every rotation entry
# jittered by up to 0.005 (R^T R off by up to about 0.014, as BOP's own ground truth), plus a
# second, lower-scored and 20 cm-off estimate of each instance. refine and eval accept it with
# one warning each; eval counts the higher score only, so every estimate is correct.
python3 - "$lmo/test/000002/scene_gt.json" "$out/loose.csv" <<'PY'
import json, random, sys
random.seed(5)
gt = json.load(open(sys.argv[1]))
with open(sys.argv[2], "w") as f:
    f.write("scene_id,im_id,obj_id,score,R,t,time\n")
    for im, annotations in gt.items():
        for a in annotations:
            if a["obj_id"] not in (1, 5):
                continue
            R = " ".join(f"{v + random.uniform(-0.005, 0.005):.6f}" for v in a["cam_R_m2c"])
            t = a["cam_t_m2c"]
            f.write(f"2,{im},{a['obj_id']},0.9,{R},{t[0]} {t[1]} {t[2]},-1\n")
            f.write(f"2,{im},{a['obj_id']},0.1,{R},{t[0] + 200} {t[1]} {t[2]},-1\n")
PY
run "$bin" eval --dataset "$lmo" --objects 1,5 --results "$out/loose.csv" --out "$out/loose_eval"
grep -q "replaced by its nearest rotation" "$out/log" || { cat "$out/log"; fail "eval: no warning of projected rotations"; }
grep -q "are not counted" "$out/log" || { cat "$out/log"; fail "eval: no warning of the estimates left out"; }
python3 - "$out/loose_eval/metrics.json" <<'PY' || fail "eval of ground truth with loose rotations"
import json, sys
m = json.load(open(sys.argv[1]))["all"]
assert m["add_0.1d"] == 100 and m["proj2d_2px"] == 100, m
PY
run "$bin" refine --dataset "$lmo" --objects 1 --init "$out/loose.csv" --max-poses 2 --steps 1 \
  --frame-width 96 --frame-height 72 --out "$out/loose_refined.csv"
grep -q "replaced by its nearest rotation" "$out/log" || { cat "$out/log"; fail "refine: no warning of projected rotations"; }

# Bad input: a NaN in the initial poses, an unknown object, missing mask files.
expect_error() {  # expect_error PATTERN COMMAND...
  local pattern=$1; shift
  if "$@" >"$out/log" 2>&1; then fail "should have failed: $*"; fi
  grep -q -- "$pattern" "$out/log" || { cat "$out/log"; fail "message should mention '$pattern'"; }
}
sed '2s/^\([^,]*,[^,]*,[^,]*,[^,]*,[^,]*,\)[^ ]*/\1nan/' "$out/results.csv" >"$out/nan.csv"
expect_error "nan.csv:2" "$bin" refine --dataset "$lmo" --init "$out/nan.csv" --out "$out/x.csv"
sed '2s/^\([^,]*,[^,]*,\)[^,]*/\177/' "$out/results.csv" >"$out/unknown.csv"
# A row of an object the dataset has no mesh for is skipped with a warning, as BOP's own files
# hold (LM-O's eggbox and hole puncher in this sample), not an error.
run "$bin" eval --dataset "$lmo" --results "$out/unknown.csv" --out "$out/e2"
grep -q "object 77 has no mesh in the dataset: its 1 rows are not scored" "$out/log" ||
  { cat "$out/log"; fail "eval should warn of the row of object 77"; }
expect_error "no mask_visib file" "$bin" refine --dataset "$lmo" --objects 1 --max-poses 1 \
  --target mask_visib --out "$out/x.csv"
expect_error "lmo/nope not found" "$bin" refine --dataset "$lmo" --split nope --out "$out/x.csv"

# The trained policies of assets/policies improve poses of frames they never trained on: the
# first 8 held-out instances of each, 10 steps, mean IoU up by a clear margin (measured over all
# held-out instances at 20 steps, seeds 1-3: ape_box 0.409 -> 0.801 on its contiguous held-out
# block, ape_mask 0.415 -> 0.902 and lmo_box 0.426 -> 0.781 on their hashed splits, lmo_visible
# 0.433 -> 0.628 on its block with the visible parts' boxes). They are shipped
# (assets/policies/README.md): a missing one fails.
for policy in ape_box ape_mask lmo_box lmo_visible; do
  [ -f "$policies/$policy.pt" ] || fail "$policies/$policy.pt not found (assets/policies/README.md trains it)"
  box=target; [[ $policy == lmo_visible ]] && box=visible
  run "$bin" refine --method policy --checkpoint "$policies/$policy.pt" --box $box \
    --heldout-of "$policies/$policy.pt" --dataset "$lmo" --max-poses 8 --steps 10 --seed 1 \
    --out "$out/$policy.csv" --summary "$out/$policy.json"
  python3 - "$out/$policy.json" <<'PY' || fail "policy $policy should raise the held-out IoU"
import json, sys
s = json.load(open(sys.argv[1]))["all"]
assert s["poses"] == 8 and s["iou"] > s["iou_initial"] + 0.1, s
PY
done
echo "refine, eval and viz: OK"
