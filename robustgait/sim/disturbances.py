"""External forces on the COM for the validation scenarios (both plants).

A disturbance is a callable ``force(t_s) -> (3,) N`` in world axes (a scenario of the spec
becomes one in :func:`robustgait.assemble.disturbance`). Random forces are drawn from a
seeded generator on a fixed 1 ms grid, so the same seed gives the same force on any plant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Disturbance = Callable[[float], np.ndarray]
RANDOM_GRID_S = 1e-3
AXIS = {"x": 0, "y": 1}  # the push axis names of a scenario


@dataclass(frozen=True)
class NoForce:
    def __call__(self, t_s: float) -> np.ndarray:
        return np.zeros(3)


@dataclass(frozen=True)
class HalfSinePush:
    """peak sin(pi (t - start) / (end - start)) along one axis for start <= t <= end (Fig. 4)."""

    axis: int
    peak_N: float
    start_s: float
    end_s: float

    def __call__(self, t_s: float) -> np.ndarray:
        f = np.zeros(3)
        if self.start_s <= t_s <= self.end_s:
            f[self.axis] = self.peak_N * np.sin(
                np.pi * (t_s - self.start_s) / (self.end_s - self.start_s)
            )
        return f


class RandomForce:
    """Smooth random horizontal force: an Ornstein-Uhlenbeck process per axis with time
    constant ``correlation_time_s`` and stationary deviation ``max_N / 2``, its magnitude
    clipped to ``max_N`` (the paper's Fig. 6 trial draws forces in x and y)."""

    def __init__(self, max_N: float, correlation_time_s: float, duration_s: float, seed: int):
        rng = np.random.default_rng(seed)
        n = int(np.ceil(duration_s / RANDOM_GRID_S)) + 2
        a = np.exp(-RANDOM_GRID_S / correlation_time_s)
        sigma = 0.5 * max_N
        noise = rng.standard_normal((n, 2)) * sigma * np.sqrt(1 - a * a)
        f = np.zeros((n, 2))
        f[0] = rng.standard_normal(2) * sigma
        for i in range(1, n):
            f[i] = a * f[i - 1] + noise[i]
        mag = np.linalg.norm(f, axis=1)
        scale = np.minimum(1.0, max_N / np.maximum(mag, 1e-12))
        self.grid = np.zeros((n, 3))
        self.grid[:, 0:2] = f * scale[:, None]
        self.max_N = max_N

    def __call__(self, t_s: float) -> np.ndarray:
        i = min(int(t_s / RANDOM_GRID_S + 1e-9), self.grid.shape[0] - 1)
        return self.grid[i].copy()


@dataclass(frozen=True)
class Gated:
    """``force`` switched off before ``start_s`` (a fair start: no force before every
    controller is fully on, trap 26); from ``start_s`` on it is ``force`` unchanged."""

    force: Disturbance
    start_s: float

    def __call__(self, t_s: float) -> np.ndarray:
        if t_s < self.start_s:
            return np.zeros(3)
        return self.force(t_s)
