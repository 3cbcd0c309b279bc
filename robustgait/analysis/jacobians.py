"""Closed-loop Jacobians along the orbit, eq. (9) and (28)-(30).

Two methods:

``exact``
    The Jacobian of the true nonlinear closed loop ``z_{k+1} = F_k(z_k, v_k, w_k)`` of
    :class:`~robustgait.sim.template.TemplateLoop`: RK4 plant, QP solve and the Raibert
    foothold choice, in the state augmented with the stance footholds (n = 16, docs/design.md,
    trap 1). Derivatives are taken by complex-step differentiation through the KKT system of
    the QP at its (empty, by Assumption 2) active set: exact to machine precision, no step size
    to tune, no interior-point tolerance in the way (trap 4).

``paper``
    The closed form of eq. (29)-(30): the MPC-model loop ``A_op + B_op dpi/dx`` with the foot
    vectors frozen (n = 12). It ignores how the foot vectors and the footholds depend on the
    state (traps 1-2), which is why it is kept for comparison only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from robustgait.control.mpc import ConvexMPC
from robustgait.control.qp import QPResult
from robustgait.model.srb import NU, NW, NX, A_op, B_op_leg, E_op
from robustgait.sim.template import TemplateLoop

CS_STEP = 1e-30  # complex step; any tiny value works since no subtraction is involved


@dataclass(frozen=True)
class Linearization:
    """Periodic LTV system (9): A_cl (M,n,n), B (M,n,12), E (M,n,3), C (M,3,n)."""

    A_cl: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    method: str
    D_u: np.ndarray | None = None  # (M, 12, n) d pi_k / d z_k (exact method only)

    @property
    def n(self) -> int:
        return self.A_cl.shape[1]


def complex_step_jacobian(
    f, x0: np.ndarray, h: float = CS_STEP, batched: bool = False, value: bool = False
):
    """d f / d x at x0 by complex steps, one column per coordinate; ``batched``: f takes every
    stepped point at once, (n, n) -> (n, m), and the columns come from one call, and with
    ``value`` the pair (Jacobian, f(x0)), f(x0) being the real part of the first row."""
    if batched:
        X = x0.astype(complex)[None, :].repeat(x0.size, axis=0)
        X[np.arange(x0.size), np.arange(x0.size)] += 1j * h
        FX = f(X)
        J = (np.imag(FX) / h).T
        return (J, np.real(FX[0])) if value else J
    cols = []
    for j in range(x0.size):
        xc = x0.astype(complex)
        xc[j] += 1j * h
        cols.append(np.imag(f(xc)) / h)
    return np.stack(cols, axis=1)


def step_jacobians(
    loop: TemplateLoop, k: int, z: np.ndarray, qp: QPResult
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(dF/dz, dF/dv, dF/dw, d pi/dz) of the augmented closed loop at sample k (exact method).

    The QP does not depend on v or w (v is added to its first input), so only the MPC's first
    input pi(k, z) goes through the QP's KKT system (D_u = d pi / d z, by complex steps at the
    orbit's active set, :func:`input_jacobian`); the plant step F(z, u, w) is differentiated
    on its own, in the stance forces only (pi gives the swing legs none), and the chain rule
    dF/dz = F_z + F_u D_u gives the closed loop. D_u is one batched build and KKT solve (its
    real part is pi itself) and serves both A and the tune stage's survival output; the
    plant's columns (z, stance forces, w) are one batched plant step. A agrees with the
    complex step through the whole step to rounding.
    """
    D_u, u0 = input_jacobian(loop, k, qp, z, value=True)
    stance = np.flatnonzero(loop.stance_mask(k))  # swing rows of D_u and columns of B are 0
    n, ns = z.size, stance.size

    def plant(P: np.ndarray) -> np.ndarray:  # P (B, n + ns + 3): z, stance forces, w
        U = np.repeat(u0.astype(P.dtype)[None, :], P.shape[0], axis=0)
        U[:, stance] += P[:, n : n + ns]
        return loop.advance(k, P[:, :n], U, P[:, n + ns :])

    p0 = np.concatenate([z, np.zeros(ns + NW)])
    dF = complex_step_jacobian(plant, p0, batched=True)  # (n, n + ns + 3), one plant step
    F_z, E = dF[:, :n], dF[:, n + ns :]
    B = np.zeros((n, NU))
    B[:, stance] = dF[:, n : n + ns]
    return F_z + B[:, stance] @ D_u[stance], B, E, D_u


