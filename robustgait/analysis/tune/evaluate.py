"""One evaluation of a nominal MPC design: its orbit, exact linearization and certified norm."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from robustgait.analysis.certify.periodic import periodic_product, spectral_radius
from robustgait.analysis.certify.periodic_h2 import periodic_h2, shaped
from robustgait.analysis.jacobians import exact_linearization
from robustgait.analysis.orbit import OrbitError, OrbitSettings, find_orbit, monodromy
from robustgait.analysis.tune.design import VARIABLES, Design
from robustgait.analysis.tune.output import Budgets, channel_shares, survival_output
from robustgait.model.invariance import law_coordinates
from robustgait.model.srb import NX
from robustgait.sim.template import TemplateLoop

#: The penalized objective's weight on a normalized constraint violation.
PENALTY = 10.0
#: The objective of a design without an orbit (or without a finite norm).
NO_ORBIT = 1e3
#: Speeds below this (m/s) are judged against it, so a slow gait's tolerance stays finite.
MIN_REFERENCE_SPEED = 0.05


@dataclass(frozen=True)
class Constraints:
    """What a design must satisfy to be chosen."""

    speed_tolerance: float  # |mean speed - command| / command at most
    min_margin_N: float  # Assumption 2's margin on the orbit at least
    max_rho: float  # periodic spectral radius of the normal MPC's closed loop at most


@dataclass(frozen=True)
class NormSettings:
    """The disturbance and output of the norm."""

    w_scale_N: tuple[float, float, float]  # w = diag(w_scale) w_hat, as in synth
    correlation: float  # a of the shaping filter w+ = a w + sqrt(1 - a^2) w_hat (0: white)
    budgets: Budgets
    hips_xy: np.ndarray  # (4, 2) hips relative to the COM, body axes


@dataclass
class Evaluation:
    """The record of one design: everything ``tune.h5`` stores about it."""

    design: Design
    key: str
    feasible: bool = False
    reason: str = ""
    h2: float = math.inf  # rms of the budget-weighted output per unit w_hat
    channels_sq: dict[str, float] = field(default_factory=dict)
    speed_mps: float = math.nan
    speed_error: float = math.nan  # fraction of the command
    margin_N: float = math.nan
    rho: float = math.nan
    certified: bool = False
    closure: float = math.nan
    wall_s: float = 0.0

    def objective(self, c: Constraints) -> float:
        """The search's objective: the norm, raised by every normalized violation."""
        if not math.isfinite(self.h2):
            return NO_ORBIT
        viol = (
            max(0.0, self.speed_error / c.speed_tolerance - 1.0)
            + max(0.0, (c.min_margin_N - self.margin_N) / c.min_margin_N)
            + max(0.0, (self.rho - c.max_rho) / (1.0 - c.max_rho))
        )
        return self.h2 * (1.0 + PENALTY * viol)

    def to_json(self) -> dict[str, object]:
        d = asdict(self)
        d["design"] = self.design.as_dict()
        return d

    @classmethod
    def from_json(cls, d: dict) -> Evaluation:
        d = dict(d)
        d["design"] = Design(**d["design"])
        return cls(**d)


class Neighbours:
    """The period-map Jacobians of the designs evaluated so far: the next evaluation's orbit
    search uses the one of the nearest design (search vector over every variable, same
    position reference and friction coefficient). Its order of evaluation is the search's,
    so the warm starts, like the search, do not depend on the number of processes."""

    def __init__(self) -> None:
        self._seen: list[tuple[tuple[str, float], np.ndarray, np.ndarray]] = []

    @staticmethod
    def _where(d: Design) -> tuple[tuple[str, float], np.ndarray]:
        return (d.position_reference, d.friction_mu), d.vector(VARIABLES)

    def nearest(self, d: Design) -> np.ndarray | None:
        kind, v = self._where(d)
        near = [(float(np.abs(u - v).max()), g) for k, u, g in self._seen if k == kind]
        return min(near, key=lambda t: t[0])[1] if near else None

    def add(self, d: Design, guess: np.ndarray | None) -> None:
        if guess is not None:
            self._seen.append((*self._where(d), guess))


