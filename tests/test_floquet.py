"""Functional tests of the discrete-time Floquet transform (Theorem 2, eq. 10-16)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sla

from robustgait.analysis.floquet import (
    FloquetError,
    FloquetResult,
    floquet_transform,
    monodromy,
    rank_profile,
)
from robustgait.analysis.polytope import h_norms, transform_io

RTOL_RECURSION = 1e-8  # required of the recursion and periodicity residuals
RTOL_ROOT = 1e-8  # required: ‖Ā^P − Φ_slow‖/‖Φ_slow‖
MAX_COND = 1e3  # required of the max_k cond(Λ_k)
RTOL_SLOW_MULT = 1e-8  # required: slow multipliers relative accuracy
ATOL_LOG10_FAST = 1e-6  # required: log10 |fast multipliers| absolute accuracy
RTOL_KNOWN = 1e-9  # well-conditioned synthetic data: Λ_k = T_k recovered to rounding × cond
RTOL_EIG = 1e-9  # eigenvalues of Ā vs the known ones (simple, well separated)
NAIVE_FAIL_IMAG = 1e-6  # a "real" root with a larger relative imaginary part is unusable
NAIVE_FAIL_PERIODIC = 1e-2  # ‖Λ_M − I‖ of the naive recursion above this is a failure

M = 60  # samples per gait period (docs/design.md §1)


# --------------------------------------------------------------------------- builders


def _orth(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def _real_block(mults: list[complex], period: int) -> np.ndarray:
    """Block-diagonal real matrix whose eigenvalues are principal roots of ``mults``."""
    blocks = []
    for lam in mults:
        mu = complex(lam) ** (1.0 / period)
        if abs(complex(lam).imag) > 0:
            blocks.append(np.array([[mu.real, mu.imag], [-mu.imag, mu.real]]))
        else:
            blocks.append(np.array([[mu.real]]))
    return sla.block_diag(*blocks)


def _periodic_similarities(rng: np.random.Generator, n: int, period: int, s: float):
    """Well-conditioned periodic ``T_k`` with ``T_0 = T_period = I``."""
    T = [np.eye(n)] + [np.eye(n) + s * rng.standard_normal((n, n)) for _ in range(period - 1)]
    T.append(np.eye(n))
    return T


def _known_system(seed: int = 1, n: int = 6, period: int = M):
    """``A_k = T_{k+1} Ā_true T_k⁻¹``: Φ = Ā_true^M, principal root Ā_true, Λ_k = T_k."""
    rng = np.random.default_rng(seed)
    mults = [0.9, 0.6 * np.exp(0.4j), 0.4, 0.2 * np.exp(-1.1j)][: {4: 3, 6: 4}[n]]
    D = _real_block(mults, period)
    V = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    A_true = V @ D @ np.linalg.inv(V)
    T = _periodic_similarities(rng, n, period, 0.25)
    A = np.array([T[k + 1] @ A_true @ np.linalg.inv(T[k]) for k in range(period)])
    expected = np.concatenate([np.array(mults), np.conj(np.array(mults[1::2]))])
    return A, A_true, T, expected


SLOW_MULTS = np.array([0.8, 0.5 + 0.2j, 0.5 - 0.2j, 0.3])
FAST_LOG10 = np.array([-60.0, -75.0, -90.0, -90.0, -105.0, -120.0])  # -90: a complex pair
N_ZERO = 3


def _stiff_system(seed: int = 0):
    """Slow 4×4 block, fast modes 1e-60..1e-120, exact zeros, time-varying mixing.

    In modal coordinates ``A_k = V_{k+1} D_k V_k⁻¹`` with ``D_k = diag(S_k, F_k, Z_k)``:
    ``S_k = Y_{k+1} Ā_s Y_k⁻¹`` (multipliers 0.8, 0.5±0.2i, 0.3), ``F_k`` upper triangular
    with per-step factors whose products are 1e-60 .. 1e-120 (one rotating pair), and
    ``Z_k`` fast modes whose rows and columns are zero at the "touchdown" steps 19 and 49
    (so those ``A_k`` are rank deficient and Φ has exact zero multipliers).
    ``V_k = U_k L_k``: random orthogonal ``U_k`` times an oblique ``L_k``, so the slow and the
    fast subspaces are not orthogonal.
    """
    rng = np.random.default_rng(seed)
    ns, nf = 4, len(FAST_LOG10)
    n = ns + nf + N_ZERO
    A_s = _real_block([0.8, 0.5 + 0.2j, 0.3], M)
    Y = _periodic_similarities(rng, ns, M, 0.2)
    V = []
    for _ in range(M):
        L = np.eye(n)
        L[:ns, ns:] = 0.5 * rng.standard_normal((ns, n - ns))
        V.append(_orth(rng, n) @ L)
    V.append(V[0])
    wiggle = 1 + 0.5 * np.sin(np.arange(M)[:, None] + np.arange(nf)[None, :])  # (M, nf)
    wiggle /= np.exp(np.log(wiggle).mean(axis=0))  # keep the per-period products exact
    base = 10.0 ** (FAST_LOG10 / M)
    th = 0.3
    A = []
    for k in range(M):
        S = Y[k + 1] @ A_s @ np.linalg.inv(Y[k])
        F = np.diag(base * wiggle[k]) + np.triu(0.02 * rng.standard_normal((nf, nf)), 1)
        c, s = np.cos(th), np.sin(th)
        F[2:4, 2:4] = base[2] * wiggle[k, 2] * np.array([[c, -s], [s, c]])
        Zb = np.diag(np.full(N_ZERO, 1e-3)) + np.triu(1e-4 * rng.standard_normal((3, 3)), 1)
        if k in (19, 49):
            Zb[:, 1:] = 0.0  # zero columns: exactly annihilated directions
            Zb[0, 0] = 0.0
        A.append(V[k + 1] @ sla.block_diag(S, F, Zb) @ np.linalg.inv(V[k]))
    return np.array(A), V


def _foothold_system(seed: int = 3, period: int = M):
    """Trap 10 in miniature: states that are held (gain 1) and reset at touchdown.

    Block upper triangular in modal coordinates: slow (0.8, 0.5±0.2i, 0.3), fast (0.1 per
    step), and 3 "foothold" states with gain 1 between the touchdowns at k = 29, 59, where
    they are zeroed (rank n − 3).  The footholds drive the slow and fast states.  Between
    touchdowns they dominate even the slow modes, which is what defeats naive methods.
    """
    rng = np.random.default_rng(seed)
    ns, nf, nz = 4, 5, 3
    n = ns + nf + nz
    A_s = _real_block([0.8, 0.5 + 0.2j, 0.3], period)
    Y = _periodic_similarities(rng, ns, period, 0.2)
    V = [
        _orth(rng, n) @ (np.eye(n) + np.triu(0.3 * rng.standard_normal((n, n)), 1))
        for _ in range(period)
    ]
    V.append(V[0])
    A = []
    for k in range(period):
        D = np.zeros((n, n))
        D[:ns, :ns] = Y[k + 1] @ A_s @ np.linalg.inv(Y[k])
        D[ns : ns + nf, ns : ns + nf] = np.diag(0.05 + 0.1 * rng.random(nf))
        D[: ns + nf, ns + nf :] = 0.3 * rng.standard_normal((ns + nf, nz))
        D[:ns, ns : ns + nf] = 0.3 * rng.standard_normal((ns, nf))
        D[ns + nf :, ns + nf :] = 0.0 if k in (29, 59) else np.eye(nz)
        A.append(V[k + 1] @ D @ np.linalg.inv(V[k]))
    return np.array(A), ns, nz


def _negative_system(period: int, seed: int = 5):
    """One real negative multiplier −0.5 (a reflection at k = 0) among positive ones."""
    rng = np.random.default_rng(seed)
    n = 4
    a = 0.5 ** (1.0 / period)
    B = _real_block([0.7, 0.4 * np.exp(0.5j)], period)
    A_true = sla.block_diag([[a]], B)
    J = np.diag([-1.0, 1.0, 1.0, 1.0])
    T = _periodic_similarities(rng, n, period, 0.2)
    A = np.array(
        [T[k + 1] @ (A_true @ J if k == 0 else A_true) @ np.linalg.inv(T[k]) for k in range(period)]
    )
    expected = np.array([-0.5, 0.7, 0.4 * np.exp(0.5j), 0.4 * np.exp(-0.5j)])
    return A, expected


# --------------------------------------------------------------------------- checks


def _direct_residuals(res: FloquetResult, A: np.ndarray) -> float:
    """Independent check of eq. (12) and its dual, Λinv_k Λ_k = I, at every k."""
    P, Mo = res.period, A.shape[0]
    worst = 0.0
    for k in range(P):
        Ak = A[k % Mo]
        L0, L1 = res.Lambda[k], res.Lambda[k + 1]
        I0, I1 = res.Lambda_inv[k], res.Lambda_inv[k + 1]
        scale = np.linalg.norm(Ak, 2) * max(np.linalg.norm(L0, 2), np.linalg.norm(I1, 2))
        worst = max(
            worst,
            np.linalg.norm(L1 @ res.A_bar - Ak @ L0, 2) / scale,
            np.linalg.norm(I1 @ Ak - res.A_bar @ I0, 2) / scale,
            np.linalg.norm(I0 @ L0 - np.eye(res.m), 2),
        )
    return worst


def _assert_good(res: FloquetResult, A: np.ndarray) -> None:
    assert np.isrealobj(res.A_bar)
    assert res.recursion_residual <= RTOL_RECURSION
    assert res.periodicity_error <= RTOL_RECURSION
    assert res.root_residual <= RTOL_ROOT
    assert res.max_cond_Lambda <= MAX_COND
    assert _direct_residuals(res, A) <= RTOL_RECURSION
    np.testing.assert_array_equal(res.Lambda[res.period], res.Lambda[0])


def _match_sets(got: np.ndarray, want: np.ndarray) -> float:
    """Largest relative distance after greedy nearest matching of two multisets."""
    got = list(np.asarray(got, dtype=complex))
    worst = 0.0
    for w in np.asarray(want, dtype=complex):
        j = int(np.argmin([abs(g - w) for g in got]))
        worst = max(worst, abs(got.pop(j) - w) / abs(w))
    return worst


# --------------------------------------------------------------------------- tests


def test_known_system_recovers_transform_exactly():
    A, A_true, T, expected = _known_system()
    res = floquet_transform(A)
    assert res.m == A.shape[1] and res.period == M and res.real_root and not res.period_doubled
    _assert_good(res, A)
    assert _match_sets(res.multipliers, expected) <= RTOL_SLOW_MULT
    assert _match_sets(np.linalg.eigvals(res.A_bar), np.linalg.eigvals(A_true)) <= RTOL_EIG
    # Λ_0 = Λ_M = I exactly, and the transform is the one used to build the data
    np.testing.assert_array_equal(res.Lambda[0], np.eye(A.shape[1]))
    np.testing.assert_array_equal(res.Lambda[M], np.eye(A.shape[1]))
    np.testing.assert_allclose(res.A_bar, A_true, rtol=0, atol=RTOL_KNOWN)
    for k in range(M + 1):
        np.testing.assert_allclose(res.Lambda[k], T[k], rtol=0, atol=RTOL_KNOWN * 10)
    np.testing.assert_allclose(
        res.log10_abs_multipliers, np.log10(np.abs(res.multipliers)), rtol=0, atol=1e-12
    )
    assert np.all(np.diff(np.abs(res.multipliers)) <= 1e-15)


def test_stiff_system_split_is_accurate_and_naive_root_fails():
    A, V = _stiff_system()
    n = A.shape[1]

    # the naive approach: principal root of the plain product, then eq. (12) forward
    Phi = monodromy(A)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        naive = np.asarray(sla.fractional_matrix_power(Phi, 1.0 / M))
        imag = np.linalg.norm(np.imag(naive)) / np.linalg.norm(naive)
        Lam = np.eye(n, dtype=complex)
        inv = np.linalg.pinv(naive)
        for Ak in A:
            Lam = Ak @ Lam @ inv
        periodic = np.linalg.norm(Lam - np.eye(n))
    assert imag > NAIVE_FAIL_IMAG or not np.isfinite(periodic) or periodic > NAIVE_FAIL_PERIODIC

    res = floquet_transform(A)
    assert res.m == 4 and res.period == M and res.real_root
    _assert_good(res, A)
    assert res.decoupling <= RTOL_RECURSION
    assert res.Lambda.shape == (M + 1, n, 4) and res.Lambda_inv.shape == (M + 1, 4, n)
    assert _match_sets(res.multipliers[:4], SLOW_MULTS) <= RTOL_SLOW_MULT
    assert _match_sets(np.linalg.eigvals(res.A_bar) ** M, SLOW_MULTS) <= RTOL_SLOW_MULT
    fast = res.log10_abs_multipliers[4:]
    np.testing.assert_allclose(fast[: len(FAST_LOG10)], FAST_LOG10, rtol=0, atol=ATOL_LOG10_FAST)
    assert np.all(np.isneginf(fast[len(FAST_LOG10) :])) and len(fast) == len(FAST_LOG10) + N_ZERO
    assert np.all(res.multipliers[4 + len(FAST_LOG10) :] == 0)
    # Λ_k spans the slow subspace V_k[:, :4]; Λinv_k annihilates the (oblique) fast one
    for k in range(M + 1):
        slow, fast = V[k][:, :4], V[k][:, 4:]
        coef = np.linalg.lstsq(slow, res.Lambda[k], rcond=None)[0]
        assert np.linalg.norm(slow @ coef - res.Lambda[k]) <= RTOL_RECURSION
        ratio = np.linalg.norm(res.Lambda_inv[k] @ fast) / np.linalg.norm(res.Lambda_inv[k])
        assert ratio <= RTOL_RECURSION


def test_foothold_like_resets_are_split_off():
    A, ns, nz = _foothold_system()
    res = floquet_transform(A)
    assert res.m == ns
    _assert_good(res, A)
    # the dominant eigenvalues of the plain product are accurate (0.3 ≫ rounding)
    dominant = np.linalg.eigvals(monodromy(A))
    dominant = dominant[np.argsort(-np.abs(dominant))][:ns]
    assert _match_sets(res.multipliers[:ns], dominant) <= RTOL_SLOW_MULT
    assert _match_sets(res.multipliers[:ns], SLOW_MULTS) <= RTOL_SLOW_MULT
    assert np.count_nonzero(np.isneginf(res.log10_abs_multipliers)) == nz
    assert np.all(res.log10_abs_multipliers[ns:] < -6)


@pytest.mark.parametrize("period", [M, M - 1])
def test_negative_multiplier(period: int):
    A, expected = _negative_system(period)
    res = floquet_transform(A)
    assert _match_sets(res.multipliers, expected) <= RTOL_SLOW_MULT
    _assert_good(res, A)
    ev = np.linalg.eigvals(res.A_bar)
    if period % 2 == 0:  # no real M-th root: period doubling
        assert not res.real_root and res.period_doubled and res.period == 2 * period
        assert res.Lambda.shape == (2 * period + 1, 4, 4)
        assert _match_sets(ev ** (2 * period), expected**2) <= RTOL_SLOW_MULT
        np.testing.assert_array_equal(res.Lambda[2 * period], np.eye(4))
    else:  # odd period: the real odd root keeps P = M, Ā has a negative eigenvalue
        assert res.real_root and not res.period_doubled and res.period == period
        assert _match_sets(ev**period, expected) <= RTOL_SLOW_MULT
        assert np.min(ev.real) < 0


def test_wide_slow_spread_at_default_threshold():
    # worst case the default fast_threshold admits for a stable gait: slow multipliers from
    # 1 down to 2e-6 (the plain recursion G_{k+1} = T_k G_k Ā⁻¹ loses ~1e-7 here)
    rng = np.random.default_rng(9)
    n = 5
    mults = [1.0, 0.9 * np.exp(0.3j), 1e-2, 2e-6]
    V = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    A_true = V @ _real_block(mults, M) @ np.linalg.inv(V)
    T = _periodic_similarities(rng, n, M, 0.3)
    A = np.array([T[k + 1] @ A_true @ np.linalg.inv(T[k]) for k in range(M)])
    res = floquet_transform(A)
    assert res.m == n
    _assert_good(res, A)
    err = max(np.linalg.norm(res.Lambda[k] - T[k], 2) for k in range(M + 1))
    assert err <= RTOL_RECURSION * res.max_cond_Lambda


def test_rank_profile_with_rank_deficient_step():
    rng = np.random.default_rng(7)
    n, period = 5, 8
    Q = [_orth(rng, n) for _ in range(period)]
    Q.append(Q[0])
    gains = np.array([1.0, 0.5, 1e-4, 1e-4, 1e-4])  # a stiff but genuine contraction
    D = np.tile(gains, (period, 1))
    D[3, 4] = 0.0  # mode 4 is annihilated at k = 3
    D[6, 0] = 0.0  # mode 0 at k = 6
    A = np.array([Q[k + 1] @ np.diag(D[k]) @ Q[k].T for k in range(period)])
    R = rank_profile(A)
    assert R.shape == (n, period) and R.dtype.kind == "i"
    for i in range(1, n + 1):
        for j in range(period):
            steps = {(j + t) % period for t in range(i)}
            assert R[i - 1, j] == n - len(steps & {3, 6}), (i, j)
    assert not np.all(R == R[:, :1])  # Assumption 3 fails here, as it does with footholds
    # the product of 5 steps 7, 0, 1, 2 has singular values down to 1e-16 relative: a
    # numerical rank of the product loses them, the single-step tolerance does not
    P = A[2] @ A[1] @ A[0] @ A[7]
    assert np.linalg.matrix_rank(P) < n and R[3, 7] == n
    # the stiff test system: rank n − 3 exactly at its two touchdown steps
    assert rank_profile(_stiff_system()[0])[0].tolist() == [
        13 - N_ZERO if k in (19, 49) else 13 for k in range(M)
    ]


def test_transform_io_and_h_norms():
    A, A_true, T, _ = _known_system(n=4)
    res = floquet_transform(A)
    rng = np.random.default_rng(11)
    B = rng.standard_normal((M, 4, 3))
    E = rng.standard_normal((M, 4, 2))
    C = rng.standard_normal((M, 2, 4))
    Bb, Eb, Cb = transform_io(res, B, E, C)
    assert Bb.shape == (M, 4, 3) and Eb.shape == (M, 4, 2) and Cb.shape == (M, 2, 4)
    k = 7
    np.testing.assert_allclose(Bb[k], np.linalg.solve(T[k + 1], B[k]), atol=1e-9)
    np.testing.assert_allclose(Cb[k], C[k] @ T[k], atol=1e-9)
    h = h_norms(Bb, Eb, Cb)
    assert h.shape == (M,)
    Hk = np.block([[np.zeros((4, 4)), Bb[k], Eb[k]], [Cb[k], np.zeros((2, 3)), np.zeros((2, 2))]])
    assert h[k] == pytest.approx(np.linalg.norm(Hk, 2), rel=1e-12)
    # hand-checked value: ‖[[0, B, E], [C, 0, 0]]‖ = max(‖[B E]‖, ‖C‖)
    Bh = np.array([[[3.0], [0.0]]])
    Eh = np.array([[[0.0], [4.0]]])
    Ch = np.array([[[1.0, 2.0]]])
    assert h_norms(Bh, Eh, Ch)[0] == pytest.approx(4.0)
    assert h_norms(Bh, Eh, 10 * Ch)[0] == pytest.approx(10 * np.sqrt(5.0))


def test_transform_io_period_doubled_indexes_mod_M():
    A, _ = _negative_system(M)
    res = floquet_transform(A)
    rng = np.random.default_rng(2)
    B, E, C = rng.standard_normal((M, 4, 2)), rng.standard_normal((M, 4, 1)), np.eye(4)[None]
    Bb, Eb, Cb = transform_io(res, B, E, np.repeat(C, M, axis=0))
    assert Bb.shape == (2 * M, 4, 2) and Cb.shape == (2 * M, 4, 4)
    np.testing.assert_allclose(Bb[M + 3], res.Lambda_inv[M + 4] @ B[3], atol=1e-12)


def test_split_moves_to_nearest_gap_or_raises():
    rng = np.random.default_rng(4)
    mults = np.array([0.9, 1e-5, 1e-8, 1e-20])
    D = np.diag(mults ** (1.0 / M))
    T = _periodic_similarities(rng, 4, M, 0.2)
    A = np.array([T[k + 1] @ D @ np.linalg.inv(T[k]) for k in range(M)])
    res = floquet_transform(A, fast_threshold=1e-6, min_gap=1e2)
    assert res.m == 2  # the threshold sits in the 1e3 gap between 1e-5 and 1e-8
    _assert_good(res, A)
    np.testing.assert_allclose(res.log10_abs_multipliers, np.log10(mults), rtol=0, atol=1e-9)
    # with min_gap 1e4 that gap is too small: the nearest admissible one (in decades from
    # the threshold) is 0.9 | 1e-5 (one decade away), not 1e-8 | 1e-20 (two decades)
    res = floquet_transform(A, fast_threshold=1e-6, min_gap=1e4)
    assert res.m == 1
    _assert_good(res, A)
    with pytest.raises(FloquetError, match="no gap") as err:
        floquet_transform(A, fast_threshold=1e-6, min_gap=1e20)
    assert "\n" not in str(err.value)
    with pytest.raises(FloquetError, match="fast_threshold"):
        floquet_transform(A, fast_threshold=0.95)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros((M, 3, 4)), "shape"),
        (np.zeros((3, 3)), "shape"),
        (np.full((M, 3, 3), np.nan), "NaN"),
        (np.eye(3)[None] * 1j, "imaginary"),
        (np.array([[["a"]]]), "numeric"),
    ],
)
def test_malformed_input_raises_one_line(bad: np.ndarray, match: str):
    for fn in (floquet_transform, monodromy, rank_profile):
        with pytest.raises(FloquetError, match=match) as err:
            fn(bad)
        assert "\n" not in str(err.value) and ";" in str(err.value)
    assert issubclass(FloquetError, ValueError)


def test_transform_io_rejects_bad_shapes():
    A, *_ = _known_system(n=4)
    res = floquet_transform(A)
    good = np.zeros((M, 4, 2))
    with pytest.raises(FloquetError, match="B must"):
        transform_io(res, np.zeros((M, 5, 2)), good, np.zeros((M, 2, 4)))
    with pytest.raises(FloquetError, match="NaN"):
        transform_io(res, good, good, np.full((M, 2, 4), np.nan))
    with pytest.raises(FloquetError, match="h_norms"):
        h_norms(good, good, np.zeros((M, 2, 3)))
