"""Discrete-time Floquet transform of a periodic LTV system (Theorem 2, eq. 10-16).

The closed loop linearized along a gait is the periodic LTV system
``δz_{k+1} = A_k δz_k`` with period ``M`` (eq. 9).  Theorem 2 asks for a periodic, invertible
``Λ_k`` and a constant ``Ā`` with ``Λ_{k+1} Ā = A_k Λ_k`` (eq. 12), hence ``Ā^M = Φ`` with the
monodromy ``Φ = A_{M-1} ⋯ A_0`` (eq. 13).

On real gait data this cannot be done literally (DESIGN.md §3, traps 3 and 10): the stiff MPC
weights give multipliers of 1e-50 .. 1e-130 and the touchdown steps are rank deficient, so
``Φ`` has exact zero multipliers, the plain product returns noise for the tiny ones, its
``M``-th root is complex and the ``Λ`` recursion explodes.  This module therefore works on the
*slow* invariant subspace only (DESIGN.md §4): the columns of ``Λ_k`` (``n × m``) span the slow
invariant subspace at time ``k`` and ``Λinv_k`` (``m × n``) projects along the fast one.  Every
step uses orthogonal transformations and products with ``A_k`` or ``A_kᵀ`` only; no ``A_k`` is
ever inverted and no product of many ``A_k`` is formed (except in :func:`monodromy`, which is
for reference and plots); the only product formed is the ``m × m`` slow monodromy.

Algorithm (what :func:`floquet_transform` does)
-----------------------------------------------
1. *Multiplier magnitudes without underflow.*  Periodic orthogonal iteration with ``n``
   columns, a periodic Schur / Lyapunov-exponent sweep: ``A_k Q_k = Q_{k+1} R_k`` (QR with a
   nonnegative diagonal, random orthogonal ``Q_0``), repeated over periods.  Once the
   wrap-around ``Z = Q_0ᵀ Q_M`` is block diagonal, the eigenvalues of the diagonal blocks of
   ``Z ∏ R_k`` are the multipliers.  They are evaluated from the diagonal blocks of the
   ``R_k`` with per-step rescaling (logarithms are summed), so 1e-300 is as accurate as 0.8
   and phases are available too; a complex pair is a 2×2 block whose magnitude comes from
   its determinant (summed logs of the diagonals).
2. *Exact zeros.*  A column whose diagonal ``R_k[i, i]`` is ``≤ rank_tol · ‖A_k‖₂`` at some
   step is annihilated there: its multiplier is exactly zero (``0``, ``log10 = -inf``).
   Limitation: if such directions decay *more slowly* between the annihilating steps than
   some genuine fast mode (e.g. footholds held constant between touchdowns, DESIGN.md §3
   trap 10), the rounding they leave behind (≈ eps per annihilation, amplified by their gain
   over the period) sets a floor below which fast multipliers are not determined by the data
   to any backward-stable method.  Blocks containing such zeros are then reported
   column-wise (Lyapunov-exponent estimates, typically within a few decades near the floor,
   ≈ 1e-32 with two resets per period).  This does not affect the split, the slow part or
   ``Λ``: the floor is far below ``fast_threshold``.
3. *Split.*  ``m`` = number of multipliers with ``|λ| > fast_threshold``; a gap
   ``|λ_m| / |λ_{m+1}| ≥ min_gap`` is required.  If there is none at the threshold, the split
   moves to the admissible gap nearest to the threshold (in decades); if no gap exists,
   :class:`FloquetError` is raised.
4. *Slow right bases* ``S_k`` (``n × m``, orthonormal): forward periodic orthogonal iteration
   with ``m`` columns until ``span S_0`` is stable (the fast part decays, so this is stable and
   needs no inverse); then ``S_{k+1} T_k = A_k S_k`` with ``T_k = S_{k+1}ᵀ A_k S_k`` and
   ``S_M = S_0``, so ``Φ_slow = T_{M-1} ⋯ T_0`` in the ``S_0`` basis.
5. *Slow left bases* ``W_k`` (orthonormal basis of the orthogonal complement of the fast
   subspace) by backward orthogonal iteration with ``A_kᵀ``.  The oblique projector onto
   ``span S_k`` along the fast subspace is ``S_k (W_kᵀ S_k)⁻¹ W_kᵀ``.
6. *Real root* of ``Φ_slow`` (eq. 13).  If ``Φ_slow`` has no eigenvalue on the closed negative
   real axis, ``Ā`` is its principal ``M``-th root (real).  Otherwise the negative-real part is
   split off by an ordered real Schur form and a Sylvester equation: for odd ``M`` it gets the
   real odd root ``-(-Φ_neg)^{1/M}`` (``real_root=True``); for even ``M`` no real ``M``-th root
   exists in general (Culver), and the remedy is *period doubling*: ``P = 2M`` and
   ``Ā^{2M} = Φ_slow²`` with ``Ā = (-Φ_neg)^{1/M} ⊕ Φ_rest^{1/M}`` (``real_root=False``,
   ``period_doubled=True``).  ``Λ`` is then ``2M``-periodic (``Λ_M = -Λ_0`` on the negative
   modes).
7. *Transform.*  ``Λ_k = S_k G_k X`` with ``G_{k+1} Ā = T_k G_k``, ``G_0 = I``, and
   ``Λinv_k = (W_kᵀ Λ_k)⁻¹ W_kᵀ`` (eq. 11-12).  The plain recursion
   ``G_{k+1} = T_k G_k Ā⁻¹`` amplifies rounding by the spread of the slow multipliers; ``G_k``
   is instead solved entry by entry in a periodic complex Schur form of the ``T_k``, each
   scalar recurrence in its stable direction (see ``_floquet_gains``).  With period doubling
   ``G_{k+M} = G_k J``, ``J = Φ_slow Ā^{-M}`` (``±I`` on the spectral subspaces).  When
   ``m == n``: ``S_0 = I`` and ``X = I``, so ``Λ_0 = Λ_P = I`` exactly, as in the paper.  When
   ``m < n``, ``Λ_0`` is not square and the similarity ``X`` (``Ā → X⁻¹ Ā X``) is free: it is
   chosen among a few candidates (identity, inverse square roots of the arithmetic and
   harmonic means of ``G_kᵀ G_k``) to minimize ``max_k cond(Λ_k)``.

Accuracy: the residuals grow with the spread ``max|λ| / min|λ|`` of the *slow* multipliers
(the fast ones do not matter): ≈ 1e-13 for a spread of 1e2, ≲ 1e-9 for 1e6 (the worst case
with the default ``fast_threshold`` and a stable gait), ≈ 1e-4 for 5e11.  Lowering
``fast_threshold`` below ~1e-7 therefore costs accuracy; the reported residuals say so.

The stored ``Λ_P`` and ``Λinv_P`` are *exactly* ``Λ_0`` and ``Λinv_0``; the boundary mismatch of
the recursion is reported as ``periodicity_error``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from robustgait.errors import UserError

__all__ = [
    "FloquetError",
    "FloquetResult",
    "floquet_transform",
    "h_norms",
    "monodromy",
    "rank_profile",
    "transform_io",
]

#: Default relative tolerance of a *single step* for rank decisions (eq. 10, exact zeros):
#: a direction is annihilated by step ``k`` when its singular value in ``A_k U`` is
#: ``≤ RANK_TOL · ‖A_k‖₂``.  Far above rounding of Jacobians from KKT differentiation
#: (~1e-13) and far below any genuine per-step contraction on gait data (≥ ~1e-3).
RANK_TOL = 1e-9
#: A split of the periodic Schur sweep between blocks is accepted when the wrap-around
#: rotation couples them by less than this (backward error of the magnitudes).
_SPLIT_TOL = 1e-11
#: Sweeps stop when every log10 magnitude changed by less than this between two sweeps.
_LOG_CONV_TOL = 1e-10
#: Subspace iterations stop when ``‖(I - S Sᵀ) S_new‖_F`` is below this ...
_SUBSPACE_TOL = 1e-13
#: ... and are rejected (FloquetError) when they end above this.
_SUBSPACE_ACCEPT = 1e-8
#: An eigenvalue with Re < 0 and |Im| ≤ this·|λ| counts as lying on the branch cut.
_NEG_REAL_TOL = 1.5e-8
#: Largest relative imaginary part of a computed principal root that may be discarded.
_IMAG_TOL = 1e-10
#: Fixed seed of the random starting bases (results are deterministic).
_SEED = 20240611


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


def _check_A(A: np.ndarray) -> np.ndarray:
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


def _qr_pos(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin QR with a nonnegative diagonal of ``R`` (unique for full column rank)."""
    Q, R = np.linalg.qr(Y)
    d = np.sign(np.diag(R))
    d[d == 0] = 1.0
    return Q * d, R * d[:, None]


