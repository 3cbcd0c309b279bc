"""Convex QP MPC of eq. (5) on the Euler linearization (26), condensed for speed.

The decision variables are the stance forces over the horizon, ``U = col(u_0..u_{N-1})``,
each ``u_i`` holding (f_front, f_rear) of the two stance legs of sample k+i (swing forces
are zero by construction). The predicted states are eliminated,
``X = S_x x_0 + S_u U + S_d``, which gives a dense QP with 6N variables, one friction-cone row
per face of the polygon cone (:mod:`~robustgait.model.friction`; 4 for the paper's pyramid)
per leg and sample, and simple bounds 0 <= f_z <= f_max.

Foot vectors ``r_j = p_j - r`` are taken from the current COM (B_op from the current foot
vectors, ``docs/design.md``, § 2); legs that touch down inside the horizon use the Raibert foothold
predicted from the current state.

Speed : everything that does not change within a gait sample is computed once. With
``B_op = [0; L; 0; W_j]`` (L = dt/m [I I] constant, W_j = dt I⁻¹ R_z(ψ)ᵀ hat(r_j) from yaw and
footholds) and ``A_op^p B = B + p dt N_c B`` (N_c nilpotent), the condensed matrix splits as
``S_u = S_L + S_W blkdiag(W_j)`` with constant ``S_L``, ``S_W``, and the two parts never meet a
common row of the diagonal Q. So ``H = H_L + Wᵀ (S_Wᵀ Q S_W) W`` and g is affine in x with
constant matrices; a build only forms the W blocks.

All building blocks accept complex input (complex-step Jacobians, :mod:`analysis.jacobians`);
:meth:`ConvexMPC.solve_at_active_set` re-solves the KKT system of a given active set in any
dtype, which is how the exact Jacobian differentiates through the QP (``docs/design.md``, Trap 4).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from robustgait.control import mpc_kernels
from robustgait.control.qp import ACTIVE_TOL, Backend, QPResult, QPSolver
from robustgait.errors import UserError
from robustgait.model.friction import PAPER_FACES, FrictionCone
from robustgait.model.invariance import reanchor
from robustgait.model.rotations import rotation_z
from robustgait.model.schedule import TrotSchedule, raibert_foothold, reference_horizon
from robustgait.model.srb import NX, A_op, E_op, SRBParams, d_op

N_PER_STEP = 6  # two stance legs x 3 force components


class MPCError(UserError, RuntimeError):
    """The MPC QP failed; the message names the sample, the solver status and a remedy."""


def _qp_failed(k: int, status: str) -> MPCError:
    return MPCError(
        f"MPC QP failed at sample {k} with status '{status}'; the state left the "
        "region where the QP is feasible (check the spec's weights, friction and speed)"
    )


def _times(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x for a vector x, or for each row of a batch x (..., n)."""
    return M @ x if x.ndim == 1 else x @ M.T


@dataclass(frozen=True)
class QPData:
    """One condensed MPC problem (possibly complex for complex-step differentiation)."""

    H: np.ndarray
    g: np.ndarray
    legs: np.ndarray  # (N, 2) stance legs of every horizon sample
    W: np.ndarray  # (3N, 6N) blkdiag(W_j), the state-dependent rows of B_op (module text)
    x0: np.ndarray
    mpc: ConvexMPC = field(repr=False, compare=False)

    @cached_property
    def Su(self) -> np.ndarray:
        """S_u: predicted states X = S_x x_0 + S_u U + S_d, (N*12, 6N)."""
        return self.mpc._S_L + self.mpc._S_W @ self.W


@dataclass(frozen=True)
class MPCSolution:
    """First input and diagnostics of one MPC solve."""

    u0: np.ndarray  # (12,) forces of all four legs (zeros on swing legs), N
    U: np.ndarray  # (6N,) stance forces over the horizon
    qp: QPResult
    margin_N: float  # smallest slack of every QP inequality (N)
    first_active: bool = False  # an inequality of u_0 (its 2 feet's cone rows, 6 bounds) is active

    @classmethod
    def of(cls, u0: np.ndarray, qp: QPResult, margin_N: float, faces: int) -> MPCSolution:
        first = bool(qp.active_rows[: 2 * faces].any() or qp.active_bounds[:N_PER_STEP].any())
        return cls(u0=u0, U=qp.x, qp=qp, margin_N=margin_N, first_active=first)


