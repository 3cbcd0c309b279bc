"""Discrete-time Floquet transform of a periodic LTV system (Theorem 2, eq. 10-16).

The closed loop linearized along a gait is the periodic LTV system
``δz_{k+1} = A_k δz_k`` with period ``M`` (eq. 9).  Theorem 2 asks for a periodic, invertible
``Λ_k`` and a constant ``Ā`` with ``Λ_{k+1} Ā = A_k Λ_k`` (eq. 12), hence ``Ā^M = Φ`` with the
monodromy ``Φ = A_{M-1} ⋯ A_0`` (eq. 13).

On real gait data this cannot be done literally (docs/design.md, traps 3 and 10): the stiff MPC
weights give multipliers of 1e-50 .. 1e-130 and the touchdown steps are rank deficient, so ``Φ`` has
exact zero multipliers, the plain product returns noise for the tiny ones, its ``M``-th root is
complex and the ``Λ`` recursion explodes.  This module therefore works on the *slow* invariant
subspace only (docs/design.md §5.2): the columns of ``Λ_k`` (``n × m``) span the slow invariant
subspace at time ``k`` and ``Λinv_k`` (``m × n``) projects along the fast one.  Every step uses
orthogonal transformations and products with ``A_k`` or ``A_kᵀ`` only; no ``A_k`` is ever inverted
and no product of many ``A_k`` is formed (except in :func:`monodromy`, which is for reference and
plots); the only product formed is the ``m × m`` slow monodromy.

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
   some genuine fast mode (e.g. footholds held constant between touchdowns, docs/design.md,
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

import numpy as np
import scipy.linalg as sla

from robustgait.analysis.certify import periodic_product
from robustgait.analysis.floquet.multipliers import (
    choose_split,
    periodic_schur_multipliers,
    sort_desc,
)
from robustgait.analysis.floquet.orthogonal import norm2, step_norms
from robustgait.analysis.floquet.records import FloquetError, FloquetResult, check_steps
from robustgait.analysis.floquet.root import monodromy_root
from robustgait.analysis.floquet.subspace import slow_left, slow_right
from robustgait.analysis.floquet.tolerances import RANK_TOL, SEED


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
    mismatch = max(norm2(G[0] - np.eye(m)), norm2(G[M] - J) / max(norm2(J), 1e-300))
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
    full state, docs/design.md, trap 10) and multipliers down to 1e-300 and below.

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
    A = check_steps(A)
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
    rng = np.random.default_rng(SEED)

    # 1-2: all multiplier magnitudes, exact zeros
    vals, logs = periodic_schur_multipliers(A, rank_tol, max_sweeps, rng)

    # 3: split
    m = choose_split(logs, fast_threshold, min_gap)

    # 4-5: slow bases
    Ss, Ts = slow_right(A, m, max_sweeps, rng)
    Ws = None if m == n else slow_left(A, m, max_sweeps, rng)
    norms = step_norms(A)
    scale = np.where(norms > 0, norms, 1.0)
    decoupling = 0.0
    for k in range(M):
        res = A[k] @ Ss[k] - Ss[k + 1] @ Ts[k]
        decoupling = max(decoupling, norm2(res) / scale[k])
        if Ws is not None:
            Y = A[k].T @ Ws[k + 1]
            decoupling = max(decoupling, norm2(Y - Ws[k] @ (Ws[k].T @ Y)) / scale[k])

    Phi_slow = periodic_product(Ts)
    ev_slow = np.linalg.eigvals(Phi_slow)
    with np.errstate(divide="ignore"):
        lg_slow = np.log10(np.abs(ev_slow))
    v_slow, l_slow = sort_desc(ev_slow.astype(complex), lg_slow)
    multipliers = np.concatenate([v_slow, vals[m:]])
    log10_abs = np.concatenate([l_slow, logs[m:]])

    # 6: real root, period doubling if needed
    A_bar, J, P, real_root, doubled = monodromy_root(Phi_slow, M)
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
    nA = norm2(A_bar)
    rec = 0.0
    for k in range(P):
        Ak = A[k % M]
        nk = scale[k % M]
        r1 = norm2(Lam_inv[k + 1] @ Ak @ Lam[k] - A_bar) / nA
        r2 = norm2(Lam[k + 1] @ A_bar - Ak @ Lam[k]) / (nk * norm2(Lam[k]))
        r3 = norm2(Lam_inv[k + 1] @ Ak - A_bar @ Lam_inv[k]) / (nk * norm2(Lam_inv[k + 1]))
        rec = max(rec, r1, r2, r3)
    root_res = norm2(np.linalg.matrix_power(A_bar, P) - Phi_P) / norm2(Phi_P)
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
