#!/usr/bin/env bash
# `posefree refine --detections`: a pose estimator's results (--init) refined against a
# segmentation's detections (BOP/COCO JSON, masks as COCO RLE in either form) on data whose
# ground truth is not read. Every row of --init comes out, in file order, with its scene, image,
# object and score; a missed detection, an object without a mesh and an estimate without a
# detection of its class keep their pose; a refined pose is returned only when it beats its start
# by --accept-margin, whether the search or a policy refined it; the same poses come out with the
# ground truth deleted; eval scores the output; malformed detections and a missing --init fail
# with messages that say where and what.
# Usage: test_cli_refine_detections.sh POSEFREE_BINARY TOY_MESH
set -euo pipefail
bin=$1
mesh=$2
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run, two_object_scenes

# Two instances per image (objects 1 and 2, the same shape), an occluder: six images.
two_object_scenes "$bin" "$mesh" 6 4 "$out/gt"
opts=(--split train --frame-width 96 --frame-height 72)
margin=$("$bin" refine --help | grep -o -- '--accept-margin FLOAT[^=]*=[0-9.]*' | sed 's/.*=//')
[[ -n "$margin" ]] || fail "no default of --accept-margin in refine --help"

# The initial poses: ground truth + the paper's noise, as a results file; then a missed detection
# (identity R, t = 0; a high score, so that eval counts it for its instance) and an estimate of an
# object without a mesh (7).
run "$bin" refine --dataset "$out/gt" "${opts[@]}" --steps 0 --seed 2 --out "$out/init.csv"
python3 - "$out/init.csv" <<'PY'
import csv, sys
path = sys.argv[1]
rows = list(csv.DictReader(open(path)))
assert len(rows) == 12 and rows[0]["im_id"] == "0", rows
other = rows[4]  # a real pose, for the object without a mesh
with open(path, "a") as f:
    f.write(f"1,0,1,0.9,1 0 0 0 1 0 0 0 1,0 0 0,{rows[0]['time']}\n")
    f.write(f"1,{other['im_id']},7,0.8,{other['R']},{other['t']},{other['time']}\n")
PY

# The detections, from the masks that synth wrote (BOP layout: IMAGE_K.png, K the instance's
# index in scene_gt.json), in pure Python: an 8-bit grey PNG reader and pycocotools' RLE.
python3 - "$out" <<'PY'
import json, struct, sys, zlib
out = sys.argv[1]
scene = f"{out}/gt/train/000001"
W, H = 320, 240

def read_png(path):  # 8-bit greyscale, non-interlaced; filter types 0-4
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    p, idat, hdr = 8, b"", None
    while p < len(data):
        n, kind = struct.unpack(">I4s", data[p:p + 8])
        body = data[p + 8:p + 8 + n]
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        p += 12 + n
    w, h, depth, colour, _, _, interlace = hdr
    assert depth == 8 and colour == 0 and interlace == 0, (path, hdr)
    raw = zlib.decompress(idat)
    assert len(raw) == h * (w + 1), (path, len(raw))
    rows, prev = [], bytearray(w)
    for y in range(h):
        f, line = raw[y * (w + 1)], bytearray(raw[y * (w + 1) + 1:(y + 1) * (w + 1)])
        for x in range(w):
            a = line[x - 1] if x else 0
            b, c = prev[x], prev[x - 1] if x else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
            else: assert f == 0, (path, y, f)
        rows.append(line)
        prev = line
    return w, h, rows

def encode(rows, w, h):  # COCO RLE counts: column-major runs, a 0-run first
    counts, value, run = [], 0, 0
    for x in range(w):
        for y in range(h):
            v = 1 if rows[y][x] else 0
            if v != value:
                counts.append(run)
                run, value = 0, v
            run += 1
    counts.append(run)
    return counts

def to_string(counts):  # pycocotools' rleToString
    s = ""
    for i, c in enumerate(counts):
        x = c - counts[i - 2] if i > 2 else c
        more = True
        while more:
            ch = x & 0x1F
            x >>= 5
            more = x != -1 if ch & 0x10 else x != 0
            if more: ch |= 0x20
            s += chr(48 + ch)
    return s

