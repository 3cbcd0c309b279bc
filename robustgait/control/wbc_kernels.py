"""Compiled parts of the WBC at 1 kHz (issue 9): targets, QP assembly (eq. 31–33), output.

Profiling showed the numpy assembly of the WBC QP to cost about 40 numpy calls per 1 ms step,
each 1–3 µs of call overhead for a few dozen flops: numpy cannot get below that, so the steps
around MuJoCo's ``mj_jac``/``mj_solveM`` calls are loops compiled by numba (``cache=True``:
compiled once per installation and reused). MuJoCo's own functions still compute every
Jacobian. A numba call costs ≈ 0.06 µs per argument, so the kernels take few, packed arrays.

The arithmetic is that of the numpy / scalar Python expressions they replace (same operations
in the same order per entry; dot products summed left to right), so the control is unchanged.

Packed layouts (see :class:`robustgait.control.wbc._Pattern`):

* ``idx`` (int64): ``[feet_rows (12) | stance legs (n_c) | swing legs (4 - n_c) | n_c]``;
* ``vec`` (4, n_eq): rows J̇q̇, h_des (first n_h entries), ḣ_des, ḧ_ff;
* ``tb`` (18,): base target pos, vel, acc, rpy, omega, omega_dot (``WBCTargets.base_buffer``);
* ``ts`` (3, 4, 3): swing target pos, vel, acc per leg (``WBCTargets.swing_buffer``);
* ``prm`` (4,): K_P, K_D, γ₂, 1.0 if the base output is the COM else 0.0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve

__all__ = [
    "KKT_OK",
    "assemble_qp",
    "base_swing_targets",
    "kkt_solve",
    "output_rows",
    "solution_parts",
    "warm_up",
]


@njit(cache=True)
def rotation_error(quat, rpy, out):
    """Rotation vector of R R_desᵀ in world axes into ``out`` (its rate is ω − ω_des for small
    errors; the orientation output of eq. 32).

    ``quat`` is the trunk's (w, x, y, z) quaternion and R_des = Rz(yaw) Ry(pitch) Rx(roll) of
    ``rpy``. Computed as q ⊗ q_des⁻¹ in scalar math: no gimbal lock and no yaw wrap-around,
    unlike a difference of roll-pitch-yaw angles.
    """
    w1, x1, y1, z1 = quat[0], quat[1], quat[2], quat[3]
    hr, hp, hy = 0.5 * rpy[0], 0.5 * rpy[1], 0.5 * rpy[2]
    cr, sr, cp, sp = math.cos(hr), math.sin(hr), math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    w2 = cy * cp * cr + sy * sp * sr
    x2 = cy * cp * sr - sy * sp * cr
    y2 = cy * sp * cr + sy * cp * sr
    z2 = sy * cp * cr - cy * sp * sr
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = -w1 * x2 + x1 * w2 - y1 * z2 + z1 * y2
    y = -w1 * y2 + x1 * z2 + y1 * w2 - z1 * x2
    z = -w1 * z2 - x1 * y2 + y1 * x2 + z1 * w2
    if w < 0.0:  # shortest rotation
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    k = 2.0 if s < 1e-12 else 2.0 * math.atan2(s, w) / s
    out[0] = k * x
    out[1] = k * y
    out[2] = k * z


@njit(cache=True)
def output_rows(jac, qvel, idx, J, vec, tb, ts, base_now, quat, xmat, pts):
    """Foot rows of J and J̇q̇ (swing legs, then stance legs) and the output targets.

    ``jac`` is (2, 12, nv): the four foot points' Jacobians and their time derivatives.
    ``J[6:] = jac[0][feet_rows]``, ``J̇q̇[6:] = (jac[1] q̇)[feet_rows]``, ``J[3:6, 3:6]`` the
    trunk rotation ``xmat`` (world ω = R ω_body); ``h_des`` is the target minus the current
    output (base position ``tb[0:3] - base_now``, orientation minus the rotation error of
    ``quat`` to ``tb[9:12]``, swing feet ``ts[0] - pts``), ``ḣ_des``, ``ḧ_ff`` the target rates
    and feed-forward accelerations.
    """
    nv = qvel.shape[0]
    jf, jdf = jac[0], jac[1]
    jdq, h_des, hd_des, a_ff = vec[0], vec[1], vec[2], vec[3]
    for r in range(12):
        src = idx[r]
        s = 0.0
        for c in range(nv):
            J[6 + r, c] = jf[src, c]
            s += jdf[src, c] * qvel[c]
        jdq[6 + r] = s
    for i in range(3):
        for j in range(3):
            J[3 + i, 3 + j] = xmat[3 * i + j]
    rot_err = np.empty(3)
    rotation_error(quat, tb[9:12], rot_err)
    for i in range(3):
        h_des[i] = tb[i] - base_now[i]
        h_des[3 + i] = -rot_err[i]
        hd_des[i] = tb[3 + i]
        hd_des[3 + i] = tb[12 + i]
        a_ff[i] = tb[6 + i]
        a_ff[3 + i] = tb[15 + i]
    n_c = idx[16]
    for k in range(4 - n_c):
        leg = idx[12 + n_c + k]
        for i in range(3):
            h_des[6 + 3 * k + i] = ts[0, leg, i] - pts[leg, i]
            hd_des[6 + 3 * k + i] = ts[1, leg, i]
            a_ff[6 + 3 * k + i] = ts[2, leg, i]


@njit(cache=True)
def assemble_qp(J, X, bias, passive, F, qvel, vec, gravity, prm, idx, A, b_eq, g, f_des):
    """Equality rows of eq. (33) after eliminating q̈ = D⁻¹(Sᵀτ + J_cᵀf − F) (eq. 31).

    ``F = bias − passive`` is written to ``F``. With X = J D⁻¹: ``A_eq = [X_joints, X J_cᵀ]``,
    ``b_eq = X F − J̇q̇`` plus, on the output rows, ``ḧ_des + K_P (h_des − h) + K_D (ḣ_des −
    J q̇)``; with the COM output the COM rows' J̇q̇ is ``g + (X F)[0:3]`` (momentum balance,
    trap 15). ``g`` gets ``−γ₂ f_des`` of the stance legs.
    """
    n_eq, nv = X.shape
    nj = nv - 6
    n_c = idx[16]
    n_f = 3 * n_c
    n_h = n_eq - n_f
    kp, kd, gamma_f = prm[0], prm[1], prm[2]
    jdq, h_des, hd_des, a_ff = vec[0], vec[1], vec[2], vec[3]
    for c in range(nv):
        F[c] = bias[c] - passive[c]
    XF = np.empty(n_eq)
    for r in range(n_eq):
        s = 0.0
        for c in range(nv):
            s += X[r, c] * F[c]
        XF[r] = s
    if prm[3] != 0.0:
        for i in range(3):
            jdq[i] = gravity[i] + XF[i]
    # X J_cᵀ: each entry summed over c in order, the n_f sums of a row side by side (the same
    # bits as one dot product after another, without waiting on each sum's additions)
    JcT = np.empty((nv, n_f))
    for j in range(n_f):
        for c in range(nv):
            JcT[c, j] = J[n_h + j, c]
    acc = np.empty(n_f)
    for r in range(n_eq):
        for c in range(nj):
            A[r, c] = X[r, 6 + c]
        for j in range(n_f):
            acc[j] = 0.0
        for c in range(nv):
            xc = X[r, c]
            Jc = JcT[c]
            for j in range(n_f):
                acc[j] += xc * Jc[j]
        for j in range(n_f):
            A[r, nj + j] = acc[j]
        b = XF[r] - jdq[r]
        if r < n_h:
            jq = 0.0
            for c in range(nv):
                jq += J[r, c] * qvel[c]
            b += a_ff[r] + kp * h_des[r] + kd * (hd_des[r] - jq)
        b_eq[r] = b
    for k in range(n_c):
        leg = idx[12 + k]
        for i in range(3):
            g[nj + 3 * k + i] = f_des[leg, i] * -gamma_f


@njit(cache=True)
def solution_parts(x, idx, tau, f):
    """Split a QP solution x = (τ, f_stance, δ): τ into ``tau``, the stance forces into their
    rows of ``f`` (4, 3) (swing rows zero); returns |δ| (summed left to right), or NaN when an
    entry of x is not finite (then ``tau`` and ``f`` are not written)."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return math.nan
    nj = tau.shape[0]
    n_c = idx[16]
    for i in range(nj):
        tau[i] = x[i]
    for leg in range(4):
        for i in range(3):
            f[leg, i] = 0.0
    for k in range(n_c):
        leg = idx[12 + k]
        for i in range(3):
            f[leg, i] = x[nj + 3 * k + i]
    s = 0.0
    for i in range(nj + 3 * n_c, x.shape[0]):
        s += x[i] * x[i]
    return math.sqrt(s)


