"""Numbers a validation reports: drift, recovery time, success intervals, force margins and
force transmission (trap 20)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def recovery_time_s(t: np.ndarray, err: np.ndarray, after_s: float, band: float) -> float:
    """Time after ``after_s`` until |err| stays inside ``band`` for the rest of the run
    (nan if it never does; 0 if it never left)."""
    mask = t >= after_s
    if not mask.any():
        return float("nan")
    tt, ee = t[mask], np.abs(err[mask])
    outside = np.flatnonzero(ee > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == tt.size - 1:
        return float("nan")
    return float(tt[last + 1] - after_s)


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if n <= 0:
        raise ValueError("need at least one trial")
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def bisect_margin(
    survives: Callable[[float], bool], lo: float, hi: float, tol: float = 2.0
) -> tuple[float, list[tuple[float, bool]]]:
    """Largest force (to +-tol) that ``survives``: bisection on [lo, hi].

    Assumes survival at ``lo`` and failure at ``hi`` (checked; if ``hi`` survives it is
    returned, if ``lo`` fails, ``lo`` is returned). Returns the margin and the evaluations.
    """
    evals: list[tuple[float, bool]] = []

    def check(f: float) -> bool:
        ok = survives(f)
        evals.append((f, ok))
        return ok

    if check(hi):
        return hi, evals
    if not check(lo):
        return lo, evals
    while hi - lo > 2 * tol:
        mid = 0.5 * (lo + hi)
        if check(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi), evals


def _slope(desired: np.ndarray, realized: np.ndarray) -> float:
    """Least-squares slope of realized on desired (with intercept); nan if desired is constant."""
    d = desired - desired.mean()
    den = float(d @ d)
    if den <= 0.0 or d.size < 2:
        return float("nan")
    return float(d @ (realized - realized.mean())) / den


def force_transmission(
    f_des: np.ndarray, f_real: np.ndarray, stance: np.ndarray, M: int
) -> dict[str, float]:
    """How much of f_des reaches the ground (trap 20), per axis x, y, z.

    ``raw``: slope of the realized stance forces regressed on the desired ones over the run.
    ``detrended``: the same after subtracting each leg's mean per gait phase (k mod M), i.e.
    the slope of the departures from the periodic pattern, the part a disturbance and the
    robust term create (the raw slope is dominated by the gait's own force pattern).

    Parameters
    ----------
    f_des, f_real : (n, 4, 3)
        Desired and realized forces per MPC sample (N).
    stance : (n, 4) bool
        Scheduled stance legs.
    M : int
        Gait period (samples).
    """
    out: dict[str, float] = {}
    n = f_des.shape[0]
    phase = np.arange(n) % M
    dd = np.zeros_like(f_des)
    dr = np.zeros_like(f_real)
    for p in range(M):
        rows = phase == p
        if rows.any():
            dd[rows] = f_des[rows] - f_des[rows].mean(axis=0)
            dr[rows] = f_real[rows] - f_real[rows].mean(axis=0)
    for a, name in enumerate("xyz"):
        out[f"raw_{name}"] = _slope(f_des[stance][:, a], f_real[stance][:, a])
        out[f"detrended_{name}"] = _slope(dd[stance][:, a], dr[stance][:, a])
    return out
