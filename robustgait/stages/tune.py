"""Stage ``tune``: the nominal MPC's own design, chosen by a certified closed-loop norm.

Reads the spec only; writes ``tune.h5`` (docs/design.md §6): every evaluation (design, H2
norm and its channels, speed, margin, spectral radius, feasible or why not) and the chosen
design, which every later stage then uses in place of the spec's (``robustgait.pipeline``).
"""

from __future__ import annotations

import json
import os
import queue
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Protocol

import numpy as np

from robustgait.analysis.tune import Design, Evaluation, design_key, evaluate, search
from robustgait.analysis.tune.evaluate import Neighbours
from robustgait.analysis.tune.search import SearchResult, TuneError
from robustgait.artifacts import Artifact, Group
from robustgait.assemble import (
    apply_design,
    design_of,
    evaluation_context,
    orbit_settings,
    template_loop,
    tune_constraints,
    tune_norm,
    tune_search,
)
from robustgait.control import mpc_kernels
from robustgait.model import srb
from robustgait.spec import GaitSpec

NAME = "tune"
UPSTREAM: tuple[str, ...] = ()
NUMBERS = ("h2", "speed_mps", "speed_error", "margin_N", "rho", "closure", "wall_s")
DESIGN_NUMBERS = ("q_r", "q_v", "q_att", "q_w", "raibert_gain_s", "friction_mu")


class Cache(Protocol):
    """Evaluations by key (``robustgait.pipeline.EvaluationCache``)."""

    def get(self, key: str) -> dict | None: ...

    def put(self, key: str, record: dict) -> None: ...


class _NoCache:
    def get(self, key: str) -> dict | None:
        return None

    def put(self, key: str, record: dict) -> None:
        pass


def evaluator(spec: GaitSpec, cache: Cache) -> Callable[[Design], Evaluation]:
    """design -> Evaluation, through the cache (keyed by the design and its context); each
    evaluation's orbit search starts from the nearest design evaluated before it."""
    context = evaluation_context(spec)
    orbit, norm, c = orbit_settings(spec), tune_norm(spec), tune_constraints(spec)

    def make_loop(d: Design):
        return template_loop(apply_design(spec, d), compiled=True)

    neighbours = Neighbours()

    def run(d: Design) -> Evaluation:
        key = design_key(d, context)
        hit = cache.get(key)
        if hit is not None:
            return Evaluation.from_json(hit)
        e, found = evaluate(d, key, make_loop, orbit, norm, c, neighbours.nearest(d))
        neighbours.add(d, found)
        cache.put(key, e.to_json())
        return e

    return run


def warm_up(first: int = 0) -> None:
    """Compile (or load from numba's cache) the kernels an evaluation uses, in an order that
    starts at group ``first``: two workers that start at once in opposite orders each compile
    about half and load the rest from the other's cache (numba looks there before compiling a
    signature), which halves the first run's compile time (about 6 s to 3 s)."""
    groups = [mpc_kernels.warm_up, srb.warm_up]
    for group in groups[first:] + groups[:first]:
        group()


def _search_one(spec: GaitSpec, ref: str, cache: Cache, say: Callable[[str], None]) -> SearchResult:
    """One reference's search (a worker process of :func:`search_all`)."""
    warm_up(list(spec.tune.references).index(ref) % 2)
    s = replace(tune_search(spec), references=(ref,))
    return search(design_of(spec), s, tune_constraints(spec), evaluator(spec, cache), say)


def search_all(
    spec: GaitSpec, cache: Cache, progress: Callable[[str], None], workers: int | None = None
) -> SearchResult:
    """Every reference's search, one process each (at most one per core), merged in the order
    of ``tune.references``; the result does not depend on the number of processes."""
    refs = list(spec.tune.references)
    workers = min(len(refs), workers or os.cpu_count() or 1)
    if workers <= 1:
        parts = [_search_one(spec, r, cache, progress) for r in refs]
    else:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        with ctx.Manager() as manager, ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            messages = manager.Queue()
            futures = [pool.submit(_search_one, spec, r, cache, messages.put) for r in refs]
            while not all(f.done() for f in futures):
                try:
                    progress(messages.get(timeout=0.5))
                except queue.Empty:
                    pass
            while not messages.empty():
                progress(messages.get())
            parts = [f.result() for f in futures]
    evaluations = [e for p in parts for e in p.evaluations]
    feasible = [e for e in evaluations if e.feasible]
    best = min(feasible, key=lambda e: e.h2) if feasible else None
    return SearchResult(evaluations, best, [p.starts[0] for p in parts])


