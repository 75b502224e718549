#!/usr/bin/env bash
# End to end: `posefree train` on a small synthetic dataset writes its log, checkpoint and curves,
# resumes from the checkpoint (a best's checkpoint writing best_policy.pt again; a run without --resume
# replacing the folder's earlier run), and `posefree refine --method policy` uses the checkpoint; a bad
# configuration is refused naming the key; a policy trained with the mask target channel refines
# too. Usage: test_cli_train.sh POSEFREE_BINARY
set -euo pipefail
bin=$1
source "$(dirname "$0")/cli_lib.sh"  # $out, fail, run

run "$bin" synth --out "$out/data" --images 24 --width 320 --height 240 --seed 2
cp "$(dirname "$0")/../assets/tiny_train.toml" "$out/tiny.toml"  # 2 iterations, checkpoint every one
run "$bin" train --config "$out/tiny.toml" --dataset "$out/data" --out "$out/run"
for f in checkpoint.pt policy.pt metrics.jsonl config.toml curves.png heldout_initial.csv heldout_refined.csv; do
  [ -s "$out/run/$f" ] || fail "train did not write $f"
done
[ "$(wc -l <"$out/run/metrics.jsonl")" = 2 ] || fail "two iterations should log two lines"
run "$bin" train --config "$out/tiny.toml" --dataset "$out/data" --out "$out/run" --resume --iterations 3
grep -q "resumed" "$out/log" || fail "resume not reported"
[ "$(wc -l <"$out/run/metrics.jsonl")" = 3 ] || fail "the resumed run should add the third iteration only"
# A resume that would split the images otherwise is refused, naming the key, and changes nothing.
sed 's/^\[run\]/[run]\ntest_fraction = 0.4/' "$out/tiny.toml" >"$out/resplit.toml"
if "$bin" train --config "$out/resplit.toml" --dataset "$out/data" --out "$out/run" --resume --iterations 4 \
  >"$out/log" 2>&1; then
  fail "a resume with another held-out share should be refused"
fi
grep -q "run.test_fraction = 0.4 (0.3)" "$out/log" || { cat "$out/log"; fail "the refusal should name run.test_fraction"; }
[ "$(wc -l <"$out/run/metrics.jsonl")" = 3 ] || fail "a refused resume should leave the log as it was"
python3 - "$out/run/metrics.jsonl" <<'PY' || fail "metrics.jsonl content"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert [l["iteration"] for l in lines] == [1, 2, 3], lines
for key in ("global_step", "charts/SPS", "charts/episodic_return", "charts/final_iou", "charts/goal_rate",
            "losses/policy_loss", "losses/value_loss", "losses/entropy", "losses/approx_kl",
            "losses/vtrace_value_loss", "vtrace/rho", "charts/final_rotation_error_deg"):
    assert key in lines[-1], key
assert "eval/add_0.1d" in lines[1], lines[1]
PY
# A wall-time budget: the run stops after the iteration that reaches it, evaluated and checkpointed.
# 0.001 min is 60 ms: on a fast machine a tiny iteration takes less, so the run may stop after a
# few, but long before 50.
run "$bin" train --config "$out/tiny.toml" --dataset "$out/data" --out "$out/timed" --iterations 50 --minutes 0.001
stopped=$(sed -n 's/.*stopped at iteration \([0-9]*\) of 50.*/\1/p' "$out/log")
[ -n "$stopped" ] && [ "$stopped" -lt 50 ] || { cat "$out/log"; fail "the time limit should stop the run"; }
python3 - "$out/timed/metrics.jsonl" "$stopped" <<'PY' || fail "the timed run's log"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert [l["iteration"] for l in lines] == list(range(1, int(sys.argv[2]) + 1)), lines
assert "eval/add_0.1d" in lines[-1], lines[-1]
PY
[ -s "$out/timed/checkpoint.pt" ] || fail "the timed run's checkpoint"
# A validation block: every evaluation is of it, best_policy.pt is the best one's policy, and with
# patience 1 the run stops at the first evaluation that is not better than all before, once the
# best beats its starts (or runs to the end if none qualifies).
sed -e 's/^eval_every = 2/eval_every = 1/' -e 's/^\[run\]/[run]\nvalidation_fraction = 0.2\npatience = 1/' \
  "$out/tiny.toml" >"$out/validated.toml"
