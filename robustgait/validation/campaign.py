"""Campaigns on the template: single runs, robustness-margin sweeps and seeded trial batches.

Sweeps and batches run in a process pool over the machine's cores. Each task builds its own
template loop, so tasks share nothing but their (picklable) inputs.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.metrics import bisect_margin
from robustgait.validation.srb import run_srb_trial

MARGIN_TOL_N = 2.0  # issue 3: bisection to +-2 N


@dataclass(frozen=True)
class MarginResult:
    controller: str
    axis: str
    margin_N: float
    evaluations: list[tuple[float, bool]]


@dataclass(frozen=True)
class TrialOutcome:
    controller: str
    seed: int
    survived: bool
    failure_time_s: float
    failure_reason: str
    max_abs_y_m: float


def workers() -> int:
    return max(1, os.cpu_count() or 1)


def _margin_task(
    spec: GaitSpec, scenario: Scenario, law: RobustLaw, z0: np.ndarray, axis: str, hi_N: float
) -> MarginResult:
    sc = scenario.model_copy(update={"axis": axis})

    def survives(peak: float) -> bool:
        return run_srb_trial(spec, sc, law, z0, peak_N=peak).survived

    margin, evals = bisect_margin(survives, 0.0, hi_N, MARGIN_TOL_N)
    return MarginResult(law.name, axis, margin, evals)


def margin_sweep(
    spec: GaitSpec,
    scenario: Scenario,
    laws: dict[str, RobustLaw],
    z0: np.ndarray,
    hi_N: float,
    on_done: Callable[[MarginResult], None] = lambda _r: None,
) -> list[MarginResult]:
    """Largest survivable push peak (to +-2 N) for each controller and axis x, y."""
    tasks = [(law, axis) for law in laws.values() for axis in ("x", "y")]
    out = []
    with ProcessPoolExecutor(max_workers=workers()) as pool:
        futs = [pool.submit(_margin_task, spec, scenario, law, z0, ax, hi_N) for law, ax in tasks]
        for f in as_completed(futs):
            r = f.result()
            on_done(r)
            out.append(r)
    order = {(law.name, ax): i for i, (law, ax) in enumerate(tasks)}
    return sorted(out, key=lambda r: order[(r.controller, r.axis)])


def _trial_task(
    spec: GaitSpec, scenario: Scenario, law: RobustLaw, z0: np.ndarray, seed: int
) -> TrialOutcome:
    sc = scenario.model_copy(update={"seed": seed})
    log = run_srb_trial(spec, sc, law, z0)
    a = log.attrs
    return TrialOutcome(
        law.name,
        seed,
        bool(a["survived"]),
        float(a["failure_time_s"]),
        a["failure_reason"],
        float(a["max_abs_y_m"]),
    )


def trial_batch(
    spec: GaitSpec,
    scenario: Scenario,
    laws: dict[str, RobustLaw],
    z0: np.ndarray,
    seeds: list[int],
) -> Iterator[TrialOutcome]:
    """Seeded trials for every controller (paired: the same seeds for each), as completed."""
    with ProcessPoolExecutor(max_workers=workers()) as pool:
        futs = [
            pool.submit(_trial_task, spec, scenario, law, z0, s)
            for s in seeds
            for law in laws.values()
        ]
        for f in as_completed(futs):
            yield f.result()
