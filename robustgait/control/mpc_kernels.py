"""Compiled MPC sample path (issue 9): the condensed QP build of eq. (5), the QP's outputs,
Raibert footholds and the SRB one-sample prediction, for float64 input.

Profiling showed the numpy versions to cost 100–200 numpy calls per MPC sample, each 1–3 µs of
call overhead for a handful of flops. These loops, compiled by numba (``cache=True``: compiled
once per installation and reused), compute the same quantities with the same formulas, in the
order of the numpy expressions they replace where that order is defined (elementwise
arithmetic, sequential sums); matrix products are summed left to right, which can differ from
BLAS in the last bit. The numpy code stays the general path (complex input, other QP backends)
and ``tests/test_mpc_kernels.py`` checks every kernel against it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve

__all__ = [
    "build_qp",
    "interior_solution",
    "qp_outputs",
    "raibert_xy",
    "read_state",
    "robust_term",
    "srb_prediction",
    "warm_up",
]


@njit(cache=True)
def raibert_xy(off, c, s, r0, r1, v0, v1, half_t, gain, v_des, out):  # fmt: skip
    """Raibert foothold (x, y) of one leg into ``out`` (2,), as
    :func:`robustgait.model.schedule.raibert_foothold`: ``off`` (2,) the leg's nominal offset,
    ``c, s`` = cos, sin of the yaw, ``half_t`` = T_st / 2, ``gain`` = k_v."""
    d0 = off[0] * c + off[1] * -s
    d1 = off[0] * s + off[1] * c
    out[0] = r0 + d0 + half_t * v0 + gain * (v0 - v_des)
    out[1] = r1 + d1 + half_t * v1 + gain * (v1 - 0.0)


@njit(cache=True)
def build_qp(
    x_in, stance_in, km, reanchored, v_off, use_v, t_td, new_legs, slots, offsets, half_t,
    gain, v_des, Gi, H_L, g_L0, D, g_Lx, y_x, y_0, u0_idx, H, g,
):  # fmt: skip
    """H and g of the condensed QP (``ConvexMPC.build``) at sample ``km`` (mod M), into
    ``H`` (6N, 6N) and ``g`` (6N,); with ``use_v``, g <- g - H[:, :6] v_off[u0_idx[km]].

    Footholds: the current stance legs keep ``stance_in`` (2, 2), the other pair gets the
    Raibert foothold predicted at its touchdown time ``t_td[km]``. W = blkdiag(W_j) with
    W_j = (dt I⁻¹) R_z(ψ)ᵀ hat(r_j); H = H_L + Wᵀ (D W), g = g_Lx x + g_L0 + Wᵀ (y_x x + y_0).
    W is block diagonal (3 x 6 per sample), so only its blocks are formed and multiplied.
    """
    n = H.shape[0]
    N = n // 6
    x = x_in.copy()
    st = stance_in.copy()
    if reanchored:  # robustgait.model.invariance.reanchor
        for j in range(2):
            st[j, 0] = stance_in[j, 0] - x_in[0]
            st[j, 1] = stance_in[j, 1] - x_in[1]
        x[0] = 0.0
        x[1] = 0.0
    # footholds of the 4 slots: current stance pair, then the pair touching down next
    c, s = math.cos(x[8]), math.sin(x[8])
    slot_xy = np.empty((4, 2))
    slot_xy[0:2] = st
    tt = t_td[km]
    r0, r1 = x[0] + x[3] * tt, x[1] + x[4] * tt
    for j in range(2):
        raibert_xy(offsets[new_legs[km, j]], c, s, r0, r1, x[3], x[4], half_t, gain, v_des,
                   slot_xy[2 + j])  # fmt: skip
    # G = (dt I^-1) R_z(psi)^T
    Rt = np.zeros((3, 3))
    Rt[0, 0], Rt[0, 1], Rt[1, 0], Rt[1, 1], Rt[2, 2] = c, s, -s, c, 1.0
    G = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for e in range(3):
                acc += Gi[a, e] * Rt[e, b]
            G[a, b] = acc
    # W blocks: Wb[i, r, 3 leg + c] = (G hat(arm))[r, c]
    Wb = np.empty((N, 3, 6))
    hat = np.zeros((3, 3))
    for i in range(N):
        for leg in range(2):
            p = slot_xy[slots[km, i, leg]]
            a0, a1, a2 = p[0] - x[0], p[1] - x[1], -x[2]
            hat[0, 1], hat[0, 2] = -a2, a1
            hat[1, 0], hat[1, 2] = a2, -a0
            hat[2, 0], hat[2, 1] = -a1, a0
            for r in range(3):
                for cc in range(3):
                    acc = 0.0
                    for e in range(3):
                        acc += G[r, e] * hat[e, cc]
                    Wb[i, r, 3 * leg + cc] = acc
    # DW = D W (3N, 6N): block column j is D[:, 3j:3j+3] Wb[j]
    DW = np.empty((3 * N, n))
    for rr in range(3 * N):
        for j in range(N):
            for cc in range(6):
                acc = 0.0
                for e in range(3):
                    acc += D[rr, 3 * j + e] * Wb[j, e, cc]
                DW[rr, 6 * j + cc] = acc
    # H = H_L + W^T DW: row block i of W^T is Wb[i]^T
    HL = H_L[km]
    for i in range(N):
        for a in range(6):
            ra = 6 * i + a
            for b in range(n):
                acc = 0.0
                for e in range(3):
                    acc += Wb[i, e, a] * DW[3 * i + e, b]
                H[ra, b] = HL[ra, b] + acc
    # g = g_Lx x + g_L0 + W^T (y_x x + y_0)
    y = np.empty(3 * N)
    for rr in range(3 * N):
        acc = 0.0
        for e in range(12):
            acc += y_x[rr, e] * x[e]
        y[rr] = acc + y_0[rr]
    gL0 = g_L0[km]
    for i in range(N):
        for a in range(6):
            ra = 6 * i + a
            acc = 0.0
            for e in range(12):
                acc += g_Lx[ra, e] * x[e]
            acc2 = 0.0
            for e in range(3):
                acc2 += Wb[i, e, a] * y[3 * i + e]
            g[ra] = acc + gL0[ra] + acc2
    if use_v:
        vv = np.empty(6)
        for a in range(6):
            vv[a] = v_off[u0_idx[km, a]]
        for ra in range(n):
            acc = 0.0
            for a in range(6):
                acc += H[ra, a] * vv[a]
            g[ra] = g[ra] - acc


@njit(cache=True)
def interior_solution(H, g, G, h, lb, ub, L, U):  # fmt: skip
    """The unconstrained minimizer U = -H⁻¹ g (Cholesky, into ``U``), and whether it satisfies
    every inequality (``lb <= U <= ub``, ``G U <= h``). If it does, it is the QP's solution
    with no active constraint, the one daqp returns (its first iterate, accepted when no
    constraint is violated by more than its primal tolerance); if not, or if H is not
    positive definite, the caller solves the QP."""
    n = H.shape[0]
    for i in range(n):
        for j in range(i + 1):
            L[i, j] = H[i, j]
    if not cholesky_in_place(L, n):
        return False
    for i in range(n):
        U[i] = -g[i]
    cholesky_solve(L, U)  # L y = -g, then Lᵀ U = y
    for i in range(n):
        if not (lb[i] <= U[i] <= ub[i]):
            return False
    for r in range(G.shape[0]):
        acc = 0.0
        for c in range(n):
            acc += G[r, c] * U[c]
        if not acc <= h[r]:
            return False
    return True


@njit(cache=True)
def qp_outputs(U, lam, tol, legs0, mu_c, f_max, act_b, act_r, u0):  # fmt: skip
    """After a daqp solve: active bounds and rows (|multiplier| > tol, bounds first in
    ``lam``), the first input u0 (12,) in its legs' slots, and the smallest slack of every
    QP inequality (``ConvexMPC.margin``) and whether an inequality of u_0 (its 8 cone rows or
    6 bounds) is active, which are returned."""
    n = act_b.shape[0]
    for i in range(n):
        act_b[i] = abs(lam[i]) > tol
    for i in range(act_r.shape[0]):
        act_r[i] = abs(lam[n + i]) > tol
    u0[:] = 0.0
    for s in range(2):
        for c in range(3):
            u0[3 * legs0[s] + c] = U[3 * s + c]
    m = np.inf
    for j in range(n // 3):
        fx, fy, fz = U[3 * j], U[3 * j + 1], U[3 * j + 2]
        m = min(m, mu_c * fz - abs(fx), mu_c * fz - abs(fy), fz, f_max - fz)
    first = act_r[:8].any() or act_b[:6].any()  # an inequality of u_0 (2 legs) is active
    return m, first


@njit(cache=True)
def robust_term(z, k, Z_star, position_feedback, S, use_S, Lambda_inv, K, mask, v_max, use_v_max,
                weight, v):  # fmt: skip
    """v = K Lambda_inv_k S (z - z*_k) masked to the stance legs of sample k, scaled down to
    ``v_max`` and then multiplied by ``weight``
    (:meth:`robustgait.control.robust_law.RobustLaw.__call__`), into ``v`` (12,)."""
    M = mask.shape[0]
    zs, Li, mk = Z_star[k % M], Lambda_inv[k % (Lambda_inv.shape[0] - 1)], mask[k % M]
    n = zs.shape[0]
    dz = np.empty(n)
    for i in range(n):
        dz[i] = z[i] - zs[i]
    if not position_feedback:
        dz[0:3] = 0.0
    e = dz
    if use_S:
        e = np.empty(S.shape[0])
        for r in range(S.shape[0]):
            acc = 0.0
            for c in range(n):
                acc += S[r, c] * dz[c]
            e[r] = acc
    w = np.empty(Li.shape[0])
    for r in range(Li.shape[0]):
        acc = 0.0
        for c in range(e.shape[0]):
            acc += Li[r, c] * e[c]
        w[r] = acc
    peak = 0.0
    for r in range(12):
        acc = 0.0
        for c in range(w.shape[0]):
            acc += K[r, c] * w[c]
        v[r] = acc * mk[r]
        peak = max(peak, abs(v[r]))
    if use_v_max and peak > v_max:
        f = v_max / peak
        for r in range(12):
            v[r] = v[r] * f
    for r in range(12):
        v[r] = v[r] * weight


@njit(cache=True)
def read_state(com, xmat, qvel, jac, site_xpos, sites, legs, ref, x, feet, z):  # fmt: skip
    """The MPC sample's measurement (:class:`robustgait.sim.measure.SRBMeasure`): x~ (12,)
    = (r - r_ref, J_com qdot, roll-pitch-yaw of ``xmat`` (9,), qvel[3:6]) into ``x``, the feet
    (4, 3) into ``feet`` and z = (x~, stance feet (x, y) - r_ref) (16,) into ``z``."""
    x[0], x[1], x[2] = com[0] - ref[0], com[1] - ref[1], com[2]
    for i in range(3):
        acc = 0.0
        for c in range(qvel.shape[0]):
            acc += jac[i, c] * qvel[c]
        x[3 + i] = acc
    x[6] = math.atan2(xmat[7], xmat[8])
    x[7] = math.asin(max(-1.0, min(1.0, -xmat[6])))
    x[8] = math.atan2(xmat[3], xmat[0])
    x[9], x[10], x[11] = qvel[3], qvel[4], qvel[5]
    for leg in range(4):
        for i in range(3):
            feet[leg, i] = site_xpos[sites[leg], i]
    z[0:12] = x
    for j in range(2):
        z[12 + 2 * j] = feet[legs[j], 0] - ref[0]
        z[13 + 2 * j] = feet[legs[j], 1] - ref[1]


@njit(cache=True)
def _rates(a0, a1, w0, w1, w2, out):  # fmt: skip
    """alpha_dot = T(alpha)^-1 omega (robustgait.model.srb.euler_rates)."""
    cf, sf = math.cos(a0), math.sin(a0)
    ct, tt = math.cos(a1), math.tan(a1)
    out[0] = w0 + sf * tt * w1 + cf * tt * w2
    out[1] = cf * w1 - sf * w2
    out[2] = (sf * w1 + cf * w2) / ct


@njit(cache=True)
def srb_prediction(
    mass, gravity, inertia, inertia_inv, ground_z, dt, x, r_abs, f_des, feet, contact, P0, P1,
    P2,
):  # fmt: skip
    """Quadratic base plan of :func:`robustgait.sim.base_plan.srb_prediction_plan` into
    ``P0``, ``P1``, ``P2`` (18,): SRB dynamics (eq. 1) under f_des from the measured state."""
    r, p, yw = x[6], x[7], x[8]
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(yw), \
        math.sin(yw)  # fmt: skip
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    acc = np.empty(3)
    for i in range(3):
        a = f_des[0, i]
        for leg in range(1, 4):
            a += f_des[leg, i]
        acc[i] = a / mass
    acc[2] -= gravity
    tau = np.zeros(3)
    for leg in range(4):
        if contact[leg]:
            a0, a1 = feet[leg, 0] - r_abs[0], feet[leg, 1] - r_abs[1]
            a2 = ground_z - r_abs[2]
            f0, f1, f2 = f_des[leg, 0], f_des[leg, 1], f_des[leg, 2]
            tau[0] += a1 * f2 - a2 * f1
            tau[1] += a2 * f0 - a0 * f2
            tau[2] += a0 * f1 - a1 * f0
    om = x[9:12]
    Iom = np.empty(3)
    for i in range(3):
        Iom[i] = inertia[i, 0] * om[0] + inertia[i, 1] * om[1] + inertia[i, 2] * om[2]
    b = np.empty(3)  # R^T tau - omega x (I omega)
    b[0] = (
        R[0, 0] * tau[0] + R[1, 0] * tau[1] + R[2, 0] * tau[2] - (om[1] * Iom[2] - om[2] * Iom[1])
    )
    b[1] = (
        R[0, 1] * tau[0] + R[1, 1] * tau[1] + R[2, 1] * tau[2] - (om[2] * Iom[0] - om[0] * Iom[2])
    )
    b[2] = (
        R[0, 2] * tau[0] + R[1, 2] * tau[1] + R[2, 2] * tau[2] - (om[0] * Iom[1] - om[1] * Iom[0])
    )
    om_dot = np.empty(3)
    for i in range(3):
        om_dot[i] = inertia_inv[i, 0] * b[0] + inertia_inv[i, 1] * b[1] + inertia_inv[i, 2] * b[2]
    a_d = np.empty(3)
    _rates(x[6], x[7], om[0], om[1], om[2], a_d)
    a_n = np.empty(3)
    _rates(x[6] + a_d[0] * dt, x[7] + a_d[1] * dt, om[0] + om_dot[0] * dt, om[1] + om_dot[1] * dt,
           om[2] + om_dot[2] * dt, a_n)  # fmt: skip
    for i in range(3):
        om_w = R[i, 0] * om[0] + R[i, 1] * om[1] + R[i, 2] * om[2]
        omd_w = R[i, 0] * om_dot[0] + R[i, 1] * om_dot[1] + R[i, 2] * om_dot[2]
        a_dd = (a_n[i] - a_d[i]) / dt
        P0[i], P0[3 + i], P0[6 + i] = r_abs[i], x[3 + i], acc[i]
        P0[9 + i], P0[12 + i], P0[15 + i] = x[6 + i], om_w, omd_w
        P1[i], P1[3 + i], P1[6 + i] = x[3 + i], acc[i], 0.0
        P1[9 + i], P1[12 + i], P1[15 + i] = a_d[i], omd_w, 0.0
        P2[i], P2[3 + i], P2[6 + i] = 0.5 * acc[i], 0.0, 0.0
        P2[9 + i], P2[12 + i], P2[15 + i] = 0.5 * a_dd, 0.0, 0.0


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel, so that no timed step pays for it."""
    N, n = 2, 12
    f = np.zeros(1)
    H, g = np.zeros((n, n)), np.zeros(n)
    build_qp(
        np.zeros(12), np.zeros((2, 2)), 0, True, np.zeros(12), True, f,
        np.zeros((1, 2), dtype=np.int64), np.zeros((1, N, 2), dtype=np.int64), np.zeros((4, 2)),
        0.1, 0.0, 0.0, np.eye(3), np.zeros((1, n, n)), np.zeros((1, n)), np.zeros((3 * N, 3 * N)),
        np.zeros((n, 12)), np.zeros((3 * N, 12)), np.zeros(3 * N), np.zeros((1, 6), dtype=np.int64),
        H, g,
    )  # fmt: skip
    qp_outputs(np.zeros(n), np.zeros(n + 8), 1e-9, np.zeros(2, dtype=np.int64), 0.4, 250.0,
               np.zeros(n, dtype=bool), np.zeros(8, dtype=bool), np.zeros(12))  # fmt: skip
    interior_solution(np.eye(n), np.zeros(n), np.zeros((8, n)), np.zeros(8), -np.ones(n),
                      np.ones(n), np.zeros((n, n)), np.zeros(n))  # fmt: skip
    z16 = np.zeros(16)
    robust_term(z16, 0, np.zeros((2, 16)), True, np.eye(2), False, np.zeros((2, 1, 16)),
                np.zeros((12, 1)), np.ones((1, 12)), 1.0, True, 1.0, np.zeros(12))  # fmt: skip
    read_state(np.zeros(3), np.eye(3).ravel(), np.zeros(18), np.zeros((3, 18)), np.zeros((5, 3)),
               np.arange(4, dtype=np.int64), np.array([0, 3], dtype=np.int64), np.zeros(2),
               np.zeros(12), np.zeros((4, 3)), z16)  # fmt: skip
    P = np.zeros(18)
    srb_prediction(1.0, 9.81, np.eye(3), np.eye(3), 0.0, 0.01, np.zeros(12), np.zeros(3),
                   np.zeros((4, 3)), np.zeros((4, 3)), np.ones(4, dtype=bool), P, P.copy(),
                   P.copy())  # fmt: skip
    raibert_xy(np.zeros(2), 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, np.zeros(2))
