"""Closed-loop H2 and H-infinity norms (eq. 18) of the vertices of (16) and of every sample k.

The closed loop of a vertex (or of a frozen sample k) is
``xbar+ = (Abar + Bbar K) xbar + Ebar diag(w_scale) w_hat``, ``z = [Cbar; W_v K] xbar``; all
norms are returned *squared*, as in Theorem 3 (``||T||^2 < mu``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.optimize import minimize_scalar

from robustgait.analysis.certify.periodic import spectral_radius

Norm = Literal["h2", "hinf"]

#: Default number of frequencies of the H-infinity sweep on [0, pi] (before refinement). The
#: angles of A's eigenvalues are always added, so lightly damped peaks are bracketed anyway.
HINF_GRID = 1024
#: Number of the largest local maxima of the grid that are refined by a bounded scalar search.
HINF_N_REFINE = 6
#: Absolute frequency tolerance (rad/sample) of the refinement.
HINF_XATOL = 1e-12


def _check_system(A, E, C, D):
    A = np.atleast_2d(np.asarray(A, dtype=float))
    E = np.asarray(E, dtype=float).reshape(A.shape[0], -1)
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got {A.shape}")
    if D is None:
        D = np.zeros((C.shape[0], E.shape[1]))
    else:
        D = np.asarray(D, dtype=float).reshape(C.shape[0], E.shape[1])
    return A, E, C, D


def h2_norm_sq(A: np.ndarray, E: np.ndarray, C: np.ndarray, D: np.ndarray | None = None) -> float:
    """Squared H2 norm of the discrete system ``x+ = A x + E w, z = C x + D w``.

    ``||T||_2^2 = trace(D D^T) + trace(C G C^T)`` with the controllability Gramian
    ``G = A G A^T + E E^T`` (eq. 18, first line, evaluated through its Lyapunov form). The closed
    loops of this package have no feedthrough from w (``D = None``); it is accepted for generality.

    Parameters
    ----------
    A, E, C : ndarray
        State (n, n), disturbance (n, nw) and output (nz, n) matrices.
    D : ndarray, optional
        Feedthrough (nz, nw) from w to z; zero when omitted.

    Returns
    -------
    float
        The squared norm, ``inf`` if ``rho(A) >= 1``.
    """
    A, E, C, D = _check_system(A, E, C, D)
    if spectral_radius(A) >= 1.0:
        return float("inf")
    G = solve_discrete_lyapunov(A, E @ E.T)
    G = 0.5 * (G + G.T)
    val = float(np.trace(C @ G @ C.T) + np.sum(D * D))
    return max(val, 0.0)


def _sigma_max_sq(A, E, C, D, omegas: np.ndarray) -> np.ndarray:
    """Largest squared singular value of ``C (e^{jw} I - A)^{-1} E + D`` at each frequency."""
    n = A.shape[0]
    z = np.exp(1j * np.asarray(omegas, dtype=float))
    M = z[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(E.astype(complex), (z.size, *E.shape)))
    T = C[None] @ X + D[None]
    s = np.linalg.svd(T, compute_uv=False)
    return s[:, 0] ** 2


def hinf_norm_sq(
    A: np.ndarray,
    E: np.ndarray,
    C: np.ndarray,
    D: np.ndarray | None = None,
    *,
    n_grid: int = HINF_GRID,
) -> float:
    """Squared H-infinity norm of ``x+ = A x + E w, z = C x + D w`` (eq. 18, second line).

    The supremum of ``sigma_max(T(e^{jw}))^2`` over ``w in [0, pi]`` (real data, so the circle is
    symmetric) is taken on a uniform grid of ``n_grid`` points augmented by the angles of A's
    eigenvalues, then the ``HINF_N_REFINE`` largest local maxima are refined by a bounded scalar
    search between their grid neighbours.

    Returns
    -------
    float
        The squared norm, ``inf`` if ``rho(A) >= 1``.
    """
    A, E, C, D = _check_system(A, E, C, D)
    if n_grid < 3:
        raise ValueError("n_grid must be at least 3")
    if spectral_radius(A) >= 1.0:
        return float("inf")
    if E.shape[1] == 0 or C.shape[0] == 0:
        return 0.0
    eig_ang = np.abs(np.angle(np.linalg.eigvals(A))) if A.size else np.zeros(0)
    grid = np.unique(np.concatenate([np.linspace(0.0, np.pi, n_grid), eig_ang]))
    vals = _sigma_max_sq(A, E, C, D, grid)
    best = float(np.max(vals))
    # local maxima of the sampled curve (end points included)
    padded = np.concatenate([[-np.inf], vals, [-np.inf]])
    is_max = (padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
    idx = np.flatnonzero(is_max)
    idx = idx[np.argsort(vals[idx])[::-1][:HINF_N_REFINE]]
    for i in idx:
        lo = grid[max(i - 1, 0)]
        hi = grid[min(i + 1, grid.size - 1)]
        if hi <= lo:
            continue
        res = minimize_scalar(
            lambda w: -float(_sigma_max_sq(A, E, C, D, np.array([w]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": HINF_XATOL},
        )
        best = max(best, -float(res.fun))
    return best


def _as_vertex_tuple(vertex) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(vertex, tuple | list):
        B, E, C = vertex
    else:
        B, E, C = vertex.B_bar, vertex.E_bar, vertex.C_bar
    return (np.asarray(B, dtype=float), np.asarray(E, dtype=float), np.asarray(C, dtype=float))


def closed_loop(
    A_bar: np.ndarray,
    vertex,
    K: np.ndarray,
    W_v: np.ndarray,
    w_scale: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed loop of one vertex of (17) under ``v = K xbar``.

    Parameters
    ----------
    A_bar : ndarray (m, m)
        Floquet state matrix.
    vertex : Vertex or tuple (B_bar, E_bar, C_bar)
        One vertex ``H^l`` of (16).
    K : ndarray (nu, m)
        State-feedback gain in physical units.
    W_v : ndarray (nv, nu)
        Penalty on v in the performance output (the D term).
    w_scale : ndarray (nw,)
        Disturbance scaling, ``w = diag(w_scale) w_hat``.

    Returns
    -------
    A_cl, E_cl, C_cl : ndarray
        ``Abar + Bbar K``, ``Ebar diag(w_scale)`` and ``[Cbar; W_v K]``.
    """
    B, E, C = _as_vertex_tuple(vertex)
    A_bar = np.asarray(A_bar, dtype=float)
    K = np.asarray(K, dtype=float)
    W_v = np.atleast_2d(np.asarray(W_v, dtype=float))
    w = np.asarray(w_scale, dtype=float).reshape(-1)
    A_cl = A_bar + B @ K
    E_cl = E * w[None, :]
    C_cl = np.vstack([C, W_v @ K])
    return A_cl, E_cl, C_cl


