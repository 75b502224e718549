"""The example scripts of examples/ run as their docstrings show and do what they say."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import posefree

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_refine_results_improves_noisy_poses(toy_dataset, tmp_path):
    data = posefree.Dataset(str(toy_dataset), split="train")
    ann = data.annotations()
    n = len(ann["obj_id"])
    c, s = np.cos(0.08), np.sin(0.08)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    noisy = {"scene_id": ann["scene_id"], "im_id": ann["im_id"], "obj_id": ann["obj_id"],
             "R": Rz @ ann["R"], "t": ann["t"] + [8.0, -6.0, 30.0]}
    posefree.write_results(tmp_path / "noisy.csv", noisy)
    run = subprocess.run([sys.executable, str(EXAMPLES / "refine_results.py"), str(toy_dataset),
                          str(tmp_path / "noisy.csv"), str(tmp_path / "refined.csv"), "--split", "train", "--steps", "20"],
                         capture_output=True, text=True, env=os.environ)
    assert run.returncode == 0, run.stderr
    assert f"{n} of {n} estimates refined" in run.stdout, run.stdout
    refined = posefree.read_results(tmp_path / "refined.csv")
    (obj_id,) = data.objects
    model = data.model_points(obj_id)
    K = data.camera(int(ann["scene_id"][0]), int(ann["im_id"][0]))  # synth: one camera
    before = model.errors(noisy["R"], noisy["t"], ann["R"], ann["t"], K)["add_mm"]
    after = model.errors(refined["R"], refined["t"], ann["R"], ann["t"], K)["add_mm"]
    assert np.median(after) < 0.5 * np.median(before), (np.median(before), np.median(after))
    assert np.all(refined["score"] > 0.5)
