"""All Floquet multipliers without underflow, exact zeros, and the slow/fast split (steps 1-3).

See :mod:`robustgait.analysis.floquet.transform` for the algorithm.
"""

from __future__ import annotations

import numpy as np

from robustgait.analysis.floquet.orthogonal import qr_pos, random_orth, step_norms
from robustgait.analysis.floquet.records import FloquetError
from robustgait.analysis.floquet.tolerances import LOG_CONV_TOL, SPLIT_TOL


def _block_splits(Z: np.ndarray) -> list[int]:
    """Block boundaries of the (nearly block-diagonal) orthogonal wrap ``Z = Q_0ᵀ Q_M``."""
    r = Z.shape[0]
    splits = [0]
    for j in range(1, r):
        if np.linalg.norm(Z[j:, :j]) <= SPLIT_TOL:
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


def sort_desc(vals: np.ndarray, logs: np.ndarray, *rest: np.ndarray) -> tuple:
    """Sort by log10 magnitude descending (conjugate pairs: positive imaginary part first)."""
    order = np.lexsort((-vals.imag, -logs))
    return (vals[order], logs[order], *(r[order] for r in rest))


def periodic_schur_multipliers(
    A: np.ndarray, rank_tol: float, max_sweeps: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """All multipliers by periodic orthogonal iteration with ``n`` columns (steps 1-2)."""
    M, n, _ = A.shape
    thr = rank_tol * step_norms(A)
    Q0 = random_orth(n, n, rng)
    prev = None
    vals = logs = None
    for _ in range(max(max_sweeps, 2)):
        Q = Q0
        Rs = []
        zero_col = np.zeros(n, dtype=bool)
        for k in range(M):
            Q, R = qr_pos(A[k] @ Q)
            Rs.append(R)
            zero_col |= np.diag(R) <= thr[k]
        vals, logs, noisy = sort_desc(*_block_multipliers(Q0.T @ Q, Rs, zero_col))
        Q0 = Q
        if prev is not None and np.array_equal(np.isinf(logs), np.isinf(prev)):
            check = np.isfinite(logs) & ~noisy
            if np.all(np.abs(logs[check] - prev[check]) <= LOG_CONV_TOL):
                break
        prev = logs
    return vals, logs


def choose_split(logs: np.ndarray, fast_threshold: float, min_gap: float) -> int:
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
