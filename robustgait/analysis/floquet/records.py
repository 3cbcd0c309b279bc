"""The result and the error of the Floquet transform, and the check of its input."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.errors import UserError


class FloquetError(UserError, ValueError):
    """The Floquet transform cannot be computed; the message names the cause and the fix."""


@dataclass(frozen=True)
class FloquetResult:
    """Floquet transform of a periodic LTV system restricted to its slow subspace.

    Attributes
    ----------
    A_bar : ndarray, shape (m, m)
        Real ``Ā`` with ``Ā^P = Φ_slow`` (eq. 13), ``Φ_slow`` the monodromy restricted to the
        slow invariant subspace (``Φ_slow²`` when the period was doubled).
    Lambda : ndarray, shape (P+1, n, m)
        ``Λ_k``: ``Λ_{k+1} Ā = A_k Λ_k`` (eq. 12), ``Λ_P = Λ_0`` (``= I`` when ``m == n``).
    Lambda_inv : ndarray, shape (P+1, m, n)
        ``Λinv_k``: ``Λinv_{k+1} A_k = Ā Λinv_k`` and ``Λinv_k Λ_k = I_m``; it projects along
        the fast subspace (the inverse of ``Λ_k`` in eq. 11 when ``m == n``).
    multipliers : ndarray, shape (n,), complex
        All Floquet multipliers (eigenvalues of ``Φ``, period ``M``), sorted by ``|.|``
        descending.  The ``m`` slow ones are eigenvalues of ``Φ_slow``; the fast ones come
        from the periodic Schur sweep (accurate magnitudes and phases, possibly underflowing
        to 0; see the module docstring for the floor exact zeros can impose); exact zeros
        (directions annihilated at some step) are 0.
    log10_abs_multipliers : ndarray, shape (n,)
        ``log10 |multiplier|`` from summed logarithms (no underflow); ``-inf`` for exact zeros.
    m : int
        Slow dimension.
    period : int
        ``P``: ``M``, or ``2M`` when period doubling was needed.
    period_doubled : bool
        True when ``P = 2M``.
    real_root : bool
        True when a real ``M``-th root of ``Φ_slow`` exists for the original period (no
        eigenvalue on the closed negative real axis, or ``M`` odd).
    recursion_residual : float
        ``max_k`` over ``k = 0..P-1`` (``A`` indexed ``k mod M``, stored ``Λ_P = Λ_0``) of the
        largest of ``‖Λinv_{k+1} A_k Λ_k − Ā‖/‖Ā‖``,
        ``‖Λ_{k+1} Ā − A_k Λ_k‖/(‖A_k‖ ‖Λ_k‖)`` and
        ``‖Λinv_{k+1} A_k − Ā Λinv_k‖/(‖Λinv_{k+1}‖ ‖A_k‖)`` (2-norms).  The first alone would
        not detect a ``Λ`` that fails to span an invariant subspace.
    periodicity_error : float
        Boundary mismatch of the recursion for ``Λ`` before the stored ``Λ_P`` was set to
        ``Λ_0``: ``max(‖G_0 − I‖, ‖G_M − J‖/‖J‖)`` with ``Λ_k = S_k G_k X``, ``S_k``
        orthonormal, ``J = I`` unless the period was doubled; i.e. the relative
        ``‖Λ_P − Λ_0‖`` up to ``cond(X)``.
    root_residual : float
        ``‖Ā^P − Φ_slow‖ / ‖Φ_slow‖`` in the basis of ``Ā``.
    max_cond_Lambda : float
        ``max_k cond(Λ_k)`` (``σ_max/σ_min`` of the ``n × m`` matrix).
    decoupling : float
        Invariance of the slow subspaces, the larger of
        ``max_k ‖(I − S_{k+1}S_{k+1}ᵀ) A_k S_k‖/‖A_k‖`` and its left analogue
        ``max_k ‖(I − W_k W_kᵀ) A_kᵀ W_{k+1}‖/‖A_k‖`` (0 up to rounding when ``m == n``).
    """

    A_bar: np.ndarray
    Lambda: np.ndarray
    Lambda_inv: np.ndarray
    multipliers: np.ndarray
    log10_abs_multipliers: np.ndarray
    m: int
    period: int
    period_doubled: bool
    real_root: bool
    recursion_residual: float
    periodicity_error: float
    root_residual: float
    max_cond_Lambda: float
    decoupling: float


# --------------------------------------------------------------------------- helpers


def check_steps(A: np.ndarray) -> np.ndarray:
    """Validate the stacked per-step matrices and return them as float64 ``(M, n, n)``."""
    A = np.asarray(A)
    if A.ndim != 3 or A.shape[1] != A.shape[2] or A.shape[0] < 1 or A.shape[1] < 1:
        raise FloquetError(
            f"A must have shape (M, n, n) with M, n >= 1, got {A.shape}; "
            "stack the per-step closed-loop matrices A_k along axis 0"
        )
    if np.iscomplexobj(A):
        if np.any(np.imag(A) != 0):
            raise FloquetError(
                "A has nonzero imaginary parts; pass the real closed-loop Jacobians A_k"
            )
        A = A.real
    if not np.issubdtype(A.dtype, np.number) and A.dtype != np.bool_:
        raise FloquetError(f"A must be numeric, got dtype {A.dtype}; pass a float array")
    A = A.astype(np.float64)
    bad = ~np.isfinite(A).all(axis=(1, 2))
    if bad.any():
        steps = np.flatnonzero(bad).tolist()
        raise FloquetError(
            f"A contains NaN or inf at steps {steps[:10]}; fix the linearization at those "
            "steps before the Floquet stage"
        )
    return A