def _reasons(e: Evaluation, c: Constraints) -> list[str]:
    out = []
    if e.speed_error > c.speed_tolerance:
        out.append(
            f"trots at {e.speed_mps:.4f} m/s, {100 * e.speed_error:.2f} % off the command "
            f"(> {100 * c.speed_tolerance:g} %)"
        )
    if e.margin_N < c.min_margin_N:
        out.append(f"margin {e.margin_N:.2f} N < {c.min_margin_N:g} N (Assumption 2)")
    if e.rho > c.max_rho:
        out.append(f"periodic spectral radius {e.rho:.3f} > {c.max_rho:g}")
    if not e.certified:
        out.append(f"norm not certified (closure {e.closure:.1e})")
    return out


def evaluate(
    design: Design,
    key: str,
    make_loop: Callable[[Design], TemplateLoop],
    orbit: OrbitSettings,
    norm: NormSettings,
    c: Constraints,
    guess: np.ndarray | None = None,
) -> tuple[Evaluation, np.ndarray | None]:
    """Orbit (Assumptions 1-2), exact Jacobians (eq. 9, 28-30, trap 1), the invariant
    coordinates when re-anchored, and the certified periodic H2 norm from w to the
    survival output (:mod:`robustgait.analysis.certify.periodic_h2`).

    ``guess``, a neighbouring design's period-map Jacobian, shortens the orbit search
    (:func:`~robustgait.analysis.orbit.find_orbit`); the evaluation's own (exact, from the
    step Jacobians it computes anyway) is returned beside it for the next design (None
    without an orbit)."""
    t0 = time.perf_counter()
    e = Evaluation(design, key)
    loop = make_loop(design)
    try:
        orb = find_orbit(loop, orbit, J_guess=guess)
    except OrbitError as exc:
        e.reason = f"no orbit: {exc}"
        e.wall_s = time.perf_counter() - t0
        return e, None
    M, dt, v_cmd = loop.M, loop.sched.dt_s, loop.sched.speed_mps
    velocity = np.array([v_cmd, 0.0]) + orb.drift_m / (M * dt)
    e.speed_mps = float(velocity[0])
    e.speed_error = float(np.linalg.norm(velocity - [v_cmd, 0.0]) / max(v_cmd, MIN_REFERENCE_SPEED))
    e.margin_N = float(orb.constraint_margin_N)
    qps = [s.qp for s in orb.solutions]
    lin = exact_linearization(loop, orb.Z, qps)
    found = monodromy(loop, lin.A_cl, orb.Z[0, :NX])[:NX]
    legs = [loop.sched.stance_legs(k) for k in range(M)]
    Cz = survival_output(orb.Z, legs, norm.hips_xy, norm.budgets, lin.D_u)
    try:
        A, _B, E, C, _S, _defect = law_coordinates(loop.mpc.reanchored, lin.A_cl, lin.B, lin.E, Cz)
    except ValueError as exc:
        e.reason = str(exc)
        e.wall_s = time.perf_counter() - t0
        return e, found
    e.rho = spectral_radius(periodic_product(A))
    G = E * np.asarray(norm.w_scale_N)[None, None, :]
    h2 = periodic_h2(*shaped(A, G, C, norm.correlation))
    e.h2 = math.sqrt(h2.norm_sq) if math.isfinite(h2.norm_sq) else math.inf
    e.channels_sq = channel_shares(h2.per_row_sq[: Cz.shape[1]])
    e.certified, e.closure = h2.certified, h2.closure
    reasons = _reasons(e, c)
    e.feasible = not reasons
    e.reason = "; ".join(reasons)
    e.wall_s = time.perf_counter() - t0
    return e, found