def chosen_design(art: Artifact) -> Design:
    """The design ``tune.h5`` chose."""
    return Design(**json.loads(art.attrs["chosen_json"]))


def _table(evals: list[Evaluation]) -> Group:
    g = Group()
    g.data = {n: np.array([getattr(e, n) for e in evals], dtype=float) for n in NUMBERS}
    for n in DESIGN_NUMBERS:
        g.data[n] = np.array([getattr(e.design, n) for e in evals], dtype=float)
    g.data["feasible"] = np.array([e.feasible for e in evals], dtype=bool)
    g.data["certified"] = np.array([e.certified for e in evals], dtype=bool)
    for ch in ("velocity", "attitude", "reach", "force"):
        g.data[f"{ch}_sq"] = np.array([e.channels_sq.get(ch, np.nan) for e in evals])
    g.data["reanchored"] = np.array(
        [e.design.position_reference == "reanchored" for e in evals], dtype=bool
    )
    g.attrs["reasons_json"] = json.dumps([e.reason for e in evals])
    g.attrs["keys_json"] = json.dumps([e.key for e in evals])
    g.units = {"h2": "1 (budget-weighted rms per unit w_hat)", "speed_mps": "m/s", "margin_N": "N"}
    return g


def run(
    spec: GaitSpec,
    upstream: dict[str, Artifact],
    progress: Callable[[str], None],
    cache: Cache | None = None,
) -> Group:
    ev = evaluator(spec, cache or _NoCache())
    start = design_of(spec)
    c = tune_constraints(spec)
    if spec.tune.search:
        res = search_all(spec, cache or _NoCache(), progress)
        if res.best is None:
            closest = min(res.evaluations, key=lambda e: e.objective(c))
            raise TuneError(
                f"no feasible design in {len(res.evaluations)} evaluations (closest: "
                f"{closest.design.position_reference}, {closest.reason}); widen the [tune] "
                "bounds, raise tune.max_evaluations or relax the constraints"
            )
        best = res.best
    else:
        e = ev(start)
        res = SearchResult([e], e, [e])
        best = e
        if not e.feasible:
            progress(f"warning: the spec's own design is kept but {e.reason}")
    g = Group()
    g.groups["evaluations"] = _table(res.evaluations)
    g.attrs = {
        "search": spec.tune.search,
        "chosen_json": json.dumps(best.design.as_dict(), sort_keys=True),
        "chosen_h2": best.h2,
        "chosen_feasible": best.feasible,
        "chosen_index": res.evaluations.index(best),
        "start_h2_json": json.dumps(
            {s.design.position_reference: s.h2 for s in res.starts}, sort_keys=True
        ),
        "evaluations": len(res.evaluations),
        "unique_evaluations": len({e.key for e in res.evaluations}),
        "evaluation_wall_s": float(sum(e.wall_s for e in res.evaluations)),
        "objective": "H2 of the normal MPC's periodic closed loop, w -> survival output",
    }
    for n in DESIGN_NUMBERS:
        g.attrs[f"chosen_{n}"] = getattr(best.design, n)
    g.attrs["chosen_position_reference"] = best.design.position_reference
    d0 = start
    progress(
        f"chosen: {best.design.position_reference}, Q r {best.design.q_r:.3g} (start "
        f"{d0.q_r:.3g}), v {best.design.q_v:.3g} ({d0.q_v:.3g}), att {best.design.q_att:.3g} "
        f"({d0.q_att:.3g}), omega {best.design.q_w:.3g} ({d0.q_w:.3g}), k_v "
        f"{best.design.raibert_gain_s:.3g} s, mu {best.design.friction_mu:.3g}; H2 "
        f"{best.h2:.4f}, speed {best.speed_mps:.4f} m/s, margin {best.margin_N:.1f} N, "
        f"rho {best.rho:.3f}"
    )
    return g
