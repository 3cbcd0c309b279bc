"""Compiled MPC sample path: the condensed QP build of eq. (5), its interior solution and the
QP's outputs, for float64 input.

Profiling showed the numpy versions to cost 100–200 numpy calls per MPC sample, each 1–3 µs of
call overhead for a handful of flops. These loops, compiled by numba (:func:`robustgait.jit.
kernel`: cached on disk, recompiled when a kernel module changes), compute the same
quantities with the same formulas, in the order of the numpy expressions they replace where
that order is defined (elementwise arithmetic, sequential sums); matrix products are summed
left to right, which can differ from BLAS in the last bit. The numpy code stays the general
path (complex input, other QP backends) and ``tests/test_mpc_fast.py`` checks every kernel
against it (``tests/test_kernels.py`` lists the pairs).
"""

from __future__ import annotations

import math

import numpy as np

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve
from robustgait.jit import kernel
from robustgait.model.schedule import raibert_xy

__all__ = ["build_qp", "interior_solution", "qp_outputs", "warm_up"]


@kernel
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
    for j in range(2):
        slot_xy[j, 0], slot_xy[j, 1] = st[j, 0], st[j, 1]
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
            sl = slots[km, i, leg]
            a0, a1, a2 = slot_xy[sl, 0] - x[0], slot_xy[sl, 1] - x[1], -x[2]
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


@kernel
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


@kernel
def qp_outputs(U, lam, tol, legs0, normals, c, f_max, act_b, act_r, u0):  # fmt: skip
    """After a daqp solve: active bounds and rows (|multiplier| > tol, bounds first in
    ``lam``), the first input u0 (12,) in its legs' slots, and the smallest slack of every
    QP inequality (``ConvexMPC.margin``: ``c f_z - n_i . f_xy`` for each face normal n_i of
    ``normals`` (faces, 2), f_z, f_max - f_z) and whether an inequality of u_0 (its two feet's
    cone rows or 6 bounds) is active, which are returned."""
    n = act_b.shape[0]
    for i in range(n):
        act_b[i] = abs(lam[i]) > tol
    for i in range(act_r.shape[0]):
        act_r[i] = abs(lam[n + i]) > tol
    for i in range(u0.shape[0]):
        u0[i] = 0.0
    for s in range(2):
        for a in range(3):
            u0[3 * legs0[s] + a] = U[3 * s + a]
    m = np.inf
    faces = normals.shape[0]
    for j in range(n // 3):
        fx, fy, fz = U[3 * j], U[3 * j + 1], U[3 * j + 2]
        m = min(m, fz, f_max - fz)
        for i in range(faces):
            m = min(m, c * fz - (normals[i, 0] * fx + normals[i, 1] * fy))
    first = False  # an inequality of u_0 (its two feet's cone rows or 6 bounds) is active
    for i in range(2 * faces):
        first = first or act_r[i]
    for i in range(6):
        first = first or act_b[i]
    return m, first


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
    qp_outputs(np.zeros(n), np.zeros(n + 8), 1e-9, np.zeros(2, dtype=np.int64),
               np.zeros((4, 2)), 0.4, 250.0, np.zeros(n, dtype=bool), np.zeros(8, dtype=bool),
               np.zeros(12))  # fmt: skip
    interior_solution(np.eye(n), np.zeros(n), np.zeros((8, n)), np.zeros(8), -np.ones(n),
                      np.ones(n), np.zeros((n, n)), np.zeros(n))  # fmt: skip
    raibert_xy(np.zeros(2), 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, np.zeros(2))
