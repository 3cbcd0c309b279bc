"""Every periodic closed-loop product and spectral radius of the package, in one place.

The periodic system (9) closed by the robust term of eq. (22) has the factors
``A_k + B_k K Lambda_inv_k`` (:func:`closed_loop_factors`); its monodromy is their plain
product (:func:`periodic_product`, eq. 13) and its stability the spectral radius of that
product, accumulated without underflow (:func:`product_spectral_radius`).
"""

from __future__ import annotations

import numpy as np

from robustgait.model.invariance import lift, selection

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


def periodic_product(A: np.ndarray) -> np.ndarray:
    """Plain product ``A_{M-1} ⋯ A_1 A_0`` (the monodromy, eq. 13); on stiff data its small
    eigenvalues are rounding noise (trap 3), its dominant ones and the period map are not."""
    A = np.asarray(A)
    P = np.eye(A.shape[1])
    for Ak in A:
        P = Ak @ P
    return P


def closed_loop_factors(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray | None,
    Lambda_inv: np.ndarray,
) -> np.ndarray:
    """Factors ``A_k + B_k K Lambda_inv_k`` of the periodic closed loop (9) under eq. (22).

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
    ndarray (M, n, n)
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
    return np.stack([A[k] + B[k] @ K @ Li[k] for k in range(M)])


def product_spectral_radius(F: np.ndarray) -> float:
    """Spectral radius of the product ``F_{M-1} ⋯ F_0`` of a periodic system's factors.

    The product is accumulated with a running normalisation so that strongly contracting (or
    expanding) factors neither underflow nor overflow; the dominant eigenvalue is well
    conditioned in the plain product, which is all that is needed here (trap 3 concerns the
    small multipliers, not this one).
    """
    F = np.asarray(F, dtype=float)
    Phi = np.eye(F.shape[1])
    log_scale = 0.0
    for Fk in F:
        Phi = Fk @ Phi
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


def periodic_spectral_radius(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray | None,
    Lambda_inv: np.ndarray,
) -> float:
    """``rho(prod_{k=M-1..0} (A_k + B_k K Lambda_inv_k))``: the periodic closed loop (9) under
    eq. (22), in the original coordinates (:func:`closed_loop_factors`,
    :func:`product_spectral_radius`)."""
    return product_spectral_radius(closed_loop_factors(A, B, K, Lambda_inv))


def closed_loop_multipliers(
    A: np.ndarray, B: np.ndarray, K: np.ndarray | None, Lambda_inv: np.ndarray
) -> np.ndarray:
    """Eigenvalues of the plain closed-loop product ``prod_k (A_k + B_k K Lambda_inv_k)``,
    sorted by modulus, largest first (for the record: the small ones are rounding noise)."""
    cl = np.linalg.eigvals(periodic_product(closed_loop_factors(A, B, K, Lambda_inv)))
    return cl[np.argsort(-np.abs(cl))]


def applied_periodic_spectral_radius(
    A: np.ndarray, B: np.ndarray, G: np.ndarray, T: np.ndarray | None = None
) -> float:
    """Spectral radius of the periodic loop ``prod_k (A_k + B_k G_k)`` of a law as applied.

    ``G`` (M, nu, n) are the linear maps from the state error to the term that the law really
    applies at each sample (masks included: docs/design.md, trap 23), in the coordinates of (9).
    When the loop is translation invariant (``T`` given: the open loop has ``A_k T = T`` and the law
    ``G_k T = 0``), the two neutral translation multipliers are quotiented out and the radius of the
    remaining ones is returned; a law that does not annihilate ``T`` is certified on the full state,
    translation included.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    G = np.asarray(G, dtype=float)
    n = A.shape[1]
    A_cl = A + B @ G
    if T is not None and np.abs(A_cl @ T - T).max() <= SYMMETRY_ABS_TOL * max(
        1.0, float(np.abs(A_cl).max())
    ):
        S, R = selection(n), lift(n)
        A_cl = S @ A_cl @ R
    return product_spectral_radius(A_cl)
