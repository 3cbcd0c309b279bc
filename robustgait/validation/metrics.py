"""Numbers a validation reports: drift, recovery time, success intervals, force margins."""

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