@dataclass(frozen=True)
class MPCSettings:
    """The weights, horizon and constraints of the QP of eq. (5)."""

    horizon: int  # N, samples
    Q_diag: tuple[float, ...]  # diag(Q_r, Q_rdot, Q_alpha, Q_omega), 12 entries
    P_scale: float  # terminal weight P = P_scale Q
    R_diag: tuple[float, ...]  # diag(R), 12 entries, 1/N^2
    friction_mu: float  # the planning cone's mu (:mod:`~robustgait.model.friction`)
    f_max_N: float  # 0 <= f_z <= f_max_N
    qp_solver: Backend = "daqp"
    reanchored: bool = False  # x, y reference re-anchored to the COM at every sample
    friction_faces: int = PAPER_FACES  # the polygon inscribed in that cone; 4: the pyramid


class ConvexMPC:
    """The nominal MPC law pi(k, x) of eq. (5)."""

    def __init__(
        self,
        params: SRBParams,
        sched: TrotSchedule,
        m: MPCSettings,
        backend: Backend | None = None,
    ) -> None:
        self.params, self.sched = params, sched
        self.N = m.horizon
        self.dt = sched.dt_s
        self.cone = FrictionCone(m.friction_mu, m.friction_faces)
        self.f_max = m.f_max_N
        self.solver = QPSolver(backend or m.qp_solver)
        self.reanchored = m.reanchored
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
        # constant constraint data
        self.G = self.cone.block(2 * N)
        self.h = np.zeros(self.G.shape[0])
        cap = self.cone.c * self.f_max  # the polygon's extent on x and y (redundant bounds)
        self.ub = np.tile([cap, cap, self.f_max], 2 * N)
        self.lb = np.tile([-cap, -cap, 0.0], 2 * N)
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
        self._condense_constants()

    def _condense_constants(self) -> None:
        """The parts of the condensed QP that no state changes (see the module text)."""
        N, n, dt = self.N, N_PER_STEP * self.N, self.dt
        # A^p B = B + p dt Nc B with Nc nilpotent (Nc^2 = 0): p = i - j for block (i, j)
        ii, jj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
        lower, pdt = (ii >= jj).astype(float), (ii - jj).clip(min=0) * dt
        S_L = np.zeros((N, NX, N, N_PER_STEP))  # block (i, j) = A^{i-j} [0; L; 0; 0]
        S_L[:, 0:3] = (lower * pdt)[:, None, :, None] * self._B_lin[None, :, None, :]
        S_L[:, 3:6] = lower[:, None, :, None] * self._B_lin[None, :, None, :]
        S_W = np.zeros((N, NX, N, 3))  # block (i, j) = A^{i-j} [0; 0; 0; I] per W_j row
        S_W[:, 6:9] = (lower * pdt)[:, None, :, None] * np.eye(3)[None, :, None, :]
        S_W[:, 9:12] = lower[:, None, :, None] * np.eye(3)[None, :, None, :]
        self._S_L, self._S_W = S_L.reshape(N * NX, n), S_W.reshape(N * NX, 3 * N)
        qS_L, qS_W = self.q_bar[:, None] * self._S_L, self.q_bar[:, None] * self._S_W
        e0 = self.Sd - self.x_des
        self._H_L = [self._S_L.T @ qS_L + np.diag(r) for r in self._r_bar]
        self._D = self._S_W.T @ qS_W  # (3N, 3N): H = H_L + W^T D W
        self._g_Lx, self._y_x = qS_L.T @ self.Sx, qS_W.T @ self.Sx  # g = g_Lx x + W^T y + ..
        self._g_L0 = [qS_L.T @ e0 - r * self._u_des for r in self._r_bar]
        self._y_0 = qS_W.T @ e0
        r, c = np.meshgrid(np.arange(3), np.arange(N_PER_STEP), indexing="ij")
        self._W_rows = (3 * np.arange(N)[:, None, None] + r).ravel()  # blkdiag positions
        self._W_cols = (N_PER_STEP * np.arange(N)[:, None, None] + c).ravel()
        # Footholds over the horizon: slots 0, 1 are the current stance legs, 2, 3 the other
        # pair with Raibert footholds predicted at their touchdown time (``docs/design.md``, § 2).
        self._slots, self._t_td, self._new_legs = [], [], []
        for k in range(self.sched.M):
            now, other = self.sched.stance_legs(k), self.sched.stance_legs(k + self.sched.half)
            legs, slots = self._legs[k], np.zeros((N, 2), dtype=int)
            for slot, leg in enumerate((*now, *other)):
                slots[legs == leg] = slot
            self._slots.append(slots)
            switch = np.flatnonzero(legs[:, 0] != now[0])
            self._t_td.append((switch[0] if switch.size else 0) * dt)
            self._new_legs.append(np.array(other))
        self._u0_idx = [(3 * legs[0][:, None] + np.arange(3)).ravel() for legs in self._legs]
        self._fast_constants()

    def _fast_constants(self) -> None:
        """Stacked constants and buffers of the compiled float64 + daqp path (:meth:`solve`)."""
        n, sched = N_PER_STEP * self.N, self.sched
        self.fast = self.solver.backend == "daqp"  # False: always the general path
        self._k_t_td = np.array(self._t_td, dtype=float)
        self._k_new_legs = np.array(self._new_legs, dtype=np.int64)
        self._k_slots = np.array(self._slots, dtype=np.int64)
        self._k_H_L = np.ascontiguousarray(np.array(self._H_L))
        self._k_g_L0 = np.ascontiguousarray(np.array(self._g_L0))
        self._k_u0_idx = np.array(self._u0_idx, dtype=np.int64)
        self._k_legs0 = np.array([legs[0] for legs in self._legs], dtype=np.int64)
        self._k_Gi = self.dt * self.params.inertia_inv
        self._k_D = np.ascontiguousarray(self._D)
        self._k_g_Lx = np.ascontiguousarray(self._g_Lx)
        self._k_y_x = np.ascontiguousarray(self._y_x)
        self._k_y_0 = np.ascontiguousarray(self._y_0)
        self._k_offsets = np.ascontiguousarray(self.params.foot_offsets_m, dtype=float)
        self._k_half_t = 0.5 * sched.stance_time_s  # the grouping of raibert_foothold
        self._k_bupper = np.concatenate([self.ub, self.h])
        self._k_blower = np.concatenate([self.lb, np.full(self.h.shape[0], -1e30)])
        self._k_H, self._k_g = np.zeros((n, n)), np.zeros(n)
        self._k_zero_v = np.zeros(12)
        self._k_L = np.zeros((n, n))  # Cholesky factor of the interior solve
        self._k_zero_lam = np.zeros(n + self.G.shape[0])
        self._k_normals = np.ascontiguousarray(self.cone.normals)
        if self.fast:
            import daqp

            self._daqp_solve = daqp.solve
            mpc_kernels.warm_up()  # compiled (or loaded from numba's cache) before any timing

    # ------------------------------------------------------------------------------------
    def _stance_footholds(self, k: int, x: np.ndarray, stance_xy: np.ndarray) -> np.ndarray:
        """World (x, y) of the two stance legs of every horizon sample: (..., N, 2, 2).

        The current stance legs keep ``stance_xy``; the other pair gets the Raibert foothold
        (:func:`~robustgait.model.schedule.raibert_foothold`) predicted from x at its
        touchdown time, vectorized over the two legs (and over a leading batch axis of x).
        """
        km = k % self.sched.M
        r_td = x[..., 0:2] + x[..., 3:5] * self._t_td[km]
        new = raibert_foothold(
            self.params, self.sched, self._new_legs[km], r_td[..., None, :], x[..., None, 3:5],
            x[..., 8],
        )  # fmt: skip
        return np.concatenate([stance_xy, new], axis=-2)[..., self._slots[km], :]

    def horizon_feet(self, k: int, x: np.ndarray, stance_xy: np.ndarray) -> np.ndarray:
        """World (x, y) of every leg used over the horizon: (N, 4, 2), zero where unused.

        ``stance_xy`` (2, 2) are the footholds of the current stance legs (front first).
        Legs touching down within the horizon get the Raibert foothold predicted from x.
        """
        feet = np.zeros((self.N, 4, 2), dtype=np.result_type(x, stance_xy))
        feet[self._rows, self._legs[k % self.sched.M]] = self._stance_footholds(k, x, stance_xy)
        return feet

    def build(self, k: int, x: np.ndarray, stance_xy: np.ndarray) -> QPData:
        """Condensed QP of eq. (5) at sample k from state x (coordinates moving with the
        reference) and the current stance footholds. A re-anchored MPC first moves its
        reference to the current COM (:func:`~robustgait.model.invariance.reanchor`).

        x (..., 12) and stance_xy (..., 2, 2) may carry a leading batch axis (every column of
        a complex-step Jacobian in one call): then H (..., 6N, 6N), g (..., 6N) and W are
        batched the same way, each entry computed by the formulas of the single problem."""
        if self.reanchored:
            x, stance_xy = reanchor(x, stance_xy)
        N, km = self.N, k % self.sched.M
        xy = self._stance_footholds(k, x, stance_xy)
        dtype, lead = xy.dtype, x.shape[:-1]
        # foot vectors r_j = p_j - r of the stance legs, (..., N, 2, 3)
        arms = np.empty((*lead, N, 2, 3), dtype=dtype)
        arms[..., 0:2] = xy - x[..., None, None, 0:2]
        arms[..., 2] = -x[..., None, None, 2]
        # rows 9:12 of B_op: dt I^{-1} R_z(psi)^T hat(r_j), eq. (25)-(26)
        Rz_T = np.moveaxis(rotation_z(x[..., 8]), (0, 1), (-1, -2))  # R_z(psi)^T, (..., 3, 3)
        G = (self.dt * self.params.inertia_inv) @ Rz_T
        hats = np.zeros((*lead, N, 2, 3, 3), dtype=dtype)
        hats[..., 0, 1], hats[..., 0, 2] = -arms[..., 2], arms[..., 1]
        hats[..., 1, 0], hats[..., 1, 2] = arms[..., 2], -arms[..., 0]
        hats[..., 2, 0], hats[..., 2, 1] = -arms[..., 1], arms[..., 0]
        W = np.zeros((*lead, 3 * N, N_PER_STEP * N), dtype=dtype)
        GH = G[..., None, None, :, :] @ hats  # (..., N, 2, 3, 3): [i, leg, row, col]
        W[..., self._W_rows, self._W_cols] = GH.swapaxes(-3, -2).reshape(*lead, -1)
        WT = W.swapaxes(-1, -2)
        H = self._H_L[km] + WT @ (self._D @ W)
        y = _times(self._y_x, x) + self._y_0
        g = _times(self._g_Lx, x) + self._g_L0[km] + (WT @ y[..., None])[..., 0]
        return QPData(H=H, g=g, legs=self._legs[km], W=W, x0=x, mpc=self)

    def solve(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None = None,
        ref_offset: np.ndarray | None = None,
        disturbance: np.ndarray | None = None,
    ) -> MPCSolution:
        """pi(k, x): solve the QP with the configured backend.

        ``v_offset`` (12,) puts an auxiliary input into the QP as a linear cost offset on the
        first input: g <- g - H[:, :6] v. Where no inequality is active this moves u_0 by
        exactly v and leaves the rest of the plan unchanged (so the linearization's B_k is
        the right input matrix); where the cone or a bound binds, the QP keeps it (trap 7).
        ``ref_offset`` (2,) changes the tracked horizontal velocity over the horizon by
        (dv_x, dv_y) (:attr:`velocity_reference_gain`): the MPC plans for it.
        ``disturbance`` (3,) is a force on the COM (N) that the prediction holds constant over
        the horizon (:attr:`disturbance_gain`; an estimate, :mod:`~robustgait.control.
        disturbance_observer`): the MPC plans against it.
        """
        if (
            self.fast
            and x.dtype == np.float64
            and stance_xy.dtype == np.float64
            and (v_offset is None or v_offset.dtype == np.float64)
        ):
            return self._solve_fast(k, x, stance_xy, v_offset, ref_offset, disturbance)
        return self.solve_general(k, x, stance_xy, v_offset, ref_offset, disturbance)

    @cached_property
    def velocity_reference_gain(self) -> np.ndarray:
        """Gamma (6N, 2): a change dv of the tracked horizontal velocity (x_des_i gains
        (dv t_i, dv) on its position and velocity rows) changes the condensed cost's linear
        term by g <- g - Gamma dv. Only S_L meets those rows (S_W's are attitude and rate, and
        Q is diagonal), so Gamma = S_L^T Q T is constant."""
        N = self.N
        T = np.zeros((N * NX, 2))
        for i in range(N):
            T[i * NX + 0, 0] = T[i * NX + 1, 1] = (i + 1) * self.dt
            T[i * NX + 3, 0] = T[i * NX + 4, 1] = 1.0
        return (self.q_bar[:, None] * self._S_L).T @ T

    @cached_property
    def disturbance_gain(self) -> np.ndarray:
        """Gamma_w (6N, 3): a constant force w on the COM adds E_op w (eq. 26) to every
        predicted step, so the predicted states gain S_w w with S_w the sums of powers of A_op
        times E_op; those are position and velocity rows, which only S_L meets (as for
        :attr:`velocity_reference_gain`), so g <- g + Gamma_w w with constant
        Gamma_w = S_L^T Q S_w."""
        A, E = A_op(self.dt), E_op(self.params, self.dt)
        Sw, acc = np.zeros((self.N * NX, E.shape[1])), np.zeros_like(E)
        for i in range(self.N):
            acc = A @ acc + E
            Sw[i * NX : (i + 1) * NX] = acc
        return (self.q_bar[:, None] * self._S_L).T @ Sw

    def cost_offset(
        self, ref_offset: np.ndarray | None, disturbance: np.ndarray | None
    ) -> np.ndarray | None:
        """The change of the condensed cost's linear term g by a tracked-velocity change and a
        predicted force (:meth:`solve`), or None for neither."""
        out = None
        if ref_offset is not None:
            out = -(self.velocity_reference_gain @ ref_offset)
        if disturbance is not None:
            d = self.disturbance_gain @ disturbance
            out = d if out is None else out + d
        return out

    def solve_general(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None = None,
        ref_offset: np.ndarray | None = None,
        disturbance: np.ndarray | None = None,
    ) -> MPCSolution:
        """:meth:`solve` by the numpy build (:meth:`build`) and :class:`QPSolver`: any dtype
        of the build, any backend. The reference of the compiled path."""
        data = self.build(k, x, stance_xy)
        g = data.g
        if v_offset is not None:
            g = g - data.H[:, :N_PER_STEP] @ v_offset[self._u0_idx[k % self.sched.M]]
        dg = self.cost_offset(ref_offset, disturbance)
        if dg is not None:
            g = g + dg
        res = self.solver.solve(data.H, g, self.lb, self.ub, self.G, self.h)
        if not res.ok:
            raise _qp_failed(k, res.status)
        return MPCSolution.of(
            self.first_input(data, res.x), res, self.margin(res.x), self.cone.faces
        )

    def _solve_fast(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None,
        ref_offset: np.ndarray | None = None,
        disturbance: np.ndarray | None = None,
    ) -> MPCSolution:
        """:meth:`solve` for float64 input and daqp: the build of :meth:`build` (and the cost
        offset) compiled (:func:`~robustgait.control.mpc_kernels.build_qp`); the unconstrained
        minimizer if it is feasible (:func:`~robustgait.control.mpc_kernels.interior_solution`:
        then no constraint is active, as on the orbit, and it is daqp's solution), else one
        plain ``daqp.solve``; the outputs compiled. ``tests/test_mpc_fast.py`` checks it
        against :meth:`solve_general`."""
        km = k % self.sched.M
        H, g = self._k_H, self._k_g
        use_v = v_offset is not None
        mpc_kernels.build_qp(
            np.ascontiguousarray(x), np.ascontiguousarray(stance_xy), km, self.reanchored,
            v_offset if use_v else self._k_zero_v, use_v, self._k_t_td, self._k_new_legs,
            self._k_slots, self._k_offsets, self._k_half_t, self.sched.raibert_gain_s,
            self.sched.speed_mps, self._k_Gi, self._k_H_L, self._k_g_L0, self._k_D, self._k_g_Lx,
            self._k_y_x, self._k_y_0, self._k_u0_idx, H, g,
        )  # fmt: skip
        dg = self.cost_offset(ref_offset, disturbance)
        if dg is not None:
            g += dg
        t0 = time.perf_counter()
        U = np.empty(H.shape[0])
        if mpc_kernels.interior_solution(H, g, self.G, self.h, self.lb, self.ub, self._k_L, U):
            lam = self._k_zero_lam  # no constraint active: U is daqp's answer (Assumption 2)
        else:
            U, _f, flag, info = self._daqp_solve(H, g, self.G, self._k_bupper, self._k_blower)
            if flag != 1:
                raise _qp_failed(k, f"daqp_exitflag_{flag}")
            U, lam = np.asarray(U), np.asarray(info["lam"])
        solve_s = time.perf_counter() - t0
        n, p = H.shape[0], self.G.shape[0]
        act_b, act_r, u0 = np.empty(n, dtype=bool), np.empty(p, dtype=bool), np.empty(12)
        margin, first = mpc_kernels.qp_outputs(
            U, lam, ACTIVE_TOL, self._k_legs0[km], self._k_normals, self.cone.c, self.f_max,
            act_b, act_r, u0,
        )  # fmt: skip
        qp = QPResult(U, "optimal", act_b, act_r, solve_s)
        return MPCSolution(u0=u0, U=U, qp=qp, margin_N=float(margin), first_active=bool(first))

    def project(self, u: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, bool]:
        """Project forces (12,) onto the friction cone's polygon and bounds (f_z clipped first,
        then the nearest f_xy of the polygon at that f_z); swing legs get zero.
        Returns the projected forces and whether anything changed."""
        f = u.reshape(4, 3).copy()
        f[~contact] = 0.0
        fz = np.clip(f[:, 2], 0.0, self.f_max)
        fxy = self.cone.project_xy(f[:, 0:2], fz)
        out = np.concatenate([fxy, fz[:, None]], axis=1).reshape(-1)
        return out, bool(np.any(np.abs(out - u * np.repeat(contact, 3)) > 1e-12))

    def first_input(self, data: QPData, U: np.ndarray) -> np.ndarray:
        """u_0 (12,): the first sample's stance forces in their legs' slots, zeros elsewhere."""
        u0 = np.zeros((*U.shape[:-1], 12), dtype=U.dtype)
        u0[..., (3 * data.legs[0][:, None] + np.arange(3)).ravel()] = U[..., :N_PER_STEP]
        return u0

    def margin(self, U: np.ndarray) -> float:
        """Smallest slack (N) of every QP inequality at U (Assumption 2 needs it > 0)."""
        f = U.reshape(-1, 3)
        slacks = np.concatenate(
            [self.cone.slacks(f).ravel(), f[:, 2], self.f_max - f[:, 2]]
        )
        return float(slacks.min())

    def solve_at_active_set(self, data: QPData, qp: QPResult) -> np.ndarray:
        """Solution of the QP with the active set of ``qp`` held fixed, by the KKT system.

        Works in any dtype (complex step) and on a batch of problems (:meth:`build`). With no
        active constraint this is U = -H^{-1} g, the equality-constrained solution of eq. (28)
        in condensed form.
        """
        rows = [self.G[qp.active_rows]]
        rhs = [self.h[qp.active_rows]]
        if qp.active_bounds.any():
            idx = np.flatnonzero(qp.active_bounds)
            E = np.zeros((idx.size, data.H.shape[-1]))
            E[np.arange(idx.size), idx] = 1.0
            rows.append(E)
            at_upper = np.abs(qp.x[idx] - self.ub[idx]) < np.abs(qp.x[idx] - self.lb[idx])
            rhs.append(np.where(at_upper, self.ub[idx], self.lb[idx]))
        A = np.vstack(rows)
        lead = data.g.shape[:-1]
        if A.shape[0] == 0:
            return np.linalg.solve(data.H, -data.g[..., None])[..., 0]
        b = np.concatenate(rhs)
        n, p = data.H.shape[-1], A.shape[0]
        K = np.zeros((*lead, n + p, n + p), dtype=data.H.dtype)
        K[..., :n, :n] = data.H
        K[..., :n, n:] = A.T
        K[..., n:, :n] = A
        rhs_all = np.concatenate([-data.g, np.broadcast_to(b, (*lead, p))], axis=-1)
        sol = np.linalg.solve(K, rhs_all[..., None])[..., 0]
        return sol[..., :n]
