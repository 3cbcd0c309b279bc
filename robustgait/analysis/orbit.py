"""Periodic orbit of the MPC closed loop (Assumptions 1-2): simulation, then Newton shooting.

The unknown is the SRB state x~_0 at sample 0 (a touchdown), in coordinates that move with
the reference; the footholds at sample 0 follow from it by Raibert's heuristic, so the period
map is ``P: x~_0 -> x~_M`` on R^12. Newton's method uses the exact Jacobian of ``P`` (the
product of the complex-step step Jacobians, :mod:`analysis.jacobians`).

With a re-anchored MPC the closed loop is translation invariant
(:mod:`robustgait.model.invariance`): ``P(x + t) = P(x) + t`` for horizontal translations t, so
the orbit is a relative periodic orbit, ``P(x_0) = x_0 + t`` with a drift t that need not be
zero (the average speed need not equal the command exactly). It is found in the quotient: the
start has zero horizontal position, and the residual and Newton step use the 10 coordinates
without it. ``Orbit.drift_m`` records t.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robustgait.analysis.certify import periodic_product
from robustgait.analysis.jacobians import foothold_lift, step_jacobians
from robustgait.control.mpc import MPCError, MPCSolution
from robustgait.errors import UserError
from robustgait.model.invariance import POSITION_ROWS
from robustgait.model.srb import NX
from robustgait.sim.template import TemplateLoop

#: A QP inequality within this margin of its bound on the orbit counts as active (Assumption 2
#: fails): a margin of rounding size (1e-15 N) must not decide feasibility either way.
ACTIVE_MARGIN_N = 1e-9
# limits beyond which the transient counts as diverged (not a gait any more)
MAX_ABS_ANGLE_RAD = 0.7
MIN_HEIGHT_FRACTION = 0.5
MAX_POSITION_LAG_M = 0.5


class OrbitError(UserError, RuntimeError):
    """No periodic orbit: the message says what diverged and what to change."""


@dataclass(frozen=True)
class Orbit:
    """The gait: augmented states Z (M+1, 16), applied forces U (M, 12), MPC solutions."""

    Z: np.ndarray
    U: np.ndarray
    solutions: list[MPCSolution]
    period_residual: float
    constraint_margin_N: float
    observed_contraction: float
    periods_simulated: int
    newton_residuals: list[float]
    drift_m: np.ndarray  # (2,) horizontal drift per period (zero for absolute tracking)


def _check_sane(loop: TemplateLoop, z: np.ndarray, where: str) -> None:
    x = z[:NX]
    z0 = loop.params.com_height_m
    if not np.all(np.isfinite(z)):
        raise OrbitError(f"closed loop diverged ({where}): state is not finite")
    if np.abs(x[6:9]).max() > MAX_ABS_ANGLE_RAD:
        raise OrbitError(
            f"closed loop diverged ({where}): body angle {np.abs(x[6:9]).max():.2f} rad; "
            "lower gait.raibert_gain_s or the speed, or raise mpc.Q_diag on the angles"
        )
    if x[2] < MIN_HEIGHT_FRACTION * z0:
        raise OrbitError(f"closed loop diverged ({where}): COM height {x[2]:.3f} m")
    if np.abs(x[0:2]).max() > MAX_POSITION_LAG_M:
        raise OrbitError(
            f"closed loop diverged ({where}): COM {np.abs(x[0:2]).max():.2f} m from the "
            "reference (foot placement fights position tracking, trap 9); change "
            "gait.raibert_gain_s"
        )


def period_map(loop: TemplateLoop, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
    """One period from x~_0 with touchdown footholds; returns (Z (M+1,16), U (M,12), sols)."""
    z0 = np.concatenate([x0, loop.footholds(0, x0).reshape(-1)])
    M = loop.M
    Z = np.zeros((M + 1, z0.size))
    U = np.zeros((M, 12))
    Z[0] = z0
    sols = []
    for k in range(M):
        try:
            r = loop.step(k, Z[k])
        except MPCError as exc:
            raise OrbitError(f"closed loop diverged: {exc}") from None
        Z[k + 1], U[k] = r.z_next, r.u
        sols.append(r.mpc)
    return Z, U, sols


def period_map_jacobian(loop: TemplateLoop, Z: np.ndarray, sols: list[MPCSolution]) -> np.ndarray:
    """Exact d z_M / d x~_0 (16 x 12) along one period."""
    A = np.stack([step_jacobians(loop, k, Z[k], sols[k].qp)[0] for k in range(loop.M)])
    return monodromy(loop, A, Z[0, :NX])


def monodromy(loop: TemplateLoop, A_cl: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """d z_M / d x~_0 (16 x 12) from the step Jacobians A_cl (M, 16, 16) of one period that
    starts at x~_0 with its touchdown footholds (the Jacobian of :func:`period_map`)."""
    return periodic_product(A_cl) @ foothold_lift(loop, x0)


def _free_rows(loop: TemplateLoop) -> np.ndarray:
    """The coordinates of x~_0 that shooting solves for (all, or all but the horizontal
    position when the loop is translation invariant)."""
    if loop.mpc.reanchored:
        return np.array([i for i in range(NX) if i not in POSITION_ROWS])
    return np.arange(NX)


def _restart(loop: TemplateLoop, x: np.ndarray) -> np.ndarray:
    """The next period's start: x itself, or x translated to zero horizontal position."""
    x = x.copy()
    if loop.mpc.reanchored:
        x[list(POSITION_ROWS)] = 0.0
    return x


