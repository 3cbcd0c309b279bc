"""The LMI blocks of Theorem 3, eq. (19) (H2) and (20) (H-infinity), with the D term.

Each block is built for numpy or cvxpy operands: the same function gives the constraint of
the solve and the matrix whose eigenvalues certify the returned point.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np


def _any_cvx(*ops) -> bool:
    return any(isinstance(o, cp.Expression) for o in ops)


def stack_output(C, D, X, L):
    """``[C X; D L]``: the performance output ``z = [C x; D v]`` times ``X`` (``L = K X``)."""
    if D.shape[0] == 0:
        return C @ X
    if _any_cvx(X, L):
        return cp.vstack([C @ X, D @ L])
    return np.vstack([C @ X, D @ L])


def blocks_h2(A, B, E, C, D, X, L, P, W, *, reduced: bool):
    """The two matrix blocks of (19) with the D term, for numpy or cvxpy operands.

    ``reduced`` Schur-complements the identity block of the second one away:
    ``[[P - E E^T, A X + B L], [., X + X^T - P]]``.
    """
    m, nw = E.shape
    AXBL = A @ X + B @ L
    S = X + X.T - P
    Z = stack_output(C, D, X, L)
    bm = cp.bmat if _any_cvx(X, L, P, W) else np.block
    M1 = bm([[W, Z], [Z.T, S]])
    if reduced:
        M2 = bm([[P - E @ E.T, AXBL], [AXBL.T, S]])
    else:
        M2 = bm(
            [
                [P, AXBL, E],
                [AXBL.T, S, np.zeros((m, nw))],
                [E.T, np.zeros((nw, m)), np.eye(nw)],
            ]
        )
    return M1, M2


def block_hinf(A, B, E, C, D, X, L, P, mu, *, reduced: bool):
    """The matrix block of (20) with the D term, for numpy or cvxpy operands.

    ``reduced`` Schur-complements the identity (disturbance) block away.
    """
    m, nw = E.shape
    AXBL = A @ X + B @ L
    S = X + X.T - P
    Z = stack_output(C, D, X, L)
    q = Z.shape[0]
    bm = cp.bmat if _any_cvx(X, L, P, mu) else np.block
    if reduced:
        return bm(
            [
                [P - E @ E.T, AXBL, np.zeros((m, q))],
                [AXBL.T, S, Z.T],
                [np.zeros((q, m)), Z, mu * np.eye(q)],
            ]
        )
    return bm(
        [
            [P, AXBL, E, np.zeros((m, q))],
            [AXBL.T, S, np.zeros((m, nw)), Z.T],
            [E.T, np.zeros((nw, m)), np.eye(nw), np.zeros((nw, q))],
            [np.zeros((q, m)), Z, np.zeros((q, nw)), mu * np.eye(q)],
        ]
    )


def sym(M):
    return 0.5 * (M + M.T)


def _min_eig(M: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(sym(M))[0])


def paper_min_eig(norm, A, B, E, C, D, X, L, P, W, mu) -> float:
    """Smallest eigenvalue of the paper-form blocks of (19)/(20) at one vertex."""
    if norm == "h2":
        M1, M2 = blocks_h2(A, B, E, C, D, X, L, P, W, reduced=False)
        return min(_min_eig(M1), _min_eig(M2), mu - float(np.trace(W)))
    return _min_eig(block_hinf(A, B, E, C, D, X, L, P, mu, reduced=False))