@njit(cache=True)
def _swing_point(p, s, apex_m, T_s, out, leg):
    """``swing.swing_point`` (same scalar arithmetic): p = (p0, p1) (2, 3); writes
    ``out[:, leg]`` of the (3, 4, 3) swing buffer."""
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    s2 = s * s
    b = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    db = 30.0 * s2 * (1.0 - 2.0 * s + s2) / T_s
    ddb = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (T_s * T_s)
    dx, dy = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1]
    apex = max(p[0, 2], p[1, 2]) + apex_m
    if s <= 0.5:
        u, a, c, k = 2.0 * s, p[0, 2], apex, 2.0
    else:
        u, a, c, k = 2.0 * s - 1.0, apex, p[1, 2], 2.0
    u2 = u * u
    d = c - a
    out[0, leg, 0] = p[0, 0] + dx * b
    out[0, leg, 1] = p[0, 1] + dy * b
    out[0, leg, 2] = a + d * u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
    out[1, leg, 0] = dx * db
    out[1, leg, 1] = dy * db
    out[1, leg, 2] = d * k * 30.0 * u2 * (1.0 - 2.0 * u + u2) / T_s
    out[2, leg, 0] = dx * ddb
    out[2, leg, 1] = dy * ddb
    out[2, leg, 2] = d * k * k * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T_s * T_s)