def first_input_at_active_set(
    loop: TemplateLoop,
    k: int,
    qp: QPResult,
    z: np.ndarray,
    dv: np.ndarray | None = None,
    w_hat: np.ndarray | None = None,
) -> np.ndarray:
    """pi(k, z) (12,), the MPC's first input with the active set of ``qp`` held fixed (any
    dtype, for complex steps; z (..., 16) may be a batch); ``dv`` changes its tracked
    horizontal velocity and ``w_hat`` (3,) is a force its prediction holds
    (``ConvexMPC.cost_offset``)."""
    data = loop.mpc.build(k, z[..., :NX], z[..., NX:].reshape(*z.shape[:-1], 2, 2))
    dg = loop.mpc.cost_offset(dv, w_hat)
    if dg is not None:
        data = dataclasses.replace(data, g=data.g + dg)
    return loop.mpc.first_input(data, loop.mpc.solve_at_active_set(data, qp))


def input_jacobian(
    loop: TemplateLoop, k: int, qp: QPResult, z: np.ndarray, value: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """d pi(k, z) / d z (12, n) of the MPC's first input, by complex steps through the KKT
    system at the active set of ``qp``, every column in one batched build and solve; with
    ``value`` also pi(k, z) itself, the real part of the same solve (equal to rounding)."""
    return complex_step_jacobian(
        lambda zc: first_input_at_active_set(loop, k, qp, zc), z, batched=True, value=value
    )


def input_jacobians(loop: TemplateLoop, Z: np.ndarray, qps: list[QPResult]) -> np.ndarray:
    """D_u (M, 12, n): :func:`input_jacobian` along the orbit."""
    return np.stack([input_jacobian(loop, k, qps[k], Z[k]) for k in range(loop.M)])


def _offset_jacobians(loop, Z, qps, of) -> np.ndarray:
    """(M, 12, 2): d u_k / d p of the first input at the orbit's active set, for a horizontal
    pair p entering the QP's cost as ``of(p)`` gives it (keyword arguments of
    :func:`first_input_at_active_set`)."""
    return np.stack([
        complex_step_jacobian(
            lambda p, k=k: first_input_at_active_set(loop, k, qps[k], Z[k], **of(p)), np.zeros(2)
        )
        for k in range(loop.M)
    ])  # fmt: skip


def reference_jacobians(loop: TemplateLoop, Z: np.ndarray, qps: list[QPResult]) -> np.ndarray:
    """J (M, 12, 2): d u_k / d dv of the MPC's first input with respect to a change dv of its
    tracked horizontal velocity, by complex steps through the KKT system at the orbit's
    active set (as :func:`input_jacobians`)."""
    return _offset_jacobians(loop, Z, qps, lambda p: {"dv": p})


def disturbance_jacobians(loop: TemplateLoop, Z: np.ndarray, qps: list[QPResult]) -> np.ndarray:
    """J_w (M, 12, 2): d u_k / d w_hat_xy of the MPC's first input with respect to the
    horizontal force its prediction holds (``ConvexMPC.disturbance_gain``), as
    :func:`reference_jacobians`."""
    return _offset_jacobians(loop, Z, qps, lambda p: {"w_hat": np.concatenate([p, p[:1] * 0])})


def foothold_lift(loop: TemplateLoop, x0: np.ndarray) -> np.ndarray:
    """d z_0 / d x_0 (16 x 12) when the footholds at k = 0 are chosen from x_0 (touchdown)."""

    def lift(xc: np.ndarray) -> np.ndarray:
        return np.concatenate([xc, loop.footholds(0, xc).reshape(-1)])

    return complex_step_jacobian(lift, x0)


def exact_linearization(loop: TemplateLoop, Z: np.ndarray, qps: list[QPResult]) -> Linearization:
    """Exact Jacobians along the orbit Z (M+1, 16) with the QP results of each sample, and
    the MPC's input Jacobians D_u (:func:`step_jacobians`)."""
    M, n = loop.M, Z.shape[1]
    A, B, E = np.zeros((M, n, n)), np.zeros((M, n, NU)), np.zeros((M, n, NW))
    D_u = np.zeros((M, NU, n))
    for k in range(M):
        A[k], B[k], E[k], D_u[k] = step_jacobians(loop, k, Z[k], qps[k])
    C = np.zeros((M, 3, n))
    C[:, :, 0:3] = np.eye(3)
    return Linearization(A, B, E, C, "exact", D_u)


def paper_mpc_gain(mpc: ConvexMPC, k: int, x: np.ndarray, stance_xy: np.ndarray) -> np.ndarray:
    """d pi / d x on the orbit, eq. (29), from the uncondensed KKT system of eq. (27)-(28).

    .. math:: \\partial\\pi/\\partial x = \\Pi_{proj} \\bar Q^{-1} A_{eq}^T
              (A_{eq} \\bar Q^{-1} A_{eq}^T)^{-1} \\Pi_{lift}

    The decision vector is xi = col(x_1..x_N, u_0..u_{N-1}) with all four legs' forces per
    sample (swing columns of B_op are zero, and R pulls those forces to zero); the foot vectors
    are frozen at their values on the orbit, as the paper assumes.
    """
    N, dt, p = mpc.N, mpc.dt, mpc.params
    feet = mpc.horizon_feet(k, x, stance_xy)
    A = A_op(dt)
    nxi = N * NX + N * NU
    Aeq = np.zeros((N * NX, nxi))
    for i in range(N):
        Aeq[i * NX : (i + 1) * NX, i * NX : (i + 1) * NX] = np.eye(NX)
        if i > 0:
            Aeq[i * NX : (i + 1) * NX, (i - 1) * NX : i * NX] = -A
        for leg in mpc.sched.stance_legs(k + i):
            arm = np.array([feet[i, leg, 0] - x[0], feet[i, leg, 1] - x[1], -x[2]])
            c0 = N * NX + i * NU + 3 * leg
            Aeq[i * NX : (i + 1) * NX, c0 : c0 + 3] = -B_op_leg(p, arm, x[8], dt)
    q_bar = np.concatenate([mpc.q_bar, np.tile(mpc.R_diag.reshape(-1), N)])
    Qinv_AT = Aeq.T / q_bar[:, None]
    S = Aeq @ Qinv_AT
    Pi_lift = np.zeros((N * NX, NX))
    Pi_lift[0:NX] = A  # b_eq = col(A_op x + d_op, d_op, ...)
    dxi = Qinv_AT @ np.linalg.solve(S, Pi_lift)
    return dxi[N * NX : N * NX + NU]


def paper_linearization(loop: TemplateLoop, Z: np.ndarray) -> Linearization:
    """A_cl, B, E, C of eq. (30) along the orbit (12-dimensional state)."""
    M, dt, p = loop.M, loop.sched.dt_s, loop.params
    A = np.zeros((M, NX, NX))
    B = np.zeros((M, NX, NU))
    E = np.repeat(E_op(p, dt)[None], M, axis=0)
    for k in range(M):
        x, stance = Z[k, :NX], Z[k, NX:].reshape(2, 2)
        feet = loop.mpc.horizon_feet(k, x, stance)
        Bk = np.zeros((NX, NU))
        for leg in loop.sched.stance_legs(k):
            arm = np.array([feet[0, leg, 0] - x[0], feet[0, leg, 1] - x[1], -x[2]])
            Bk[:, 3 * leg : 3 * leg + 3] = B_op_leg(p, arm, x[8], dt)
        B[k] = Bk
        A[k] = A_op(dt) + Bk @ paper_mpc_gain(loop.mpc, k, x, stance)
    C = np.zeros((M, 3, NX))
    C[:, :, 0:3] = np.eye(3)
    return Linearization(A, B, E, C, "paper")
