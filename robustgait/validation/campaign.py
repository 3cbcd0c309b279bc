"""Campaigns: paired seeded trials on either plant (resumable), their calibration, and the
template's robustness-margin sweeps.

A trial campaign runs every controller of ``validation.laws.CONTROLLERS`` (or the ones asked
for) on the same seeds (a paired design). :func:`run_campaign` loads the records already in
the campaign's :class:`~robustgait.validation.records.RecordStore`, hands the missing
(controller, seed) tasks to an executor (:mod:`robustgait.validation.executors`), which calls
the one trial function :func:`~robustgait.validation.runner.run_trial`, and appends each
returned record once. :func:`calibrate` bisects the magnitude (force, or block height) until
the normal MPC's success lies in a band (default 20-60 %, trap 26), each evaluation a small
resumable campaign of its own.

Margin sweeps run in a process pool over the machine's cores; each task builds its own
template loop, so tasks share nothing but their (picklable) inputs.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, Scenario, canonical_json, one_scenario, without_fields
from robustgait.validation.executors import Executor
from robustgait.validation.metrics import bisect_margin
from robustgait.validation.records import RecordStore
from robustgait.validation.runner import (
    TrialRecord,
    TrialTask,
    magnitude_field,
    raw_term_peak_N,
    run_trial,
    trial_scenario,
)
from robustgait.validation.srb import run_srb_trial
from robustgait.validation.stats import success

MARGIN_TOL_N = 2.0  # bisection of the margin to +-2 N


@dataclass(frozen=True)
class MarginResult:
    """The margin of one controller along one axis; ``max_raw_v_N`` is the largest raw robust
    term over the surviving evaluations (:func:`~robustgait.validation.runner.raw_term_peak_N`)."""

    controller: str
    axis: str
    margin_N: float
    evaluations: list[tuple[float, bool]]
    max_raw_v_N: float = 0.0


def workers() -> int:
    return max(1, os.cpu_count() or 1)


def _margin_task(
    spec: GaitSpec, scenario: Scenario, law: RobustLaw, z0: np.ndarray, axis: str, hi_N: float
) -> MarginResult:
    raw = [0.0]

    def survives(peak: float) -> bool:
        # the push of this evaluation, resolved and validated like a campaign's scenario
        sc = Scenario.model_validate({**scenario.model_dump(), "axis": axis, "peak_N": peak})
        log = run_srb_trial(spec, sc, law, z0)
        if log.survived:
            raw[0] = max(raw[0], raw_term_peak_N(law, log))
        return log.survived

    margin, evals = bisect_margin(survives, 0.0, hi_N, MARGIN_TOL_N)
    return MarginResult(law.name, axis, margin, evals, raw[0])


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


# ---------------------------------------------------------------------------------------
# Paired trial campaigns
CALIBRATION_BAND = (0.2, 0.6)  # the normal MPC's success band of a calibrated campaign
CALIBRATION_MAX_EVALS = 8  # magnitudes tried at most by one calibration
CALIBRATION_MAX_DOUBLINGS = 3  # an easy paper magnitude is doubled at most this often
RESOLUTION = {"max_N": 0.5, "peak_N": 0.5, "terrain_block_height_m": 5e-4}  # bisection stop

OWN_MODEL = "robustgait.sim.a1"  # the campaign key's model of a run without --model
OnRecord = Callable[[TrialRecord | None, dict[tuple[str, int], TrialRecord]], None]


RECORD_CARRIED: dict[str, tuple[str, ...] | None] = {
    "rmpc": None,
    "validate": ("rmpc_vertices",),
}
"""Spec fields (a whole section: None) that decide only the RL-based robust MPC's records,
which carry the digest of the network they ran (the orbit-mean ablation's is its own): a
campaign's key leaves them out, so other weights or the ablation resume a campaign's other
controllers instead of refusing the folder."""


def campaign_spec_sha256(data: dict) -> str:
    """The ``spec_sha256`` of a campaign's key: sha256 of a one-scenario spec dump (the dict of
    ``json.loads(canonical_json(spec))``) without the :data:`RECORD_CARRIED` fields."""
    kept = without_fields(data, RECORD_CARRIED)
    spec_json = json.dumps(kept, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(spec_json.encode()).hexdigest()


@dataclass(frozen=True)
class Plan:
    """One campaign: who runs which seeds at which magnitude, on which plant and model."""

    spec: GaitSpec
    plant: str
    scenario_name: str
    laws: dict[str, RobustLaw]
    z0: np.ndarray
    seeds: list[int]
    magnitude: float
    model_path: str | None = None
    #: sha256 of the MJCF at ``model_path`` (the pipeline reads it), or our own model's name
    model_sha256: str = OWN_MODEL

    @property
    def scenario(self) -> Scenario:
        return self.spec.scenario(self.scenario_name)

    def key(self) -> dict[str, object]:
        """What a campaign folder's records belong to (:class:`RecordStore`)."""
        # the resolved spec without the other scenarios: adding one resumes, not restarts
        data = one_scenario(json.loads(canonical_json(self.spec)), self.scenario_name)
        return {
            "spec_sha256": campaign_spec_sha256(data),
            "plant": self.plant,
            "scenario": self.scenario_name,
            "magnitude_field": magnitude_field(self.scenario),
            "magnitude": self.magnitude,
            "model_sha256": self.model_sha256,
        }

    def tasks(self) -> list[TrialTask]:
        """Seed-major order, so a partial campaign is as paired as it can be."""
        return [
            TrialTask(self.spec, self.plant, sc, name, seed, law, self.z0, self.model_path)
            for seed in self.seeds
            for sc in (trial_scenario(self.spec, self.scenario, seed, self.magnitude),)
            for name, law in self.laws.items()
        ]


