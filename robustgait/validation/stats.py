"""Statistics of a paired campaign: success with Wilson intervals, McNemar's exact test,
failure tallies and survival against time or distance.

Pure functions of outcomes; no files, no simulation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from robustgait.validation.metrics import wilson_interval

__all__ = [
    "PairedCounts",
    "Success",
    "mcnemar_exact_p",
    "paired_counts",
    "success",
    "survival_curve",
]


@dataclass(frozen=True)
class Success:
    """k successes of n trials, the rate and its 95 % Wilson interval."""

    k: int
    n: int
    rate: float
    ci_low: float
    ci_high: float


def success(outcomes: Iterable[bool]) -> Success:
    ok = [bool(o) for o in outcomes]
    n, k = len(ok), sum(ok)
    if n == 0:
        return Success(0, 0, math.nan, math.nan, math.nan)
    lo, hi = wilson_interval(k, n)
    return Success(k, n, k / n, lo, hi)


def mcnemar_exact_p(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value of b and c discordant pairs.

    Under H0 (both controllers equally likely to survive) the discordant pairs split as a
    Binomial(b + c, 1/2); p = min(1, 2 P[X <= min(b, c)]). No discordant pair gives p = 1.

    .. math:: p = \\min\\left(1, 2 \\sum_{i=0}^{\\min(b,c)} \\binom{b+c}{i} 2^{-(b+c)}\\right)
    """
    if b < 0 or c < 0:
        raise ValueError("counts must be non-negative")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1))
    return min(1.0, 2.0 * tail / 2**n)


@dataclass(frozen=True)
class PairedCounts:
    """A robust controller against the normal MPC on the seeds both have finished."""

    robust: str
    both: int
    only_robust: int
    only_normal: int
    neither: int
    mcnemar_p: float

    @property
    def pairs(self) -> int:
        return self.both + self.only_robust + self.only_normal + self.neither


def paired_counts(robust: str, rob: Mapping[int, bool], normal: Mapping[int, bool]) -> PairedCounts:
    """Paired 2x2 table of survivals by seed, and McNemar's exact p on its discordant cells."""
    seeds = sorted(set(rob) & set(normal))
    both = sum(rob[s] and normal[s] for s in seeds)
    only_r = sum(rob[s] and not normal[s] for s in seeds)
    only_n = sum(normal[s] and not rob[s] for s in seeds)
    neither = len(seeds) - both - only_r - only_n
    return PairedCounts(robust, both, only_r, only_n, neither, mcnemar_exact_p(only_r, only_n))


def survival_curve(
    end: np.ndarray, survived: np.ndarray, grid: np.ndarray, full: float
) -> np.ndarray:
    """Fraction of trials still going at each grid point (Fig. 10: success against distance).

    ``end`` is each trial's distance (or time) at failure; survivors count as reaching ``full``
    and are still going there. A failed trial is going strictly before its failure only, so a
    curve whose every trial failed reaches 0 at the last failure (with ``>=`` it would end at
    1/n when the grid ends at the latest failure).
    """
    ok = np.asarray(survived, dtype=bool)
    end = np.where(ok, full, np.asarray(end, dtype=float))
    if end.size == 0:
        return np.full(grid.shape, np.nan)
    g = grid[:, None]
    return np.where(ok[None, :], end[None, :] >= g, end[None, :] > g).mean(axis=1)
