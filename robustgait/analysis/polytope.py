"""The polytope of eq. (14)-(16): its data in Floquet coordinates, its vertices, its output.

The periodic system (9) in Floquet coordinates has the constant ``Abar`` and the periodic
``H_k = [[0, Bbar_k, Ebar_k], [Cbar_k, 0, 0]]`` (eq. 14); the vertices ``H^l`` of the polytope
(16) are ``H_k`` at the chosen samples k. Here the polytope is built once for the synthesis, the
certificates and the stage that stores it:

- :func:`transform_io`, :func:`h_norms`: ``Bbar_k, Ebar_k, Cbar_k`` (eq. 11) and ``||H_k||``;
- :func:`performance_output`: the output rows ``z = [Cbar x_bar; W_x Lambda x_bar; W_v v]``,
  the same for mu, the vertices and every k (trap 24); :func:`input_weight` the ``W_v`` rows;
- :func:`polytope_vertices`: the vertices at the chosen samples, doubled by
  :func:`sector_vertices` when the robust term is scaled down (``sector_min < 1``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robustgait.analysis.floquet.records import FloquetError, FloquetResult
from robustgait.analysis.lmi.records import Vertex
from robustgait.errors import UserError
from robustgait.model import invariance
from robustgait.model.srb import NU

__all__ = [
    "PolytopeError",
    "h_norms",
    "input_weight",
    "performance_output",
    "polytope_vertices",
    "sector_vertices",
    "transform_io",
]


class PolytopeError(UserError, ValueError):
    """An output weight the polytope's coordinates cannot carry; the message names the fix."""


