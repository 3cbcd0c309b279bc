"""The ``tune`` stage's search: bounded Nelder-Mead per position reference, every evaluation
through one (cached) callable, the best feasible design chosen."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from robustgait.analysis.tune.design import VARIABLES, Design
from robustgait.analysis.tune.evaluate import Constraints, Evaluation
from robustgait.errors import UserError


class TuneError(UserError, RuntimeError):
    """No feasible design: the message names the closest one and what it violates."""


@dataclass(frozen=True)
class SearchSettings:
    """Which references are searched, how long, and within which bounds."""

    references: tuple[str, ...]
    max_evaluations: int  # per reference, the start included
    bounds: dict[str, tuple[float, float]]  # per entry of VARIABLES
    steps: dict[str, float]  # the initial simplex's edge per variable
    xatol: float  # Nelder-Mead's tolerance on the (log10) vector
    fixed: tuple[str, ...] = ()  # entries of VARIABLES held at the start's value


@dataclass(frozen=True)
class SearchResult:
    evaluations: list[Evaluation]  # in the order they were asked for (cache hits included)
    best: Evaluation | None  # the feasible design of least norm, or None
    starts: list[Evaluation]  # the start design of each reference


def _simplex(x0: np.ndarray, names: tuple[str, ...], s: SearchSettings) -> np.ndarray:
    lo = np.array([s.bounds[n][0] for n in names])
    hi = np.array([s.bounds[n][1] for n in names])
    pts = [x0]
    for i, n in enumerate(names):
        x = x0.copy()
        x[i] += s.steps[n]
        if x[i] > hi[i]:
            x[i] = x0[i] - s.steps[n]
        pts.append(np.clip(x, lo, hi))
    return np.array(pts)


def search(
    start: Design,
    s: SearchSettings,
    c: Constraints,
    evaluate: Callable[[Design], Evaluation],
    progress: Callable[[str], None] = lambda _m: None,
) -> SearchResult:
    """Minimize the penalized norm (:meth:`Evaluation.objective`) from ``start`` for each
    reference of ``s``; return every evaluation and the best feasible one."""
    unknown = set(VARIABLES) - set(s.bounds)
    if unknown:
        raise ValueError(f"no bounds for {sorted(unknown)}")
    evaluations: list[Evaluation] = []
    starts: list[Evaluation] = []
    for ref in s.references:
        d0 = replace(start, position_reference=ref)
        names = d0.free(s.fixed)
        lo = np.array([s.bounds[n][0] for n in names])
        hi = np.array([s.bounds[n][1] for n in names])
        x0 = np.clip(d0.vector(names), lo, hi)
        d0 = d0.with_vector(x0, names)
        count = 0

        def fun(x: np.ndarray, d0: Design = d0, ref: str = ref, lo=lo, hi=hi, names=names) -> float:
            nonlocal count
            e = evaluate(d0.with_vector(np.clip(x, lo, hi), names))
            evaluations.append(e)
            count += 1
            tag = "feasible" if e.feasible else (e.reason.split(";")[0] or "infeasible")
            progress(f"{ref} {count:3d}: H2 {e.h2:.4f}  ({tag})")
            return e.objective(c)

        first = fun(x0)
        starts.append(evaluations[-1])
        if s.max_evaluations > 1 and first < 1e3 and names:
            minimize(
                fun,
                x0,
                method="Nelder-Mead",
                bounds=list(zip(lo, hi, strict=True)),
                options={
                    "maxfev": s.max_evaluations - 1,
                    "initial_simplex": _simplex(x0, names, s),
                    "xatol": s.xatol,
                    "fatol": 1e-4,
                },
            )
    feasible = [e for e in evaluations if e.feasible]
    best = min(feasible, key=lambda e: e.h2) if feasible else None
    return SearchResult(evaluations, best, starts)
