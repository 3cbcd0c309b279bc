"""Compiled assembly of the WBC QP (eq. 31–33) at 1 kHz (issue 9).

Profiling showed the numpy assembly of the WBC QP to cost about 40 numpy calls per 1 ms step,
each 1–3 µs of call overhead for a few dozen flops: numpy cannot get below that, so the two
steps around MuJoCo's ``mj_solveM`` are loops compiled by numba (``cache=True``: compiled once
per installation and reused). MuJoCo's own functions still compute every Jacobian.

The arithmetic is that of the numpy expressions they replace (same operations in the same
order per entry; dot products summed left to right).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assemble_qp", "output_rows", "warm_up"]


@njit(cache=True)
def output_rows(
    jf, jdf, qvel, feet_rows, J, jdq, h_des, hd_des, a_ff, base_err, rot_err, base_vel,
    base_omega, base_acc, base_omega_dot, swing, swing_pos, swing_vel, swing_acc, pts,
):  # fmt: skip
    """Foot rows of J and J̇q̇ (swing legs, then stance legs) and the output targets.

    ``J[6:] = jf[feet_rows]``, ``jdq[6:] = (jdf q̇)[feet_rows]``; ``h_des`` is the target minus
    the current output (base position error given as ``base_err``, orientation ``-rot_err``,
    swing feet), ``hd_des`` and ``a_ff`` the target rates and feed-forward accelerations.
    """
    nv = qvel.shape[0]
    for r in range(feet_rows.shape[0]):
        src = feet_rows[r]
        s = 0.0
        for c in range(nv):
            J[6 + r, c] = jf[src, c]
            s += jdf[src, c] * qvel[c]
        jdq[6 + r] = s
    for i in range(3):
        h_des[i] = base_err[i]
        h_des[3 + i] = -rot_err[i]
        hd_des[i] = base_vel[i]
        hd_des[3 + i] = base_omega[i]
        a_ff[i] = base_acc[i]
        a_ff[3 + i] = base_omega_dot[i]
    for k in range(swing.shape[0]):
        leg = swing[k]
        for i in range(3):
            h_des[6 + 3 * k + i] = swing_pos[leg, i] - pts[leg, i]
            hd_des[6 + 3 * k + i] = swing_vel[leg, i]
            a_ff[6 + 3 * k + i] = swing_acc[leg, i]


@njit(cache=True)
def assemble_qp(
    J, X, F, qvel, jdq, gravity, com, h_des, hd_des, a_ff, kp, kd, n_h, n_f, A, b_eq, g,
    f_des, stance, gamma_f,
):  # fmt: skip
    """Equality rows of eq. (33) after eliminating q̈ = D⁻¹(Sᵀτ + J_cᵀf − F) (eq. 31).

    With X = J D⁻¹: ``A_eq = [X_joints, X J_cᵀ]``, ``b_eq = X F − J̇q̇`` plus, on the output
    rows, ``ḧ_des + K_P (h_des − h) + K_D (ḣ_des − J q̇)``; with ``com`` the COM rows' J̇q̇ is
    ``g + (X F)[0:3]`` (momentum balance, trap 15). ``g`` gets ``−γ₂ f_des`` of the stance legs.
    """
    n_eq, nv = X.shape
    nj = nv - 6
    XF = np.empty(n_eq)
    for r in range(n_eq):
        s = 0.0
        for c in range(nv):
            s += X[r, c] * F[c]
        XF[r] = s
    if com:
        for i in range(3):
            jdq[i] = gravity[i] + XF[i]
    for r in range(n_eq):
        for c in range(nj):
            A[r, c] = X[r, 6 + c]
        for j in range(n_f):
            s = 0.0
            for c in range(nv):
                s += X[r, c] * J[n_h + j, c]
            A[r, nj + j] = s
        b = XF[r] - jdq[r]
        if r < n_h:
            jq = 0.0
            for c in range(nv):
                jq += J[r, c] * qvel[c]
            b += a_ff[r] + kp * h_des[r] + kd * (hd_des[r] - jq)
        b_eq[r] = b
    for k in range(stance.shape[0]):
        for i in range(3):
            g[nj + 3 * k + i] = f_des[stance[k], i] * -gamma_f


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels for the argument types the WBC
    passes, so that no 1 kHz step pays for it (and no step's timing includes it)."""
    nv, n_h, n_f = 18, 12, 6
    v, m = np.zeros(nv), np.zeros((12, nv))
    J, X, A = np.zeros((n_h + n_f, nv)), np.zeros((n_h + n_f, nv)), np.zeros((n_h + n_f, 36))
    e, f43 = np.zeros(n_h), np.zeros((4, 3))
    legs, rows, z3 = np.array([0, 3]), np.arange(12), np.zeros(3)
    output_rows(m, m, v, rows, J, np.zeros(n_h + n_f), e, e.copy(), e.copy(), z3, z3, z3, z3,
                z3, z3, legs, f43, f43, f43, f43)  # fmt: skip
    assemble_qp(J, X, v, v, np.zeros(n_h + n_f), z3, True, e, e, e, 1.0, 1.0, n_h, n_f, A,
                np.zeros(n_h + n_f), np.zeros(36), f43, legs, 1.0)  # fmt: skip
