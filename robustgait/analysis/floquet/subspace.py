"""The slow invariant subspaces by periodic orthogonal (subspace) iteration (steps 4-5).

See :mod:`robustgait.analysis.floquet.transform` for the algorithm.
"""

from __future__ import annotations

import numpy as np

from robustgait.analysis.floquet.orthogonal import qr_pos, random_orth
from robustgait.analysis.floquet.records import FloquetError
from robustgait.analysis.floquet.tolerances import SUBSPACE_ACCEPT, SUBSPACE_TOL


def _converge_subspace(sweep, X0: np.ndarray, max_sweeps: int, what: str) -> np.ndarray:
    """Iterate ``X ← sweep(X)`` until ``span X`` is stable (steps 4 and 5)."""
    X = X0
    change_prev = np.inf
    change = np.inf
    for _ in range(max_sweeps):
        Xn = sweep(X)
        change = float(np.linalg.norm(Xn - X @ (X.T @ Xn)))
        X = Xn
        if change <= SUBSPACE_TOL or (change <= 1e-10 and change >= 0.5 * change_prev):
            return X
        change_prev = change
    if change > SUBSPACE_ACCEPT:
        raise FloquetError(
            f"the {what} slow subspace did not converge in max_sweeps={max_sweeps} sweeps "
            f"(last change {change:.1e}); increase max_sweeps or min_gap"
        )
    return X


def slow_right(A: np.ndarray, m: int, max_sweeps: int, rng: np.random.Generator):
    """``S_k`` (k = 0..M, ``S_M = S_0``) and ``T_k = S_{k+1}ᵀ A_k S_k`` (step 4)."""
    M, n, _ = A.shape

    def sweep(S: np.ndarray) -> np.ndarray:
        for Ak in A:
            S = qr_pos(Ak @ S)[0]
        return S

    if m == n:
        S0 = np.eye(n)
    else:
        S0 = _converge_subspace(sweep, random_orth(n, m, rng), max_sweeps, "right")
    Ss = [S0]
    Ts = []
    for k in range(M - 1):
        S, R = qr_pos(A[k] @ Ss[-1])
        Ss.append(S)
        Ts.append(R)
    Ts.append(S0.T @ (A[M - 1] @ Ss[-1]))
    Ss.append(S0)
    return Ss, Ts


def slow_left(A: np.ndarray, m: int, max_sweeps: int, rng: np.random.Generator):
    """``W_k`` (k = 0..M, ``W_M = W_0``), orthonormal, ``span W_k = (fast_k)^⊥`` (step 5)."""
    M, n, _ = A.shape

    def sweep(W: np.ndarray) -> np.ndarray:
        for Ak in A[::-1]:
            W = qr_pos(Ak.T @ W)[0]
        return W

    W0 = _converge_subspace(sweep, random_orth(n, m, rng), max_sweeps, "left")
    Ws = [W0] * (M + 1)
    for k in range(M - 1, 0, -1):
        Ws[k] = qr_pos(A[k].T @ Ws[k + 1])[0]
    return Ws
