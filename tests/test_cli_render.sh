#!/usr/bin/env bash
# End to end: `posefree render` on the shipped toy figure and example poses writes the masks,
# depth maps, colour images and stats.json a user relies on, and bad input fails with a message
# that names the problem. Usage: test_cli_render.sh POSEFREE_BINARY ASSETS_DIR
set -euo pipefail
bin=$1
assets=$2
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run

"$bin" render --mesh "$assets/toy_figure.ply" --poses "$assets/example_poses.json" --out "$out/r" \
  --lod auto >"$out/log" 2>&1 || { cat "$out/log"; fail "render exited non-zero"; }
# POSEFREE_VALIDATION=1 (set by ctest) logs every validation-layer message: none may appear.
if grep -q "Vulkan validation" "$out/log"; then cat "$out/log"; fail "validation messages"; fi
for i in 000000 000007; do
  for kind in mask depth rgb; do
    [ -s "$out/r/${kind}_$i.png" ] || fail "missing ${kind}_$i.png"
  done
done
[ -s "$out/r/target_mask.png" ] || fail "missing target_mask.png"
python3 - "$out/r/stats.json" <<'PY' || fail "stats.json content"
import json, sys
stats = json.load(open(sys.argv[1]))
assert len(stats) == 8, len(stats)
for s in stats:
    assert set(s) >= {"area", "intersection", "union", "iou", "centroid", "bbox"}, s
    assert 0.0 <= s["iou"] <= 1.0 and s["intersection"] <= min(s["area"], s["union"])
# Hypothesis 0 is the target pose itself, rendered with the LOD: near-perfect overlap.
assert stats[0]["iou"] > 0.97, stats[0]
assert all(s["iou"] < stats[0]["iou"] for s in stats[1:]), [s["iou"] for s in stats]
x, y, w, h = stats[0]["bbox"]
cx, cy = stats[0]["centroid"]
assert x <= cx <= x + w and y <= cy <= y + h
PY

# Every mesh format loads through the executable itself, with its own link order (a library
# exporting another build of tinygltf once shadowed the real one here while the unit tests,
# linked differently, passed): the seed meshes of the fuzz harnesses, a 10 mm tetrahedron, in view.
corpus=$(dirname "$0")/fuzz/corpus
for mesh in fuzz_mesh_ply/ascii.ply fuzz_mesh_ply/binary_colour_quad.ply fuzz_mesh_obj/plain.obj \
            fuzz_mesh_stl/binary.stl fuzz_mesh_gltf/tetra.gltf fuzz_mesh_glb/tetra.glb; do
  "$bin" render --mesh "$corpus/$mesh" --poses "$corpus/fuzz_poses_json/with_target.json" \
    --out "$out/formats" >"$out/log" 2>&1 || { cat "$out/log"; fail "render of $mesh exited non-zero"; }
  python3 - "$out/formats/stats.json" "$mesh" <<'PY' || fail "render of $mesh: nothing drawn"
import json, sys
stats = json.load(open(sys.argv[1]))
assert len(stats) == 2 and stats[0]["area"] > 0, (sys.argv[2], stats)
PY
done

# The same scores against the target given as a mask file (the target_mask.png just written).
python3 - "$assets/example_poses.json" "$out/no_target.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
del doc["target"]
json.dump(doc, open(sys.argv[2], "w"))
PY
"$bin" render --mesh "$assets/toy_figure.ply" --poses "$out/no_target.json" --out "$out/m" \
  --lod auto --target-mask "$out/r/target_mask.png" >"$out/log2" 2>&1 || { cat "$out/log2"; fail "render with --target-mask"; }
cmp -s "$out/r/stats.json" "$out/m/stats.json" || fail "stats against the mask file differ from stats against the pose"

# The benchmark writes only into its --out folder (nothing into the current one), and prints its
# table on stdout while its log goes to stderr.
mkdir "$out/cwd"
(cd "$out/cwd" && "$bin" bench render --mesh "$assets/toy_figure.ply" --res 64 --batch 4 --backends cpu \
   --lod none --min-time 0.01 --cpu-batch 4 --out "$out/bench" >"$out/bench.stdout" 2>"$out/bench.stderr") ||
  { cat "$out/bench.stderr"; fail "bench render"; }
[ -z "$(ls -A "$out/cwd")" ] || fail "bench render wrote into the current folder: $(ls -A "$out/cwd")"
[ -s "$out/bench/bench_render.json" ] && [ -s "$out/bench/bench_render_64px.png" ] || fail "bench render --out files"
grep -q "hypotheses/s" "$out/bench.stdout" || { cat "$out/bench.stdout"; fail "bench render table on stdout"; }
# Every row has its rate and the CPU time per hypothesis that went into it (all threads).
python3 - "$out/bench/bench_render.json" <<'PY' || fail "bench render rows: rate and CPU time"
import json, sys
rows = json.load(open(sys.argv[1]))["rows"]
assert rows and all(r["hypotheses_per_s"] > 0 and r["cpu_us_per_hypothesis"] > 0 for r in rows), rows
PY
grep -q "results: " "$out/bench.stderr" || fail "bench render log on stderr"
! grep -q "results: " "$out/bench.stdout" || fail "log lines on stdout"