# (With an hour's budget too, which an early stop must not be reported as.)
run "$bin" train --config "$out/validated.toml" --dataset "$out/data" --out "$out/validated" --iterations 6 --minutes 60
grep -q "validation" "$out/log" || fail "the run should report its validation instances"
[ -s "$out/validated/best_policy.pt" ] || fail "train did not write best_policy.pt"
[ -s "$out/validated/validation_refined.csv" ] || fail "train did not write validation_refined.csv"
python3 - "$out/validated/metrics.jsonl" <<'PY' || { cat "$out/log"; fail "early stopping"; }
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert all(l["eval/set"] == "validation" for l in lines), lines
assert lines[0]["eval/best"], lines[0]
score = lambda l: l["eval/add_0.1d"] + l["eval/proj2d_5px"]
start = lambda l: l["eval/add_0.1d_initial"] + l["eval/proj2d_5px_initial"]
best_score, stop = -1, 6
for l in lines:
    if score(l) > best_score: best_score = score(l)
    elif best_score > start(l): stop = l["iteration"]; break
assert len(lines) == stop, [(l["iteration"], l["eval/best"], score(l), start(l)) for l in lines]
best = [l for l in lines if l["eval/best"]]
assert all(score(b) > score(a) for a, b in zip(best, best[1:])), best
PY
if [ "$(wc -l <"$out/validated/metrics.jsonl")" -lt 6 ]; then
  grep -q "run.patience = 1: no better validation score" "$out/log" || fail "early stopping should be reported"
  ! grep -q "stopped at iteration" "$out/log" || { cat "$out/log"; fail "an early stop was reported as the time limit's"; }
  # Resumed, a run that stopped early stays stopped.
  lines=$(wc -l <"$out/validated/metrics.jsonl")
  run "$bin" train --config "$out/validated.toml" --dataset "$out/data" --out "$out/validated" --iterations 6 --resume
  grep -q "the run stopped early" "$out/log" || { cat "$out/log"; fail "a resumed early-stopped run should say so"; }
  [ "$(wc -l <"$out/validated/metrics.jsonl")" = "$lines" ] || fail "a resumed early-stopped run should not go on"
fi
run "$bin" refine --method policy --checkpoint "$out/validated/best_policy.pt" --dataset "$out/data" \
  --split train --max-poses 2 --steps 2 --out "$out/best.csv"
# Killed after a new best's checkpoint but before its best_policy.pt: the resume writes that file
# again, from the checkpoint. A run's first evaluation is always a best.
run "$bin" train --config "$out/validated.toml" --dataset "$out/data" --out "$out/best1" --iterations 1
[ -s "$out/best1/best_policy.pt" ] || fail "a one-iteration validated run should write best_policy.pt"
mv "$out/best1/best_policy.pt" "$out/best1_expected.pt"
run "$bin" train --config "$out/validated.toml" --dataset "$out/data" --out "$out/best1" --iterations 1 --resume
cmp -s "$out/best1/best_policy.pt" "$out/best1_expected.pt" ||
  fail "a resume from a best's checkpoint should write that best's best_policy.pt again"
# A new run in a run's folder removes the earlier run's checkpoint and policies: a later --resume
# cannot continue the earlier run under the new log, and no earlier best_policy.pt stays beside it.
run "$bin" train --config "$out/tiny.toml" --dataset "$out/data" --out "$out/best1" --iterations 1
grep -q "the earlier run's checkpoint.pt, policy.pt, best_policy.pt removed" "$out/log" ||
  { cat "$out/log"; fail "a new run should say which of the earlier run's files it removed"; }
[ ! -e "$out/best1/best_policy.pt" ] || fail "a new run without a validation block should leave no best_policy.pt"
[ -s "$out/best1/checkpoint.pt" ] || fail "the new run should write its own checkpoint"
rc=0; "$bin" train --dataset "$out/data" --minutes -1 >"$out/log" 2>&1 || rc=$?
[ "$rc" = 2 ] || { cat "$out/log"; fail "a bad option should exit with status 2, not $rc"; }
run "$bin" refine --method policy --checkpoint "$out/run/checkpoint.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --out "$out/policy.csv"
[ "$(wc -l <"$out/policy.csv")" = 4 ] || fail "policy refinement should write 3 estimates"
# The policy file (what assets/policies ships) refines as the checkpoint does.
run "$bin" refine --method policy --checkpoint "$out/run/policy.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --out "$out/policy_file.csv"
cmp <(cut -d, -f1-6 "$out/policy.csv") <(cut -d, -f1-6 "$out/policy_file.csv") || fail "policy.pt and checkpoint.pt should refine alike"
run "$bin" refine --method policy --box initial --checkpoint "$out/run/checkpoint.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --out "$out/policy_initial_box.csv"
if "$bin" refine --method policy --box gt --checkpoint "$out/run/checkpoint.pt" --dataset "$out/data" \
  --split train --out "$out/x.csv" >"$out/log" 2>&1; then
  fail "an unknown --box should be refused"