def from_string(s):  # rleFrString, to check to_string
    counts, p = [], 0
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            c = ord(s[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p, k = p + 1, k + 1
            if not more and c & 0x10: x |= -1 << (5 * k)
        if len(counts) > 2: x += counts[-2]
        counts.append(x)
    return counts

def decode(counts, w, h):
    flat, v = [], 0
    for c in counts:
        flat += [v] * c
        v ^= 1
    assert len(flat) == w * h
    return [[flat[x * h + y] for x in range(w)] for y in range(h)]

# The helpers against the example of envs/coco_rle.h and each other.
assert encode([[0, 1], [1, 0], [1, 0]], 2, 3) == [1, 3, 2]
for counts in ([1, 3, 2], [0, 5, 70000, 3, 2, 76719], [76800], [100, 1, 0, 76699]):
    assert from_string(to_string(counts)) == counts, counts

def box_of(rows):
    ys = [y for y, r in enumerate(rows) if any(r)]
    xs = [x for x in range(W) if any(r[x] for r in rows)]
    return [min(xs), min(ys), max(xs) + 1 - min(xs), max(ys) + 1 - min(ys)] if xs else None

gt = json.load(open(f"{scene}/scene_gt.json"))
dets, plan = [], {}
for im in sorted(gt, key=int):
    for k, inst in enumerate(gt[im]):
        w, h, rows = read_png(f"{scene}/mask_visib/{int(im):06d}_{k:06d}.png")
        assert (w, h) == (W, H)
        counts = encode(rows, w, h)
        assert decode(counts, w, h) == [[1 if v else 0 for v in r] for r in rows]
        box = box_of(rows)
        key = (int(im), inst["obj_id"])
        if box is None:  # hidden entirely: a detector sees nothing
            plan[key] = "hidden"
            continue
        if key == (3, 1):  # no detection, but for a low-score one (below)
            plan[key] = "none"
            low = {"scene_id": 1, "image_id": 3, "category_id": 1, "score": 0.1, "bbox": box,
                   "segmentation": {"size": [h, w], "counts": counts}}
            continue
        d = {"scene_id": 1, "image_id": int(im), "category_id": inst["obj_id"], "score": 0.9 - 0.05 * k,
             "bbox": [box[0] - 0.4, box[1] + 0.3, box[2] + 0.2, box[3]], "time": 0.05}
        if key == (2, 2):  # box only: the mask dropped
            plan[key] = "box"
        elif int(im) in (1, 3) or key == (5, 2):  # uncompressed counts
            d["segmentation"] = {"size": [h, w], "counts": counts}
            plan[key] = "list"
        else:
            d["segmentation"] = {"size": [h, w], "counts": to_string(counts)}
            plan[key] = "string"
        dets.append(d)

def rect(x0, y0, x1, y1):
    return [[255 if x0 <= x < x1 and y0 <= y < y1 else 0 for x in range(W)] for y in range(H)]

# A false positive of a class that is no object of the dataset (it may hide the others).
fp = rect(0, 0, 40, 30)
dets.insert(1, {"scene_id": 1, "image_id": 4, "category_id": 99, "score": 0.99, "bbox": [0, 0, 40, 30],
                "segmentation": {"size": [H, W], "counts": to_string(encode(fp, W, H))}})
json.dump(dets, open(f"{out}/dets_no_low.json", "w"))
# The low-score detection of object 1 in image 3, its true mask, whose object 1 has no detection
# otherwise: ignored both as a target and as a region that may hide (the poses must be the same
# without it).
json.dump(dets[:3] + [low] + dets[3:], open(f"{out}/dets.json", "w"))
json.dump({f"{i},{o}": v for (i, o), v in plan.items()}, open(f"{out}/plan.json", "w"))
assert list(plan.values()).count("string") >= 4 and "list" in plan.values(), plan
PY

refine=(refine "${opts[@]}" --init "$out/init.csv" --steps 12)
run "$bin" "${refine[@]}" --dataset "$out/gt" --detections "$out/dets.json" --out "$out/refined.csv" \
  --summary "$out/summary.json"
# The never-worse rule where it bites: a margin between the gains of the search (the same search).
margin2=$(python3 -c 'import json, sys
gains = sorted(p["score"] - p["score_initial"] for p in json.load(open(sys.argv[1]))["poses"])
print((gains[len(gains) // 2 - 1] + gains[len(gains) // 2]) / 2)' "$out/summary.json")
run "$bin" "${refine[@]}" --dataset "$out/gt" --detections "$out/dets.json" --accept-margin "$margin2" \
  --out "$out/margin2.csv" --summary "$out/margin2.json"
run "$bin" "${refine[@]}" --dataset "$out/gt" --detections "$out/dets_no_low.json" --out "$out/no_low.csv"
# ... which would matter if it were not ignored (so that the comparison can fail).
run "$bin" "${refine[@]}" --dataset "$out/gt" --detections "$out/dets.json" --min-score 0.05 \
  --occluder-min-score 0.05 --out "$out/with_low.csv"
# A policy against the detections: its poses are judged by the same rule and the same score.
run "$bin" "${refine[@]}" --dataset "$out/gt" --detections "$out/dets.json" --method policy --checkpoint ape_box \
  --out "$out/policy.csv" --summary "$out/policy.json"
# The same with no ground truth, nor mask files, in the dataset.
cp -r "$out/gt" "$out/nogt"
rm -r "$out"/nogt/train/000001/{scene_gt.json,scene_gt_info.json,mask,mask_visib}
run "$bin" "${refine[@]}" --dataset "$out/nogt" --detections "$out/dets.json" --out "$out/nogt.csv"

# eval scores the output against the ground truth, the missed row and the mesh-less one included.
run "$bin" eval --dataset "$out/gt" --split train --results "$out/refined.csv" --init "$out/init.csv" \
  --vsd off --out "$out/eval"
grep -q "object 7 has no mesh" "$out/log" || { cat "$out/log"; fail "eval should warn of object 7's rows"; }

python3 - "$out" "$margin" "$margin2" <<'PY' || fail "refine --detections"
import csv, json, sys
out, margin, margin2 = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
read = lambda name: list(csv.DictReader(open(f"{out}/{name}")))
init, refined = read("init.csv"), read("refined.csv")
plan = {tuple(map(int, k.split(","))): v for k, v in json.load(open(f"{out}/plan.json")).items()}
ids = lambda r: (r["scene_id"], r["im_id"], r["obj_id"], r["score"])
pose = lambda r: (r["R"], r["t"])

# 1. Every row of --init, in order, its ids and score as they were; the rows that cannot be
# refined keep their pose, byte for byte.
assert len(init) == 14 and [ids(r) for r in refined] == [ids(r) for r in init], "rows or their order changed"
missed, meshless = 12, 13
assert pose(refined[missed]) == pose(init[missed]) == ("1 0 0 0 1 0 0 0 1", "0 0 0"), refined[missed]
assert pose(refined[meshless]) == pose(init[meshless]), "object 7 (no mesh) was changed"
none = [k for k, r in enumerate(init) if plan.get((int(r["im_id"]), int(r["obj_id"]))) in ("none", "hidden", "box")]
assert none and all(pose(refined[k]) == pose(init[k]) for k in none), "an estimate without a detection's mask was changed"

# 3. The never-worse rule, per pose of the summary (row: the 1-based line of --init, its header
# line 1); score and score_initial are the search's, before the rule.
def check_rule(summary, results, margin):
    poses = json.load(open(f"{out}/{summary}"))["poses"]
    matched = [k for k, r in enumerate(init[:12]) if plan[(int(r["im_id"]), int(r["obj_id"]))] in ("string", "list")]
    assert sorted(p["row"] - 2 for p in poses) == matched, ([p["row"] for p in poses], matched)
    output = read(results)
    assert [ids(r) for r in output] == [ids(r) for r in init], results
    for p in poses:
        r, o = init[p["row"] - 2], output[p["row"] - 2]
        assert (p["scene_id"], p["im_id"], p["obj_id"]) == (int(r["scene_id"]), int(r["im_id"]), int(r["obj_id"])), p
        assert p["returned"] in ("refined", "start"), p
        assert (p["returned"] == "refined") == (p["score"] >= p["score_initial"] + margin), ("the rule", margin, p)
        if p["returned"] == "refined":
            assert p["steps"] > 0 and pose(o) != pose(r), ("returned refined, written as it was", p)
        else:
            assert pose(o) == pose(r), ("returned its start, written changed", p)
    return poses, output
poses, _ = check_rule("summary.json", "refined.csv", margin)
n_refined = sum(p["returned"] == "refined" for p in poses)
before = sum(p["score_initial"] for p in poses) / len(poses)
after = sum(p["score"] if p["returned"] == "refined" else p["score_initial"] for p in poses) / len(poses)
print(f"{n_refined} of {len(poses)} matched estimates refined; mean score {before:.3f} -> {after:.3f}")
assert 2 * n_refined >= len(poses) and after > before + margin, "the refiner did not work"
unchanged = [k for k in range(len(init)) if pose(refined[k]) == pose(init[k])]
assert len(unchanged) == 2 + len(none) + len(poses) - n_refined, unchanged
# With the higher margin, the same search: some starts kept, the others' poses as before.
poses2, output2 = check_rule("margin2.json", "margin2.csv", margin2)
strip = lambda p: {k: v for k, v in p.items() if k != "returned"}
assert [strip(p) for p in poses2] == [strip(p) for p in poses], "another search with another margin"
kept = [p for p in poses2 if p["returned"] == "start"]
assert 0 < len(kept) < len(poses2), (margin2, poses2)
for p in poses2:
    if p["returned"] == "refined":
        assert pose(output2[p["row"] - 2]) == pose(refined[p["row"] - 2]), p

# The policy's poses: the same rule, its starts scored exactly as the search's starts were.
poses_policy, output_policy = check_rule("policy.json", "policy.csv", margin)
start_scores = lambda ps: sorted((p["row"], p["score_initial"], p["iou_initial"]) for p in ps)
assert start_scores(poses_policy) == start_scores(poses), "the policy's starts judged otherwise"
assert any(p["score"] != p["score_initial"] for p in poses_policy), "the policy's poses were not scored"

# The time: the estimator's plus the refinement's, one per image (BOP's time is the image's).
delta = {}
for o, i in zip(refined, init):
    delta.setdefault(i["im_id"], set()).add(round(float(o["time"]) - float(i["time"]), 9))
assert all(len(d) == 1 and min(d) >= 0 for d in delta.values()), delta
assert all(min(delta[str(p["im_id"])]) > 0 for p in poses), ("an image refined without time", delta)

# 2. No ground truth read: the same poses without it. The low-score detection changes nothing
# (and would, admitted).
for name in ("nogt.csv", "no_low.csv"):
    assert [ids(r) + pose(r) for r in read(name)] == [ids(r) + pose(r) for r in refined], name
assert [pose(r) for r in read("with_low.csv")] != [pose(r) for r in refined], "the low-score detection matters not"

# 4. eval scored every instance, for the output and for the initial poses, and the output better
# in the image.
metrics = json.load(open(f"{out}/eval/metrics.json"))
text = json.dumps(metrics)
assert "NaN" not in text and "Infinity" not in text, "eval wrote a non-number"
assert metrics["all"]["n"] == metrics["initial"]["all"]["n"] == 12, metrics
assert metrics["all"]["proj2d_5px"] > metrics["initial"]["all"]["proj2d_5px"] + 25, metrics
PY

# 5. Errors.
expect_error() {  # expect_error PATTERN COMMAND...
  local pattern=$1; shift
  if "$@" >"$out/log" 2>&1; then fail "should have failed: $*"; fi
  grep -q -- "$pattern" "$out/log" || { cat "$out/log"; fail "message should mention '$pattern'"; }
}
echo '{"a": 1}' >"$out/object.json"
expect_error "$out/object.json: expected a JSON list" "$bin" "${refine[@]}" --dataset "$out/gt" \
  --detections "$out/object.json" --out "$out/x.csv"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
dets = json.load(open(f"{out}/dets.json"))
dets[2]["segmentation"] = {"size": [240, 320], "counts": [0, 240 * 320 - 1]}  # one pixel short
json.dump(dets, open(f"{out}/short.json", "w"))
dets = json.load(open(f"{out}/dets.json"))
dets[0]["segmentation"] = {"size": [120, 160], "counts": [0, 120 * 160]}  # not its image's size
json.dump(dets, open(f"{out}/size.json", "w"))
PY
expect_error "$out/short.json: detection 2: .*add up to 76799" "$bin" "${refine[@]}" --dataset "$out/gt" \
  --detections "$out/short.json" --out "$out/x.csv"
expect_error "size.json: detection 0: its segmentation is 160x120" "$bin" "${refine[@]}" --dataset "$out/gt" \
  --detections "$out/size.json" --out "$out/x.csv"
expect_error "--init FILE.csv" "$bin" refine "${opts[@]}" --dataset "$out/gt" --detections "$out/dets.json" \
  --out "$out/x.csv"
[[ ! -e "$out/x.csv" ]] || fail "a failed run wrote its output"
echo "refine --detections: OK"
