#!/usr/bin/env bash
# Real use without ground truth (docs/refining_your_data.md): `posefree refine` on a copy of a
# dataset whose scene_gt.json and scene_gt_info.json were deleted, with the initial poses from a
# results file and the masks from files (the split's mask_visib/, or --masks DIR of per-instance
# PNGs under other names), gets the same poses as with the ground truth present; without it,
# what needs ground truth fails with a message saying what to give instead.
# Usage: test_cli_refine_without_gt.sh POSEFREE_BINARY TOY_MESH POLICY_DIR
set -euo pipefail
bin=$1
mesh=$2
policies=$3
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run, two_object_scenes

# Two instances per image (two objects of the same shape, so only position tells their masks
# apart), an occluder: six images.
two_object_scenes "$bin" "$mesh" 6 4 "$out/gt"
scene="$out/gt/train/000001"
opts=(--split train --frame-width 96 --frame-height 72)

# The initial poses: ground truth + the paper's noise, as a results file.
run "$bin" refine --dataset "$out/gt" "${opts[@]}" --steps 0 --seed 2 --out "$out/init.csv"
run "$bin" refine --dataset "$out/gt" "${opts[@]}" --steps 6 --init "$out/init.csv" --target mask_visib \
  --out "$out/with_gt.csv" --summary "$out/with_gt.json"

cp -r "$out/gt" "$out/nogt"
rm "$out/nogt/train/000001/scene_gt.json" "$out/nogt/train/000001/scene_gt_info.json"
run "$bin" refine --dataset "$out/nogt" "${opts[@]}" --steps 6 --init "$out/init.csv" \
  --out "$out/without_gt.csv" --summary "$out/without_gt.json"
grep -q "has no ground truth" "$out/log" || { cat "$out/log"; fail "refine should say there is no ground truth"; }

# A segmentation's masks: the same files, renamed (K reversed: nothing ties them to an instance).
mkdir -p "$out/masks/000001"
for f in "$scene"/mask_visib/*.png; do
  name=$(basename "$f" .png)
  k=${name#*_}
  cp "$f" "$out/masks/000001/${name%_*}_$(printf '%06d' $((7 - 10#$k))).png"
done
rm -r "$out/nogt/train/000001/mask_visib" "$out/nogt/train/000001/mask"
run "$bin" refine --dataset "$out/nogt" "${opts[@]}" --steps 6 --init "$out/init.csv" --masks "$out/masks" \
  --out "$out/own_masks.csv"

# The policy path too (ape_mask.pt refines object 1 whatever its mesh; here the toy figure's).
policy=(--method policy --checkpoint "$policies/ape_mask.pt" --objects 1)
run "$bin" refine --dataset "$out/gt" "${opts[@]}" "${policy[@]}" --steps 4 --init "$out/init.csv" \
  --masks "$out/masks" --out "$out/policy_with_gt.csv"
run "$bin" refine --dataset "$out/nogt" "${opts[@]}" "${policy[@]}" --steps 4 --init "$out/init.csv" \
  --masks "$out/masks" --out "$out/policy_without_gt.csv"

python3 - "$out" <<'PY' || fail "the poses without ground truth differ from the ones with it"
import csv, json, sys
out = sys.argv[1]
def poses(name):
    with open(f"{out}/{name}") as f:
        return sorted((r["scene_id"], r["im_id"], r["obj_id"], r["R"], r["t"], r["score"]) for r in csv.DictReader(f))
reference = poses("with_gt.csv")
assert len(reference) == 12, len(reference)
assert poses("without_gt.csv") == reference, "mask_visib files of the split"
assert poses("own_masks.csv") == reference, "--masks"
policy = poses("policy_with_gt.csv")
assert len(policy) == 6 and poses("policy_without_gt.csv") == policy, "policy"
with_gt, without = json.load(open(f"{out}/with_gt.json"))["all"], json.load(open(f"{out}/without_gt.json"))["all"]
assert with_gt["proj2d_5px"] is not None and without["proj2d_5px"] is None, (with_gt, without)
assert without["iou"] == with_gt["iou"] and without["iou"] > without["iou_initial"] + 0.05, without
PY

expect_error() {  # expect_error PATTERN COMMAND...
  local pattern=$1; shift
  if "$@" >"$out/log" 2>&1; then fail "should have failed: $*"; fi
  grep -q -- "$pattern" "$out/log" || { cat "$out/log"; fail "message should mention '$pattern'"; }
}
expect_error "give the initial poses with --init" "$bin" refine --dataset "$out/nogt" --split train --out "$out/x.csv"
expect_error "no ground truth to render" "$bin" refine --dataset "$out/nogt" --split train \
  --init "$out/init.csv" --target render --out "$out/x.csv"
expect_error "no mask file" "$bin" refine --dataset "$out/nogt" "${opts[@]}" --steps 6 --init "$out/init.csv" \
  --out "$out/x.csv"
# An instance hidden entirely (its mask empty) is named, with what to do.
cp -r "$out/gt" "$out/hidden"
python3 - "$out/hidden/train/000001/mask_visib/000002_000001.png" <<'PY'
import struct, sys, zlib
def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
w, h = 320, 240  # an 8-bit grey PNG, all 0
raw = b"".join(b"\0" + bytes(w) for _ in range(h))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
open(sys.argv[1], "wb").write(png + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
PY
expect_error "scene 1 image 2 object .*mask.* is empty" "$bin" refine --dataset "$out/hidden" "${opts[@]}" \
  --steps 2 --init "$out/init.csv" --target mask_visib --out "$out/x.csv"
expect_error "ground truth" "$bin" eval --dataset "$out/nogt" --split train --results "$out/init.csv" \
  --out "$out/e"
echo "refine without ground truth: OK"
