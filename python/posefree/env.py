"""VectorEnv: the batched pose-refinement MDP of PFRL (docs/environment.md) as a Gymnasium 1.x
vector environment with next-step autoreset, over the C++ environment's own buffers."""

import numpy as np

from . import _core
from .spaces import Box, MultiDiscrete


class VectorEnv:
    """B episodes of refining an object's pose from a noisy start, stepped together on the GPU.

    dataset: a BOP dataset folder or a posefree.Dataset; object_ids: the objects whose annotations
    the episodes are drawn from (None: all), each starting at ground truth + the paper's noise.
    actions: "discrete" (int [B, 2]: rotation and translation op, 13 each) or "continuous"
    (float [B, 7]: quaternion offset, du px, dv px, v_z). Settings not given keep the C++
    defaults (envs/batch_env.h): max_steps, width, height (state size), target_channel ("box" |
    "mask"), box_coverage (bool: the box channel's edges at sub-pixel position), target ("render"
    | "mask_visib" | "mask"), box ("target" | "initial" | "visible"), box_jitter (each box edge's
    sd as a fraction of the box's extent), action_scores ("none" | "single" |
    "joint"), action_scores_every (k: score them at every k-th state of each episode, staggered
    over the slots; the others' rows are not valid), frame_width, frame_height, iou_thr, lod; with a folder, also split ("test") and
    min_visib (0).

    Autoreset is Gymnasium's next-step mode: an episode that terminated or was truncated keeps
    its final observation for that step; the next step() ignores its action and starts a new one
    (info["reset"] True, reward 0). Observations are a view of the environment's state buffer,
    rewritten in place by every reset() and step(): copy what you keep.
    """

    metadata = {"autoreset_mode": "NextStep"}

    def __init__(self, dataset, object_ids=None, num_envs=64, seed=0, device=None, actions="discrete", **config):
        if isinstance(object_ids, int):
            object_ids = [object_ids]
        object_ids = list(object_ids or [])
        if not isinstance(dataset, _core.Dataset):
            dataset = _core.Dataset(str(dataset), split=config.pop("split", "test"), objects=object_ids,
                                    min_visib=config.pop("min_visib", 0.0))
        if actions not in ("discrete", "continuous"):
            raise ValueError(f"actions must be 'discrete' or 'continuous', not {actions!r}")
        self.dataset = dataset
        self._env = _core.BatchEnv(dataset, object_ids, num_envs, seed, device, **config)
        self._seed = seed
        self.num_envs = self._env.num_envs
        self.continuous = actions == "continuous"
        self.single_observation_space = Box(0, 255, self._env.state_shape, np.uint8)
        self.observation_space = Box(0, 255, (self.num_envs, *self._env.state_shape), np.uint8)
        if self.continuous:
            self.single_action_space = Box(-np.inf, np.inf, (7,), np.float32)
            self.action_space = Box(-np.inf, np.inf, (self.num_envs, 7), np.float32)
        else:
            self.single_action_space = MultiDiscrete([13, 13])
            self.action_space = MultiDiscrete([[13, 13]] * self.num_envs)
        self._obs = self._env.observations()  # the buffer itself: the same memory every step

    @property
    def observations(self):
        """The state batch [B, H, W, 8] uint8 (channels in docs/environment.md), not a copy."""
        return self._obs

    def observations_torch(self):
        """The same memory as a torch.uint8 tensor (no copy)."""
        import torch
        return torch.from_numpy(self._obs)

    def reset(self, seed=None, options=None):
        """Starts every episode; seed re-seeds the per-episode generators. Returns (obs, info)."""
        self._env.reset(seed)
        return self._obs, self._env.info()

    def step(self, actions):
        """One step of every episode. Returns (obs, reward, terminated, truncated, info): reward
        float32 [B], terminated (IoU reached iou_thr) and truncated (max_steps taken) bool [B], info
        a dict of [B] arrays (every reward term, iou, iou_before, steps, reset, obj_id, ... and
        action_scores [B, K] when enabled)."""
        actions = np.asarray(actions)
        if self.continuous:
            actions = actions.astype(np.float64, copy=False)
        elif not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"discrete actions must be integers, not {actions.dtype}")
        self._env.step(actions)
        return self._obs, self._env.rewards(), self._env.terminated(), self._env.truncated(), self._env.info()

    def poses(self):
        """(R [B, 3, 3], t [B, 3] mm): each episode's current pose."""
        return self._env.poses()

    def ground_truth(self):
        """(R, t) of each episode's annotation: for evaluation, never for training (pose-free)."""
        return self._env.ground_truth()

    def close(self):
        self._obs = None
        self._env = None

    def __repr__(self):
        return f"<posefree.VectorEnv {self.num_envs} x {self.single_observation_space.shape}>"