@njit(cache=True)
def base_swing_targets(t_s, plan, swing, apex_m, base_out, swing_out, f_des, f_out, st, st_out):
    """All WBC targets of one tick from the interval's packed plan.

    ``plan`` (4, 18): t0 in ``plan[3, 0]``, then P0, P1, P2 of the base plan as rows 0–2:
    ``base_out = P0 + tau (P1 + tau P2)`` with ``tau = t - t0``. ``swing`` (4, 8): per leg
    ``(p0, p1, t_lift-off, t_touchdown)``, a NaN lift-off time for a leg not in swing; each
    swing leg's (pos, vel, acc) goes to ``swing_out[:, leg]`` (:func:`_swing_point`).
    ``f_des`` (4, 3) and the stance mask ``st`` are copied to ``f_out`` and ``st_out``.
    """
    tau = t_s - plan[3, 0]
    for i in range(18):
        base_out[i] = plan[0, i] + tau * (plan[1, i] + tau * plan[2, i])
    for leg in range(4):
        st_out[leg] = st[leg]
        for i in range(3):
            f_out[leg, i] = f_des[leg, i]
        t_lo = swing[leg, 6]
        if t_lo == t_lo:
            T = swing[leg, 7] - t_lo
            _swing_point(swing[leg, 0:6].reshape(2, 3), (t_s - t_lo) / T, apex_m, T,
                         swing_out, leg)  # fmt: skip


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types the WBC and
    the loop pass, so that no 1 kHz step pays for it (and no step's timing includes it)."""
    nv, n_eq = 18, 18
    v = np.zeros(nv)
    J, X, A = np.zeros((n_eq, nv)), np.zeros((n_eq, nv)), np.zeros((n_eq + 8, 30))
    idx = np.array([*range(12), 1, 2, 0, 3, 2], dtype=np.int64)
    vec, tb, ts = np.zeros((4, n_eq)), np.zeros(18), np.zeros((3, 4, 3))
    f43, z3 = np.zeros((4, 3)), np.zeros(3)
    output_rows(np.zeros((2, 12, nv)), v, idx, J, vec, tb, ts, z3, np.array([1.0, 0, 0, 0]),
                np.eye(3).ravel(), f43)  # fmt: skip
    assemble_qp(J, X, v, v, v.copy(), v, vec, z3, np.zeros(4), idx, A, np.zeros(n_eq),
                np.zeros(30), f43)  # fmt: skip
    solution_parts(np.zeros(30), idx, np.zeros(12), f43)
    H, ws = np.ones(30), np.zeros(30 + 8, dtype=np.int8)
    kkt_solve(H, np.zeros(30), A, np.zeros(n_eq), -H, H, n_eq, ws, np.full(3, 1e-9), np.zeros(30),
              np.zeros(n_eq + 8))  # fmt: skip
    swing = np.full((4, 8), np.nan)
    swing[0] = (0, 0, 0, 1, 0, 0, 0.0, 0.2)
    st = np.ones(4, dtype=np.bool_)
    base_swing_targets(0.1, np.zeros((4, 18)), swing, 0.08, tb, ts, f43, f43.copy(), st, st.copy())


# ---------------------------------------------------------------- certified KKT fast path
KKT_OK, KKT_NOT_PD, KKT_PRIMAL, KKT_DUAL, KKT_EQ = 0, 1, 2, 3, 4  # kkt_solve outcomes
N_REFINE = 2  # refinement steps of kkt_solve with inequalities in the working set (one without:
# it already brings the rows to ~1e-14; the second helps when bounds or cone rows are fixed)


@njit(cache=True)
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
