"""The one trial runner of a campaign: picklable task in, small record out.

Every executor (:mod:`robustgait.validation.executors`: the local process pool, Dask) calls
:func:`run_trial` and nothing else, so a trial's outcome depends only on its task: the same
(spec, scenario, controller, seed, magnitude, model) gives a bit-identical record on any
executor, worker count or run (wall time aside).

What the seed picks (the same for every controller: a paired design):

``random_force``
    the force history (:class:`~robustgait.sim.disturbances.RandomForce`);
terrain (``terrain = true``)
    the block heightmap (:class:`~robustgait.sim.terrain.BlockTerrain`); the trial runs until
    the robot has travelled ``terrain_length_m`` at the commanded speed
    (``terrain_length_m / gait.speed_mps``, the paper's 30 m: 60 s at 0.5 m/s) or fails, and
    records the distance travelled;
``push`` (and ``payload_push``)
    the push's gait phase: its start is delayed by a seeded uniform fraction of one gait
    period (the run is lengthened by the same amount).

The magnitude a campaign varies (:func:`magnitude_field`) is the random force's ``max_N``,
the push's ``peak_N`` or the terrain's ``terrain_block_height_m``.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.trial import TrialLog

__all__ = [
    "FALL_WINDOW_S",
    "TrialRecord",
    "TrialTask",
    "magnitude_field",
    "nan_safe",
    "raw_term_peak_N",
    "raw_term_peaks",
    "reason_category",
    "reason_tally",
    "run_trial",
    "trial_scenario",
]

#: The last seconds before a failure, left out of ``max_raw_v_N_before_fall``: there the state
#: leaves the orbit because the robot is falling, and the raw term grows with it (on 5 cm blocks
#: the tuned H2's term stayed at 8-18 N until this window on 11 of 12 maps, then reached
#: 26-223 N; README, Fig. 10 at 5 cm).
FALL_WINDOW_S = 1.0
TRACE_EVERY = 4  # push trials keep the COM y, z trace every 4th MPC sample (40 Hz; Fig. 11)
PUSH_PHASE_SEED_OFFSET = 0x5EED  # the push-phase generator's stream, apart from other draws
OUTCOME_FIELDS = (
    "controller",
    "seed",
    "magnitude",
    "survived",
    "failure_time_s",
    "failure_reason",
    "distance_m",
    "simulated_s",
    "max_abs_y_m",
    "trace_t_s",
    "trace_com_y_m",
    "trace_com_z_m",
    "max_raw_v_N",
    "max_raw_v_N_before_fall",
)


def magnitude_field(sc: Scenario) -> str:
    """The scenario field a campaign calibrates and records as its magnitude."""
    if sc.terrain:
        return "terrain_block_height_m"
    if sc.kind == "random_force":
        return "max_N"
    if sc.kind == "push":
        return "peak_N"
    raise ValueError(
        "a scenario of kind 'none' without terrain has nothing to draw per seed; trials need "
        "a random_force, push or terrain scenario"
    )


def trial_scenario(spec: GaitSpec, sc: Scenario, seed: int, magnitude: float) -> Scenario:
    """The scenario of one trial: the seed and magnitude set, the duration of a terrain run,
    validated (:class:`~robustgait.spec.Scenario`)."""
    upd: dict[str, Any] = {"seed": seed, magnitude_field(sc): magnitude}
    if sc.terrain:
        upd["duration_s"] = sc.terrain_length_m / spec.gait.speed_mps
    elif sc.kind == "push":
        period_s = spec.gait.period_samples * spec.gait.dt_s
        shift = float(np.random.default_rng([seed, PUSH_PHASE_SEED_OFFSET]).uniform(0, period_s))
        upd.update(
            start_s=sc.start_s + shift, end_s=sc.end_s + shift, duration_s=sc.duration_s + shift
        )
    # model_validate, not model_copy: the resolved scenario is checked like any other
    return Scenario.model_validate({**sc.model_dump(), **upd})


@dataclass(frozen=True)
class TrialTask:
    """Everything one trial needs, picklable (sent to process-pool or Dask workers).

    ``scenario`` is the trial's resolved scenario (:func:`trial_scenario`: seed, magnitude and
    duration set, validated); ``law`` the controller's :class:`RobustLaw` (K = 0 for
    'normal'); ``z0`` the template's start on the orbit (``gait.h5`` ``z_aug[0]``; unused on
    the A1); ``model_path`` another A1 MJCF (None: our own model).
    """

    spec: GaitSpec
    plant: str
    scenario: Scenario
    controller: str
    seed: int
    law: RobustLaw
    z0: np.ndarray
    model_path: str | None = None

    @property
    def key(self) -> tuple[str, int]:
        return (self.controller, self.seed)

    @property
    def weights(self) -> str:
        """The vertex network's digest for an RL-based robust MPC, else ''."""
        return "" if self.law.rmpc is None else self.law.rmpc.digest()

    @property
    def law_sha256(self) -> str:
        """The digest of the law as applied (:meth:`RobustLaw.digest`)."""
        return self.law.digest()

    @property
    def magnitude(self) -> float:
        """The campaign's magnitude, as the resolved scenario holds it."""
        return float(getattr(self.scenario, magnitude_field(self.scenario)))


