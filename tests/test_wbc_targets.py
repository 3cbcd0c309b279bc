"""The WBC's compiled targets and packed records equal the Python they replace.

Same control means the same bits: the kernels repeat the scalar arithmetic of
:func:`tests.reference.swing.swing_point` and of the base plan's quadratic, so the
comparisons here are exact. (The orientation error,
``robustgait.model.rotations.rotation_error``, is checked
against the log map in ``tests/test_wbc.py``.)
"""

from __future__ import annotations

import numpy as np

from robustgait.control.swing import base_swing_targets
from robustgait.control.wbc import WBCTargets
from tests.reference.swing import swing_point


def test_targets_kernel_is_the_python_arithmetic() -> None:
    rng = np.random.default_rng(11)
    P0, P1, P2 = rng.normal(size=(3, 18))
    t0, apex, T = 0.4375, 0.08, 0.1875
    plan = np.zeros((4, 18))
    plan[0], plan[1], plan[2], plan[3, 0] = P0, P1, P2, t0
    p0 = [[0.18, -0.13, 0.02], [-0.2, 0.13, 0.021]]
    p1 = [[0.23, -0.12, 0.019], [-0.15, 0.12, 0.02]]
    swing = np.full((4, 8), np.nan)
    legs = (0, 3)
    for k, leg in enumerate(legs):
        swing[leg] = (*p0[k], *p1[k], t0, t0 + T)
    f_des, stance = rng.normal(size=(4, 3)), np.array([False, True, True, False])
    tg = WBCTargets.packed()
    for t_s in (t0, t0 + 0.001, t0 + 0.09, t0 + 0.12, t0 + T, t0 + T + 0.003):
        base_swing_targets(
            t_s, plan, swing, apex, tg.base_buffer, tg.swing_buffer, f_des, tg.f_des, stance,
            tg.stance,
        )  # fmt: skip
        tau = t_s - t0
        assert np.array_equal(tg.base_buffer, P0 + tau * (P1 + tau * P2))
        for k, leg in enumerate(legs):
            out = np.zeros((3, 3))
            swing_point(p0[k], p1[k], apex, (t_s - t0) / T, T, out)
            assert np.array_equal(tg.swing_buffer[:, leg], out)
        assert np.array_equal(tg.f_des, f_des) and np.array_equal(tg.stance, stance)


def test_every_record_is_packed() -> None:
    """The base and swing fields are views of two buffers, also after ``replace``."""
    from dataclasses import replace

    tg = WBCTargets(np.ones(4, bool), np.zeros((4, 3)), [1.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    for rec in (tg, replace(tg, base_omega=[0.0, 0.0, 1.0])):
        assert np.shares_memory(rec.base_pos, rec.base_buffer)
        assert np.shares_memory(rec.swing_acc, rec.swing_buffer)
        np.testing.assert_array_equal(rec.base_buffer[0:3], [1.0, 2.0, 3.0])
        np.testing.assert_array_equal(rec.base_buffer[9:12], [0.1, 0.2, 0.3])
    rec.swing_vel[2] = 5.0
    assert np.all(rec.swing_buffer[1, 2] == 5.0)
    assert rec.base_buffer[14] == 1.0 and not np.shares_memory(rec.base_buffer, tg.base_buffer)
