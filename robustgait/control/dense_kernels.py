"""Small dense linear algebra shared by the compiled MPC and WBC solves.

Both fast paths solve a symmetric positive definite system once per call: the MPC's
unconstrained minimizer −H⁻¹g (:func:`robustgait.control.mpc_kernels.interior_solution`) and
the Schur complement of the WBC's working-set KKT system
(:func:`robustgait.control.wbc.backends.kkt_solve`). Sizes are a few dozen, where a compiled
loop beats a LAPACK call's overhead; sums run in index order (the arithmetic the tests of both
fast paths were written against). The kernels calling these are compiled with them; an edit
here moves every kernel to a fresh cache (:mod:`robustgait.jit`), so none keeps the old
arithmetic.
"""

from __future__ import annotations

import math

from robustgait.jit import kernel

__all__ = ["cholesky_in_place", "cholesky_solve"]


@kernel
def cholesky_in_place(L, m):
    """Overwrite the lower triangle of ``L[:m, :m]`` (a symmetric matrix's) with its Cholesky
    factor, L Lᵀ = A; False (L partly overwritten) if A is not positive definite."""
    for j in range(m):
        s = L[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        ljj = math.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, m):
            s = L[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / ljj
    return True


@kernel
def cholesky_solve(L, y):
    """y <- (L Lᵀ)⁻¹ y with L lower triangular (forward, then backward substitution)."""
    m = y.shape[0]
    for i in range(m):  # forward: L z = y
        s = y[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):  # backward: Lᵀ v = z
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]
