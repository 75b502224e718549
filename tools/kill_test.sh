#!/usr/bin/env bash
# Crash safety of training: kills small `posefree train` runs with SIGKILL (no chance to clean
# up) at random moments and, in every other trial, the moment a checkpoint write has begun (its
# .tmp file exists), then resumes each with --resume until it finishes. Every trial must end
# with the full iteration count, one metrics.jsonl line per iteration, and a checkpoint that
# `posefree refine` loads.
# Usage: tools/kill_test.sh [TRIALS] [POSEFREE_BINARY]   (default 20 trials, build/tools/posefree)
set -euo pipefail
trials=${1:-20}
bin=${2:-build/tools/posefree}
[ -x "$bin" ] || { echo "kill_test: no posefree binary at $bin (run tools/build.sh)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "kill_test: FAIL: $*" >&2; exit 1; }
iterations=6

"$bin" synth --out "$work/data" --images 16 --width 320 --height 240 --seed 2 >"$work/synth.log" 2>&1 ||
  { cat "$work/synth.log"; fail "synth"; }
tiny="$(dirname "$0")/../assets/tiny_train.toml"  # a checkpoint every iteration
# An array, not a shell function: a function run with & is a subshell, and kill -9 of the
# subshell's PID would leave the posefree process it started running beside the resume.
train=("$bin" train --config "$tiny" --dataset "$work/data" --iterations "$iterations")

# How long an uninterrupted run takes: the random kills fall within it.
start=$(date +%s.%N)
"${train[@]}" --out "$work/reference" >"$work/reference.log" 2>&1 || { cat "$work/reference.log"; fail "reference run"; }
duration=$(python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$(date +%s.%N)")
echo "kill_test: an uninterrupted run takes ${duration%.*} s; $trials trials"

for trial in $(seq 1 "$trials"); do
  run="$work/run_$trial"
  mkdir -p "$run"
  "${train[@]}" --out "$run" >"$run/first.log" 2>&1 &
  pid=$!
  if (( trial % 2 )); then
    how="at a random moment"
    sleep "$(python3 -c "import random, sys; print(random.uniform(0.3, float(sys.argv[1])))" "$duration")"
  else
    how="during a checkpoint write"
    deadline=$((SECONDS + 120))
    until [ -e "$run/checkpoint.pt.tmp" ]; do
      kill -0 "$pid" 2>/dev/null || { how="after it finished (no write seen)"; break; }
      (( SECONDS < deadline )) || fail "trial $trial: no checkpoint write seen in 120 s"
    done
  fi
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  kill -0 "$pid" 2>/dev/null && fail "trial $trial: the killed run $pid is still running"
  resumes=0
  until "${train[@]}" --out "$run" --resume >"$run/resume.log" 2>&1; do
    resumes=$((resumes + 1))
    (( resumes < 3 )) || { cat "$run/resume.log"; fail "trial $trial: --resume failed 3 times"; }
  done
  python3 - "$run/metrics.jsonl" "$iterations" <<'PY' || fail "trial $trial: metrics.jsonl"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
assert [l["iteration"] for l in lines] == list(range(1, int(sys.argv[2]) + 1)), [l["iteration"] for l in lines]
PY
  "$bin" refine --method policy --checkpoint "$run/checkpoint.pt" --dataset "$work/data" --split train \
    --max-poses 2 --steps 1 --out "$run/check.csv" >"$run/refine.log" 2>&1 ||
    { cat "$run/refine.log"; fail "trial $trial: the final checkpoint does not load"; }
  echo "kill_test: trial $trial/$trials passed (killed $how)"
  rm -rf "$run"
done
echo "kill_test: all $trials trials passed"
