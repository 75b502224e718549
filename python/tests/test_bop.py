"""BOP helpers: results files read and written by the C++ code, and the pose metrics equal to what
`posefree eval` reports for the same estimates."""

import csv
import subprocess

import numpy as np
import pytest

import posefree


def test_results_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    from conftest import rotation
    R = np.stack([rotation(*rng.uniform(-3, 3, 3)) for _ in range(5)])
    t = rng.uniform(-100, 100, (5, 3)) + [0, 0, 800]
    results = {"scene_id": np.array([1, 1, 2, 2, 3]), "im_id": np.arange(5), "obj_id": np.array([1, 5, 1, 5, 8]),
               "score": rng.uniform(size=5), "R": R, "t": t}
    path = tmp_path / "r.csv"
    posefree.write_results(path, results)
    assert open(path).readline().strip() == "scene_id,im_id,obj_id,score,R,t,time"
    back = posefree.read_results(path)
    for key in ("scene_id", "im_id", "obj_id", "score", "R", "t"):
        np.testing.assert_array_equal(back[key], results[key], err_msg=key)
    np.testing.assert_array_equal(back["time"], -1)
    with pytest.raises(ValueError, match="pose 0"):
        posefree.write_results(path, {**results, "R": R * 2})
    with pytest.raises(ValueError, match="no 'obj_id'"):
        posefree.write_results(path, {k: v for k, v in results.items() if k != "obj_id"})
    path.write_text("scene_id,im_id,obj_id,score,R,t,time\n1,2,3,0.5,1 0 0,0 0 1,-1\n")
    with pytest.raises(RuntimeError, match="r.csv:2"):
        posefree.read_results(path)


def test_dataset_and_metrics_equal_the_cli(binary, toy_dataset, tmp_path):
    data = posefree.Dataset(str(toy_dataset), split="train")
    ann = data.annotations()
    n = len(data)
    assert n == len(ann["obj_id"]) > 0 and ann["R"].shape == (n, 3, 3) and ann["t"].shape == (n, 3)
    (obj_id,) = data.objects.keys()
    assert data.objects[obj_id]["diameter_mm"] > 0
    # Estimates: the ground truth moved 5 mm along x and turned a little about the camera's z.
    c, s = np.cos(0.05), np.sin(0.05)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    R_est, t_est = Rz @ ann["R"], ann["t"] + [5.0, 0, 0]
    results = {"scene_id": ann["scene_id"], "im_id": ann["im_id"], "obj_id": ann["obj_id"], "R": R_est, "t": t_est}
    posefree.write_results(tmp_path / "est.csv", results)
    subprocess.run([str(binary), "eval", "--dataset", str(toy_dataset), "--results", str(tmp_path / "est.csv"),
                    "--split", "train", "--out", str(tmp_path / "eval")], check=True, capture_output=True)
    cli = list(csv.DictReader(open(tmp_path / "eval" / "errors.csv")))
    assert len(cli) == n
    model = data.model_points(obj_id)
    for i, row in enumerate(cli):
        K = data.camera(int(row["scene_id"]), int(row["im_id"]))
        j = i  # errors.csv keeps the results file's order
        assert (ann["scene_id"][j], ann["im_id"][j]) == (int(row["scene_id"]), int(row["im_id"]))
        e = model.errors(R_est[j:j + 1], t_est[j:j + 1], ann["R"][j:j + 1], ann["t"][j:j + 1], K)
        for key in ("add_mm", "adds_mm", "proj2d_px", "rotation_deg", "translation_mm", "mssd_mm", "mspd_px"):
            assert e[key][0] == pytest.approx(float(row[key]), abs=6e-5), key
        np.testing.assert_allclose(e["axis_mm"][0], [5, 0, 0], atol=1e-9)
    with pytest.raises(KeyError):
        data.model_points(999)


def test_dataset_errors(tmp_path):
    with pytest.raises(RuntimeError, match="nowhere"):
        posefree.Dataset(str(tmp_path / "nowhere"))
    with pytest.raises(ValueError):
        posefree.ModelPoints(np.zeros((0, 3)))
