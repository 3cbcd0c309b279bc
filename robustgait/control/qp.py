"""One small interface to the convex QP backends (daqp, piqp, clarabel).

Problem form::

    minimize    1/2 x' H x + g' x
    subject to  lb <= x <= ub          (simple bounds on every variable)
                G x <= h               (general inequality rows)

Backends return a :class:`QPResult`; a failed solve is a status, never an exception, and the
caller decides what to do (the MPC raises :class:`~robustgait.control.mpc.MPCError`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

Backend = Literal["daqp", "piqp", "clarabel"]
BACKENDS: tuple[Backend, ...] = ("daqp", "piqp", "clarabel")

ACTIVE_TOL = 1e-9  # a constraint counts as active when its multiplier exceeds this


@dataclass(frozen=True)
class QPResult:
    """Outcome of one QP solve."""

    x: np.ndarray
    status: str  # 'optimal' or the backend's word
    active_bounds: np.ndarray  # bool (n,), bound multiplier nonzero (either side)
    active_rows: np.ndarray  # bool (p,), row multiplier nonzero
    solve_time_s: float

    @property
    def ok(self) -> bool:
        return self.status == "optimal"


class QPSolver:
    """Dispatch to one backend.

    For daqp the stacked bounds (``[ub; h]``, ``[lb; -inf]``) are kept between calls made with
    the same ``lb``, ``ub`` and ``h`` objects (the MPC's constant arrays): callers must not
    change those arrays in place between solves.
    """

    def __init__(self, backend: Backend = "daqp") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown QP backend '{backend}'; choose one of {', '.join(BACKENDS)}")
        self.backend = backend
        self._solve = {"daqp": self._solve_daqp, "piqp": _solve_piqp, "clarabel": _solve_clarabel}[
            backend
        ]
        self._bounds: tuple = ()  # (lb, ub, h, bupper, blower) of the last daqp call

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
    ) -> QPResult:
        t0 = time.perf_counter()
        x, status, act_b, act_r = self._solve(H, g, lb, ub, G, h)
        return QPResult(x, status, act_b, act_r, time.perf_counter() - t0)

    def _solve_daqp(self, H, g, lb, ub, G, h):
        b = self._bounds
        if not (b and b[0] is lb and b[1] is ub and b[2] is h):
            bupper = np.concatenate([ub, h])
            blower = np.concatenate([lb, np.full(h.shape[0], -1e30)])
            self._bounds = b = (lb, ub, h, bupper, blower)
        return _solve_daqp(H, g, G, b[3], b[4])


def _solve_daqp(H, g, G, bupper, blower):
    import daqp

    n = H.shape[0]
    x, _f, flag, info = daqp.solve(
        np.ascontiguousarray(H), np.ascontiguousarray(g), np.ascontiguousarray(G), bupper, blower
    )
    lam = np.asarray(info["lam"])
    status = "optimal" if flag == 1 else f"daqp_exitflag_{flag}"
    return np.asarray(x), status, np.abs(lam[:n]) > ACTIVE_TOL, np.abs(lam[n:]) > ACTIVE_TOL


def _solve_piqp(H, g, lb, ub, G, h):
    import piqp

    s = piqp.DenseSolver()
    s.settings.eps_abs = 1e-10
    s.settings.eps_rel = 1e-10
    s.setup(np.asfortranarray(H), g, None, None, np.asfortranarray(G), None, h, lb, ub)
    st = s.solve()
    ok = st == piqp.PIQP_SOLVED
    res = s.result
    z = np.asarray(res.z_u)
    zb = np.asarray(res.z_bu) + np.asarray(res.z_bl)
    scale = max(1.0, float(np.abs(g).max()))
    return (
        np.asarray(res.x).copy(),
        "optimal" if ok else f"piqp_{st}",
        zb > 1e-6 * scale,
        z > 1e-6 * scale,
    )


def _solve_clarabel(H, g, lb, ub, G, h):
    import clarabel
    from scipy import sparse

    n = H.shape[0]
    A = sparse.vstack([sparse.csc_matrix(G), sparse.eye(n), -sparse.eye(n)]).tocsc()
    b = np.concatenate([h, ub, -lb])
    P = sparse.triu(sparse.csc_matrix(H)).tocsc()
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-10
    settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(P, g, A, b, [clarabel.NonnegativeConeT(A.shape[0])], settings)
    sol = solver.solve()
    ok = str(sol.status) == "Solved"
    z = np.asarray(sol.z)
    p = G.shape[0]
    scale = max(1.0, float(np.abs(g).max()))
    act_r = z[:p] > 1e-6 * scale
    act_b = (z[p : p + n] + z[p + n :]) > 1e-6 * scale
    return np.asarray(sol.x), "optimal" if ok else f"clarabel_{sol.status}", act_b, act_r
