"""The bound one vertex of the polytope (16) certifies for fixed LMI variables ``(X, L)``.

With ``X, L`` fixed, the smallest bound a vertex admits is given by the maximal solution of a
matrix equation ``Q + Y Q^-1 Y^T = R`` (Engwerda, Ran and Rijkeboer 1993), computed by a
structure-preserving doubling iteration; this is what lets the active set of
:func:`robustgait.analysis.lmi.synthesize` certify the vertices it does not solve over.
"""

from __future__ import annotations

import numpy as np

from robustgait.analysis.lmi.blocks import stack_output, sym
from robustgait.analysis.lmi.records import Norm

#: relative residual of ``Q + Y Q^-1 Y^T = R`` accepted at the end.
SDA_TOL = 1e-14
SDA_MAX_ITER = 100
SDA_RESIDUAL = 1e-9
#: Relative accuracy of the H-infinity vertex bound found by bisection on mu, and the number of
#: factor-4 steps the bracketing may take either way (4^60 ~ 1e36).
HINF_BISECT_RTOL = 1e-7
HINF_BRACKET_STEPS = 60


def sda_max_solution(Y: np.ndarray, R: np.ndarray) -> np.ndarray | None:
    """Maximal positive definite solution of ``Q + Y Q^-1 Y^T = R``, or ``None``.

    Structure-preserving doubling for ``X + A^T X^-1 A = R`` with ``A = Y^T`` (Lin and Xu 2006):
    ``A_{k+1} = A_k W_k^-1 A_k``, ``Q_{k+1} = Q_k - A_k^T W_k^-1 A_k``,
    ``P_{k+1} = P_k + A_k W_k^-1 A_k^T``, ``W_k = Q_k - P_k``, from ``A_0 = A, Q_0 = R, P_0 = 0``;
    ``Q_k`` decreases to the maximal solution, quadratically when it exists with margin. ``None``
    when ``W_k`` loses definiteness (no positive definite solution), or on no convergence.
    """
    Ak, Qk = Y.T.copy(), sym(R)
    Pk = np.zeros_like(Qk)
    for _ in range(SDA_MAX_ITER):
        Wk = Qk - Pk
        try:
            cW = np.linalg.cholesky(Wk)
        except np.linalg.LinAlgError:
            return None
        WiA = np.linalg.solve(cW.T, np.linalg.solve(cW, Ak))
        WiAt = np.linalg.solve(cW.T, np.linalg.solve(cW, Ak.T))
        Qn = sym(Qk - Ak.T @ WiA)
        Pk = sym(Pk + Ak @ WiAt)
        Ak = Ak @ WiA
        step = float(np.linalg.norm(Qn - Qk))
        Qk = Qn
        if not np.all(np.isfinite(Qk)):
            return None
        if step <= SDA_TOL * float(np.linalg.norm(Qk)):
            break
    try:
        np.linalg.cholesky(Qk)
    except np.linalg.LinAlgError:
        return None
    res = float(np.linalg.norm(Qk + Y @ np.linalg.solve(Qk, Y.T) - R))
    if not res <= SDA_RESIDUAL * max(float(np.linalg.norm(R)), 1.0):
        return None
    return Qk


def vertex_bound(
    norm: Norm,
    A: np.ndarray,
    B: np.ndarray,
    E: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    X: np.ndarray,
    L: np.ndarray,
    eps: float,
    *,
    mu_hint: float = np.inf,
    mu_max: float = np.inf,
) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """Smallest bound one vertex certifies for fixed ``(X, L)``, with its ``P`` (and ``W``).

    With ``X, L`` fixed, (19)/(20) at one vertex (reduced forms, margin ``eps``) are feasible in
    ``P`` iff ``Q + Y Q^-1 Y^T <= R`` has a solution ``Q > 0``, where ``Y = A X + B L``,
    ``Z = [C X; D L]`` and, with ``Q = X + X^T - P - eps I`` (H2) or
    ``Q = X + X^T - P - eps I - Z^T Z / (mu - eps)`` (H-infinity),
    ``R = X + X^T - E E^T - 2 eps I`` (H2) or that minus ``Z^T Z / (mu - eps)`` (H-infinity).
    The maximal solution ``Q+`` is the best ``P``; for H2 the bound is
    ``trace(Z Q+^-1 Z^T) + (q + 1) eps`` with ``W = eps I + Z Q+^-1 Z^T``, for H-infinity the
    smallest feasible mu is found by bisection (relative accuracy ``HINF_BISECT_RTOL``).

    Parameters
    ----------
    norm : {'h2', 'hinf'}
    A, B, E, C, D : scaled data of the vertex (``E`` including the disturbance scaling).
    X, L : the shared LMI variables.
    eps : strictness margin.
    mu_hint, mu_max : float
        H-infinity only: where the bisection starts, and above which it gives up (``inf``).

    Returns
    -------
    mu_l, P, W
        ``(inf, None, None)`` when the vertex cannot be certified with this ``(X, L)``;
        ``W`` is ``None`` for H-infinity.
    """
    m = A.shape[0]
    Y = A @ X + B @ L
    Z = stack_output(C, D, X, L)
    q = Z.shape[0]
    H = X + X.T
    R0 = H - E @ E.T - 2.0 * eps * np.eye(m)
    ZtZ = Z.T @ Z
    if norm == "h2":
        Qp = sda_max_solution(Y, R0)
        if Qp is None:
            return float("inf"), None, None
        ZQ = np.linalg.solve(Qp, Z.T)
        W = eps * np.eye(q) + sym(Z @ ZQ)
        P = sym(H - eps * np.eye(m) - Qp)
        return float(np.trace(W)) + eps, P, W

    if not np.any(ZtZ):  # no output: any mu > eps is certified iff the P-part is feasible
        Qp = sda_max_solution(Y, R0)
        if Qp is None:
            return float("inf"), None, None
        return eps, sym(H - eps * np.eye(m) - Qp), None

    def feasible(gamma: float) -> np.ndarray | None:
        return sda_max_solution(Y, R0 - ZtZ / gamma)

    g = mu_hint - eps if np.isfinite(mu_hint) and mu_hint > eps else 1.0
    Qg = feasible(g)
    if Qg is None:  # bracket upwards
        if sda_max_solution(Y, R0) is None:  # infeasible even for mu -> inf (monotone in mu)
            return float("inf"), None, None
        lo = g
        for _ in range(HINF_BRACKET_STEPS):
            lo, g = g, 4.0 * g
            if g + eps > mu_max:
                return float("inf"), None, None
            Qg = feasible(g)
            if Qg is not None:
                break
        if Qg is None:
            return float("inf"), None, None
        hi, Qhi = g, Qg
    else:  # bracket downwards
        hi, Qhi, lo = g, Qg, 0.0
        for _ in range(HINF_BRACKET_STEPS):
            Ql = feasible(hi / 4.0)
            if Ql is None:
                lo = hi / 4.0
                break
            hi, Qhi = hi / 4.0, Ql
    while hi - lo > HINF_BISECT_RTOL * hi:
        mid = 0.5 * (lo + hi)
        Qm = feasible(mid)
        if Qm is None:
            lo = mid
        else:
            hi, Qhi = mid, Qm
    P = sym(H - eps * np.eye(m) - ZtZ / hi - Qhi)
    return hi + eps, P, None