def _norm_fn(norm: Norm):
    if norm == "h2":
        return h2_norm_sq
    if norm == "hinf":
        return hinf_norm_sq
    raise ValueError(f"norm must be 'h2' or 'hinf', got {norm!r}")


def vertex_norms_sq(
    norm: Norm,
    A_bar: np.ndarray,
    vertices: Sequence,
    K: np.ndarray,
    W_v: np.ndarray,
    w_scale: np.ndarray,
) -> np.ndarray:
    """Squared closed-loop norm (H2 or H-infinity) at every vertex of the polytope (16).

    Returns an array (n_H,), ``inf`` where the vertex's closed loop is unstable.
    """
    fn = _norm_fn(norm)
    return np.array([fn(*closed_loop(A_bar, v, K, W_v, w_scale)) for v in vertices], dtype=float)


def stagewise_norms_sq(
    norm: Norm,
    A_bar: np.ndarray,
    B_bar: np.ndarray,
    E_bar: np.ndarray,
    C_bar: np.ndarray,
    K: np.ndarray,
    W_v: np.ndarray,
    w_scale: np.ndarray,
) -> np.ndarray:
    """Squared norm of the frozen closed loop ``(Abar + Bbar_k K, Ebar_k, Cbar_k)`` at every k.

    docs/design.md, trap 6/11: four vertices need not cover every sample, so every k is checked.

    Parameters
    ----------
    B_bar, E_bar, C_bar : ndarray
        Stacks (P, m, nu), (P, m, nw), (P, nz, m) of eq. (11)/(14).

    Returns
    -------
    ndarray (P,)
        ``inf`` where the frozen closed loop is unstable.
    """
    B_bar = np.asarray(B_bar, dtype=float)
    E_bar = np.asarray(E_bar, dtype=float)
    C_bar = np.asarray(C_bar, dtype=float)
    if not (B_bar.shape[0] == E_bar.shape[0] == C_bar.shape[0]):
        raise ValueError("B_bar, E_bar, C_bar must share their first (time) dimension")
    verts = [(B_bar[k], E_bar[k], C_bar[k]) for k in range(B_bar.shape[0])]
    return vertex_norms_sq(norm, A_bar, verts, K, W_v, w_scale)
