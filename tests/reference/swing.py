"""Oracles of the swing kernels (:mod:`robustgait.control.swing`): the general Bézier
evaluation of the swing curve, and its closed form in Python."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import comb

import numpy as np


@dataclass(frozen=True)
class SwingPoint:
    """Position (m), velocity (m/s) and acceleration (m/s²) of a swing foot, each shape (3,)."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


def bezier(control_points: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bézier curve and its first two derivatives with respect to the phase ``s``.

    .. math:: B(s) = \\sum_{i=0}^{n} \\binom{n}{i} s^i (1 - s)^{n-i} P_i

    Parameters
    ----------
    control_points : ndarray, shape (n + 1, d) or (n + 1,)
        Control points :math:`P_0 \\dots P_n`.
    s : float
        Phase in [0, 1] (not clipped here).

    Returns
    -------
    (B, dB/ds, d²B/ds²) : tuple of ndarray, each of shape (d,) (or scalars for 1-D input)
    """
    P = np.asarray(control_points, dtype=float)
    n = P.shape[0] - 1

    def basis(deg: int) -> np.ndarray:
        if deg < 0:
            return np.zeros(0)
        return np.array([comb(deg, i) * s**i * (1.0 - s) ** (deg - i) for i in range(deg + 1)])

    b0 = basis(n) @ P
    d1 = n * np.diff(P, axis=0)  # control points of the derivative curve
    b1 = basis(n - 1) @ d1 if n >= 1 else np.zeros_like(b0)
    d2 = (n - 1) * np.diff(d1, axis=0) if n >= 2 else None
    b2 = basis(n - 2) @ d2 if d2 is not None else np.zeros_like(b0)
    return b0, b1, b2


def _quintic_blend(a: float | np.ndarray, b: float | np.ndarray, s: float):
    """Quintic Bézier with control points (a, a, a, b, b, b): value, d/ds, d²/ds²."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return bezier(np.stack([a, a, a, b, b, b]), s)


def swing_curve(
    p0: np.ndarray,
    p1: np.ndarray,
    apex_height_m: float,
    s: float,
    duration_s: float,
) -> SwingPoint:
    """Swing-foot target at phase ``s`` of a swing from ``p0`` to ``p1``.

    Parameters
    ----------
    p0, p1 : array_like, shape (3,)
        Last and next foothold (world, m).
    apex_height_m : float
        Apex height above the higher of the two footholds (>= 0).
    s : float
        Phase ``t / duration_s``; values outside [0, 1] are clipped (the foot then rests at a
        foothold with zero velocity).
    duration_s : float
        Swing duration (> 0).

    Returns
    -------
    SwingPoint
        Position, velocity and acceleration in world axes.
    """
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0 (got {duration_s}); give the swing time in s")
    if not apex_height_m >= 0:
        raise ValueError(f"apex_height_m must be >= 0 (got {apex_height_m}); e.g. 0.08")
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    s = float(np.clip(s, 0.0, 1.0))
    xy, dxy, ddxy = _quintic_blend(p0[:2], p1[:2], s)
    apex = max(p0[2], p1[2]) + apex_height_m
    if s <= 0.5:  # local phase 2 s: ds_local/ds = 2
        z, dz, ddz = _quintic_blend(p0[2], apex, 2.0 * s)
    else:
        z, dz, ddz = _quintic_blend(apex, p1[2], 2.0 * s - 1.0)
    dz, ddz = 2.0 * dz, 4.0 * ddz
    T = duration_s
    return SwingPoint(
        pos=np.array([xy[0], xy[1], z]),
        vel=np.array([dxy[0], dxy[1], dz]) / T,
        acc=np.array([ddxy[0], ddxy[1], ddz]) / (T * T),
    )


def swing_point(
    p0: Sequence[float], p1: Sequence[float], apex_m: float, s: float, T_s: float, out: np.ndarray
) -> None:
    """:func:`swing_curve` in closed form, written into ``out``.

    ``out`` (3, 3) receives position, velocity and acceleration. The quintic Bézier with
    control points (a, a, a, b, b, b) is ``a + (b - a)(10 s^3 - 15 s^4 + 6 s^5)``; this is the
    same curve (checked by a test) at a fraction of the cost of the general Bézier evaluation,
    which matters at 1 kHz for two legs (pass ``p0``, ``p1`` as lists of floats: scalar
    arithmetic on numpy elements is several times slower).
    """
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    s2 = s * s
    b = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    db = 30.0 * s2 * (1.0 - 2.0 * s + s2) / T_s
    ddb = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (T_s * T_s)
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    apex = max(p0[2], p1[2]) + apex_m
    if s <= 0.5:
        u, a, c, k = 2.0 * s, p0[2], apex, 2.0
    else:
        u, a, c, k = 2.0 * s - 1.0, apex, p1[2], 2.0
    u2 = u * u
    d = c - a
    out[:] = (
        (p0[0] + dx * b, p0[1] + dy * b, a + d * u2 * u * (10.0 - 15.0 * u + 6.0 * u2)),
        (dx * db, dy * db, d * k * 30.0 * u2 * (1.0 - 2.0 * u + u2) / T_s),
        (dx * ddb, dy * ddb, d * k * k * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T_s * T_s)),
    )
