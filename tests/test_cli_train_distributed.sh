#!/usr/bin/env bash
# End to end: `posefree train --nproc 2` trains one policy as two data-parallel ranks on
# loopback (docs/distributed.md): every iteration's log says 2 ranks and replicas equal to the
# last bit, rank 1's samples count, rank 0 alone writes, and the 2-rank run resumes from its
# checkpoint; a rank killed mid-run makes the run exit with an error within 60 s, not hang; bad
# torchrun variables are refused naming them; posefree bench train --nproc 1 2 prints its table.
# Usage: test_cli_train_distributed.sh POSEFREE_BINARY
set -euo pipefail
bin=$1
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run

run "$bin" synth --out "$out/data" --images 24 --width 320 --height 240 --seed 2
tiny="$(dirname "$0")/../assets/tiny_train.toml"  # 2 iterations, checkpoint every one
run "$bin" train --config "$tiny" --dataset "$out/data" --out "$out/one"
run "$bin" train --nproc 2 --config "$tiny" --dataset "$out/data" --out "$out/two"
grep -q "starting 2 ranks" "$out/log" || { cat "$out/log"; fail "the launch should be reported"; }
[ "$(grep -c "training objects" "$out/log")" = 1 ] || { cat "$out/log"; fail "rank 1 should log warnings only"; }
python3 - "$out/one/metrics.jsonl" "$out/two/metrics.jsonl" <<'PY' || fail "the 2-rank run's metrics.jsonl"
import json, sys
one, two = ([json.loads(l) for l in open(p)] for p in sys.argv[1:])
assert [l["iteration"] for l in two] == [1, 2], two
for l in two:
    assert l["distributed/world_size"] == 2 and l["distributed/replica_max_abs_diff"] == 0.0, l
assert all(l["distributed/world_size"] == 1 and l["distributed/replica_max_abs_diff"] == 0.0 for l in one), one
# Rank 0 is the one-rank run's environments (same seeds); rank 1 adds its own samples.
assert two[0]["global_step"] > one[0]["global_step"], (two[0]["global_step"], one[0]["global_step"])
assert "eval/add_0.1d" in two[1], two[1]
PY
run "$bin" train --nproc 2 --config "$tiny" --dataset "$out/data" --out "$out/two" --resume --iterations 3
grep -q "resumed" "$out/log" || { cat "$out/log"; fail "the 2-rank resume should be reported"; }
[ "$(wc -l <"$out/two/metrics.jsonl")" = 3 ] || fail "the resumed 2-rank run should add the third iteration only"

# A rank killed mid-run: the other rank, and so the launch, fails within 60 s with the message.
"$bin" train --nproc 2 --config "$tiny" --dataset "$out/data" --out "$out/killed" --iterations 500 >"$out/kill.log" 2>&1 &
launcher=$!
for _ in $(seq 600); do
  [ -s "$out/killed/metrics.jsonl" ] && break
  sleep 0.1
done
[ -s "$out/killed/metrics.jsonl" ] || { cat "$out/kill.log"; fail "the 2-rank run did not start"; }
rank1=$(python3 - "$launcher" <<'PY'
import os, sys
for pid in filter(str.isdigit, os.listdir("/proc")):  # the launcher's child whose RANK is 1
    try:
        ppid = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1]
        env = open(f"/proc/{pid}/environ", "rb").read().split(b"\0")
    except OSError:
        continue
    if ppid == sys.argv[1] and b"RANK=1" in env:
        print(pid)
PY
)
[ -n "$rank1" ] || fail "no rank-1 process under the launcher"
kill -9 "$rank1"
start=$SECONDS
rc=0; wait "$launcher" || rc=$?
[ "$rc" != 0 ] || fail "the run should fail when a rank dies"
(( SECONDS - start <= 60 )) || fail "the surviving rank took $((SECONDS - start)) s to give up (limit 60)"
grep -q "another rank died" "$out/kill.log" || { cat "$out/kill.log"; fail "the error should say a rank died"; }
grep -q "rank 1 exited with status 137" "$out/kill.log" || { cat "$out/kill.log"; fail "the launch should name the dead rank"; }

rc=0; RANK=2 WORLD_SIZE=2 "$bin" train --config "$tiny" --dataset "$out/data" --out "$out/bad" >"$out/log" 2>&1 || rc=$?
[ "$rc" = 1 ] || { cat "$out/log"; fail "RANK outside WORLD_SIZE should fail with status 1, not $rc"; }
grep -q "RANK=2 is not in \[0, WORLD_SIZE=2)" "$out/log" || { cat "$out/log"; fail "the message should name RANK"; }
rc=0; WORLD_SIZE=2 RANK=0 "$bin" train --nproc 2 --config "$tiny" --dataset "$out/data" --out "$out/bad" >"$out/log" 2>&1 || rc=$?
[ "$rc" = 1 ] && grep -q "drop --nproc" "$out/log" || { cat "$out/log"; fail "--nproc inside a launched rank should be refused"; }
run "$bin" bench train --nproc 1 2 --config "$tiny" --dataset "$out/data" --iterations 1 --out "$out/bench"
grep -qE "^ +2 +[0-9]+ +[0-9.]+x +[0-9]+ +[0-9.]+% +[0-9.]+$" "$out/log" || { cat "$out/log"; fail "bench train should print a row for 2 ranks"; }
python3 -c "import json, sys; rows = json.load(open(sys.argv[1])); assert [r['world_size'] for r in rows] == [1, 2], rows" \
  "$out/bench/bench_train.json" || fail "bench train's JSON should hold both rows"
echo "train --nproc 2: equal replicas, resume, a dead rank's error, bench train --nproc 1 2: OK"
