#!/usr/bin/env bash
# End to end: `posefree refine --nproc 2`, and two ranks started as torchrun starts them (RANK,
# WORLD_SIZE, MASTER_PORT), refine a synthetic dataset's images split between them into one
# results file with the poses of the one-rank run, to the digit, per step and in the summary as
# well; --nproc inside a launched rank is refused. No LM-O needed.
# Usage: test_cli_refine_ranks.sh POSEFREE_BINARY MESH
set -euo pipefail
bin=$1 mesh=$2
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run
two_object_scenes "$bin" "$mesh" 10 5 "$out/data"
refine=(refine --dataset "$out/data" --split train --init noise --seed 3 --steps 4 --batch-images 3)
poses() { cut -d, -f1-6 "$1"; }  # without the time column: each run's own

run "$bin" "${refine[@]}" --out "$out/one.csv" --trajectory-dir "$out/one_steps" --summary "$out/one.json"
run "$bin" "${refine[@]}" --nproc 2 --out "$out/two.csv" --trajectory-dir "$out/two_steps" --summary "$out/two.json"
grep -q "starting 2 ranks" "$out/log" || { cat "$out/log"; fail "the launch should be reported"; }
grep -q "of rank 0 of 2" "$out/log" || { cat "$out/log"; fail "rank 0's progress should say so"; }
[ "$(wc -l <"$out/one.csv")" = 21 ] || fail "the one-rank run should write 20 estimates"
cmp -s <(poses "$out/one.csv") <(poses "$out/two.csv") || fail "--nproc 2 gave other poses than one rank"
for step in 000 002 004; do
  cmp -s <(poses "$out/one_steps/step_$step.csv") <(poses "$out/two_steps/step_$step.csv") ||
    fail "--nproc 2 gave other poses at step $step"
done
python3 - "$out/one.json" "$out/two.json" <<'PY' || fail "the summaries' poses differ"
import json, sys
one, two = (json.load(open(p))["poses"] for p in sys.argv[1:])
assert one == two, (one[:2], two[:2])
PY
[ ! -e "$out/two.csv.parts" ] || fail "the parts folder should be removed once the results are written"

# torchrun's way: each rank a process of its own, meeting at MASTER_PORT.
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
pids=()
for rank in 0 1; do
  RANK=$rank WORLD_SIZE=2 MASTER_PORT=$port "$bin" "${refine[@]}" --out "$out/torchrun.csv" >"$out/rank$rank.log" 2>&1 &
  pids+=($!)
done
for rank in 0 1; do
  wait "${pids[$rank]}" || { cat "$out/rank$rank.log"; fail "rank $rank failed"; }
done
cmp -s <(poses "$out/one.csv") <(poses "$out/torchrun.csv") || fail "two launched ranks gave other poses"
if RANK=0 WORLD_SIZE=2 "$bin" "${refine[@]}" --nproc 2 --out "$out/x.csv" >"$out/log" 2>&1; then
  fail "--nproc inside a launched rank should be refused"
fi
grep -q "drop --nproc under torchrun" "$out/log" || { cat "$out/log"; fail "the refusal should say what to do"; }
echo "refine over ranks: the one-rank results, split and rejoined"
