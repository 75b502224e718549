"""Fixtures of the Python tests: the posefree executable and assets of the build (ctest sets
POSEFREE_BINARY, POSEFREE_ASSETS and PYTHONPATH; python/CMakeLists.txt), and a small synthetic BOP
dataset of the toy figure written by `posefree synth` once per session."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest


def _env_path(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set: run these tests through ctest (README), which sets it")
    return Path(value)


@pytest.fixture(scope="session")
def binary():
    return _env_path("POSEFREE_BINARY")


@pytest.fixture(scope="session")
def assets():
    return _env_path("POSEFREE_ASSETS")


@pytest.fixture(scope="session")
def toy_dataset(binary, tmp_path_factory):
    out = tmp_path_factory.mktemp("toy") / "data"
    subprocess.run([str(binary), "synth", "--out", str(out), "--images", "12", "--width", "320", "--height", "240",
                    "--seed", "2"], check=True, capture_output=True)
    return out


def rotation(rx, ry, rz):
    """R = Rz Ry Rx from angles in radians."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
