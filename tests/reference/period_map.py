"""The template's period map with a law, by central differences of the trial runner: the
independent check that a law applies the loop it was designed for."""

from __future__ import annotations

import numpy as np


def template_period_map(spec, law, h: float = 1e-6) -> np.ndarray:
    """d z_M / d z_0 (n, n) of run_srb_trial from the orbit's z*_0, no force."""
    from robustgait.spec import Scenario
    from robustgait.validation.srb import run_srb_trial

    M = law.M
    scenario = Scenario(kind="none", duration_s=M * spec.gait.dt_s)
    z_star = law.Z_star[0]
    cols = []
    for j in range(z_star.size):
        e = np.zeros(z_star.size)
        e[j] = h
        ends = [run_srb_trial(spec, scenario, law, z_star + s * e).data["z_aug"][M]
                for s in (1, -1)]  # fmt: skip
        cols.append((ends[0] - ends[1]) / (2 * h))
    return np.stack(cols, axis=1)
