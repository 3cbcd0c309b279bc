"""A robust MPC over a polytope of additive unmodeled dynamics: the convex QP of eq. (5) with one
predicted trajectory per vertex and a common first input (multi-stage, non-anticipative).

The unmodeled dynamics are a generalized acceleration ``d = (a, alpha)`` (6,): a linear
acceleration ``a`` (m/s², world axes) added to r̈ and an angular one ``alpha`` (rad/s², the
coordinates of ω in x) added to ω̇, i.e. an unmodeled wrench on the trunk divided by the mass and
the inertia. It is constant over the horizon and lies in ``conv{d¹ … dᵖ}``; in the Euler model
(26) vertex j predicts ``x_{i+1} = A_op x_i + B_op u_i + d_op + dt E_d dʲ``, so

    X^j = S_x x_0 + S_u U^j + S_d + S_dist dʲ,     S_dist block i = sum_{l<=i} A_op^l dt E_d.

Decision variable: ``Z = (u_0, V_1, …, V_p)`` with ``U^j = (u_0, V_j)``: every vertex has its
own forces after the first sample and all share u_0, the input applied now (non-anticipativity).
The cost is the mean over vertices of eq. (5)'s cost of each trajectory; every friction cone
and force bound is enforced on every vertex's forces (the QP of eq. (5) has input constraints
only). With every vertex at zero the p trajectories are one problem and Z's optimum is the
normal MPC's plan repeated, so u_0 equals the normal MPC's to solver precision
(``tests/test_rmpc.py``).

The footholds of legs that touch down within the horizon are the Raibert footholds predicted
from the current state, the same for every vertex (as in the normal MPC, they are data of the
QP, not decisions). Solved with daqp: the unconstrained minimizer when it is feasible (no
inequality active), else one ``daqp.solve``.
"""

from __future__ import annotations

import time

import numpy as np

from robustgait.control.dense_kernels import cholesky_in_place, cholesky_solve
from robustgait.control.mpc import N_PER_STEP, ConvexMPC, MPCSolution, _qp_failed
from robustgait.control.qp import ACTIVE_TOL, QPResult
from robustgait.model.srb import NX, A_op

__all__ = ["D_DIM", "RobustMPC", "disturbance_matrix"]

D_DIM = 6  # (a_x, a_y, a_z, alpha_x, alpha_y, alpha_z)


def disturbance_matrix(dt_s: float) -> np.ndarray:
    """dt E_d (12, 6): d's linear part on the velocity rows, its angular part on ω's."""
    E = np.zeros((NX, D_DIM))
    E[3:6, 0:3] = dt_s * np.eye(3)
    E[9:12, 3:6] = dt_s * np.eye(3)
    return E


