"""The Cholesky kernels shared by the compiled MPC and WBC solves, against LAPACK."""

from __future__ import annotations

import numpy as np

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve

RTOL = 1e-12  # well-conditioned 42 x 42 systems (cond ~ 1e2): a few hundred ulps at most


def test_factor_and_solve_equal_lapack() -> None:
    rng = np.random.default_rng(4)
    for n in (1, 6, 18, 42):
        M = rng.normal(size=(n, n))
        A = M @ M.T + n * np.eye(n)
        L = np.full((n + 3, n + 3), np.nan)  # a larger work array: only L[:n, :n] is used
        L[:n, :n] = A
        assert cholesky_in_place(L, n)
        np.testing.assert_allclose(np.tril(L[:n, :n]), np.linalg.cholesky(A), rtol=RTOL, atol=0)
        b = rng.normal(size=n)
        y = b.copy()
        cholesky_solve(L[:n, :n], y)
        np.testing.assert_allclose(y, np.linalg.solve(A, b), rtol=1e-10, atol=1e-14)


def test_an_indefinite_matrix_is_refused() -> None:
    A = np.diag([2.0, 1.0, -1e-9])
    assert not cholesky_in_place(A.copy(), 3)
    assert not cholesky_in_place(np.zeros((2, 2)), 2)
