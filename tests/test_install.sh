#!/usr/bin/env bash
# posefree installed as a user installs it, and used from another folder:
# - cmake --install BUILD --prefix P: P/bin/posefree runs the README's quick start in small and
#   finds its shipped assets by name (the toy figure as synth's default mesh, `train --config
#   tiny_train`, `--checkpoint ape_box`), and an unknown name's error lists the shipped ones;
# - the Python module under P/lib/python3.X/dist-packages imports and scores a pose;
# - examples/score_poses, a C++ program, configures with find_package(posefree), builds against
#   the installed libraries and headers, and its scores pass its own checks;
# - the Debian package that CPack makes holds the same, and its unpacked executable runs a shipped
#   policy by name.
#   test_install.sh BUILD_DIR SOURCE_DIR PYTHON_MODULE_BUILT(0|1)
set -euo pipefail
unset POSEFREE_ASSETS  # the installed executable must find its own
source "$(dirname "$0")/cli_lib.sh"
build=$(realpath "$1") source=$(realpath "$2") python_module=$3
prefix=$out/prefix
run cmake --install "$build" --prefix "$prefix"
cd "$out"  # nowhere near the source or build tree

# use BINARY DIR: the README's quick start (tools/demo.sh's steps: synthetic data, training,
# refinement by the policy and by the search, evaluation, contours) in small, in DIR, with the
# assets installed beside BINARY (../share/posefree) found by name, not the source tree's.
use() {
  local bin=$1 where=$2 assets
  assets=$(dirname "$(dirname "$1")")/share/posefree
  rm -rf "$where" && mkdir -p "$where" && cd "$where"
  run "$bin" synth --out data --images 6 --seed 4  # the toy figure, the default mesh
  run "$bin" train --config tiny_train --dataset data --iterations 1 --out run
  [[ -s run/policy.pt ]] || fail "train --config tiny_train wrote no policy"
  run "$bin" refine --method policy --checkpoint run/policy.pt --heldout-of run/checkpoint.pt --dataset data \
    --init noise --seed 7 --steps 3 --out policy.csv --trajectory-dir steps_policy
  run "$bin" refine --heldout-of run/checkpoint.pt --dataset data --init noise --seed 7 --steps 3 --out search.csv \
    --trajectory-dir steps_search
  run "$bin" eval --dataset data --split train --results search.csv --init steps_search/step_000.csv --out eval
  [[ -s eval/metrics.json ]] || fail "eval wrote no metrics"
  run "$bin" viz --dataset data --split train --results search.csv --init steps_search/step_000.csv --out viz --frames 2
  [[ -s viz/contours_grid.png ]] || fail "viz drew no contours"
  run "$bin" refine --dataset data --split train --method policy --checkpoint ape_box --init noise --steps 2 \
    --out shipped.csv
  [[ $(wc -l <shipped.csv) == 7 ]] || fail "refine with --checkpoint ape_box wrote $(wc -l <shipped.csv) lines"
  if "$bin" refine --dataset data --split train --method policy --checkpoint no_such_policy --out x.csv 2>err; then
    fail "an unknown policy name was accepted"
  fi
  grep -q "(ape_box, ape_mask, lmo_box, lmo_visible; in $assets)" err ||
    { cat err; fail "the error does not list the policies shipped in $assets"; }
  cd "$out"
}
use "$prefix/bin/posefree" "$out/use_installed"
[[ -s $prefix/share/posefree/policies/lmo_box.pt ]] || fail "no lmo_box.pt under share/posefree/policies"

if [[ $python_module == 1 ]]; then
  site=$prefix/lib/$(/usr/bin/python3 -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')/dist-packages
  PYTHONPATH=$site run /usr/bin/python3 - "$prefix" <<'PY'
import json, sys
import numpy as np
import posefree
prefix = sys.argv[1]
assert posefree.__file__.startswith(prefix), posefree.__file__
doc = json.load(open(f"{prefix}/share/posefree/example_poses.json"))
K = np.array(doc["cam_K"], dtype=np.float64).reshape(3, 3)
R = np.array(doc["target"]["cam_R_m2c"], dtype=np.float64).reshape(3, 3)
t = np.array(doc["target"]["cam_t_m2c"], dtype=np.float64)
r = posefree.Renderer(f"{prefix}/share/posefree/toy_figure.ply", doc["width"], doc["height"])
iou = float(r.score(R[None], t[None], K, (R, t))[0]["iou"])
assert iou > 0.999, iou
PY
else
  echo "the Python module was not built (python3-dev, pybind11-dev): its installed copy is not checked"
fi

run cmake -S "$source/examples/score_poses" -B "$out/score_poses" -DCMAKE_PREFIX_PATH="$prefix"
run cmake --build "$out/score_poses"
run "$out/score_poses/score_poses"
grep -q "toy_figure" "$out/log" || fail "score_poses did not score the installed toy figure"

run cpack --config "$build/CPackConfig.cmake" -B "$out/package"
deb=$(ls "$out"/package/posefree_*.deb)
run dpkg-deb -x "$deb" "$out/root"
for f in usr/bin/posefree usr/share/posefree/policies/lmo_box.pt usr/lib/cmake/posefree/posefreeConfig.cmake \
         usr/include/posefree/engine/pose_renderer.h; do
  [[ -e $out/root/$f ]] || fail "the package has no $f"
done
dpkg-deb -f "$deb" Depends | grep -q libvulkan1 || fail "the package does not depend on the Vulkan loader"
use "$out/root/usr/bin/posefree" "$out/use_package"
echo "installed, used from $out, built against, packaged: all as expected"
