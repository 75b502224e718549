#!/usr/bin/env bash
# Crash safety of the long commands: kills small runs with SIGKILL (no chance to clean up) and
# continues each with --resume until it finishes.
#   train:  `posefree train`, killed at a random moment in odd trials and the moment a checkpoint
#           write has begun (its .tmp file exists) in even ones. Every trial must end with the full
#           iteration count, one metrics.jsonl line per iteration, and a checkpoint that
#           `posefree refine` loads.
#   refine: `posefree refine` in batches of two images, killed at a random moment in odd trials
#           and right after a batch was recorded in even ones. Every trial must end with the
#           results and per-step files of an uninterrupted run (the time column aside), and a
#           resume after a recorded batch must not refine it again.
# Usage: tools/kill_test.sh [TRIALS] [POSEFREE_BINARY] [train|refine]
#        (default 20 trials, build/tools/posefree, train)
set -euo pipefail
trials=${1:-20}
bin=${2:-build/tools/posefree}
mode=${3:-train}
[ -x "$bin" ] || { echo "kill_test: no posefree binary at $bin (run tools/build.sh)" >&2; exit 2; }
[ "$mode" = train ] || [ "$mode" = refine ] || { echo "kill_test: the mode is train or refine, not $mode" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "kill_test: FAIL ($mode): $*" >&2; exit 1; }
iterations=6

"$bin" synth --out "$work/data" --images 16 --width 320 --height 240 --seed 2 >"$work/synth.log" 2>&1 ||
  { cat "$work/synth.log"; fail "synth"; }
tiny="$(dirname "$0")/../assets/tiny_train.toml"  # a checkpoint every iteration
# Arrays, not shell functions: a function run with & is a subshell, and kill -9 of the
# subshell's PID would leave the posefree process it started running beside the resume.
# Each command is completed with the run's folder: --out DIR for train, --out DIR/r.csv
# --trajectory-dir DIR/steps for refine.
if [ "$mode" = train ]; then
  command=("$bin" train --config "$tiny" --dataset "$work/data" --iterations "$iterations")
else
  command=("$bin" refine --method search --dataset "$work/data" --split train --init noise --seed 3
           --steps 8 --batch-images 2)
fi
outputs() {  # sets out_args to the output arguments for run folder $1
  if [ "$mode" = train ]; then out_args=(--out "$1"); else out_args=(--out "$1/r.csv" --trajectory-dir "$1/steps"); fi
}
# Where a finished unit of work appears (what the even trials wait for).
marker() {
  if [ "$mode" = train ]; then echo "$1/checkpoint.pt.tmp"; else echo "$1/r.csv.parts/batch_0001.json"; fi
}

# How long an uninterrupted run takes: the random kills fall within it.
mkdir -p "$work/reference"
start=$(date +%s.%N)
outputs "$work/reference"
"${command[@]}" "${out_args[@]}" >"$work/reference.log" 2>&1 ||
  { cat "$work/reference.log"; fail "reference run"; }
duration=$(python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$(date +%s.%N)")
echo "kill_test: an uninterrupted $mode run takes ${duration%.*} s; $trials trials"

if [ "$mode" = refine ]; then
  # --resume of a run started with other options is refused, naming them, and keeps its batches.
  mkdir -p "$work/other/r.csv.parts"
  echo '{"method": "search", "steps": 99}' >"$work/other/r.csv.parts/run.json"
  outputs "$work/other"
  if "${command[@]}" "${out_args[@]}" --resume >"$work/other.log" 2>&1; then
    fail "--resume of a run with other options should be refused"
  fi
  grep -q "steps" "$work/other.log" && grep -q "differ" "$work/other.log" ||
    { cat "$work/other.log"; fail "the refusal should name the options that differ"; }
  [ -e "$work/other/r.csv.parts/run.json" ] || fail "a refused --resume should keep the earlier batches"
fi

check_train() {  # run folder
  python3 - "$1/metrics.jsonl" "$iterations" <<'PY' || fail "trial $trial: metrics.jsonl"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
assert [l["iteration"] for l in lines] == list(range(1, int(sys.argv[2]) + 1)), [l["iteration"] for l in lines]
PY
  "$bin" refine --method policy --checkpoint "$1/checkpoint.pt" --dataset "$work/data" --split train \
    --max-poses 2 --steps 1 --out "$1/check.csv" >"$1/refine.log" 2>&1 ||
    { cat "$1/refine.log"; fail "trial $trial: the final checkpoint does not load"; }
}

check_refine() {  # run folder
  python3 - "$work/reference" "$1" <<'PY' || fail "trial $trial: the results differ from an uninterrupted run's"
import csv, os, sys
ref, run = sys.argv[1:]
def rows(path):  # every column but the time, which is the run's own
    return [{k: v for k, v in r.items() if k != "time"} for r in csv.DictReader(open(path))]
files = ["r.csv"] + ["steps/" + f for f in sorted(os.listdir(os.path.join(ref, "steps")))]
for f in files:
    assert rows(os.path.join(ref, f)) == rows(os.path.join(run, f)), f
assert not os.path.exists(os.path.join(run, "r.csv.parts")), "the parts folder should be gone"
PY
}

for trial in $(seq 1 "$trials"); do
  run="$work/run_$trial"
  mkdir -p "$run"
  outputs "$run"
  "${command[@]}" "${out_args[@]}" >"$run/first.log" 2>&1 &
  pid=$!
  if (( trial % 2 )); then
    how="at a random moment"
    sleep "$(python3 -c "import random, sys; print(random.uniform(0.3, float(sys.argv[1])))" "$duration")"
  else
    how=$([ "$mode" = train ] && echo "during a checkpoint write" || echo "after a batch was recorded")
    deadline=$((SECONDS + 120))
    until [ -e "$(marker "$run")" ]; do
      kill -0 "$pid" 2>/dev/null || { how="after it finished (no marker seen)"; break; }
      (( SECONDS < deadline )) || fail "trial $trial: no $(marker "$run") seen in 120 s"
    done
  fi
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  kill -0 "$pid" 2>/dev/null && fail "trial $trial: the killed run $pid is still running"
  recorded=$([ -e "$(marker "$run")" ] && echo yes || echo no)
  resumes=0
  until "${command[@]}" "${out_args[@]}" --resume >"$run/resume.log" 2>&1; do
    resumes=$((resumes + 1))
    (( resumes < 3 )) || { cat "$run/resume.log"; fail "trial $trial: --resume failed 3 times"; }
  done
  if [ "$mode" = train ]; then
    check_train "$run"
  else
    # A recorded batch (the parts folder outlives the run only when it was killed) is loaded.
    if [ "$recorded" = yes ] && ! grep -q "resumed: " "$run/resume.log"; then
      cat "$run/resume.log"; fail "trial $trial: a recorded batch was refined again"
    fi
    check_refine "$run"
  fi
  echo "kill_test: trial $trial/$trials passed (killed $how)"
  rm -rf "$run"
done
echo "kill_test: all $trials $mode trials passed"
