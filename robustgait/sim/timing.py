"""Honest wall-time accounting of the full-order loop, and the bare-step yardstick.

The machine is shared and its speed varies by tens of percent from minute to minute, so the
figures that count are ratios to a bare ``mj_step`` on the same model and states, measured in
the same process and run (:func:`bare_step_times_s`).

:class:`LoopTimer` sums the wall time of each component of the loop over a run, and keeps
per-call samples of the two QPs for medians:

========================  ====================================================================
``physics``               ``mj_step1`` + ``mj_step2``
``mpc_qp``                ``ConvexMPC.solve``: condensed build (eq. 5) + daqp solve, per call
``mpc_other``             the rest of an MPC sample: measurement, robust law, swing and base
                          plans (``LayeredLoop._mpc_update`` minus ``mpc_qp``)
``wbc_targets``           the WBC targets at the tick (base plan, swing curves)
``wbc_build``             assembly of the WBC QP (kinematics, Jacobians, D⁻¹ solves)
``wbc_solve``             the WBC QP solve
``wbc_output``            the WBC's output record and its opt-in diagnostics (q̈, no-slip)
``probe``                 the opt-in force-transmission probe (trap 20)
``contact_forces``        one pass over the contacts after ``mj_step2``: the feet's forces and
                          the fall criterion's non-foot touches
``disturbance``           the disturbance force on the COM
``logging``               the validation's recorder (per sample and per tick)
``checks``                the validation's failure checks
========================  ====================================================================
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

__all__ = [
    "COMPONENTS",
    "DEADLINE_S",
    "LoopStats",
    "LoopTimer",
    "bare_step_times_s",
    "deadline_misses",
    "timing_attrs",
]

DEADLINE_S = 1e-3  # one WBC period: a tick whose control computation is longer misses it

COMPONENTS: tuple[str, ...] = (
    "physics",
    "mpc_qp",
    "mpc_other",
    "wbc_targets",
    "wbc_build",
    "wbc_solve",
    "wbc_output",
    "probe",
    "contact_forces",
    "disturbance",
    "logging",
    "checks",
)
_INDEX = {name: i for i, name in enumerate(COMPONENTS)}


class LoopTimer:
    """Per-component wall-time totals of a run (seconds) and per-call samples of the QPs.

    ``add(i, t0)`` adds ``perf_counter() - t0`` to component ``i`` (an index of
    :data:`COMPONENTS`; the class attributes below name them) and returns the new time, so
    consecutive sections chain without extra clock reads.
    """

    PHYSICS, MPC_QP, MPC_OTHER, WBC_TARGETS, WBC_BUILD, WBC_SOLVE, WBC_OUTPUT = range(7)
    PROBE, CONTACT_FORCES, DISTURBANCE, LOGGING, CHECKS = range(7, 12)

    def __init__(self) -> None:
        self.total_s = [0.0] * len(COMPONENTS)
        self.mpc_qp_s: list[float] = []  # per MPC call: build + solve
        self.mpc_sample_s: list[float] = []  # per MPC call: the whole sample's update
        self.wbc_s: list[float] = []  # per tick: WBC build + solve
        self.tick_s: list[float] = []  # per tick: control (MPC if due, targets, WBC)

    def add(self, i: int, t0: float) -> float:
        t = time.perf_counter()
        self.total_s[i] += t - t0
        return t

    def totals(self) -> dict[str, float]:
        return dict(zip(COMPONENTS, self.total_s, strict=True))


@dataclass
class LoopStats:
    """Counters, probe results and the wall-time accounting of a run of the layered loop."""

    timer: LoopTimer = field(default_factory=LoopTimer)
    projections: int = 0
    probe_slopes: list[np.ndarray] = field(default_factory=list)  # (6,) per probe

    @property
    def mpc_times_s(self) -> list[float]:
        """Per MPC call: the QP's build + solve (not the rest of the sample)."""
        return self.timer.mpc_qp_s

    @property
    def wbc_times_s(self) -> list[float]:
        return self.timer.wbc_s

    @property
    def tick_times_s(self) -> list[float]:
        return self.timer.tick_s


def deadline_misses(tick_times_s: list[float]) -> int:
    """Ticks whose control computation (MPC if due, targets, WBC) exceeded 1 ms."""
    return int(np.sum(np.asarray(tick_times_s) > DEADLINE_S))


def _median_us(samples: list[float]) -> float:
    return float(np.median(samples)) * 1e6 if samples else float("nan")


def timing_attrs(timer: LoopTimer, simulated_s: float) -> dict[str, float]:
    """Artifact attributes: µs per simulated ms of every component, QP medians (µs)."""
    ms = simulated_s * 1e3
    out = {
        f"time_us_per_ms_{name}": (t * 1e6 / ms if ms > 0 else float("nan"))
        for name, t in timer.totals().items()
    }
    out["mpc_qp_time_median_us"] = _median_us(timer.mpc_qp_s)
    out["mpc_sample_time_median_us"] = _median_us(timer.mpc_sample_s)
    out["wbc_build_solve_time_median_us"] = _median_us(timer.wbc_s)
    return out


def bare_step_times_s(
    model: mujoco.MjModel, states: np.ndarray, ctrls: np.ndarray, steps_per_state: int = 6
) -> np.ndarray:
    """Wall time (s) of each bare ``mj_step`` from recorded states, nothing else in the loop.

    ``states`` (n, k) are ``mjSTATE_FULLPHYSICS`` vectors and ``ctrls`` (n, nu) the controls
    applied then; from each, ``steps_per_state`` steps are taken with the control held (the
    same contacts and cache behaviour as in the run, none of the controller's work).
    """
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(len(states) * steps_per_state)
    i = 0
    for state, ctrl in zip(states, ctrls, strict=True):
        mujoco.mj_setState(model, data, state, spec)
        data.ctrl[:] = ctrl
        mujoco.mj_forward(model, data)
        for _ in range(steps_per_state):
            t0 = time.perf_counter()
            mujoco.mj_step(model, data)
            out[i] = time.perf_counter() - t0
            i += 1
    return out
