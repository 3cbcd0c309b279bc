"""Bézier swing-foot curves (paper §V: swing feet on Bézier polynomials between footholds).

A swing runs from the last foothold ``p0`` to the next one ``p1`` in ``duration_s``. With the
phase ``s = t / duration_s`` in [0, 1]:

* horizontally (x, y) it follows the quintic Bézier curve with control points
  ``p0, p0, p0, p1, p1, p1``, i.e. ``p0 + (p1 - p0) (10 s^3 - 15 s^4 + 6 s^5)``: zero velocity and
  zero acceleration at lift-off and touchdown;
* vertically it rises from ``z0`` to the apex ``max(z0, z1) + apex_height_m`` over the first half
  and descends to ``z1`` over the second, each half the same quintic Bézier in its own local phase.
  The apex is reached at ``s = 1/2`` with zero vertical velocity and acceleration, so the curve is
  twice continuously differentiable and the apex clears a step of either sign by
  ``apex_height_m``.

Velocities and accelerations are with respect to time (m/s, m/s²), ready for the whole-body
controller's swing-foot outputs (eq. 32–33).
"""

from __future__ import annotations

import numpy as np

from robustgait.jit import kernel

__all__ = ["base_swing_targets", "swing_point_into"]


@kernel
def swing_point_into(p, s, apex_m, T_s, out, leg):  # fmt: skip
    """The swing curve of this module's docstring in closed form, for p = (p0, p1) (2, 3):
    position, velocity and acceleration into ``out[:, leg]`` of the (3, 4, 3) swing buffer.

    The quintic Bézier with control points (a, a, a, b, b, b) is
    ``a + (b - a)(10 s^3 - 15 s^4 + 6 s^5)``; the general Bézier evaluation it equals lives
    with the tests (``tests/reference/swing.py``)."""
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    s2 = s * s
    b = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    db = 30.0 * s2 * (1.0 - 2.0 * s + s2) / T_s
    ddb = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (T_s * T_s)
    dx, dy = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1]
    apex = max(p[0, 2], p[1, 2]) + apex_m
    if s <= 0.5:
        u, a, c, k = 2.0 * s, p[0, 2], apex, 2.0
    else:
        u, a, c, k = 2.0 * s - 1.0, apex, p[1, 2], 2.0
    u2 = u * u
    d = c - a
    out[0, leg, 0] = p[0, 0] + dx * b
    out[0, leg, 1] = p[0, 1] + dy * b
    out[0, leg, 2] = a + d * u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
    out[1, leg, 0] = dx * db
    out[1, leg, 1] = dy * db
    out[1, leg, 2] = d * k * 30.0 * u2 * (1.0 - 2.0 * u + u2) / T_s
    out[2, leg, 0] = dx * ddb
    out[2, leg, 1] = dy * ddb
    out[2, leg, 2] = d * k * k * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T_s * T_s)


@kernel
def base_swing_targets(t_s, plan, swing, apex_m, base_out, swing_out, f_des, f_out, st, st_out):
    """All WBC targets of one tick from the interval's packed plan.

    ``plan`` (4, 18): t0 in ``plan[3, 0]``, then P0, P1, P2 of the base plan as rows 0–2:
    ``base_out = P0 + tau (P1 + tau P2)`` with ``tau = t - t0``. ``swing`` (4, 8): per leg
    ``(p0, p1, t_lift-off, t_touchdown)``, a NaN lift-off time for a leg not in swing; each
    swing leg's (pos, vel, acc) goes to ``swing_out[:, leg]`` (:func:`swing_point_into`).
    ``f_des`` (4, 3) and the stance mask ``st`` are copied to ``f_out`` and ``st_out``.
    """
    tau = t_s - plan[3, 0]
    for i in range(18):
        base_out[i] = plan[0, i] + tau * (plan[1, i] + tau * plan[2, i])
    for leg in range(4):
        st_out[leg] = st[leg]
        for i in range(3):
            f_out[leg, i] = f_des[leg, i]
        t_lo = swing[leg, 6]
        if t_lo == t_lo:
            T = swing[leg, 7] - t_lo
            swing_point_into(swing[leg, 0:6].reshape(2, 3), (t_s - t_lo) / T, apex_m, T,
                         swing_out, leg)  # fmt: skip


def warm_up() -> None:
    """Compile (or load from the cache) :func:`base_swing_targets` for the loop's types."""
    swing = np.full((4, 8), np.nan)
    swing[0] = (0, 0, 0, 1, 0, 0, 0.0, 0.2)
    st = np.ones(4, dtype=np.bool_)
    tb, ts, f43 = np.zeros(18), np.zeros((3, 4, 3)), np.zeros((4, 3))
    base_swing_targets(0.1, np.zeros((4, 18)), swing, 0.08, tb, ts, f43, f43.copy(), st, st.copy())