@dataclass(frozen=True)
class OrbitSettings:
    """How the orbit is searched for (Assumption 1) and when it is accepted."""

    max_periods: int  # periods of plain simulation at most
    settle_tol: float  # switch to Newton shooting below this period-to-period change
    period_residual_tol: float  # required ||P(x) - x||_inf
    newton_iters: int  # Newton shooting iterations at most


#: With a neighbour's Jacobian, plain simulation stops at this period-to-period change (or
#: ``settle_tol``, if larger) and quasi-Newton iterations finish: the orbit is still the one the
#: standing start converges to (6 periods and 3 iterations instead of 51 periods and exact
#: Newton on the shipped gait; the shipped search's 120 evaluations are unchanged).
WARM_SETTLE_TOL = 1e-2
#: Quasi-Newton iterations at most; a residual above BROYDEN_GROWTH times the first hands over
#: to exact Newton.
BROYDEN_ITERS = 12
BROYDEN_GROWTH = 2.0
#: Secant pairs from the last periods of the plain simulation (x_{p+1} = P(x_p) gives
#: G(x_p) = x_{p+1} - x_p for free) that update the neighbour's Jacobian before the first step.
SECANT_PAIRS = 4


def _secant_update(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Broyden's (good) rank-one update of B ~ G' so that B s = y."""
    return B + np.outer(y - B @ s, s) / (s @ s)


def _broyden(
    loop: TemplateLoop,
    o: OrbitSettings,
    x: np.ndarray,
    J: np.ndarray,
    free: np.ndarray,
    starts: list[np.ndarray],
    say,
) -> tuple[np.ndarray, list[float]] | None:
    """Shooting on G(x) = P(x) - x with Broyden's (good) method, started from a neighbour's
    period-map Jacobian ``J`` (12 x 12): G' ~ B = J - I, first updated with the secant pairs of
    the simulation's last period ``starts`` (free rows, ending at x), then x <- x - B^-1 G(x)
    and after each step s with change y of G the update B <- B + (y - B s) s^T / (s^T s), so no
    Jacobian is evaluated (superlinear convergence near the orbit). Returns the start and the
    residuals, or None when it does not converge (then exact Newton goes on from ``x``)."""
    B = J[np.ix_(free, free)] - np.eye(free.size)
    G = [b - a for a, b in zip(starts[:-1], starts[1:], strict=True)]  # G(starts[i])
    for i in range(len(G) - 1):
        B = _secant_update(B, starts[i + 1] - starts[i], G[i + 1] - G[i])
    if G:  # the pair (starts[-2], x) once G(x) is known, in the first iteration below
        g_prev, s_prev = G[-1], starts[-1] - starts[-2]
    else:
        g_prev = s_prev = None
    residuals: list[float] = []
    for it in range(BROYDEN_ITERS):
        Z, _U, _s = period_map(loop, x)
        for k in range(0, loop.M + 1, 10):
            _check_sane(loop, Z[k], f"quasi-Newton iteration {it}, sample {k}")
        g = Z[-1, free] - x[free]
        residuals.append(float(np.abs(g).max()))
        if residuals[-1] <= 0.01 * o.period_residual_tol:
            say(f"{it} quasi-Newton iterations, residual {residuals[-1]:.2e}")
            return x, residuals
        if residuals[-1] > BROYDEN_GROWTH * residuals[0]:
            return None
        if g_prev is not None:
            B = _secant_update(B, s_prev, g - g_prev)
        s_prev = -np.linalg.solve(B, g)
        g_prev = g
        x = x.copy()
        x[free] += s_prev
    return None


def _settle(loop: TemplateLoop, o: OrbitSettings, free: np.ndarray, say, tol: float):
    """Plain simulation from the standing start until the period-to-period change is below
    ``tol``; returns the start of the next period, the periods simulated, the observed
    contraction and the last :data:`SECANT_PAIRS` + 1 period starts (free rows; the last is
    the returned start)."""
    x = loop.initial_state()[:NX]
    starts = [x[free]]
    changes: list[float] = []
    p = 0
    for p in range(1, o.max_periods + 1):
        Z, _U, _s = period_map(loop, x)
        for k in range(0, loop.M + 1, 10):
            _check_sane(loop, Z[k], f"period {p}, sample {k}")
        change = float(np.abs(Z[-1, free] - x[free]).max())
        changes.append(change)
        x = _restart(loop, Z[-1, :NX])
        starts = [*starts[-SECANT_PAIRS:], x[free]]
        if change < tol:
            break
        if p >= 30 and change > 0.5 * changes[p - 20]:
            raise OrbitError(
                f"no periodic orbit: the period-to-period change stalls at {change:.2e} after "
                f"{p} periods; change gait.raibert_gain_s or the MPC weights"
            )
    else:
        if changes[-1] > 1e-3:
            raise OrbitError(
                f"no periodic orbit after {o.max_periods} periods (last change "
                f"{changes[-1]:.2e}); raise orbit.max_periods or change the gait"
            )
    say(f"simulated {p} periods, last change {changes[-1]:.2e}")
    # observed contraction: geometric mean ratio of the period-to-period changes at the tail
    tail = [c for c in changes if 1e-12 < c < 1e-3]
    if len(tail) >= 4:
        observed = float((tail[-1] / tail[0]) ** (1.0 / (len(tail) - 1)))
    else:
        observed = float("nan")
    return x, p, observed, starts


def _newton(loop: TemplateLoop, o: OrbitSettings, x: np.ndarray, free: np.ndarray, say):
    """Newton shooting on P(x) - x = 0 with the exact Jacobian; returns the start and the
    residuals."""
    residuals: list[float] = []
    for it in range(o.newton_iters):
        Z, U, sols = period_map(loop, x)
        res = Z[-1, free] - x[free]
        residuals.append(float(np.abs(res).max()))
        say(f"Newton {it}: residual {residuals[-1]:.2e}")
        if residuals[-1] <= 0.01 * o.period_residual_tol:
            break
        J = period_map_jacobian(loop, Z, sols)[np.ix_(free, free)]
        x = x.copy()
        x[free] -= np.linalg.solve(J - np.eye(free.size), res)
    return x, residuals


def find_orbit(
    loop: TemplateLoop,
    o: OrbitSettings,
    progress: Callable[[str], None] | None = None,
    J_guess: np.ndarray | None = None,
) -> Orbit:
    """Simulate to the periodic orbit, refine by Newton shooting, check Assumption 2.

    ``J_guess``, the period map's Jacobian d x~_M / d x~_0 (12 x 12) of a nearby loop (the
    tune stage's neighbouring design), ends the simulation early (:data:`WARM_SETTLE_TOL`)
    and replaces Newton by Broyden's method started from it (:func:`_broyden`); exact Newton
    takes over if that does not converge.
    Either way the orbit is the one the standing start converges to, to
    ``period_residual_tol``; ``observed_contraction`` is then read off fewer periods."""
    say = progress or (lambda _msg: None)
    free = _free_rows(loop)
    tol = o.settle_tol if J_guess is None else max(o.settle_tol, WARM_SETTLE_TOL)
    x, p, observed, starts = _settle(loop, o, free, say, tol)
    warm = None if J_guess is None else _broyden(loop, o, x, J_guess, free, starts, say)
    x, residuals = warm if warm is not None else _newton(loop, o, x, free, say)
    Z, U, sols = period_map(loop, x)
    resid = float(np.abs(Z[-1, free] - Z[0, free]).max())
    if resid > o.period_residual_tol:
        raise OrbitError(
            f"Newton shooting stalled at period residual {resid:.2e} > "
            f"{o.period_residual_tol:.0e}; raise orbit.newton_iters or check the gait"
        )
    margin = min(s.margin_N for s in sols)
    if margin <= ACTIVE_MARGIN_N:
        raise OrbitError(
            f"the orbit touches a QP inequality (margin {margin:.2e} N), so Assumption 2 fails; "
            "raise mpc.friction_mu or lower the speed"
        )
    drift = Z[-1, list(POSITION_ROWS)] - Z[0, list(POSITION_ROWS)]
    return Orbit(Z, U, sols, resid, margin, observed, p, residuals, drift)