fi
grep -q "box" "$out/log" || { cat "$out/log"; fail "the message should name --box"; }
# --heldout-of: exactly the instances the run held out (its split of the dataset), none it trained on.
run "$bin" refine --method policy --checkpoint "$out/run/checkpoint.pt" --heldout-of "$out/run/checkpoint.pt" \
  --dataset "$out/data" --steps 2 --out "$out/heldout.csv"
python3 - "$out/heldout.csv" "$out/run/heldout_initial.csv" <<'PY' || fail "--heldout-of should refine the held-out images only"
import csv, sys
images = lambda path: {(r["scene_id"], r["im_id"]) for r in csv.DictReader(open(path))}
refined, evaluated = images(sys.argv[1]), images(sys.argv[2])
assert evaluated <= refined, (evaluated, refined)   # the run's held-out evaluation used these frames
assert 0 < len(refined) < 24, len(refined)          # 30% of the 24 images, not all of them
PY
# --keep best-iou: the highest-IoU pose of each trajectory, never below the start's IoU.
run "$bin" refine --method policy --keep best-iou --checkpoint "$out/run/checkpoint.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --out "$out/best.csv" --summary "$out/best.json"
python3 - "$out/best.json" <<'PY' || fail "--keep best-iou should never end below the initial IoU"
import json, sys
s = json.load(open(sys.argv[1]))["all"]
assert s["iou"] >= s["iou_initial"], s
PY
# The held-out poses as BOP results: posefree eval reads them.
run "$bin" eval --dataset "$out/data" --split train --results "$out/run/heldout_refined.csv" \
  --init "$out/run/heldout_initial.csv" --out "$out/heldout_eval"
[ -s "$out/heldout_eval/metrics.json" ] || fail "eval of the held-out results wrote no metrics.json"

printf '[ppo]\nlearning_rate = 1\n' >"$out/bad.toml"
if "$bin" train --config "$out/bad.toml" --dataset "$out/data" --out "$out/bad" >"$out/log" 2>&1; then
  fail "an unknown key should be refused"
fi
grep -q "unknown key ppo.learning_rate" "$out/log" || { cat "$out/log"; fail "message should name the key"; }
if "$bin" train --config "$out/tiny.toml" --dataset "$out/data" --out "$out/zero" --iterations 0 >"$out/log" 2>&1; then
  fail "--iterations 0 should be refused"
fi
grep -q "iterations" "$out/log" || { cat "$out/log"; fail "the message should name --iterations"; }

# The target channel as a mask: trains, records it in the run's config, and the policy refines.
sed 's/^max_steps = 6$/max_steps = 6\ntarget_channel = "mask"/' "$out/tiny.toml" >"$out/mask.toml"
run "$bin" train --config "$out/mask.toml" --dataset "$out/data" --out "$out/mask_run" --iterations 1
grep -Eq "target_channel = ['\"]mask" "$out/mask_run/config.toml" || fail "config.toml should record the mask channel"
run "$bin" refine --method policy --checkpoint "$out/mask_run/checkpoint.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --out "$out/policy_mask.csv"
[ "$(wc -l <"$out/policy_mask.csv")" = 4 ] || fail "the mask-channel policy should write 3 estimates"
# Its state has no box channel, so a box source would be ignored: refused, saying what to do.
if "$bin" refine --method policy --checkpoint "$out/mask_run/checkpoint.pt" --dataset "$out/data" \
  --split train --max-poses 3 --steps 3 --box initial --out "$out/policy_mask_box.csv" >"$out/log" 2>&1; then
  fail "--box initial with a mask-channel checkpoint should be refused"
fi
grep -q 'target_channel = "mask".*drop --box' "$out/log" || { cat "$out/log"; fail "the refusal should name the mask channel and say to drop --box"; }
echo "train, resume and policy refinement: OK"
