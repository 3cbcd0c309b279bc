"""The real root ``Ā`` of the slow monodromy, ``Ā^P = Φ_slow`` (eq. 13, step 6)."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from robustgait.analysis.floquet.records import FloquetError
from robustgait.analysis.floquet.tolerances import IMAG_TOL, NEG_REAL_TOL


def principal_root(X: np.ndarray, p: int) -> np.ndarray:
    """Real principal ``p``-th root of a real matrix without eigenvalues on ℝ⁻ (eq. 13)."""
    if X.shape[0] == 0:
        return X.copy()
    R = np.asarray(sla.fractional_matrix_power(X, 1.0 / p))
    if np.iscomplexobj(R):
        imag = np.linalg.norm(R.imag)
        if imag > IMAG_TOL * max(np.linalg.norm(R.real), 1e-300):
            raise FloquetError(
                f"the principal root of the slow monodromy came out complex (relative "
                f"imaginary part {imag / np.linalg.norm(R.real):.1e}); the slow monodromy is "
                "too ill-conditioned: raise fast_threshold"
            )
        R = R.real
    if not np.isfinite(R).all():
        raise FloquetError("the root of the slow monodromy is not finite; check A for overflow")
    return R


def monodromy_root(Phi: np.ndarray, M: int) -> tuple[np.ndarray, np.ndarray, int, bool, bool]:
    """``(Ā, J, P, real_root, period_doubled)`` with ``Ā^P = Φ`` or ``Φ²`` (step 6).

    ``J = Φ Ā^{-M}`` is ``I``, or with period doubling the involution that is ``-I`` on the
    negative-real invariant subspace and ``I`` on the rest (it commutes with ``Ā``).
    """
    ev = np.linalg.eigvals(Phi)

    def on_cut(re: float, im: float) -> bool:
        return bool(re < 0 and abs(im) <= NEG_REAL_TOL * np.hypot(re, im))

    m = Phi.shape[0]
    if not any(on_cut(e.real, e.imag) for e in ev):
        return principal_root(Phi, M), np.eye(m), M, True, False
    T, U, sdim = sla.schur(Phi, output="real", sort=on_cut)
    q = int(sdim)
    T11, T12, T22 = T[:q, :q], T[:q, q:], T[q:, q:]
    Y = sla.solve_sylvester(T11, -T22, -T12) if q < m else np.zeros((q, 0))
    V = np.eye(m)
    V[:q, q:] = Y
    Vinv = np.eye(m)
    Vinv[:q, q:] = -Y
    X11 = principal_root(-T11, M)
    if M % 2 == 1:
        X11, P, real_root, doubled = -X11, M, True, False
    else:
        P, real_root, doubled = 2 * M, False, True
    D = sla.block_diag(X11, principal_root(T22, M))
    sign = np.diag(np.r_[np.full(q, -1.0 if doubled else 1.0), np.ones(m - q)])
    return U @ V @ D @ Vinv @ U.T, U @ V @ sign @ Vinv @ U.T, P, real_root, doubled