def transform_io(
    res: FloquetResult, B: np.ndarray, E: np.ndarray, C: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Input, disturbance and output matrices in Floquet coordinates (eq. 11).

    ``B̄_k = Λinv_{k+1} B_k``, ``Ē_k = Λinv_{k+1} E_k``, ``C̄_k = C_k Λ_k`` for
    ``k = 0..P-1``; ``B``, ``E``, ``C`` are indexed ``k mod M`` (they have period ``M`` even
    when the transform was period doubled).

    Parameters
    ----------
    res : FloquetResult
    B : ndarray, shape (M, n, nu)
    E : ndarray, shape (M, n, nw)
    C : ndarray, shape (M, nz, n)

    Returns
    -------
    B_bar : ndarray, shape (P, m, nu)
    E_bar : ndarray, shape (P, m, nw)
    C_bar : ndarray, shape (P, nz, m)
    """
    P = res.period
    M = P // 2 if res.period_doubled else P
    n = res.Lambda.shape[1]
    out = []
    for name, X, ax in (("B", B, 1), ("E", E, 1), ("C", C, 2)):
        X = np.asarray(X)
        if np.iscomplexobj(X) or X.ndim != 3 or X.shape[0] not in (M, P) or X.shape[ax] != n:
            want = f"({M}, {n}, ·)" if ax == 1 else f"({M}, ·, {n})"
            raise FloquetError(
                f"{name} must be a real array of shape {want}, got {X.shape}; "
                "stack the per-step matrices along axis 0"
            )
        X = X.astype(np.float64)
        if not np.isfinite(X).all():
            raise FloquetError(f"{name} contains NaN or inf; fix the linearization")
        out.append(X)
    B, E, C = out
    idx = [k % B.shape[0] for k in range(P)]
    B_bar = np.array([res.Lambda_inv[k + 1] @ B[idx[k]] for k in range(P)])
    E_bar = np.array([res.Lambda_inv[k + 1] @ E[k % E.shape[0]] for k in range(P)])
    C_bar = np.array([C[k % C.shape[0]] @ res.Lambda[k] for k in range(P)])
    return B_bar, E_bar, C_bar


def h_norms(B_bar: np.ndarray, E_bar: np.ndarray, C_bar: np.ndarray) -> np.ndarray:
    """Spectral norms ``‖H_k‖₂`` of ``H_k = [[0, B̄_k, Ē_k], [C̄_k, 0, 0]]`` (eq. 14).

    Because ``H_kᵀ H_k = diag(C̄_kᵀ C̄_k, [B̄_k Ē_k]ᵀ [B̄_k Ē_k])``,
    ``‖H_k‖₂ = max(‖[B̄_k  Ē_k]‖₂, ‖C̄_k‖₂)``.

    Parameters
    ----------
    B_bar : ndarray, shape (P, m, nu)
    E_bar : ndarray, shape (P, m, nw)
    C_bar : ndarray, shape (P, nz, m)

    Returns
    -------
    ndarray, shape (P,)
    """
    B_bar, E_bar, C_bar = (np.asarray(X) for X in (B_bar, E_bar, C_bar))
    ok = (
        B_bar.ndim == E_bar.ndim == C_bar.ndim == 3
        and B_bar.shape[0] == E_bar.shape[0] == C_bar.shape[0]
        and B_bar.shape[1] == E_bar.shape[1] == C_bar.shape[2]
    )
    if not ok:
        raise FloquetError(
            f"h_norms needs B_bar (P, m, nu), E_bar (P, m, nw), C_bar (P, nz, m); got "
            f"{B_bar.shape}, {E_bar.shape}, {C_bar.shape}; pass the outputs of transform_io"
        )
    BE = np.concatenate([B_bar, E_bar], axis=2)
    nb = np.linalg.norm(BE, ord=2, axis=(1, 2)) if BE.shape[2] else np.zeros(len(BE))
    nc = (
        np.linalg.norm(C_bar, ord=2, axis=(1, 2))
        if C_bar.shape[1] and C_bar.shape[2]
        else np.zeros(len(C_bar))
    )
    return np.maximum(nb, nc)


def input_weight(W_v: float | Sequence[float], nu: int = NU) -> np.ndarray:
    """``W_v`` (nu, nu), the rows ``W_v v`` of the performance output (the D term of eq. 19/20):
    a scalar weight on every input or one weight per input."""
    w = W_v
    return np.diag(np.full(nu, float(w)) if isinstance(w, int | float) else np.asarray(w))


def performance_output(
    C_bar: np.ndarray, Lambda: np.ndarray, S: np.ndarray, W_x: Sequence[float]
) -> np.ndarray:
    """C of the performance output in Floquet coordinates, the same for mu, the vertices and
    every k (trap 24): the paper's C_bar_k = C_k Lambda_k (z = r; only the height survives in
    the invariant coordinates), stacked with the rows W_x x~ = W_x L Lambda_k x_bar (L =
    :func:`invariance.state_rows` of the law's coordinates S).

    Raises
    ------
    PolytopeError
        When ``W_x`` weights a state row (absolute x, y position) the coordinates ``S`` drop.
    """
    w = np.asarray(W_x, dtype=float)
    rows = np.flatnonzero(w > 0)
    L = invariance.state_rows(S)
    blind = [int(r) for r in rows if not np.any(L[r])]
    if blind:
        raise PolytopeError(
            f"synth.W_x weights state rows {blind} (absolute x, y position), which the "
            "translation-invariant law does not see; set those entries of synth.W_x to 0"
        )
    if rows.size == 0:
        return C_bar
    P = C_bar.shape[0]
    extra = np.stack([w[rows, None] * (L @ Lambda[k])[rows] for k in range(P)])
    return np.concatenate([C_bar, extra], axis=1)


def sector_vertices(vertices: list[Vertex], beta_min: float) -> list[Vertex]:
    """The vertices, and with beta_min < 1 each again with beta_min * B_bar (v scaled down).

    The bound of Theorem 3 over the doubled polytope holds for every constant scaling of v in
    [beta_min, 1] (the input matrix enters the LMIs affinely), the form the size limit of the
    robust term takes (direction kept, size scaled). The D term is not scaled at the extra
    vertices, so there the output penalises the unscaled K x: conservative.
    """
    if beta_min >= 1.0:
        return vertices
    return vertices + [Vertex(beta_min * v.B_bar, v.E_bar, v.C_bar) for v in vertices]


def polytope_vertices(
    B_bar: np.ndarray,
    E_bar: np.ndarray,
    C_perf: np.ndarray,
    indices: Sequence[int],
    sector_min: float = 1.0,
) -> list[Vertex]:
    """The vertices ``H^l`` of (16) at the samples ``indices``, sector-doubled
    (:func:`sector_vertices`) when ``sector_min < 1``; ``C_perf`` from
    :func:`performance_output`."""
    return sector_vertices([Vertex(B_bar[k], E_bar[k], C_perf[k]) for k in indices], sector_min)
