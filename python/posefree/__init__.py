"""posefree from Python: the batched Vulkan renderer, the pose-refinement environment and BOP tools.

    import numpy as np, posefree
    r = posefree.Renderer("assets/toy_figure.ply", 640, 480)
    scores = r.score(R, t, K, target_mask)          # structured array: iou, centroid, bbox, ...
    env = posefree.VectorEnv("DATASET", [1], num_envs=64, seed=0)
    obs, info = env.reset(seed=0)                   # obs: [64, H, W, 8] uint8, the env's own buffer
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Poses follow BOP: R [N, 3, 3] row-major rotations and t [N, 3] in millimetres (object to camera),
K [3, 3] the OpenCV camera. Errors raise ValueError (bad input) or RuntimeError (device, files).
docs/python.md has the whole API.
"""

from ._core import (Dataset, Device, ModelPoints, Renderer, SearchRefiner, default_device, list_devices,
                    read_image, read_results, write_results)
from .env import VectorEnv
from . import spaces

__all__ = ["Dataset", "Device", "ModelPoints", "Renderer", "SearchRefiner", "VectorEnv", "default_device",
           "list_devices", "read_image", "read_results", "spaces", "write_results"]
