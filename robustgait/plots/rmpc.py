"""The learning curve of the RL-based robust MPC's vertex network."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robustgait.plots.figure import plt
from robustgait.plots.figure import save as _save

WINDOW = 20  # episodes of the moving averages


def _moving(y: np.ndarray, n: int) -> np.ndarray:
    n = max(1, min(n, y.size))
    return np.convolve(y, np.ones(n) / n, mode="valid")


def learning_curve_png(curve, path: Path) -> Path | None:
    """Episode return and survived time against training steps (dots: episodes; line: the
    moving mean of ``WINDOW`` episodes), and the fraction of episodes that failed."""
    steps = np.asarray(curve.steps, dtype=float)
    if steps.size == 0:
        return None
    ret, length = np.asarray(curve.returns), np.asarray(curve.lengths_s)
    failed = np.asarray(curve.failed, dtype=float)
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for a, y, label in ((ax[0], ret, "episode return"), (ax[1], length, "episode length (s)")):
        a.plot(steps, y, ".", ms=3, alpha=0.4, color="tab:gray")
        m = _moving(y, WINDOW)
        a.plot(steps[steps.size - m.size :], m, color="tab:blue", lw=1.5)
        a.set_xlabel("training steps (MPC samples)")
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    m = _moving(failed, WINDOW)
    ax[2].plot(steps[steps.size - m.size :], m, color="tab:red")
    ax[2].set_ylim(0, 1)
    ax[2].set_xlabel("training steps (MPC samples)")
    ax[2].set_ylabel(f"failed episodes (moving mean of {WINDOW})")
    ax[2].grid(alpha=0.3)
    fig.suptitle(f"vertex network training: {steps.size} episodes, {int(steps[-1])} steps")
    return _save(fig, Path(path))


def learning_curves_png(curves: dict[str, object], path: Path) -> Path | None:
    """Several trainings on one figure (one colour per label: vertices and seed): the moving
    mean of the episode return and of the failed fraction against training steps."""
    if not curves:
        return None
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    for label, c in curves.items():
        steps = np.asarray(c.steps, dtype=float)
        if steps.size == 0:
            continue
        for a, y in ((ax[0], np.asarray(c.returns)), (ax[1], np.asarray(c.failed, float))):
            m = _moving(y, WINDOW)
            a.plot(steps[steps.size - m.size :], m, lw=1.5, label=label)
    ax[0].set_ylabel(f"episode return (moving mean of {WINDOW})")
    ax[1].set_ylabel(f"failed episodes (moving mean of {WINDOW})")
    ax[1].set_ylim(0, 1)
    for a in ax:
        a.set_xlabel("training steps (MPC samples, 6.25 ms)")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.suptitle("vertex network trainings (PPO, A1 on random block terrain)")
    return _save(fig, Path(path))
