"""The condensed QP build twice: :func:`robustgait.control.mpc_kernels.build_qp` on the stacked
constants of a :class:`~robustgait.control.mpc.ConvexMPC` (the call of ``_solve_fast``), and its
numpy form (``ConvexMPC.build`` with the cost offset of ``solve_general``)."""

from __future__ import annotations

import numpy as np

from robustgait.control import mpc_kernels
from robustgait.control.mpc import ConvexMPC
from robustgait.model.srb import NX


def build_qp_compiled(
    mpc: ConvexMPC, k: int, x: np.ndarray, stance_xy: np.ndarray, v: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """H and g of the kernel at sample k, with the cost offset of ``v`` (12,) unless None."""
    H, g = np.zeros_like(mpc._k_H), np.zeros_like(mpc._k_g)
    mpc_kernels.build_qp(
        x, stance_xy, k % mpc.sched.M, mpc.reanchored, mpc._k_zero_v if v is None else v,
        v is not None, mpc._k_t_td, mpc._k_new_legs, mpc._k_slots, mpc._k_offsets,
        mpc._k_half_t, mpc.sched.raibert_gain_s, mpc.sched.speed_mps, mpc._k_Gi, mpc._k_H_L,
        mpc._k_g_L0, mpc._k_D, mpc._k_g_Lx, mpc._k_y_x, mpc._k_y_0, mpc._k_u0_idx, H, g,
    )  # fmt: skip
    return H, g


def build_qp_numpy(
    mpc: ConvexMPC, k: int, x: np.ndarray, stance_xy: np.ndarray, v: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`build_qp_compiled` by ``ConvexMPC.build``: g <- g - H[:, :6] v[u0 rows]."""
    data = mpc.build(k, x, stance_xy)
    g = data.g if v is None else data.g - data.H[:, :6] @ v[mpc._u0_idx[k % mpc.sched.M]]
    return data.H, g


def solve_differences(loop, Z: np.ndarray, k: int, key: str, dim: int, h: float) -> np.ndarray:
    """(12, 2): (u0(+h e_j) - u0(-h e_j)) / 2h of the daqp solve the loops use, for the first
    two components of the offset ``key`` of ``ConvexMPC.solve`` (of length ``dim``): the
    independent check of an input Jacobian through the KKT system."""
    x, st = Z[k, :NX], Z[k, NX:].reshape(2, 2)
    cols = []
    for j in range(2):
        e = np.zeros(dim)
        e[j] = h
        up = loop.mpc.solve(k, x, st, **{key: e}).u0
        dn = loop.mpc.solve(k, x, st, **{key: -e}).u0
        cols.append((up - dn) / (2 * h))
    return np.stack(cols, axis=1)