# bench env at the state size asked for (--state; its own synthetic dataset of the shipped mesh):
# the JSON names that size, and every row has a rate.
"$bin" bench env --envs 4 --steps 2 --state 32 24 --out "$out/bench_env" >"$out/bench_env.stdout" \
  2>"$out/bench_env.stderr" || { cat "$out/bench_env.stderr"; fail "bench env"; }
python3 - "$out/bench_env/bench_env.json" <<'PY' || fail "bench env: state size and rows"
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc["state"] == [32, 24], doc["state"]
assert doc["rows"] and all(r["env_steps_per_s"] > 0 for r in doc["rows"]), doc["rows"]
PY

# bench env with two objects (the toy figure under two ids): a mixed row, each object alone, and
# the mixed row against the same episode steps at the one-object rates (their harmonic mean
# weighted by the mixed row's episode steps per object).
"$bin" synth --mesh "$assets/toy_figure.ply" --obj-id 1 --mesh "$assets/toy_figure.ply" --obj-id 2 \
  --images 8 --width 160 --height 120 --out "$out/two_objects" >"$out/synth.log" 2>&1 ||
  { cat "$out/synth.log"; fail "synth of two objects"; }
"$bin" bench env --dataset "$out/two_objects" --split train --objects 1 2 --envs 4 --steps 2 \
  --state 32 24 --out "$out/bench_env_mixed" >"$out/bench_env_mixed.stdout" 2>"$out/bench_env_mixed.stderr" ||
  { cat "$out/bench_env_mixed.stderr"; fail "bench env --objects 1 2"; }
grep -q "Mixed batches vs the same episode steps" "$out/bench_env_mixed.stdout" || fail "bench env: no mixed summary"
python3 - "$out/bench_env_mixed/bench_env.json" <<'PY' || fail "bench env: mixed rows and summary"
import json, sys
doc = json.load(open(sys.argv[1]))
rows = {tuple(r["objects"]): r for r in doc["rows"]}
assert set(rows) == {(1, 2), (1,), (2,)}, list(rows)
mixed = rows[(1, 2)]
assert sum(mixed["episode_steps"].values()) == 4 * 2, mixed["episode_steps"]
seconds = sum(n / rows[(int(k),)]["env_steps_per_s"] for k, n in mixed["episode_steps"].items())
[s] = doc["mixed_vs_one_object"]
assert abs(s["one_object_env_steps_per_s"] - 8 / seconds) < 1e-6 * s["one_object_env_steps_per_s"], s
assert abs(s["ratio"] - mixed["env_steps_per_s"] / s["one_object_env_steps_per_s"]) < 1e-9, s
PY

# Bad input: each must fail with the documented exit status (1 runtime, 2 usage) and a message on
# stderr naming the problem.
expect_error() {  # expect_error STATUS "pattern" args...
  local status=$1 pattern=$2 rc=0; shift 2
  "$bin" "$@" >"$out/stdout" 2>"$out/err" || rc=$?
  [ "$rc" = "$status" ] || { cat "$out/err"; fail "exit status $rc, expected $status: $*"; }
  grep -q -- "$pattern" "$out/err" || { cat "$out/err"; fail "message lacks '$pattern'"; }
}
python3 - "$assets/example_poses.json" "$out/bad_rotation.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
doc["hypotheses"][3]["cam_R_m2c"] = [1, 0, 0, 0, 1, 0, 0, 0, 2]
json.dump(doc, open(sys.argv[2], "w"))
PY
echo '{"cam_K": [1, 0, 0], "width": 64, "height": 64, "hypotheses": []}' >"$out/bad_k.json"
echo 'solid nothing' >"$out/broken.stl"
python3 - "$out/no_target.json" "$out/small.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
doc["width"] = doc["height"] = 64
json.dump(doc, open(sys.argv[2], "w"))
PY
expect_error 1 "hypotheses\[3\].cam_R_m2c is not a rotation" render --mesh "$assets/toy_figure.ply" \
  --poses "$out/bad_rotation.json" --out "$out/x"
expect_error 1 "cam_K must be an array of 9 numbers" render --mesh "$assets/toy_figure.ply" \
  --poses "$out/bad_k.json" --out "$out/x"
expect_error 1 "broken.stl" render --mesh "$out/broken.stl" --poses "$assets/example_poses.json" \
  --out "$out/x"
expect_error 2 "does not exist" render --mesh "$out/missing.ply" --poses "$assets/example_poses.json" \
  --out "$out/x"
expect_error 1 "not none, auto or a positive triangle count" render --mesh "$assets/toy_figure.ply" \
  --poses "$assets/example_poses.json" --out "$out/x" --lod many
expect_error 1 "is 640x480 but the poses file renders 64x64" render --mesh "$assets/toy_figure.ply" \
  --poses "$out/small.json" --out "$out/x" --target-mask "$out/r/target_mask.png"
expect_error 2 "state" bench env --state 64 --out "$out/x"
expect_error 2 "no-such-option" render --mesh "$assets/toy_figure.ply" --poses "$assets/example_poses.json" \
  --out "$out/x" --no-such-option
echo "test_cli_render: all checks passed"
