"""Convex QP MPC of eq. (5) on the Euler linearization (26), condensed for speed.

The decision variables are the stance forces over the horizon, ``U = col(u_0..u_{N-1})``,
each ``u_i`` holding (f_front, f_rear) of the two stance legs of sample k+i (swing forces
are zero by construction). The predicted states are eliminated,
``X = S_x x_0 + S_u U + S_d``, which gives a dense QP with 6N variables, 4 friction-cone rows
per leg and sample, and simple bounds 0 <= f_z <= f_max.

Foot vectors ``r_j = p_j - r`` are taken from the current COM (B_op from the current foot
vectors, DESIGN.md §2); legs that touch down inside the horizon use the Raibert foothold
predicted from the current state.

All building blocks accept complex input (complex-step Jacobians, :mod:`analysis.jacobians`);
:meth:`ConvexMPC.solve_at_active_set` re-solves the KKT system of a given active set in any
dtype, which is how the exact Jacobian differentiates through the QP (DESIGN.md trap 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.control.qp import Backend, QPResult, QPSolver
from robustgait.model.invariance import reanchor
from robustgait.model.schedule import TrotSchedule, raibert_foothold, reference_horizon
from robustgait.model.srb import NX, A_op, SRBParams, d_op, rotation_z
from robustgait.spec import GaitSpec

N_PER_STEP = 6  # two stance legs x 3 force components


class MPCError(RuntimeError):
    """The MPC QP failed; the message names the sample, the solver status and a remedy."""


@dataclass(frozen=True)
class QPData:
    """One condensed MPC problem (possibly complex for complex-step differentiation)."""

    H: np.ndarray
    g: np.ndarray
    legs: np.ndarray  # (N, 2) stance legs of every horizon sample
    Su: np.ndarray
    x_free: np.ndarray  # S_x x_0 + S_d, predicted states with U = 0, (N*12,)


@dataclass(frozen=True)
class MPCSolution:
    """First input and diagnostics of one MPC solve."""

    u0: np.ndarray  # (12,) forces of all four legs (zeros on swing legs), N
    U: np.ndarray  # (6N,) stance forces over the horizon
    qp: QPResult
    margin_N: float  # smallest slack of every QP inequality (N)


class ConvexMPC:
    """The nominal MPC law pi(k, x) of eq. (5)."""

    def __init__(
        self,
        params: SRBParams,
        sched: TrotSchedule,
        spec: GaitSpec,
        backend: Backend | None = None,
    ) -> None:
        m = spec.mpc
        self.params, self.sched = params, sched
        self.N = m.horizon
        self.dt = sched.dt_s
        self.mu_c = m.friction_mu / np.sqrt(2.0)
        self.f_max = m.f_max_N
        self.solver = QPSolver(backend or m.qp_solver)
        self.reanchored = m.position_reference == "reanchored"
        N = self.N
        Q = np.asarray(m.Q_diag)
        self.q_bar = np.concatenate([np.tile(Q, N - 1), m.P_scale * Q])
        self.R_diag = np.asarray(m.R_diag).reshape(4, 3)
        A = A_op(self.dt)
        d = d_op(params, self.dt)
        # S_x and S_d: powers of the constant A_op
        Sx = np.zeros((N * NX, NX))
        Sd = np.zeros(N * NX)
        Ap = np.eye(NX)
        acc = np.zeros(NX)
        for i in range(N):
            acc = A @ acc + d
            Ap = A @ Ap
            Sx[i * NX : (i + 1) * NX] = Ap
            Sd[i * NX : (i + 1) * NX] = acc
        self.Sx, self.Sd = Sx, Sd
        # A^p B = B + p dt Nc B with Nc nilpotent (Nc^2 = 0): p = i - j for block (i, j)
        ii, jj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
        self._lower = (ii >= jj).astype(float)
        self._pdt = (ii - jj).clip(min=0) * self.dt
        # constant constraint data
        n = N_PER_STEP * N
        G = np.zeros((4 * 2 * N, n))
        for leg in range(2 * N):
            c = 3 * leg
            rows = 4 * leg
            G[rows + 0, [c, c + 2]] = [1.0, -self.mu_c]
            G[rows + 1, [c, c + 2]] = [-1.0, -self.mu_c]
            G[rows + 2, [c + 1, c + 2]] = [1.0, -self.mu_c]
            G[rows + 3, [c + 1, c + 2]] = [-1.0, -self.mu_c]
        self.G = G
        self.h = np.zeros(G.shape[0])
        lim = np.tile([self.mu_c * self.f_max, self.mu_c * self.f_max, self.f_max], 2 * N)
        self.ub = lim
        self.lb = np.tile([-self.mu_c * self.f_max, -self.mu_c * self.f_max, 0.0], 2 * N)
        self.x_des = reference_horizon(params, sched, N).reshape(-1)
        self.f_des_z = params.mass_kg * params.gravity_mps2 / 2.0
        self._legs = [
            np.array([sched.stance_legs(k + i) for i in range(N)]) for k in range(sched.M)
        ]
        self._rows = np.arange(N)[:, None]
        self._r_bar = [self.R_diag[legs].reshape(-1) for legs in self._legs]
        self._u_des = np.zeros(N * N_PER_STEP)
        self._u_des[2::3] = self.f_des_z
        self._B_lin = np.tile(self.dt / params.mass_kg * np.eye(3), (1, 2))

    # ------------------------------------------------------------------------------------
    def horizon_feet(self, k: int, x: np.ndarray, stance_xy: np.ndarray) -> np.ndarray:
        """World (x, y) of every leg used over the horizon: (N, 4, 2).

        ``stance_xy`` (2, 2) are the footholds of the current stance legs (front first).
        Legs touching down within the horizon get the Raibert foothold predicted from x.
        """
        sched, dtype = self.sched, np.result_type(x, stance_xy)
        feet = np.zeros((self.N, 4, 2), dtype=dtype)
        current = sched.stance_legs(k)
        known = {current[0]: stance_xy[0], current[1]: stance_xy[1]}
        for i in range(self.N):
            for leg in sched.stance_legs(k + i):
                if leg not in known:
                    t_td = i * self.dt
                    known[leg] = raibert_foothold(
                        self.params, sched, leg, x[0:2] + x[3:5] * t_td, x[3:5], x[8]
                    )
                feet[i, leg] = known[leg]
        return feet

    def build(self, k: int, x: np.ndarray, stance_xy: np.ndarray) -> QPData:
        """Condensed QP of eq. (5) at sample k from state x (coordinates moving with the
        reference) and the current stance footholds. A re-anchored MPC first moves its
        reference to the current COM (:func:`~robustgait.model.invariance.reanchor`)."""
        if self.reanchored:
            x, stance_xy = reanchor(x, stance_xy)
        N, dt = self.N, self.dt
        feet = self.horizon_feet(k, x, stance_xy)
        dtype = feet.dtype
        legs = self._legs[k % self.sched.M]
        # foot vectors r_j = p_j - r of the stance legs, (N, 2, 3)
        arms = np.empty((N, 2, 3), dtype=dtype)
        arms[:, :, 0:2] = feet[self._rows, legs] - x[0:2]
        arms[:, :, 2] = -x[2]
        # rows 9:12 of B_op: dt I^{-1} R_z(psi)^T hat(r_j), eq. (25)-(26)
        G = (dt * self.params.inertia_inv) @ rotation_z(x[8]).T
        hats = np.zeros((N, 2, 3, 3), dtype=dtype)
        hats[..., 0, 1], hats[..., 0, 2] = -arms[..., 2], arms[..., 1]
        hats[..., 1, 0], hats[..., 1, 2] = arms[..., 2], -arms[..., 0]
        hats[..., 2, 0], hats[..., 2, 1] = -arms[..., 1], arms[..., 0]
        Bs = np.zeros((N, NX, N_PER_STEP), dtype=dtype)
        Bs[:, 3:6, :] = self._B_lin
        Bs[:, 9:12, :] = (G @ hats).transpose(0, 2, 1, 3).reshape(N, 3, N_PER_STEP)
        NBs = np.zeros_like(Bs)
        NBs[:, 0:3] = Bs[:, 3:6]
        NBs[:, 6:9] = Bs[:, 9:12]
        blocks = self._lower[:, :, None, None] * (
            Bs[None, :, :, :] + self._pdt[:, :, None, None] * NBs[None, :, :, :]
        )
        Su = blocks.transpose(0, 2, 1, 3).reshape(N * NX, N * N_PER_STEP)
        x_free = self.Sx @ x + self.Sd
        r_bar = self._r_bar[k % self.sched.M]
        qSu = self.q_bar[:, None] * Su
        H = Su.T @ qSu + np.diag(r_bar)
        g = qSu.T @ (x_free - self.x_des) - r_bar * self._u_des
        return QPData(H=H, g=g, legs=legs, Su=Su, x_free=x_free)

    def solve(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None = None,
    ) -> MPCSolution:
        """pi(k, x): solve the QP with the configured backend.

        ``v_offset`` (12,) puts an auxiliary input into the QP as a linear cost offset on the
        first input: g <- g - H[:, :6] v. Where no inequality is active this moves u_0 by
        exactly v and leaves the rest of the plan unchanged (so the linearization's B_k is
        the right input matrix); where the cone or a bound binds, the QP keeps it (trap 7).
        """
        data = self.build(k, x, stance_xy)
        g = data.g
        if v_offset is not None:
            legs = data.legs[0]
            v6 = np.concatenate([v_offset[3 * leg : 3 * leg + 3] for leg in legs])
            g = g - data.H[:, :N_PER_STEP] @ v6
        res = self.solver.solve(data.H, g, self.lb, self.ub, self.G, self.h)
        if not res.ok:
            raise MPCError(
                f"MPC QP failed at sample {k} with status '{res.status}'; the state left the "
                "region where the QP is feasible (check the spec's weights, friction and speed)"
            )
        return MPCSolution(
            u0=self.first_input(data, res.x), U=res.x, qp=res, margin_N=self.margin(res.x)
        )

    def project(self, u: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """Project forces (12,) onto the friction pyramid and bounds; swing legs get zero.
        Returns the projected forces and whether anything changed."""
        f = u.reshape(4, 3).copy()
        f[~contact] = 0.0
        fz = np.clip(f[:, 2], 0.0, self.f_max)
        lim = self.mu_c * fz
        fxy = np.clip(f[:, 0:2], -lim[:, None], lim[:, None])
        out = np.concatenate([fxy, fz[:, None]], axis=1).reshape(-1)
        return out, bool(np.any(np.abs(out - u * np.repeat(contact, 3)) > 1e-12))

    def first_input(self, data: QPData, U: np.ndarray) -> np.ndarray:
        u0 = np.zeros(12, dtype=U.dtype)
        for s, leg in enumerate(data.legs[0]):
            u0[3 * leg : 3 * leg + 3] = U[3 * s : 3 * s + 3]
        return u0

    def margin(self, U: np.ndarray) -> float:
        """Smallest slack (N) of every QP inequality at U (Assumption 2 needs it > 0)."""
        f = U.reshape(-1, 3)
        slacks = np.concatenate(
            [
                self.mu_c * f[:, 2] - np.abs(f[:, 0]),
                self.mu_c * f[:, 2] - np.abs(f[:, 1]),
                f[:, 2],
                self.f_max - f[:, 2],
            ]
        )
        return float(slacks.min())

    def solve_at_active_set(self, data: QPData, qp: QPResult) -> np.ndarray:
        """Solution of the QP with the active set of ``qp`` held fixed, by the KKT system.

        Works in any dtype (complex step). With no active constraint this is U = -H^{-1} g,
        the equality-constrained solution of eq. (28) in condensed form.
        """
        rows = [self.G[qp.active_rows]]
        rhs = [self.h[qp.active_rows]]
        if qp.active_bounds.any():
            idx = np.flatnonzero(qp.active_bounds)
            E = np.zeros((idx.size, data.H.shape[0]))
            E[np.arange(idx.size), idx] = 1.0
            rows.append(E)
            at_upper = np.abs(qp.x[idx] - self.ub[idx]) < np.abs(qp.x[idx] - self.lb[idx])
            rhs.append(np.where(at_upper, self.ub[idx], self.lb[idx]))
        A = np.vstack(rows)
        if A.shape[0] == 0:
            return np.linalg.solve(data.H, -data.g)
        b = np.concatenate(rhs)
        n, p = data.H.shape[0], A.shape[0]
        K = np.zeros((n + p, n + p), dtype=data.H.dtype)
        K[:n, :n] = data.H
        K[:n, n:] = A.T
        K[n:, :n] = A
        sol = np.linalg.solve(K, np.concatenate([-data.g, b]))
        return sol[:n]
