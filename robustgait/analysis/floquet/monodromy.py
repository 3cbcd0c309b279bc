"""The monodromy ``Φ = A_{M-1} ⋯ A_0`` (eq. 13) and the rank conditions of Assumption 3 (eq. 10)."""

from __future__ import annotations

import numpy as np

from robustgait.analysis.certify import periodic_product
from robustgait.analysis.floquet.orthogonal import image_basis, step_norms
from robustgait.analysis.floquet.records import FloquetError, check_steps
from robustgait.analysis.floquet.tolerances import RANK_TOL


def monodromy(A: np.ndarray) -> np.ndarray:
    """Plain product ``Φ = A_{M-1} ⋯ A_1 A_0`` (right-hand side of eq. 13).

    For reference and plots only: on stiff data its small eigenvalues are rounding noise
    (docs/design.md, trap 3); use :func:`floquet_transform` for the multipliers.

    Parameters
    ----------
    A : ndarray, shape (M, n, n)
        Per-step matrices ``A_k``.

    Returns
    -------
    ndarray, shape (n, n)
    """
    return periodic_product(check_steps(A))


def rank_profile(A: np.ndarray, tol: float = RANK_TOL) -> np.ndarray:
    """Ranks of products of consecutive steps, the rank conditions of Assumption 3 (eq. 10).

    Entry ``[i-1, j]`` is ``rank(A_{j+i-1} ⋯ A_{j+1} A_j)`` (indices mod ``M``) for
    ``i = 1..n`` and ``j = 0..M-1``; Assumption 3 holds when every row is constant.

    The product is never formed.  An orthonormal basis ``U`` of the image is carried from step
    to step and, at step ``k``, the directions of ``A_k U`` with singular value
    ``≤ tol · ‖A_k‖₂`` are dropped.  ``tol`` is therefore relative to *each single step*:
    a stiff but genuine contraction (say 1e-2 per step, 1e-32 over 16 steps) keeps its rank,
    whereas a numerical rank of the product (``numpy.linalg.matrix_rank``) would lose it.
    The default ``RANK_TOL = 1e-9`` is far above the rounding level of exact Jacobians and far
    below genuine per-step gains; raise it for Jacobians from finite differences.

    Limitation: the image basis is pushed forward, so if a window holds two rank-deficient
    steps and, between them, directions outside the image grow faster than a weak direction
    inside it (by more than ~1e16 in total), rounding can swap them and the count for that
    window can be off.  With n = 16 and touchdowns 30 samples apart no window of length ≤ n
    holds two touchdowns.

    Parameters
    ----------
    A : ndarray, shape (M, n, n)
        Per-step matrices ``A_k``.
    tol : float, optional
        Relative single-step tolerance (see above).

    Returns
    -------
    ndarray of int, shape (n, M)
    """
    A = check_steps(A)
    if not (np.isfinite(tol) and tol >= 0):
        raise FloquetError(f"tol must be a finite number >= 0, got {tol}; e.g. 1e-9")
    M, n, _ = A.shape
    norms = step_norms(A)
    ranks = np.zeros((n, M), dtype=int)
    for j in range(M):
        U = np.eye(n)
        for i in range(n):
            k = (j + i) % M
            U = image_basis(A[k] @ U, tol * norms[k])
            ranks[i, j] = U.shape[1]
            if U.shape[1] == 0:
                break
    return ranks
