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


def _coco_counts(mask):
    """COCO's uncompressed RLE of a mask: column-major runs, starting with a run of 0."""
    flat = (mask.T.reshape(-1) > 0).astype(np.int8)
    changes = np.flatnonzero(np.diff(flat)) + 1
    ends = np.concatenate([changes, [flat.size]])
    runs = np.diff(np.concatenate([[0], ends])).tolist()
    return runs if flat[0] == 0 else [0] + runs


def test_image_evidence_prefers_the_ground_truth_to_a_far_start(toy_dataset, tmp_path):
    """With exact masks (synth's mask_visib as the detections), the masks' measures tell the
    ground truth from a start 20 degrees and 30 mm off on nearly every instance."""
    import json
    data = posefree.Dataset(str(toy_dataset), split="train")
    ann = data.annotations()
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    posefree.write_results(tmp_path / "starts.csv", {"scene_id": ann["scene_id"], "im_id": ann["im_id"],
                                                      "obj_id": ann["obj_id"], "R": Ry @ ann["R"],
                                                      "t": ann["t"] + [30.0, 0.0, 0.0]})
    detections = []
    for i, path in enumerate(ann["mask_visib"]):
        mask = posefree.read_image(path, 1)
        detections.append({"scene_id": int(ann["scene_id"][i]), "image_id": int(ann["im_id"][i]),
                           "category_id": int(ann["obj_id"][i]), "score": 1.0,
                           "segmentation": {"size": list(mask.shape), "counts": _coco_counts(mask)}})
    (tmp_path / "detections.json").write_text(json.dumps(detections))
    run = subprocess.run([sys.executable, str(EXAMPLES / "image_evidence.py"), str(toy_dataset),
                          str(tmp_path / "starts.csv"), str(tmp_path / "detections.json"), "--split", "train"],
                         capture_output=True, text=True, env=os.environ)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stdout.splitlines() if not line.startswith("[")]  # less the log
    assert lines[0].startswith(f"{len(ann['obj_id'])} instances"), run.stdout
    start_row = next(line for line in lines if line.startswith("the start"))
    _, visible, iou = (float(v.rstrip("%")) for v in start_row.split()[2:])  # edges: shading, not exact
    assert visible >= 90 and iou >= 90, run.stdout
