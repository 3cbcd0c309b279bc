"""Compiled assembly of the WBC QP at 1 kHz: output rows, equality rows (eq. 31–33), output.

Profiling showed the numpy assembly of the WBC QP to cost about 40 numpy calls per 1 ms step,
each 1–3 µs of call overhead for a few dozen flops: numpy cannot get below that, so the steps
around MuJoCo's ``mj_jac``/``mj_solveM`` calls are loops compiled by numba
(:func:`robustgait.jit.kernel`: cached on disk, recompiled when a kernel module changes).
MuJoCo's own functions still compute every Jacobian. A numba call costs ≈ 0.06 µs per
argument, so the kernels take few, packed arrays.

The arithmetic is that of the numpy / scalar Python expressions they replace (same operations
in the same order per entry; dot products summed left to right), so the control is unchanged.

Packed layouts (see :class:`robustgait.control.wbc.backends._Pattern`):

* ``idx`` (int64): ``[feet_rows (12) | stance legs (n_c) | swing legs (4 - n_c) | n_c]``;
* ``vec`` (4, n_eq): rows J̇q̇, h_des (first n_h entries), ḣ_des, ḧ_ff;
* ``tb`` (18,): base target pos, vel, acc, rpy, omega, omega_dot (``WBCTargets.base_buffer``);
* ``ts`` (3, 4, 3): swing target pos, vel, acc per leg (``WBCTargets.swing_buffer``);
* ``prm`` (4,): K_P, K_D, γ₂, 1.0 if the base output is the COM else 0.0.
"""

from __future__ import annotations

import math

import numpy as np

from robustgait.control import swing
from robustgait.control.wbc.backends import kkt_solve
from robustgait.jit import kernel
from robustgait.model.rotations import rotation_error

__all__ = ["assemble_qp", "output_rows", "solution_parts", "warm_up"]


@kernel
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


@kernel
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


@kernel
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


def warm_up() -> None:
    """Compile (or load from the cache) every WBC kernel (these, :func:`.backends.kkt_solve`,
    :func:`robustgait.control.swing.base_swing_targets`) for the argument types the WBC and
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
    swing.warm_up()
