"""A-posteriori certificates for the robust gains of Theorem 3.

Everything here is independent of the LMIs of :mod:`robustgait.analysis.lmi`: the H2 norm comes
from a discrete Lyapunov equation, the H-infinity norm from a frequency sweep of the unit circle
with local refinement, and stability of the periodic closed loop from the spectral radius of the
monodromy ``prod_k (A_k + B_k K Lambda_inv_k)`` (eq. 22 applied to the periodic system (9)).

Conventions (DESIGN §4, "Meaning of mu"): the closed loop of a vertex (or of a frozen sample k) is
``xbar+ = (Abar + Bbar K) xbar + Ebar diag(w_scale) w_hat``, ``z = [Cbar; W_v K] xbar``; all norms
are returned *squared*, as in Theorem 3 (``||T||^2 < mu``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.optimize import minimize_scalar

from robustgait.control.robust_law import RobustLaw
from robustgait.model.invariance import generators

__all__ = [
    "Certificate",
    "applied_gains",
    "applied_spectral_radius",
    "certify",
    "closed_loop",
    "h2_norm_sq",
    "hinf_norm_sq",
    "periodic_spectral_radius",
    "spectral_radius",
    "stagewise_norms_sq",
    "vertex_norms_sq",
]

Norm = Literal["h2", "hinf"]

#: Default number of frequencies of the H-infinity sweep on [0, pi] (before refinement). The
#: angles of A's eigenvalues are always added, so lightly damped peaks are bracketed anyway.
HINF_GRID = 1024
#: Number of the largest local maxima of the grid that are refined by a bounded scalar search.
HINF_N_REFINE = 6
#: Absolute frequency tolerance (rad/sample) of the refinement.
HINF_XATOL = 1e-12


#: Absolute tolerance (relative to the largest entry) of ``(A_k + B_k G_k) T = T`` under which an
#: applied loop counts as translation invariant: rounding of exact Jacobians is ~1e-14.
SYMMETRY_ABS_TOL = 1e-9


def spectral_radius(A: np.ndarray) -> float:
    """Largest eigenvalue modulus of a square matrix (``inf`` if it has non-finite entries)."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return 0.0
    if not np.all(np.isfinite(A)):
        return float("inf")
    return float(np.max(np.abs(np.linalg.eigvals(A))))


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

    DESIGN trap 6/11: four vertices need not cover every sample, so every k is checked.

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


