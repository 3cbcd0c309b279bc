"""The WBC QP of one stance pattern and its solvers: the certified KKT fast path, daqp, PIQP.

The QP (eq. 33 with q̈ eliminated by eq. 31) is strictly convex with a diagonal Hessian. The
fast path (:func:`kkt_solve`) solves it on the previous solve's working set with one Cholesky
solve and accepts the point only when the KKT conditions certify it optimal; otherwise daqp
(active set, exact) solves it, and its active set is the next guess (:class:`_DaqpBackend`).
PIQP (interior point) is the alternative backend, without the fast path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve
from robustgait.jit import kernel

__all__ = ["BACKENDS", "KKT_DUAL_TOL", "KKT_EQ_TOL", "KKT_OK", "KKT_PRIMAL_TOL", "kkt_solve"]

BACKENDS: tuple[str, ...] = ("daqp", "piqp")
# Certificate of the KKT fast path (``_DaqpBackend``); each far inside daqp's own primal
# tolerance (1e-6) so that an accepted point is as optimal as daqp's.
KKT_PRIMAL_TOL = 1e-9  # N m, N: bounds and cone rows of the accepted point
KKT_DUAL_TOL = 1e-9  # sign of the working set's multipliers (the cost's units, ~1e7 when active)
KKT_EQ_TOL = 1e-9  # m/s², rad/s²: the equality (dynamics, no-slip) and working rows
_KKT_TOL = np.array([KKT_PRIMAL_TOL, KKT_DUAL_TOL, KKT_EQ_TOL])
KKT_OK, KKT_NOT_PD, KKT_PRIMAL, KKT_DUAL, KKT_EQ = 0, 1, 2, 3, 4  # kkt_solve outcomes
N_REFINE = 2  # refinement steps of kkt_solve with inequalities in the working set (one without:
# it already brings the rows to ~1e-14; the second helps when bounds or cone rows are fixed)


@kernel
def kkt_solve(Hd, g, A, b_eq, x_lo, x_hi, n_eq, ws, tol, x, lam):
    """Solve the WBC QP on a guessed working set and certify it (KKT conditions).

    The QP is ``min ½xᵀdiag(Hd)x + gᵀx`` s.t. ``A[:n_eq] x = b_eq``, ``A[n_eq:] x <= 0`` and
    ``x_lo <= x <= x_hi``. ``ws`` (n + n_g, int8) is the working set: per variable 0 free,
    1 at its upper and -1 at its lower bound; per inequality row 1 if held as an equality.
    With the fixed variables at their bounds and the working rows C as equalities, the
    stationarity ``Hd x + g = Cᵀλ`` gives ``x_F = Hd_F⁻¹(C_Fᵀλ − g_F)`` and
    ``(C_F Hd_F⁻¹ C_Fᵀ) λ = d + C_F Hd_F⁻¹ g_F`` (Cholesky; d the rows' right-hand sides
    minus the fixed variables' part). ``x`` receives the solution and ``lam`` (n_eq + n_g)
    the multipliers of the equality and working rows (zero for the other rows).

    Returns :data:`KKT_OK` only if the point is optimal to the tolerances ``tol`` =
    (primal, dual, equality): every bound and inequality row holds to ``tol[0]``, the working
    rows' multipliers have the sign of an active ``<=`` row (λ <= ``tol[1]``) and the fixed
    variables' reduced gradients that of an active bound (>= −``tol[1]`` at a lower, <=
    ``tol[1]`` at an upper bound), and the equality and working rows hold to ``tol[2]``.
    For a strictly convex QP these conditions characterise the unique optimum. Otherwise
    the reason (:data:`KKT_NOT_PD`, :data:`KKT_PRIMAL`, :data:`KKT_DUAL`, :data:`KKT_EQ`).
    """
    n = Hd.shape[0]
    n_rows = A.shape[0]
    hinv = np.empty(n)
    for i in range(n):
        if ws[i] == 0:
            hinv[i] = 1.0 / Hd[i]
            x[i] = 0.0
        else:
            hinv[i] = 0.0
            x[i] = x_hi[i] if ws[i] > 0 else x_lo[i]
    rows = np.empty(n_rows, np.int64)
    m = 0
    for r in range(n_rows):
        if r < n_eq or ws[n + r - n_eq] != 0:
            rows[m] = r
            m += 1
    # Loops run over i outermost with independent sums inside (vectorizable; each sum still
    # adds its terms in the order of i), and skip the many zeros of A (δ's −I, cone rows).
    CT = np.empty((n, m))  # the working rows, transposed
    y = np.empty(m)
    for a in range(m):
        ra = rows[a]
        y[a] = b_eq[ra] if ra < n_eq else 0.0
        for i in range(n):
            CT[i, a] = A[ra, i]
    L = np.zeros((m, m))
    for i in range(n):
        ci = CT[i]
        if ws[i] != 0:
            xi = x[i]
            for a in range(m):
                y[a] -= ci[a] * xi
            continue
        hi = hinv[i]
        gi = g[i]
        for a in range(m):
            if ci[a] != 0.0:
                w = ci[a] * hi
                y[a] += w * gi
                La = L[a]
                for c in range(a + 1):
                    La[c] += w * ci[c]
    if not cholesky_in_place(L, m):  # L Lᵀ of the Schur complement (lower triangle)
        return KKT_NOT_PD
    cholesky_solve(L, y)
    for i in range(n):  # x_F = Hd_F⁻¹ (C_Fᵀλ − g_F)
        if ws[i] == 0:
            ci = CT[i]
            s = -g[i]
            for a in range(m):
                s += ci[a] * y[a]
            x[i] = hinv[i] * s
    # Iterative refinement, applied as increments: x_F is a sum of terms as large
    # as the multipliers (~1e5) cancelling to a few N m, so it holds the rows only to ~1e-9;
    # the increments from the rows' residual are small and bring them to ~1e-14 (daqp ~1e-11).
    res = np.empty(m)
    n_fixed = 0
    for i in range(n):
        n_fixed += ws[i] != 0
    for _ in range(N_REFINE if (m > n_eq or n_fixed > 0) else 1):
        for a in range(m):
            ra = rows[a]
            res[a] = b_eq[ra] if ra < n_eq else 0.0
        for i in range(n):
            ci = CT[i]
            xi = x[i]
            for a in range(m):
                res[a] -= ci[a] * xi
        cholesky_solve(L, res)
        for a in range(m):
            y[a] += res[a]
        for i in range(n):
            if ws[i] == 0:
                ci = CT[i]
                s = 0.0
                for a in range(m):
                    s += ci[a] * res[a]
                x[i] += hinv[i] * s
    for r in range(n_rows):
        lam[r] = 0.0
    for a in range(m):
        lam[rows[a]] = y[a]
    ptol, dtol, etol = tol[0], tol[1], tol[2]
    for i in range(n):  # bounds of x_F; reduced gradients certify the fixed variables
        if ws[i] == 0:
            if x[i] < x_lo[i] - ptol or x[i] > x_hi[i] + ptol:
                return KKT_PRIMAL
        else:
            ci = CT[i]
            s = 0.0
            for a in range(m):
                s += ci[a] * y[a]
            grad = Hd[i] * x[i] + g[i] - s  # = μ_lower − μ_upper
            if (ws[i] > 0 and grad > dtol) or (ws[i] < 0 and grad < -dtol):
                return KKT_DUAL
    Ax = np.zeros(n_rows)
    for i in range(n):
        xi = x[i]
        for r in range(n_rows):
            Ax[r] += A[r, i] * xi
    for r in range(n_rows):
        s = Ax[r]
        if r < n_eq:
            if abs(s - b_eq[r]) > etol:
                return KKT_EQ
        elif ws[n + r - n_eq] != 0:
            if abs(s) > etol:
                return KKT_EQ
            if lam[r] > dtol:  # an active G x <= 0 row needs λ = −ν <= 0
                return KKT_DUAL
        elif s > ptol:
            return KKT_PRIMAL
    return KKT_OK


@dataclass
class _Pattern:
    """Per-stance-pattern constants and work arrays of the QP.

    The QP is ``min ½xᵀHx + gᵀx`` s.t. ``A_eq x = b_eq`` (first ``n_eq`` rows of ``A``),
    ``G x <= 0`` (the friction-pyramid rows below them) and ``x_lo <= x <= x_hi``, with
    ``x = (τ, f_stance, δ)``. ``A`` has δ's ``-I`` block and the cone rows filled in once; each
    step only overwrites the (τ, f) columns of the equality rows, ``g`` and ``b_eq``.
    """

    stance: np.ndarray
    swing: np.ndarray
    n_h: int
    n_eq: int
    n_f: int
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b_eq: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    J: np.ndarray  # (n_eq, nv): output rows, then stance-foot rows
    X: np.ndarray  # J D⁻¹
    vec: np.ndarray  # (4, n_eq): rows J̇q̇, output targets h_des (first n_h), rates, ff accel.
    idx: np.ndarray  # int64 [feet_rows (12) | stance legs | swing legs | n_c] (.kernels)
    f_slots: np.ndarray  # (n_f,) entries of the stance legs' forces in the (12,) force vector
    foot_offset: np.ndarray  # (4, 3) from the foot centre to the point used (stance: contact)
    J_base: np.ndarray | None = None  # J[0:3] (view; the COM Jacobian's rows)
    backend: _DaqpBackend | _PiqpBackend | None = None

    @property
    def jdq(self) -> np.ndarray:
        """J̇ q̇ of the output and stance-foot rows."""
        return self.vec[0]

    @property
    def h_des(self) -> np.ndarray:
        """Output targets minus the current outputs (n_h,)."""
        return self.vec[1, : self.n_h]

    @property
    def hd_des(self) -> np.ndarray:
        return self.vec[2, : self.n_h]

    @property
    def a_ff(self) -> np.ndarray:
        return self.vec[3, : self.n_h]

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def A_eq(self) -> np.ndarray:
        return self.A[: self.n_eq]

    @property
    def G(self) -> np.ndarray:
        return self.A[self.n_eq :]


class _DaqpBackend:
    """Dense DAQP workspace of one stance pattern, reused with ``update`` (working set kept),
    behind the certified KKT fast path.

    Fast path (``fast``): the QP is first solved on the working set of the previous solve of
    this pattern (its bounds fixed, its cone rows held as equalities) by one Cholesky solve
    of the KKT system (:func:`kkt_solve`; H is diagonal), and
    that point is accepted only when the KKT conditions certify it optimal: every bound and
    cone row holds to :data:`KKT_PRIMAL_TOL`, the equality and working rows to
    :data:`KKT_EQ_TOL`, and the multipliers of the working set have the right sign to
    :data:`KKT_DUAL_TOL`. The QP is strictly convex, so a certified point is its unique
    optimum (up to those tolerances), the one daqp would return. Otherwise daqp solves it as
    before and its active set becomes the next guess.
    """

    def __init__(self, pat: _Pattern) -> None:
        import daqp

        self._daqp = daqp
        n, n_eq, n_g = pat.n, pat.n_eq, pat.G.shape[0]
        self._n, self._n_eq = n, n_eq
        self._bu = np.concatenate([pat.x_hi, np.zeros(n_eq + n_g)])
        self._bl = np.concatenate([pat.x_lo, np.zeros(n_eq), np.full(n_g, -np.inf)])
        self._sense = np.zeros(n + n_eq + n_g, dtype=np.int32)
        self._sense[n : n + n_eq] = 5  # equality rows
        self._eq = slice(n, n + n_eq)
        self._model: object | None = None
        self._Hd = np.ascontiguousarray(np.diag(pat.H))
        self._ws = np.zeros(n + n_g, dtype=np.int8)  # working set guess (kkt_solve's layout)
        self._x = np.zeros(n)
        self._lam = np.zeros(n_eq + n_g)

    def solve(self, pat: _Pattern, fast: bool) -> tuple[np.ndarray | None, int, bool]:
        """(x or None, daqp iterations, whether the certified fast path solved it)."""
        if fast:
            code = kkt_solve(
                self._Hd, pat.g, pat.A, pat.b_eq, pat.x_lo, pat.x_hi, self._n_eq, self._ws,
                _KKT_TOL, self._x, self._lam,
            )  # fmt: skip
            if code == KKT_OK:
                return self._x, 0, True
        self._bu[self._eq] = pat.b_eq
        self._bl[self._eq] = pat.b_eq
        if self._model is None:
            self._model = self._daqp.Model()
            flag, _ = self._model.setup(pat.H, pat.g, pat.A, self._bu, self._bl, self._sense)
            if flag < 0:
                self._model = None
                return None, 0, False
        elif self._model.update(f=pat.g, A=pat.A, bupper=self._bu, blower=self._bl) < 0:
            self._model = None
            return None, 0, False
        x, _, exitflag, info = self._model.solve()
        if exitflag < 1:
            self._model = None  # the next solve starts from a clean workspace
            return None, int(info.get("iterations", 0)), False
        # daqp's multipliers: > 0 at an upper bound (or an active cone row), < 0 at a lower
        lam = info["lam"]
        n = self._n
        np.sign(lam[:n], out=self._ws[:n], casting="unsafe")
        np.not_equal(lam[n + self._n_eq :], 0.0, out=self._ws[n:], casting="unsafe")
        return np.asarray(x, dtype=float), int(info["iterations"]), False


class _PiqpBackend:
    """Dense PIQP (interior point) of one stance pattern; missing bounds are ±inf (facts §13)."""

    def __init__(self, pat: _Pattern) -> None:
        import piqp

        self._piqp = piqp
        self._solver: object | None = None

    def solve(self, pat: _Pattern, fast: bool) -> tuple[np.ndarray | None, int, bool]:
        """(x or None, PIQP iterations, False): no fast path (PIQP is not exact)."""
        piqp = self._piqp
        A_eq = np.asfortranarray(pat.A_eq)
        if self._solver is None:
            solver = piqp.DenseSolver()
            solver.settings.verbose = False
            n_g = pat.G.shape[0]
            solver.setup(
                np.asfortranarray(pat.H),
                pat.g,
                A_eq,
                pat.b_eq,
                np.asfortranarray(pat.G),
                np.full(n_g, -np.inf),
                np.zeros(n_g),
                pat.x_lo,
                pat.x_hi,
            )
            self._solver = solver
        else:
            self._solver.update(c=pat.g, A=A_eq, b=pat.b_eq)
        status = self._solver.solve()
        n_iter = int(self._solver.result.info.iter)
        if status != piqp.PIQP_SOLVED:
            self._solver = None
            return None, n_iter, False
        return np.array(self._solver.result.x, dtype=float), n_iter, False
