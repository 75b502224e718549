"""examples/ppo.py learns: after its default training on one toy dataset, its greedy policy ends
held-out episodes (another toy dataset: other images, other poses) at a higher mean IoU than the
no-op policy, from the same starts. Its own ctest (test_python_ppo), beside the rest of pytest."""

import json
import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ppo.py"


def synth(binary, out, images, seed):
    subprocess.run([str(binary), "synth", "--out", str(out), "--images", str(images), "--width", "320",
                    "--height", "240", "--seed", str(seed)], check=True, capture_output=True)
    return out


def test_ppo_example_beats_the_no_op_policy_on_held_out_episodes(binary, tmp_path):
    train = synth(binary, tmp_path / "train", 48, seed=2)
    held_out = synth(binary, tmp_path / "held_out", 16, seed=3)
    run = subprocess.run([sys.executable, str(EXAMPLE), str(train), str(held_out), "--seed", "1",
                          "--results", str(tmp_path / "results.json")],
                         capture_output=True, text=True, env=os.environ)
    assert run.returncode == 0, run.stderr[-4000:]
    assert "ETA" in run.stdout and "held-out episodes" in run.stdout, run.stdout[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    no_op, random, ppo = (results[name]["final_iou"] for name in ("no-op", "random", "ppo"))
    assert results["no-op"]["initial_iou"] == results["ppo"]["initial_iou"]  # the same starts
    assert no_op == results["no-op"]["initial_iou"]  # the no-op moves nothing
    assert random < no_op  # random steps lose overlap: the bar is not trivial
    assert ppo > no_op + 0.1, run.stdout[-1500:]
