"""Observation and action spaces described the way Gymnasium's are (shape, dtype, bounds), without
requiring gymnasium (Debian 12 does not package it): `to_gymnasium()` converts when it is installed."""

import numpy as np


class Box:
    """Values in [low, high] of `shape` and `dtype` (gymnasium.spaces.Box)."""

    def __init__(self, low, high, shape, dtype):
        self.low, self.high, self.shape, self.dtype = low, high, tuple(shape), np.dtype(dtype)

    def sample(self, rng=None):
        rng = rng or np.random.default_rng()
        if np.issubdtype(self.dtype, np.integer):
            return rng.integers(self.low, self.high, self.shape, dtype=self.dtype, endpoint=True)
        return rng.uniform(self.low, self.high, self.shape).astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and x.dtype == self.dtype and bool(np.all((x >= self.low) & (x <= self.high)))

    def to_gymnasium(self):
        import gymnasium
        return gymnasium.spaces.Box(self.low, self.high, self.shape, self.dtype)

    def __repr__(self):
        return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"


class MultiDiscrete:
    """Integer vectors with entry i in [0, nvec[i]) (gymnasium.spaces.MultiDiscrete); nvec may be
    2-D, e.g. [[13, 13]] * B for a batch of (rotation, translation) actions."""

    def __init__(self, nvec):
        self.nvec = np.asarray(nvec, dtype=np.int64)
        self.shape, self.dtype = self.nvec.shape, np.dtype(np.int64)

    def sample(self, rng=None):
        rng = rng or np.random.default_rng()
        return rng.integers(0, self.nvec, dtype=np.int64)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and np.issubdtype(x.dtype, np.integer) and bool(np.all((x >= 0) & (x < self.nvec)))

    def to_gymnasium(self):
        import gymnasium
        return gymnasium.spaces.MultiDiscrete(self.nvec)

    def __repr__(self):
        return f"MultiDiscrete({self.nvec.tolist()})"
