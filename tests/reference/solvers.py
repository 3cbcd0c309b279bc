"""Oracles of the compiled QP pieces: Cholesky, the MPC's outputs, the WBC's equality QP."""

from __future__ import annotations

import numpy as np


def qp_outputs_numpy(U, lam, tol, legs0, cone, f_max):  # noqa: ANN001, ANN201
    """Active bounds and rows, u0 (12,), the smallest QP slack and whether u_0 is active
    (its two feet's ``cone.faces`` rows each); the pyramid's slack as |f_x|, |f_y| <= c f_z."""
    n = U.shape[0]
    act_b, act_r = np.abs(lam[:n]) > tol, np.abs(lam[n:]) > tol
    u0 = np.zeros(12)
    for s in range(2):
        u0[3 * legs0[s] : 3 * legs0[s] + 3] = U[3 * s : 3 * s + 3]
    f, c = U.reshape(-1, 3), cone.c
    if cone.faces == 4:
        faces = [c * f[:, 2] - np.abs(f[:, 0]), c * f[:, 2] - np.abs(f[:, 1])]
    else:
        faces = [c * f[:, 2] - (nx * f[:, 0] + ny * f[:, 1]) for nx, ny in cone.normals]
    slack = np.stack([*faces, f[:, 2], f_max - f[:, 2]])
    first = bool(act_r[: 2 * cone.faces].any() or act_b[:6].any())
    return act_b, act_r, u0, slack.min(), first


def equality_qp_numpy(Hd, g, A_eq, b_eq):  # noqa: ANN001, ANN201
    """min ½xᵀdiag(Hd)x + gᵀx s.t. A_eq x = b_eq: (x, λ) from the dense KKT system."""
    n, m = Hd.shape[0], A_eq.shape[0]
    K = np.block([[np.diag(Hd), -A_eq.T], [A_eq, np.zeros((m, m))]])
    sol = np.linalg.solve(K, np.concatenate([-g, b_eq]))
    return sol[:n], sol[n:]