@dataclass(frozen=True)
class TrialRecord:
    """The outcome of one trial, as stored (one JSON file per trial).

    ``distance_m``: forward distance of the COM from start to end (or failure);
    ``trace_*``: the COM's y and z at 40 Hz, push scenarios only (Fig. 11), else empty.
    ``max_raw_v_N``: the largest component of the law's raw term on the stance legs, before the
    size limit, over the samples the law acted on (:func:`raw_term_peak_N`; nan in records
    written before it existed); ``max_raw_v_N_before_fall`` the same without the last
    :data:`FALL_WINDOW_S` before a failure (a survivor's is its ``max_raw_v_N``): what the law
    asked for while the robot walked, not while it fell.
    ``wall_s`` is the only field that differs between identical runs.
    """

    controller: str
    seed: int
    magnitude: float
    survived: bool
    failure_time_s: float
    failure_reason: str
    distance_m: float
    simulated_s: float
    max_abs_y_m: float
    wall_s: float
    trace_t_s: list[float] = field(default_factory=list)
    trace_com_y_m: list[float] = field(default_factory=list)
    trace_com_z_m: list[float] = field(default_factory=list)
    max_raw_v_N: float = math.nan
    max_raw_v_N_before_fall: float = math.nan
    #: sha256 of the vertex network of an RL-based robust MPC (``rmpc2``, ``rmpc3``), else ''
    weights: str = ""
    #: sha256 of the whole law the trial ran (:meth:`RobustLaw.digest`; '' in older records)
    law_sha256: str = ""

    @property
    def key(self) -> tuple[str, int]:
        return (self.controller, self.seed)

    def outcome(self) -> tuple:
        """Every field but the wall time: what determinism promises to reproduce bit for bit."""
        return tuple(nan_safe(getattr(self, f)) for f in OUTCOME_FIELDS)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True, allow_nan=True)

    @classmethod
    def from_json(cls, text: str) -> TrialRecord:
        return cls(**json.loads(text))


def nan_safe(v: Any) -> Any:
    """NaN compares unequal to itself; map it to a marker so outcomes compare as values."""
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, list):
        return tuple(nan_safe(x) for x in v)
    return v


NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
BLOCK_GEOM = re.compile(r"\bblock_\d+\b")  # terrain blocks are named block_0, block_1, ...


def reason_category(reason: str) -> str:
    """A failure reason without its numbers, the group of a tally ('tilt 35° exceeded the 34°
    limit' -> 'tilt #° exceeded the #° limit'; 'block_17' -> 'block')."""
    return NUMBER.sub("#", BLOCK_GEOM.sub("block", reason)) if reason else ""


def _value_range(vals: list[str]) -> str:
    """'lo-hi' of number strings, or one value where they agree at the precision of the
    coarsest (a limit printed as 34° and as 34.4° is one limit)."""
    lo, hi = min(vals, key=float), max(vals, key=float)
    coarse = min(vals, key=lambda v: len(v.partition(".")[2]))
    if float(hi) - float(lo) <= 0.5 * 10.0 ** -len(coarse.partition(".")[2]):
        return coarse
    return f"{lo}-{hi}"


def reason_tally(reasons: Iterable[str]) -> dict[str, int]:
    """The failure reasons ('' = survived, left out) counted by :func:`reason_category`, most
    frequent first, each group named with the range of its numbers where they differ ('tilt
    35-52° exceeded the 34° limit', 'trunk link touched the block')."""
    groups: dict[str, list[list[str]]] = {}
    for r in reasons:
        if r:
            plain = BLOCK_GEOM.sub("block", r)
            groups.setdefault(reason_category(r), []).append(NUMBER.findall(plain))
    out = {}
    for cat, rows in sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0])):
        parts = cat.split("#")
        text = parts[0]
        for i, rest in enumerate(parts[1:]):
            text += _value_range([row[i] for row in rows]) + rest
        out[text] = len(rows)
    return out


