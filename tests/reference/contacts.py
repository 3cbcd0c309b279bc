"""Contact states for :func:`robustgait.sim.contacts.scan_contacts` and its Python form
(``SRBMeasure.foot_forces`` and ``SRBMeasure.ground_touches``)."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np


def tumbling_states(
    model: mujoco.MjModel, seed: int, n_drops: int = 12, steps: int = 60, x_m=(-0.5, 1.5)
) -> Iterator[mujoco.MjData]:
    """Drops of the unactuated robot from random poses onto the scene: every kind of touch.

    Yields the same ``MjData`` after each ``mj_step`` (contacts and forces of that step)."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    for _ in range(n_drops):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[0] = rng.uniform(*x_m)
        data.qpos[1] = rng.uniform(-0.5, 0.5)
        data.qpos[2] = rng.uniform(0.05, 0.3)
        quat = rng.normal(size=4) * np.array([4.0, 1.0, 1.0, 1.0])  # mostly upright, some not
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        data.qpos[7:] += rng.uniform(-0.6, 0.6, 12)
        data.qvel[:] = rng.normal(scale=0.5, size=model.nv)
        for _ in range(steps):
            mujoco.mj_step(model, data)
            yield data