def _image_basis(Y: np.ndarray, thr: float) -> np.ndarray:
    """Orthonormal basis of the numerical range of ``Y``: singular values ``> thr``."""
    if Y.shape[1] == 0:
        return Y
    U, s, _ = np.linalg.svd(Y, full_matrices=False)
    return U[:, : int(np.count_nonzero(s > thr))]


def _random_orth(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """Random ``n × m`` orthonormal starting basis (generic: no structural deficiency)."""
    return _qr_pos(rng.standard_normal((n, m)))[0]


def _step_norms(A: np.ndarray) -> np.ndarray:
    return np.linalg.norm(A, ord=2, axis=(1, 2))


def _norm2(X: np.ndarray) -> float:
    return float(np.linalg.norm(X, 2)) if X.size else 0.0


# --------------------------------------------------------------------------- public: reference


def monodromy(A: np.ndarray) -> np.ndarray:
    """Plain product ``Φ = A_{M-1} ⋯ A_1 A_0`` (right-hand side of eq. 13).

    For reference and plots only: on stiff data its small eigenvalues are rounding noise
    (DESIGN.md §3, trap 3); use :func:`floquet_transform` for the multipliers.

    Parameters
    ----------
    A : ndarray, shape (M, n, n)
        Per-step matrices ``A_k``.

    Returns
    -------
    ndarray, shape (n, n)
    """
    A = _check_A(A)
    Phi = np.eye(A.shape[1])
    for Ak in A:
        Phi = Ak @ Phi
    return Phi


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
    A = _check_A(A)
    if not (np.isfinite(tol) and tol >= 0):
        raise FloquetError(f"tol must be a finite number >= 0, got {tol}; e.g. 1e-9")
    M, n, _ = A.shape
    norms = _step_norms(A)
    ranks = np.zeros((n, M), dtype=int)
    for j in range(M):
        U = np.eye(n)
        for i in range(n):
            k = (j + i) % M
            U = _image_basis(A[k] @ U, tol * norms[k])
            ranks[i, j] = U.shape[1]
            if U.shape[1] == 0:
                break
    return ranks


# --------------------------------------------------------------------------- multipliers


def _block_splits(Z: np.ndarray) -> list[int]:
    """Block boundaries of the (nearly block-diagonal) orthogonal wrap ``Z = Q_0ᵀ Q_M``."""
    r = Z.shape[0]
    splits = [0]
    for j in range(1, r):
        if np.linalg.norm(Z[j:, :j]) <= _SPLIT_TOL:
            splits.append(j)
    splits.append(r)
    return splits


def _block_multipliers(
    Z: np.ndarray, Rs: list[np.ndarray], zero_col: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Multipliers (complex, may underflow), log10 magnitudes and a "noisy" mask (steps 1-2).

    ``zero_col[i]`` flags a column whose diagonal ``R_k[i, i]`` is annihilated at some step:
    its multiplier is an exact zero.  A block holding such a column is reported column-wise
    (Lyapunov-exponent estimates) and flagged noisy; other blocks by their eigenvalues.
    """
    splits = _block_splits(Z)
    diag = np.array([np.diag(R) for R in Rs])  # (M, r), nonnegative
    with np.errstate(divide="ignore"):
        logdiag = np.log10(np.abs(diag)).sum(axis=0)
    vals: list[complex] = []
    logs: list[float] = []
    noisy = np.zeros(Z.shape[0], dtype=bool)
    for a, b in zip(splits[:-1], splits[1:], strict=True):
        Zb = Z[a:b, a:b]
        nzero = int(np.count_nonzero(zero_col[a:b]))
        if nzero:
            noisy[a:b] = b - a > 1
            # Exact zeros make the block's coupling rounding noise (their pseudo-values ~
            # eps·gains are not invariant): per-column Lyapunov estimates instead.
            for j in range(a, b):
                lg = -np.inf if zero_col[j] else float(logdiag[j])
                vals.append(complex(10.0**lg))
                logs.append(lg)
            continue
        if b - a == 1:
            lg = float(logdiag[a] + np.log10(abs(Zb[0, 0])))
            vals.append(complex(np.sign(Zb[0, 0]) * 10.0**lg))
            logs.append(lg)
            continue
        N = np.eye(b - a)
        s = 0.0
        for R in Rs:
            N = R[a:b, a:b] @ N
            nrm = np.linalg.norm(N)
            if nrm == 0.0:
                break
            N /= nrm
            s += np.log10(nrm)
        else:
            nrm = 1.0
        if nrm == 0.0:
            vals.extend([0j] * (b - a))
            logs.extend([-np.inf] * (b - a))
            continue
        ev = np.linalg.eigvals(Zb @ N)
        if b - a == 2 and abs(ev[0].imag) > 0:
            # complex pair: |λ|² = det(Z_b) ∏ r_ii exactly, from summed logs
            lg = 0.5 * float(logdiag[a:b].sum() + np.log10(abs(np.linalg.det(Zb))))
            lgs = np.array([lg, lg])
        else:
            with np.errstate(divide="ignore"):
                lgs = s + np.log10(np.abs(ev))
        for e, lg in zip(ev, lgs, strict=True):
            vals.append(complex(e / abs(e) * 10.0**lg) if np.isfinite(lg) else 0j)
            logs.append(float(lg))
    return np.array(vals, dtype=complex), np.array(logs), noisy


def _sort_desc(vals: np.ndarray, logs: np.ndarray, *rest: np.ndarray) -> tuple:
    """Sort by log10 magnitude descending (conjugate pairs: positive imaginary part first)."""
    order = np.lexsort((-vals.imag, -logs))
    return (vals[order], logs[order], *(r[order] for r in rest))


def _periodic_schur_multipliers(
    A: np.ndarray, rank_tol: float, max_sweeps: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """All multipliers by periodic orthogonal iteration with ``n`` columns (steps 1-2)."""
    M, n, _ = A.shape
    thr = rank_tol * _step_norms(A)
    Q0 = _random_orth(n, n, rng)
    prev = None
    vals = logs = None
    for _ in range(max(max_sweeps, 2)):
        Q = Q0
        Rs = []
        zero_col = np.zeros(n, dtype=bool)
        for k in range(M):
            Q, R = _qr_pos(A[k] @ Q)
            Rs.append(R)
            zero_col |= np.diag(R) <= thr[k]
        vals, logs, noisy = _sort_desc(*_block_multipliers(Q0.T @ Q, Rs, zero_col))
        Q0 = Q
        if prev is not None and np.array_equal(np.isinf(logs), np.isinf(prev)):
            check = np.isfinite(logs) & ~noisy
            if np.all(np.abs(logs[check] - prev[check]) <= _LOG_CONV_TOL):
                break
        prev = logs
    return vals, logs


def _choose_split(logs: np.ndarray, fast_threshold: float, min_gap: float) -> int:
    """Slow dimension ``m`` (step 3); ``logs`` sorted descending, ``-inf`` for zeros."""
    n = logs.size
    lthr = np.log10(fast_threshold) if fast_threshold > 0 else -np.inf
    lgap = np.log10(min_gap)
    m0 = int(np.count_nonzero(logs > lthr))
    if m0 == n:
        return n
    if m0 == 0:
        raise FloquetError(
            f"all {n} multipliers are below fast_threshold={fast_threshold:g} (largest "
            f"|λ| = 10^{logs[0]:.1f}); the period map has no slow part: lower fast_threshold"
        )
    with np.errstate(invalid="ignore"):
        gaps = np.nan_to_num(logs[:-1] - logs[1:], nan=0.0)  # gaps[j-1]: after j slow modes
    if gaps[m0 - 1] >= lgap:
        return m0
    best, best_d = None, np.inf
    for j in range(1, n):
        if not gaps[j - 1] >= lgap:
            continue
        d = (lthr - logs[j - 1]) if j > m0 else (logs[j] - lthr)
        if d < best_d or (d == best_d and best is not None and j > best):
            best, best_d = j, d
    if best is None:
        raise FloquetError(
            f"no gap of min_gap={min_gap:g} separates slow from fast multipliers "
            f"(log10|λ| = {np.round(logs, 2).tolist()}); lower min_gap or check the model"
        )
    return best


# --------------------------------------------------------------------------- slow subspaces


def _converge_subspace(sweep, X0: np.ndarray, max_sweeps: int, what: str) -> np.ndarray:
    """Iterate ``X ← sweep(X)`` until ``span X`` is stable (steps 4 and 5)."""
    X = X0
    change_prev = np.inf
    change = np.inf
    for _ in range(max_sweeps):
        Xn = sweep(X)
        change = float(np.linalg.norm(Xn - X @ (X.T @ Xn)))
        X = Xn
        if change <= _SUBSPACE_TOL or (change <= 1e-10 and change >= 0.5 * change_prev):
            return X
        change_prev = change
    if change > _SUBSPACE_ACCEPT:
        raise FloquetError(
            f"the {what} slow subspace did not converge in max_sweeps={max_sweeps} sweeps "
            f"(last change {change:.1e}); increase max_sweeps or min_gap"
        )
    return X


def _slow_right(A: np.ndarray, m: int, max_sweeps: int, rng: np.random.Generator):
    """``S_k`` (k = 0..M, ``S_M = S_0``) and ``T_k = S_{k+1}ᵀ A_k S_k`` (step 4)."""
    M, n, _ = A.shape

    def sweep(S: np.ndarray) -> np.ndarray:
        for Ak in A:
            S = _qr_pos(Ak @ S)[0]
        return S

    if m == n:
        S0 = np.eye(n)
    else:
        S0 = _converge_subspace(sweep, _random_orth(n, m, rng), max_sweeps, "right")
    Ss = [S0]
    Ts = []
    for k in range(M - 1):
        S, R = _qr_pos(A[k] @ Ss[-1])
        Ss.append(S)
        Ts.append(R)
    Ts.append(S0.T @ (A[M - 1] @ Ss[-1]))
    Ss.append(S0)
    return Ss, Ts


def _slow_left(A: np.ndarray, m: int, max_sweeps: int, rng: np.random.Generator):
    """``W_k`` (k = 0..M, ``W_M = W_0``), orthonormal, ``span W_k = (fast_k)^⊥`` (step 5)."""
    M, n, _ = A.shape

    def sweep(W: np.ndarray) -> np.ndarray:
        for Ak in A[::-1]:
            W = _qr_pos(Ak.T @ W)[0]
        return W

    W0 = _converge_subspace(sweep, _random_orth(n, m, rng), max_sweeps, "left")
    Ws = [W0] * (M + 1)
    for k in range(M - 1, 0, -1):
        Ws[k] = _qr_pos(A[k].T @ Ws[k + 1])[0]
    return Ws


# --------------------------------------------------------------------------- real root


def _principal_root(X: np.ndarray, p: int) -> np.ndarray:
    """Real principal ``p``-th root of a real matrix without eigenvalues on ℝ⁻ (eq. 13)."""
    if X.shape[0] == 0:
        return X.copy()
    R = np.asarray(sla.fractional_matrix_power(X, 1.0 / p))
    if np.iscomplexobj(R):
        imag = np.linalg.norm(R.imag)
        if imag > _IMAG_TOL * max(np.linalg.norm(R.real), 1e-300):
            raise FloquetError(
                f"the principal root of the slow monodromy came out complex (relative "
                f"imaginary part {imag / np.linalg.norm(R.real):.1e}); the slow monodromy is "
                "too ill-conditioned: raise fast_threshold"
            )
        R = R.real
    if not np.isfinite(R).all():
        raise FloquetError("the root of the slow monodromy is not finite; check A for overflow")
    return R


def _real_root(Phi: np.ndarray, M: int) -> tuple[np.ndarray, np.ndarray, int, bool, bool]:
    """``(Ā, J, P, real_root, period_doubled)`` with ``Ā^P = Φ`` or ``Φ²`` (step 6).

    ``J = Φ Ā^{-M}`` is ``I``, or with period doubling the involution that is ``-I`` on the
    negative-real invariant subspace and ``I`` on the rest (it commutes with ``Ā``).
    """
    ev = np.linalg.eigvals(Phi)

    def on_cut(re: float, im: float) -> bool:
        return bool(re < 0 and abs(im) <= _NEG_REAL_TOL * np.hypot(re, im))

    m = Phi.shape[0]
    if not any(on_cut(e.real, e.imag) for e in ev):
        return _principal_root(Phi, M), np.eye(m), M, True, False
    T, U, sdim = sla.schur(Phi, output="real", sort=on_cut)
    q = int(sdim)
    T11, T12, T22 = T[:q, :q], T[:q, q:], T[q:, q:]
    Y = sla.solve_sylvester(T11, -T22, -T12) if q < m else np.zeros((q, 0))
    V = np.eye(m)
    V[:q, q:] = Y
    Vinv = np.eye(m)
    Vinv[:q, q:] = -Y
    X11 = _principal_root(-T11, M)
    if M % 2 == 1:
        X11, P, real_root, doubled = -X11, M, True, False
    else:
        P, real_root, doubled = 2 * M, False, True
    D = sla.block_diag(X11, _principal_root(T22, M))
    sign = np.diag(np.r_[np.full(q, -1.0 if doubled else 1.0), np.ones(m - q)])
    return U @ V @ D @ Vinv @ U.T, U @ V @ sign @ Vinv @ U.T, P, real_root, doubled


def _ordered_schur(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complex Schur form ``X = U R Uᴴ`` with ``|R_ii|`` descending (adjacent Givens swaps)."""
    R, U = sla.schur(X.astype(complex), output="complex")
    m = R.shape[0]
    for _ in range(m):
        swapped = False
        for i in range(m - 1):
            a, b, c = R[i, i], R[i, i + 1], R[i + 1, i + 1]
            if abs(c) <= abs(a):
                continue
            x = np.array([b, c - a])
            x /= np.linalg.norm(x)
            G = np.array([[x[0], -np.conj(x[1])], [x[1], np.conj(x[0])]])
            R[:, i : i + 2] = R[:, i : i + 2] @ G
            R[i : i + 2, :] = G.conj().T @ R[i : i + 2, :]
            U[:, i : i + 2] = U[:, i : i + 2] @ G
            R[i + 1, i] = 0.0
            swapped = True
        if not swapped:
            break
    return U, R


def _floquet_gains(
    Ts: list[np.ndarray], A_bar: np.ndarray, J: np.ndarray, Phi: np.ndarray
) -> tuple[list[np.ndarray], float]:
    """``G_k`` (k = 0..M) with ``G_{k+1} Ā = T_k G_k``, ``G_0 = I``, ``G_M = J`` (step 7).

    The plain recursion ``G_{k+1} = T_k G_k Ā⁻¹`` amplifies rounding by the spread of the
    slow multipliers (``max|λ|/min|λ|`` per period).  Instead the ``T_k`` are brought to a
    periodic complex Schur form ``T_k = U_{k+1} R_k U_kᴴ`` (``U_M = U_0`` = ordered Schur
    vectors of ``Φ_slow``, propagated by QR), where ``Ā`` and ``J`` are upper triangular too;
    every entry of ``Ĝ_k = U_kᴴ G_k U_0`` then obeys a scalar periodic recurrence, which is
    solved in its stable direction (forward from ``Ĝ_0 = I`` or backward from ``Ĝ_M = Ĵ``).
    Returns the real ``G_k`` and the boundary mismatch ``max(‖G_0 − I‖, ‖G_M − J‖)``.
    """
    M = len(Ts)
    m = A_bar.shape[0]
    U0, _ = _ordered_schur(Phi)
    Us = [U0]
    Rs = []
    for k in range(M - 1):
        Q, R = np.linalg.qr(Ts[k] @ Us[-1])
        d = np.diag(R).copy()
        d = np.where(d == 0, 1.0, d / np.where(d == 0, 1.0, np.abs(d)))
        Us.append(Q * d)
        Rs.append(np.conj(d)[:, None] * R)
    Rs.append(U0.conj().T @ Ts[M - 1] @ Us[-1])
    Us.append(U0)
    Rs = np.triu(np.array(Rs))  # (M, m, m); below-diagonal parts are rounding
    Ah = np.triu(U0.conj().T @ A_bar @ U0)
    Jh = np.triu(U0.conj().T @ J @ U0)
    Gh = np.zeros((M + 1, m, m), dtype=complex)
    Gh[0] = np.eye(m)
    Gh[M] = Jh
    rdiag = np.array([np.diag(R) for R in Rs])  # (M, m)
    with np.errstate(divide="ignore"):
        logr = np.log(np.abs(rdiag)).sum(axis=0)
    for j in range(m):
        for i in range(j, -1, -1):
            # b_k = Σ_{l>i} R_k[i,l] Ĝ_k[l,j] − Σ_{l<j} Ĝ_{k+1}[i,l] Ā[l,j]
            b = np.einsum("kl,kl->k", Rs[:, i, i + 1 : j + 1], Gh[:M, i + 1 : j + 1, j])
            b -= Gh[1:, i, i:j] @ Ah[i:j, j]
            a, r = Ah[j, j], rdiag[:, i]
            if i == j or logr[i] <= M * np.log(abs(a)):
                x = Gh[0, i, j]
                for k in range(M):
                    x = (r[k] * x + b[k]) / a
                    Gh[k + 1, i, j] = x
            else:
                x = Gh[M, i, j]
                for k in range(M - 1, -1, -1):
                    x = (a * x - b[k]) / r[k]
                    Gh[k, i, j] = x
    G = [np.real(Us[k] @ Gh[k] @ U0.conj().T) for k in range(M + 1)]
    mismatch = max(_norm2(G[0] - np.eye(m)), _norm2(G[M] - J) / max(_norm2(J), 1e-300))
    return G, mismatch


# --------------------------------------------------------------------------- main


def floquet_transform(
    A: np.ndarray,
    *,
    fast_threshold: float = 1e-6,
    min_gap: float = 1e2,
    max_sweeps: int = 50,
    rank_tol: float = RANK_TOL,
) -> FloquetResult:
    """Discrete-time Floquet transform on the slow subspace (Theorem 2, eq. 11-13).

    Computes ``Ā`` (real), ``Λ_k`` and ``Λinv_k`` with ``Λ_{k+1} Ā = A_k Λ_k`` and
    ``Λinv_{k+1} A_k = Ā Λinv_k`` (eq. 12), ``Ā^P = Φ_slow`` (eq. 13), by the structure-
    preserving slow/fast split described in the module docstring: periodic orthogonal
    iterations with ``A_k`` and ``A_kᵀ`` only, no inverse of any ``A_k``, no long products.
    Works with exact zero multipliers (rank-deficient steps, where Assumption 3 fails for the
    full state, DESIGN.md §3 trap 10) and multipliers down to 1e-300 and below.

    Parameters
    ----------
    A : ndarray, shape (M, n, n)
        Per-step closed-loop matrices ``A_k`` of eq. (9), ``k = 0..M-1``.
    fast_threshold : float, optional
        Multipliers with ``|λ| ≤ fast_threshold`` (per period) are fast and split off.
    min_gap : float, optional
        Required ratio ``|λ_m| / |λ_{m+1}|`` at the split.  If the threshold does not sit in
        such a gap, the split moves to the admissible gap nearest to it (in decades);
        if there is none, :class:`FloquetError` is raised.
    max_sweeps : int, optional
        Maximum number of periods of each orthogonal iteration.
    rank_tol : float, optional
        Single-step relative tolerance for exact zeros (see :func:`rank_profile`).

    Returns
    -------
    FloquetResult

    Raises
    ------
    FloquetError
        Malformed input, no slow part, no spectral gap, or a non-converged iteration.
    """
    A = _check_A(A)
    if not (np.isfinite(fast_threshold) and 0 <= fast_threshold):
        raise FloquetError(
            f"fast_threshold must be finite and >= 0, got {fast_threshold}; e.g. 1e-6"
        )
    if not (np.isfinite(min_gap) and min_gap >= 1):
        raise FloquetError(f"min_gap must be finite and >= 1, got {min_gap}; e.g. 1e2")
    if not (np.isfinite(rank_tol) and rank_tol >= 0):
        raise FloquetError(f"rank_tol must be finite and >= 0, got {rank_tol}; e.g. 1e-9")
    if int(max_sweeps) != max_sweeps or max_sweeps < 1:
        raise FloquetError(f"max_sweeps must be a positive integer, got {max_sweeps}; e.g. 50")
    max_sweeps = int(max_sweeps)
    M, n, _ = A.shape
    rng = np.random.default_rng(_SEED)

    # 1-2: all multiplier magnitudes, exact zeros
    vals, logs = _periodic_schur_multipliers(A, rank_tol, max_sweeps, rng)

    # 3: split
    m = _choose_split(logs, fast_threshold, min_gap)

    # 4-5: slow bases
    Ss, Ts = _slow_right(A, m, max_sweeps, rng)
    Ws = None if m == n else _slow_left(A, m, max_sweeps, rng)
    norms = _step_norms(A)
    scale = np.where(norms > 0, norms, 1.0)
    decoupling = 0.0
    for k in range(M):
        res = A[k] @ Ss[k] - Ss[k + 1] @ Ts[k]
        decoupling = max(decoupling, _norm2(res) / scale[k])
        if Ws is not None:
            Y = A[k].T @ Ws[k + 1]
            decoupling = max(decoupling, _norm2(Y - Ws[k] @ (Ws[k].T @ Y)) / scale[k])

    Phi_slow = np.eye(m)
    for Tk in Ts:
        Phi_slow = Tk @ Phi_slow
    ev_slow = np.linalg.eigvals(Phi_slow)
    with np.errstate(divide="ignore"):
        lg_slow = np.log10(np.abs(ev_slow))
    v_slow, l_slow = _sort_desc(ev_slow.astype(complex), lg_slow)
    multipliers = np.concatenate([v_slow, vals[m:]])
    log10_abs = np.concatenate([l_slow, logs[m:]])

    # 6: real root, period doubling if needed
    A_bar, J, P, real_root, doubled = _real_root(Phi_slow, M)
    Phi_P = Phi_slow @ Phi_slow if doubled else Phi_slow

    # 7: Λ_k = S_k G_k X; with doubling G_{k+M} = G_k J (Φ Ā^{-M} = J commutes with Ā)
    G, periodicity = _floquet_gains(Ts, A_bar, J, Phi_slow)
    G[0] = np.eye(m)
    G[M] = J.copy()
    if doubled:
        G = G + [Gk @ J for Gk in G[1:]]
        G[P] = np.eye(m)
    X = _best_similarity(G[:P]) if m < n else np.eye(m)
    Xinv = np.linalg.inv(X)
    A_bar = Xinv @ A_bar @ X
    Phi_P = Xinv @ Phi_P @ X
    Lam = np.array([Ss[k % M] @ G[k] @ X for k in range(P + 1)])
    if m == n:
        Lam_inv = np.array([np.linalg.solve(G[k] @ X, Ss[k % M].T) for k in range(P + 1)])
    else:
        Lam_inv = np.array(
            [np.linalg.solve(Ws[k % M].T @ Lam[k], Ws[k % M].T) for k in range(P + 1)]
        )
    if m == n:
        Lam[0] = Lam[P] = np.eye(n)  # exact (eq. 12 with Λ_0 = Λ_M = I)

    # diagnostics
    nA = _norm2(A_bar)
    rec = 0.0
    for k in range(P):
        Ak = A[k % M]
        nk = scale[k % M]
        r1 = _norm2(Lam_inv[k + 1] @ Ak @ Lam[k] - A_bar) / nA
        r2 = _norm2(Lam[k + 1] @ A_bar - Ak @ Lam[k]) / (nk * _norm2(Lam[k]))
        r3 = _norm2(Lam_inv[k + 1] @ Ak - A_bar @ Lam_inv[k]) / (nk * _norm2(Lam_inv[k + 1]))
        rec = max(rec, r1, r2, r3)
    root_res = _norm2(np.linalg.matrix_power(A_bar, P) - Phi_P) / _norm2(Phi_P)
    max_cond = float(max(np.linalg.cond(L) for L in Lam))

    return FloquetResult(
        A_bar=A_bar,
        Lambda=Lam,
        Lambda_inv=Lam_inv,
        multipliers=multipliers,
        log10_abs_multipliers=log10_abs,
        m=m,
        period=P,
        period_doubled=doubled,
        real_root=real_root,
        recursion_residual=float(rec),
        periodicity_error=float(periodicity),
        root_residual=float(root_res),
        max_cond_Lambda=max_cond,
        decoupling=float(decoupling),
    )


def _best_similarity(G: list[np.ndarray]) -> np.ndarray:
    """Similarity ``X`` minimizing ``max_k cond(G_k X)`` among a few candidates (step 7)."""
    m = G[0].shape[0]
    grams = np.array([Gk.T @ Gk for Gk in G])
    cands = [np.eye(m)]
    try:
        arith = grams.mean(axis=0)
        harm = np.array([np.linalg.inv(g) for g in grams]).mean(axis=0)
        w, V = np.linalg.eigh(0.5 * (arith + arith.T))
        cands.append(V @ np.diag(w**-0.5) @ V.T)
        w, V = np.linalg.eigh(0.5 * (harm + harm.T))
        cands.append(V @ np.diag(w**0.5) @ V.T)
    except np.linalg.LinAlgError:  # pragma: no cover - G_k are invertible by construction
        pass
    best, best_c = cands[0], np.inf
    for X in cands:
        if not np.isfinite(X).all():
            continue
        c = max(np.linalg.cond(Gk @ X) for Gk in G)
        if c < best_c:
            best, best_c = X, c
    return best


# --------------------------------------------------------------------------- inputs/outputs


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