def raw_term_peak_N(
    law: RobustLaw, log: TrialLog, law_on_s: float = 0.0, until_s: float = math.inf
) -> float:
    """Largest |component| of the raw robust term K Lambda_k^-1 S (z - z*_k) (eq. 22) on the
    stance legs, before the size limit ``v_max_N``, over the samples from ``law_on_s`` on and
    before ``until_s``.

    The certificate of a saturation-aware synthesis (``synth.sector_min``) covers raw terms up
    to ``v_max_N / sector_min``; this is what the trial's law actually asked for. The state is
    the law's input as logged (``z_aug`` on the template, ``z`` on the A1), at sample k = i
    mod M; only the samples the law acted on count (as many as rows of ``v``).
    """
    t, peaks = _raw_term_samples(law, log, law_on_s)
    return _peak(peaks[t < until_s])


def _raw_term_samples(
    law: RobustLaw, log: TrialLog, law_on_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """(t, peak): the time and the stance legs' largest |raw term| of each sample the law acted
    on from ``law_on_s``, with a finite state (:func:`raw_term_peak_N`)."""
    Z = log.data["z_aug"] if "z_aug" in log.data else log.data["z"]
    t = log.data["t"]
    steps = min(len(log.data["v"]), len(Z))
    mask = np.repeat(law.contact, 3, axis=1)
    times, peaks = [], []
    for i in range(steps):
        if t[i] < law_on_s or not np.all(np.isfinite(Z[i])):
            continue
        k = i % law.M
        times.append(t[i])
        peaks.append(float(np.abs(law.raw(k, Z[i, : law.n]) * mask[k]).max()))
    return np.array(times, dtype=float), np.array(peaks, dtype=float)


def raw_term_peaks(law: RobustLaw, log: TrialLog, law_on_s: float = 0.0) -> tuple[float, float]:
    """(``max_raw_v_N``, ``max_raw_v_N_before_fall``) of a trial (:func:`raw_term_peak_N`; the
    second without the last :data:`FALL_WINDOW_S` before a failure, a survivor's equal), from
    one pass over the log."""
    t, peaks = _raw_term_samples(law, log, law_on_s)
    until_s = math.inf
    if not log.attrs["survived"]:
        until_s = float(log.attrs["failure_time_s"]) - FALL_WINDOW_S
    return _peak(peaks), _peak(peaks[t < until_s])


def _peak(peaks: np.ndarray) -> float:
    """The largest entry, 0 for none (no sample the law acted on)."""
    return float(peaks.max()) if peaks.size else 0.0


def run_trial(task: TrialTask) -> TrialRecord:
    """Run one trial of ``task`` on its plant and return its record (never raises for a fall:
    a failure is an outcome)."""
    spec, sc = task.spec, task.scenario
    wall0 = time.perf_counter()
    if task.plant == "srb":
        from robustgait.validation.srb import run_srb_trial

        log = run_srb_trial(spec, sc, task.law, task.z0)
        t, com = log.data["t"], log.data["x"][:, 0:3]
        simulated = float(log.attrs["duration_s"])
        law_on_s = 0.0
    else:
        from robustgait.assemble import layered_config
        from robustgait.validation.a1 import run_a1_trial

        # A campaign keeps outcomes only: the per-tick diagnostics (WBC q̈, no-slip residual,
        # transmission probe) change no control (tests/test_layered.py) and are off here.
        config = replace(layered_config(spec), diagnostics=False)
        log = run_a1_trial(spec, sc, task.law, model_path=task.model_path, config=config)
        t, com = log.data["t"], log.data["com"]
        simulated = float(log.attrs["simulated_s"])
        law_on_s = spec.a1.law_start_s
    wall = time.perf_counter() - wall0
    a = log.attrs
    peak, before_fall = raw_term_peaks(task.law, log, law_on_s)
    trace: dict[str, list[float]] = {}
    if sc.kind == "push" and t.size:
        trace = {
            "trace_t_s": t[::TRACE_EVERY].tolist(),
            "trace_com_y_m": com[::TRACE_EVERY, 1].tolist(),
            "trace_com_z_m": com[::TRACE_EVERY, 2].tolist(),
        }
    return TrialRecord(
        controller=task.controller,
        seed=task.seed,
        magnitude=float(task.magnitude),
        survived=bool(a["survived"]),
        failure_time_s=float(a["failure_time_s"]),
        failure_reason=str(a["failure_reason"]),
        distance_m=float(com[-1, 0] - com[0, 0]) if t.size else 0.0,
        simulated_s=simulated,
        max_abs_y_m=float(a["max_abs_y_m"]),
        wall_s=wall,
        **trace,
        max_raw_v_N=peak,
        max_raw_v_N_before_fall=before_fall,
        weights=task.weights,
        law_sha256=task.law_sha256,
    )
