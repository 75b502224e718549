"""posefree.Renderer: the same numbers as `posefree render` (the C++ path), statistics that agree
with numpy on its own rendered masks, and ValueErrors for bad input."""

import json
import subprocess

import numpy as np
import pytest

import posefree

from conftest import rotation


@pytest.fixture(scope="module")
def example(assets):
    doc = json.load(open(assets / "example_poses.json"))
    K = np.array(doc["cam_K"], dtype=np.float64).reshape(3, 3)
    R = np.array([h["cam_R_m2c"] for h in doc["hypotheses"]], dtype=np.float64).reshape(-1, 3, 3)
    t = np.array([h["cam_t_m2c"] for h in doc["hypotheses"]], dtype=np.float64)
    target = (np.array(doc["target"]["cam_R_m2c"]).reshape(3, 3), np.array(doc["target"]["cam_t_m2c"]))
    return doc, K, R, t, target


@pytest.fixture(scope="module")
def renderer(assets, example):
    doc = example[0]
    return posefree.Renderer(str(assets / "toy_figure.ply"), doc["width"], doc["height"], lod="auto")


def test_scores_equal_the_cli(binary, assets, example, renderer, tmp_path):
    doc, K, R, t, target = example
    subprocess.run([str(binary), "render", "--mesh", str(assets / "toy_figure.ply"), "--poses",
                    str(assets / "example_poses.json"), "--lod", "auto", "--out", str(tmp_path)],
                   check=True, capture_output=True)
    cli = json.load(open(tmp_path / "stats.json"))
    scores = renderer.score(R, t, K, target)
    assert scores.shape == (len(cli),)
    for row, expected in zip(scores, cli):
        assert int(row["area"]) == expected["area"]
        assert int(row["intersection"]) == expected["intersection"]
        assert int(row["union"]) == expected["union"]
        assert row["iou"] == pytest.approx(expected["iou"], abs=1e-12)
        if expected["bbox"] is None:
            assert np.all(row["bbox"] == -1) and np.all(np.isnan(row["centroid"]))
        else:
            assert row["bbox"].tolist() == expected["bbox"]
            assert row["centroid"] == pytest.approx(expected["centroid"], abs=1e-9)
    assert scores["iou"][0] > 0.97  # hypothesis 0 is the target pose (its LOD against the full mesh)


def test_statistics_match_the_rendered_masks(example, renderer):
    doc, K, R, t, target = example
    images = renderer.render(R, t, K, what=("mask", "depth"))
    masks, depth = images["mask"], images["depth"]
    assert masks.shape == (len(R), doc["height"], doc["width"]) and masks.dtype == np.uint8
    assert depth.shape == masks.shape and depth.dtype == np.float32
    inside = masks > 0
    assert np.all(depth[inside] > 0) and np.all(depth[~inside] == 0)
    # A mask target: the first hypothesis' own render. numpy's overlap counts are the GPU's.
    target_mask = inside[0]
    scores = renderer.score(R, t, K, target_mask)
    for i, row in enumerate(scores):
        assert row["area"] == inside[i].sum()
        assert row["target_area"] == target_mask.sum()
        assert row["intersection"] == (inside[i] & target_mask).sum()
        assert row["union"] == (inside[i] | target_mask).sum()
        if inside[i].any():
            ys, xs = np.nonzero(inside[i])
            assert row["centroid"] == pytest.approx([xs.mean(), ys.mean()], abs=1e-6)
            assert row["bbox"].tolist() == [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]
    assert scores["iou"][0] == 1.0


def test_one_submission_holds_many_hypotheses(example, renderer):
    doc, K, _, _, target = example
    n = 300  # several submissions: at 640x480 lavapipe holds 54 hypotheses per batch
    rng = np.random.default_rng(0)
    R = np.stack([rotation(*rng.uniform(-np.pi, np.pi, 3)) for _ in range(n)])
    t = np.tile([0.0, 0.0, 600.0], (n, 1))
    scores = renderer.score(R, t, K, target)
    assert scores.shape == (n,) and np.all(scores["area"] > 0)
    assert 1 <= renderer.batch <= 256 and renderer.batch < n


def test_bad_input_raises_value_errors(example, renderer, assets):
    doc, K, R, t, target = example
    with pytest.raises(ValueError, match=r"R must have shape \[N, 3, 3\]"):
        renderer.score(R[:, :2], t, K, target)
    with pytest.raises(ValueError, match=r"t must have shape"):
        renderer.score(R, t[:1], K, target)
    bad = R.copy()
    bad[1] *= 2
    with pytest.raises(ValueError, match="pose 1 is not a finite rigid transform"):
        renderer.score(bad, t, K, target)
    nan = t.copy()
    nan[2, 0] = np.nan
    with pytest.raises(ValueError, match="pose 2"):
        renderer.render(R, nan, K)
    with pytest.raises(ValueError, match="the target mask must have shape"):
        renderer.score(R, t, K, np.ones((10, 10), np.uint8))
    with pytest.raises(ValueError, match="the target mask is empty"):
        renderer.score(R, t, K, np.zeros((doc["height"], doc["width"]), bool))
    with pytest.raises(ValueError, match="what must name"):
        renderer.render(R, t, K, what=("normals",))
    with pytest.raises(ValueError, match="focal lengths"):
        renderer.score(R, t, np.zeros((3, 3)), target)
    with pytest.raises(RuntimeError, match="nope.ply"):
        posefree.Renderer(str(assets / "nope.ply"), 64, 48)
    with pytest.raises(ValueError, match="must be positive"):
        posefree.Renderer(str(assets / "toy_figure.ply"), 0, 48)


def test_the_renderer_keeps_its_device_alive(assets, example):
    doc, K, R, t, target = example
    device = posefree.Device()
    r = posefree.Renderer(str(assets / "toy_figure.ply"), 64, 48, lod="none", device=device)
    assert r.device.name == device.name
    del device  # the renderer still holds it
    K_small = K.copy()
    K_small[:2] /= 10
    assert r.score(R, t, K_small, target).shape == (len(R),)
    del r