def _task_key(plan_tag: str) -> Callable[[TrialTask], str]:
    return lambda t: f"trial-{plan_tag}-{t.controller}-s{t.seed}"


def run_campaign(
    plan: Plan,
    store: RecordStore,
    executor: Executor,
    on_record: OnRecord = lambda _r, _all: None,
) -> dict[tuple[str, int], TrialRecord]:
    """Run the plan's missing trials; return its records (old and new) keyed (controller, seed).

    A record that comes back twice (a retried task whose first attempt also finished) is
    stored and counted once.
    """
    digests = {c: law.digest() for c, law in plan.laws.items()}
    weights = {t.key: t.weights for t in plan.tasks()}
    # records of seeds beyond this plan (an earlier, larger --trials) stay on disk, unused;
    # an RL-based robust MPC's records run with other weights (a retrained network) run
    # again, and so does a record of another law (older records name none)
    loaded = store.load()
    results = {
        k: r
        for k, r in loaded.items()
        if k in weights and r.weights == weights[k] and r.law_sha256 in ("", digests[r.controller])
    }
    stale = {k for k in loaded if k in weights and k not in results}
    other_law = sorted({c for (c, _s), r in loaded.items() if (c, _s) in stale and r.law_sha256})
    for c in other_law:
        n = sum(1 for k in stale if k[0] == c)
        store.warn(f"warning: {n} records of {c} ran another law than today's artifacts give; "
                   "they run again")  # fmt: skip
    on_record(None, results)
    todo = [t for t in plan.tasks() if t.key not in results]
    tag = hashlib.sha256(json.dumps(plan.key(), sort_keys=True).encode()).hexdigest()[:10]
    for rec in executor.map_unordered(run_trial, todo, _task_key(tag)):
        if rec.key in results:
            continue
        store.append(rec, replace=rec.key in stale)
        results[rec.key] = rec
        on_record(rec, results)
    return results


@dataclass(frozen=True)
class Calibration:
    """Where the normal MPC's success falls in ``band``: the evaluations of the bisection."""

    field: str
    paper_magnitude: float
    magnitude: float
    rate: float
    in_band: bool
    band: tuple[float, float]
    seeds: list[int]
    evaluations: list[tuple[float, int, int]] = field(default_factory=list)  # (mag, k, n)

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        d = json.loads(text)
        d["band"] = tuple(d["band"])
        d["evaluations"] = [tuple(e) for e in d["evaluations"]]
        return cls(**d)

    def to_json(self) -> str:
        return json.dumps(
            {
                "field": self.field,
                "paper_magnitude": self.paper_magnitude,
                "magnitude": self.magnitude,
                "rate": self.rate,
                "in_band": self.in_band,
                "band": list(self.band),
                "seeds": self.seeds,
                "evaluations": [list(e) for e in self.evaluations],
            },
            sort_keys=True,
        )


StoreFor = Callable[[float, dict[str, object]], RecordStore]


def calibrate(
    plan: Plan,
    store_for: StoreFor,
    executor: Executor,
    band: tuple[float, float] = CALIBRATION_BAND,
    on_eval: Callable[[float, int, int], None] = lambda _m, _k, _n: None,
    on_record: OnRecord = lambda _r, _all: None,
) -> Calibration:
    """Seeded bisection of the magnitude for the normal MPC's success in ``band``.

    ``plan`` gives the normal law (``plan.laws['normal']``), the calibration seeds and the
    paper's magnitude (``plan.magnitude``). Success falls with the magnitude: from the paper's
    value, a rate above the band doubles it (at most 3 times), a rate below bisects
    [0, paper]; it stops inside the band, at the resolution (0.5 N, 0.5 mm) or after 8
    magnitudes, and returns the magnitude whose rate was closest to the band's centre. Each
    magnitude is a resumable campaign in the record store ``store_for(magnitude, key)``.
    """
    sc_field = magnitude_field(plan.scenario)
    res = RESOLUTION[sc_field]
    normal = {"normal": plan.laws["normal"]}
    lo_band, hi_band = band
    centre = 0.5 * (lo_band + hi_band)
    evals: list[tuple[float, int, int]] = []

    def rate_at(m: float) -> float:
        p = Plan(
            plan.spec,
            plan.plant,
            plan.scenario_name,
            normal,
            plan.z0,
            plan.seeds,
            m,
            plan.model_path,
            plan.model_sha256,
        )
        store = store_for(m, p.key())
        recs = run_campaign(p, store, executor, on_record)
        s = success(r.survived for r in recs.values())
        evals.append((m, s.k, s.n))
        on_eval(m, s.k, s.n)
        return s.rate

    paper = plan.magnitude
    m, r = paper, rate_at(paper)
    lo, hi = 0.0, paper
    doublings = 0
    while not lo_band <= r <= hi_band and len(evals) < CALIBRATION_MAX_EVALS:
        if r > hi_band:
            if m >= hi:  # easier than the band even at the top of the bracket: go higher
                if doublings >= CALIBRATION_MAX_DOUBLINGS:
                    break
                doublings += 1
                lo, hi = m, 2.0 * m
                m = hi
            else:
                lo = m
                m = 0.5 * (lo + hi)
        else:
            hi = m
            m = 0.5 * (lo + hi)
        m = round(m / res) * res
        if hi - lo < 2 * res or any(abs(m - e[0]) < 0.5 * res for e in evals):
            break
        r = rate_at(m)
    best = min(evals, key=lambda e: (abs(e[1] / e[2] - centre), e[0]))
    rate = best[1] / best[2]
    return Calibration(
        sc_field, paper, best[0], rate, lo_band <= rate <= hi_band, band, list(plan.seeds), evals
    )