def periodic_spectral_radius(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray | None,
    Lambda_inv: np.ndarray,
) -> float:
    """Spectral radius of the monodromy of the periodic closed loop under eq. (22).

    ``Phi = prod_{k=M-1..0} (A_k + B_k K Lambda_inv_k)`` in the original coordinates (9). The
    product is accumulated with a running normalisation so that strongly contracting (or
    expanding) factors neither underflow nor overflow; the dominant eigenvalue is well conditioned
    in the plain product, which is all that is needed here (DESIGN trap 3 concerns the small
    multipliers, not this one).

    Parameters
    ----------
    A : ndarray (M, n, n)
        Closed-loop Jacobians ``A_k^cl`` of (9).
    B : ndarray (M, n, nu)
        Input Jacobians ``B_k``.
    K : ndarray (nu, m) or None
        Gain in Floquet coordinates; ``None`` or zeros gives the open loop (the nominal MPC).
    Lambda_inv : ndarray (M+1, m, n)
        ``Lambda_inv_k``; only the first M are used.

    Returns
    -------
    float
        ``rho(Phi)``.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Li = np.asarray(Lambda_inv, dtype=float)
    M, n, _ = A.shape
    if B.shape[:2] != (M, n):
        raise ValueError(f"B must be (M, n, nu) = ({M}, {n}, nu), got {B.shape}")
    if Li.shape[0] < M or Li.shape[2] != n:
        raise ValueError(f"Lambda_inv must be (M+1, m, n), got {Li.shape}")
    if K is None:
        K = np.zeros((B.shape[2], Li.shape[1]))
    K = np.asarray(K, dtype=float)
    Phi = np.eye(n)
    log_scale = 0.0
    for k in range(M):
        Phi = (A[k] + B[k] @ K @ Li[k]) @ Phi
        s = float(np.max(np.abs(Phi)))
        if s == 0.0:
            return 0.0
        if not np.isfinite(s):
            return float("inf")
        Phi /= s
        log_scale += np.log(s)
    rho_n = spectral_radius(Phi)
    if rho_n == 0.0:
        return 0.0
    return float(np.exp(log_scale + np.log(rho_n)))


@dataclass(frozen=True)
class Certificate:
    """A-posteriori certificate of one gain (DESIGN §2 "synth", §4 synth.h5).

    Attributes
    ----------
    vertex_norm_sq : ndarray (n_H,)
        Squared norm at every vertex, in the order of the vertices.
    stagewise_norm_sq : ndarray (P,)
        Squared norm of the frozen closed loop at every k (``inf`` where unstable).
    max_vertex_norm_sq : float
    mu : float
        The bound claimed by the synthesis (Theorem 3).
    holds : bool
        ``all(vertex_norm_sq < mu)``.
    periodic_spectral_radius : float
        ``rho(prod_k (A_k + B_k K Lambda_inv_k))`` with the gain.
    periodic_spectral_radius_open : float
        The same with ``K = 0`` (the nominal MPC).
    stable : bool
        ``periodic_spectral_radius < 1``.
    warnings : tuple of str
        Findings that are reported, not errors (e.g. samples k whose frozen norm exceeds mu).
    """

    vertex_norm_sq: np.ndarray
    stagewise_norm_sq: np.ndarray
    max_vertex_norm_sq: float
    mu: float
    holds: bool
    periodic_spectral_radius: float
    periodic_spectral_radius_open: float
    stable: bool
    warnings: tuple[str, ...]


def certify(
    norm: Norm,
    A_bar: np.ndarray,
    vertices: Sequence,
    B_bar: np.ndarray,
    E_bar: np.ndarray,
    C_bar: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    Lambda_inv: np.ndarray,
    K: np.ndarray,
    mu: float,
    W_v: np.ndarray,
    w_scale: np.ndarray,
) -> Certificate:
    """Certify a gain: vertex norms, every-k norms and the periodic spectral radius.

    Parameters
    ----------
    norm : {'h2', 'hinf'}
    A_bar, vertices :
        The uncertain LTI system (17) used for the synthesis.
    B_bar, E_bar, C_bar : ndarray
        Stacks over every k (P, m, nu), (P, m, nw), (P, nz, m).
    A, B, Lambda_inv : ndarray
        The periodic system (9) and the Floquet transform, for the monodromy under (22).
    K, mu : gain and claimed bound of Theorem 3.
    W_v, w_scale : performance-output D term and disturbance scaling.

    Returns
    -------
    Certificate
    """
    vn = vertex_norms_sq(norm, A_bar, vertices, K, W_v, w_scale)
    sn = stagewise_norms_sq(norm, A_bar, B_bar, E_bar, C_bar, K, W_v, w_scale)
    rho = periodic_spectral_radius(A, B, K, Lambda_inv)
    rho_open = periodic_spectral_radius(A, B, None, Lambda_inv)
    mu = float(mu)
    holds = bool(vn.size > 0 and np.all(vn < mu))
    msgs: list[str] = []
    if not holds:
        bad = np.flatnonzero(~(vn < mu))
        msgs.append(
            f"{norm}: vertex norm^2 >= mu={mu:.6g} at vertex indices {bad.tolist()} "
            f"(max {np.max(vn):.6g}); the LMI certificate does not hold"
        )
    unstable = np.flatnonzero(~np.isfinite(sn))
    if unstable.size:
        msgs.append(
            f"{norm}: frozen closed loop Abar + Bbar_k K unstable at {unstable.size} of "
            f"{sn.size} samples k={unstable.tolist()} (DESIGN trap 11)"
        )
    over = np.flatnonzero(np.isfinite(sn) & (sn >= mu))
    if over.size:
        kw = int(over[np.argmax(sn[over])])
        msgs.append(
            f"{norm}: stagewise norm^2 exceeds mu={mu:.6g} at {over.size} of {sn.size} samples "
            f"(worst k={kw}: {sn[kw]:.6g}); the vertices do not cover every k (DESIGN trap 6)"
        )
    if not rho < 1.0:
        msgs.append(
            f"{norm}: periodic closed loop not stable, rho={rho:.6g} (open loop {rho_open:.6g})"
        )
    return Certificate(
        vertex_norm_sq=vn,
        stagewise_norm_sq=sn,
        max_vertex_norm_sq=float(np.max(vn)) if vn.size else float("nan"),
        mu=mu,
        holds=holds,
        periodic_spectral_radius=rho,
        periodic_spectral_radius_open=rho_open,
        stable=bool(rho < 1.0),
        warnings=tuple(msgs),
    )


def applied_periodic_spectral_radius(
    A: np.ndarray, B: np.ndarray, G: np.ndarray, T: np.ndarray | None = None
) -> float:
    """Spectral radius of the periodic loop ``prod_k (A_k + B_k G_k)`` of a law as applied.

    ``G`` (M, nu, n) are the linear maps from the state error to the term that the law really
    applies at each sample (masks included: DESIGN trap 23), in the coordinates of (9). When the
    loop is translation invariant (``T`` given: the open loop has ``A_k T = T`` and the law
    ``G_k T = 0``), the two neutral translation multipliers are quotiented out and the radius of
    the remaining ones is returned; a law that does not annihilate ``T`` is certified on the
    full state, translation included.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    G = np.asarray(G, dtype=float)
    M, n, _ = A.shape
    A_cl = A + B @ G
    if T is not None and np.abs(A_cl @ T - T).max() <= SYMMETRY_ABS_TOL * max(
        1.0, float(np.abs(A_cl).max())
    ):
        from robustgait.model.invariance import lift, selection

        S, R = selection(n), lift(n)
        A_cl = S @ A_cl @ R
    ident = np.zeros((M, A_cl.shape[1], 0))
    return periodic_spectral_radius(A_cl, ident, None, np.zeros((M + 1, 0, A_cl.shape[1])))


def applied_gains(law: RobustLaw) -> np.ndarray:
    """G_k (M, 12, n): the linear map from z - z*_k to the term the law applies at sample k,
    read off the law itself (masks and stance legs included, the size limit excluded: it is
    the law's linear region). Certifying this, not the synthesized K, certifies the law as
    applied (``docs/design.md`` § Traps)."""
    M, n = law.M, law.n
    G = np.zeros((M, 12, n))
    eye = np.eye(n)
    for k in range(M):
        stance = np.repeat(law.contact[k], 3)[:, None]
        G[k] = stance * np.stack([law.raw(k, law.Z_star[k] + eye[j]) for j in range(n)], axis=1)
    return G


def applied_spectral_radius(law: RobustLaw, A: np.ndarray, B: np.ndarray, invariant: bool) -> float:
    """rho of prod_k (A_k + B_k G_k) for the law as applied (A, B from ``linearize.h5``); for a
    translation-invariant loop the two neutral translation multipliers are quotiented out."""
    T = generators(law.n) if invariant else None
    return applied_periodic_spectral_radius(A, B, applied_gains(law), T)