class RobustMPC:
    """The multi-stage robust MPC over ``p`` vertices, built on a :class:`ConvexMPC`'s data.

    ``solve(k, x, stance_xy, v_offset, vertices)`` has the normal MPC's signature plus the
    vertices (p, 6); it returns an :class:`MPCSolution` whose ``U`` is the combined variable Z
    and whose ``margin_N`` is the smallest slack over every vertex's constraints.
    """

    def __init__(self, mpc: ConvexMPC, p: int) -> None:
        if p < 1:
            raise ValueError(f"a robust MPC needs at least one vertex (got {p})")
        self.mpc, self.p = mpc, p
        self.params, self.sched = mpc.params, mpc.sched
        N, dt = mpc.N, mpc.dt
        self.n_rest = N_PER_STEP * (N - 1)
        self.n = N_PER_STEP + p * self.n_rest
        A, Ed = np.eye(NX), disturbance_matrix(dt)
        Aop = A_op(dt)
        S = np.zeros((N * NX, D_DIM))
        acc = np.zeros((NX, D_DIM))
        for i in range(N):
            acc = acc + A @ Ed
            A = Aop @ A
            S[i * NX : (i + 1) * NX] = acc
        self.S_dist = S
        self._qS_dist = mpc.q_bar[:, None] * S  # diag(q̄) S_dist
        legs = self.n // 3
        self.G = mpc.cone.block(legs)
        self.h = np.zeros(self.G.shape[0])
        self.lb = np.tile(mpc.lb[:3], legs)
        self.ub = np.tile(mpc.ub[:3], legs)
        self._bupper = np.concatenate([self.ub, self.h])
        self._blower = np.concatenate([self.lb, np.full(self.h.shape[0], -1e30)])
        import daqp

        self._daqp_solve = daqp.solve
        self.last_data = None  # the normal MPC's QPData of the last solve

    # ------------------------------------------------------------------------------------
    def vertex_inputs(self, Z: np.ndarray) -> np.ndarray:
        """U^j = (u_0, V_j) of every vertex: (p, 6N)."""
        u0, rest = Z[:N_PER_STEP], Z[N_PER_STEP:].reshape(self.p, self.n_rest)
        return np.concatenate([np.tile(u0, (self.p, 1)), rest], axis=1)

    def predicted_states(
        self, k: int, x: np.ndarray, stance_xy: np.ndarray, Z: np.ndarray, vertices: np.ndarray
    ) -> np.ndarray:
        """X^j (p, N, 12) of every vertex for the combined input Z (the module's formula)."""
        data = self.mpc.build(k, x, stance_xy)
        base = self.mpc.Sx @ data.x0 + self.mpc.Sd
        U = self.vertex_inputs(Z)
        X = base[None] + U @ data.Su.T + np.asarray(vertices) @ self.S_dist.T
        return X.reshape(self.p, self.mpc.N, NX)

    def qp(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        vertices: np.ndarray,
        v_offset: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """H_c, g_c of the combined QP (the module text): the mean over vertices of eq. (5)'s
        cost of each vertex's trajectory, in Z."""
        mpc, p, n6 = self.mpc, self.p, N_PER_STEP
        d = np.asarray(vertices, dtype=float).reshape(p, D_DIM)
        data = self.last_data = mpc.build(k, x, stance_xy)
        H, g = data.H, data.g
        if v_offset is not None:
            g = g - H[:, :n6] @ v_offset[mpc._u0_idx[k % mpc.sched.M]]
        gj = g[None, :] + (self._qS_dist @ d.T).T @ data.Su  # (p, 6N): Su^T q̄ S_dist d^j
        Hc = np.zeros((self.n, self.n))
        gc = np.zeros(self.n)
        Hc[:n6, :n6] = H[:n6, :n6]
        gc[:n6] = gj[:, :n6].mean(axis=0)
        for j in range(p):
            s = slice(n6 + j * self.n_rest, n6 + (j + 1) * self.n_rest)
            Hc[:n6, s] = H[:n6, n6:] / p
            Hc[s, :n6] = H[n6:, :n6] / p
            Hc[s, s] = H[n6:, n6:] / p
            gc[s] = gj[j, n6:] / p
        return Hc, gc

    def solve(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None = None,
        vertices: np.ndarray | None = None,
    ) -> MPCSolution:
        """u_0 of the robust MPC at sample k (no vertices: all zero, the normal MPC's u_0)."""
        if vertices is None:
            vertices = np.zeros((self.p, D_DIM))
        H, g = self.qp(k, x, stance_xy, vertices, v_offset)
        t0 = time.perf_counter()
        Z, L = -g, H.copy()  # the interior minimizer by a compiled Cholesky (LAPACK's call
        if cholesky_in_place(L, self.n):  # overhead and threads dominate at this size)
            cholesky_solve(L, Z)
        if self._feasible(Z):
            lam = np.zeros(self.n + self.G.shape[0])
        else:
            Z, _f, flag, info = self._daqp_solve(H, g, self.G, self._bupper, self._blower)
            if flag != 1:
                raise _qp_failed(k, f"daqp_exitflag_{flag}")
            Z, lam = np.asarray(Z), np.asarray(info["lam"])
        solve_s = time.perf_counter() - t0
        act_b = np.abs(lam[: self.n]) > ACTIVE_TOL
        act_r = np.abs(lam[self.n :]) > ACTIVE_TOL
        qp = QPResult(Z, "optimal", act_b, act_r, solve_s)
        legs = self.mpc._legs[k % self.sched.M][0]
        u0 = np.zeros(12)
        u0[(3 * legs[:, None] + np.arange(3)).ravel()] = Z[:N_PER_STEP]
        first = bool(act_r[: 2 * self.mpc.cone.faces].any() or act_b[:N_PER_STEP].any())
        return MPCSolution(u0=u0, U=Z, qp=qp, margin_N=self.mpc.margin(Z), first_active=first)

    def _feasible(self, Z: np.ndarray) -> bool:
        return bool(
            np.all(Z >= self.lb - 1e-12)
            and np.all(Z <= self.ub + 1e-12)
            and np.all(self.G @ Z <= 1e-12)
        )

    def project(self, u: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """The normal MPC's projection on its cone (:meth:`ConvexMPC.project`)."""
        return self.mpc.project(u, contact)
