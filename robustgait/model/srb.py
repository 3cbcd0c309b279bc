"""Single-rigid-body (SRB) template of the A1: nonlinear plant (eq. 1) and its Euler
linearization (eq. 25-26) used inside the MPC.

State ``x = col(r, rdot, alpha, omega)`` with ``alpha = (roll, pitch, yaw)`` (Z-Y-X, eq. 23) and
``omega`` the body angular velocity (eq. 24). Inputs are the four ground-reaction forces in
world axes, ``u = col(f_1..f_4)`` (N); the disturbance ``w`` is a force on the COM (N).

Every function here accepts complex arrays so that Jacobians can be taken by complex-step
differentiation (exact to machine precision, no step-size trade-off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robustgait.jit import kernel
from robustgait.model.rotations import rotation_z, rotation_zyx

NX = 12
NU = 12
NW = 3


@dataclass(frozen=True)
class SRBParams:
    """Physical parameters of the template."""

    mass_kg: float
    inertia: np.ndarray  # (3, 3) body axes, kg m^2
    inertia_inv: np.ndarray
    gravity_mps2: float
    com_height_m: float
    foot_offsets_m: np.ndarray  # (4, 2) nominal foot (x, y) relative to the COM, body axes



def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector (cross product v x .)."""
    z = 0.0 * v[0]
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (numpy's np.cross is ~10x slower on 3-vectors)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def euler_rates(alpha: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """alpha_dot = T(alpha)^{-1} omega, the closed-form inverse of eq. (24)."""
    cf, sf = np.cos(alpha[0]), np.sin(alpha[0])
    ct, tt = np.cos(alpha[1]), np.tan(alpha[1])
    wx, wy, wz = omega[0], omega[1], omega[2]
    return np.array([wx + sf * tt * wy + cf * tt * wz, cf * wy - sf * wz, (sf * wy + cf * wz) / ct])


@kernel
def euler_rates_into(a0, a1, w0, w1, w2, out):  # fmt: skip
    """Kernel of :func:`euler_rates`: alpha_dot = T(alpha)^-1 omega of roll ``a0``, pitch
    ``a1`` and omega = (w0, w1, w2) into ``out`` (3,)."""
    cf, sf = math.cos(a0), math.sin(a0)
    ct, tt = math.cos(a1), math.tan(a1)
    out[0] = w0 + sf * tt * w1 + cf * tt * w2
    out[1] = cf * w1 - sf * w2
    out[2] = (sf * w1 + cf * w2) / ct


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (cheaper than np.cross for single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def srb_rhs(
    params: SRBParams,
    x: np.ndarray,
    f_sum: np.ndarray,
    f_contact: np.ndarray,
    pf_sum: np.ndarray,
) -> np.ndarray:
    """Nonlinear SRB dynamics, eq. (1)-(2).

    The forces enter through ``f_sum`` = sum_j f_j + w (w acts at the COM, no moment),
    ``f_contact`` = sum_j f_j and ``pf_sum`` = sum_j p_j x f_j (world foot positions p_j), since
    tau_net = sum_j (p_j - r) x f_j = pf_sum - r x f_contact: the torque arm depends on the
    COM position (``docs/design.md``, Trap 2).
    """
    r, rd, alpha, omega = x[0:3], x[3:6], x[6:9], x[9:12]
    J, Jinv = params.inertia, params.inertia_inv
    rdd = f_sum / params.mass_kg
    rdd[2] = rdd[2] - params.gravity_mps2
    tau_net = pf_sum - cross3(r, f_contact)
    R = rotation_zyx(alpha)
    omega_dot = Jinv @ (R.T @ tau_net - cross3(omega, J @ omega))
    return np.concatenate([rd, rdd, euler_rates(alpha, omega), omega_dot])


def force_sums(
    u: np.ndarray, w: np.ndarray, feet: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sum_j f_j + w, sum_j f_j, sum_j p_j x f_j) of :func:`srb_rhs` from the stance forces
    u (..., 12), the COM force w (..., 3) and the world feet (..., 4, 3)."""
    f = u.reshape(*u.shape[:-1], 4, 3)
    f_contact = f.sum(axis=-2)
    pf_sum = cross(feet, f).sum(axis=-2)
    return f_contact + w, f_contact, pf_sum


def srb_step(
    params: SRBParams,
    x: np.ndarray,
    u: np.ndarray,
    w: np.ndarray,
    feet: np.ndarray,
    dt_s: float,
    substeps: int,
) -> np.ndarray:
    """One sample of the nonlinear plant (eq. 1) with zero-order-hold u and w: RK4 with
    substeps. ``feet`` (4, 3) are world foot positions; swing legs must have zero force.
    x (B, 12), u (B, 12), w (B, 3) and feet (B, 4, 3) step B states, one after another."""
    if x.ndim > 1:
        return np.stack([
            srb_step(params, x[i], u[i], w[i], feet[i], dt_s, substeps) for i in range(x.shape[0])
        ])  # fmt: skip
    f_sum, f_contact, pf_sum = force_sums(u, w, feet)
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = srb_rhs(params, x, f_sum, f_contact, pf_sum)
        k2 = srb_rhs(params, x + 0.5 * h * k1, f_sum, f_contact, pf_sum)
        k3 = srb_rhs(params, x + 0.5 * h * k2, f_sum, f_contact, pf_sum)
        k4 = srb_rhs(params, x + h * k3, f_sum, f_contact, pf_sum)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def srb_step_compiled(
    params: SRBParams,
    x: np.ndarray,
    u: np.ndarray,
    w: np.ndarray,
    feet: np.ndarray,
    dt_s: float,
    substeps: int,
) -> np.ndarray:
    """:func:`srb_step` through the kernel :func:`srb_rk4` (real or complex): about 15x
    faster, equal to rounding (not bit for bit: the compiler may fuse multiply-adds). The tune
    stage's evaluations use it; every stage after it uses :func:`srb_step`, so the paper's
    spec reproduces its gains exactly. A batch (B, ...) has its force sums formed at once and
    the kernel run per state."""
    f_sum, f_contact, pf_sum = force_sums(u, w, feet)
    dtype = np.result_type(x, f_sum, pf_sum, np.float64)
    p = params
    x, f_sum = np.asarray(x, dtype), np.asarray(f_sum, dtype)
    f_contact, pf_sum = np.asarray(f_contact, dtype), np.asarray(pf_sum, dtype)
    m, g, J, Jinv, h = p.mass_kg, p.gravity_mps2, p.inertia, p.inertia_inv, dt_s / substeps
    if x.ndim == 1:
        return srb_rk4(m, g, J, Jinv, x, f_sum, f_contact, pf_sum, h, substeps)
    return np.stack([
        srb_rk4(m, g, J, Jinv, x[i], f_sum[i], f_contact[i], pf_sum[i], h, substeps)
        for i in range(x.shape[0])
    ])  # fmt: skip


@kernel
def _rhs_into(m, g, J, Jinv, x, f_sum, f_c, pf, out):  # fmt: skip
    """Kernel of :func:`srb_rhs` (eq. 1-2) into ``out`` (12,), real or complex."""
    r0, r1, r2 = x[0], x[1], x[2]
    for i in range(3):
        out[i] = x[3 + i]
        out[3 + i] = f_sum[i] / m
    out[5] = out[5] - g
    tau0 = pf[0] - (r1 * f_c[2] - r2 * f_c[1])
    tau1 = pf[1] - (r2 * f_c[0] - r0 * f_c[2])
    tau2 = pf[2] - (r0 * f_c[1] - r1 * f_c[0])
    cr, sr = np.cos(x[6]), np.sin(x[6])
    cp, sp = np.cos(x[7]), np.sin(x[7])
    cy, sy = np.cos(x[8]), np.sin(x[8])
    R00, R01, R02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R10, R11, R12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R20, R21, R22 = -sp, cp * sr, cp * cr
    w0, w1, w2 = x[9], x[10], x[11]
    tt = np.tan(x[7])
    out[6] = w0 + sr * tt * w1 + cr * tt * w2
    out[7] = cr * w1 - sr * w2
    out[8] = (sr * w1 + cr * w2) / cp
    Jw0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
    Jw1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
    Jw2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
    b0 = R00 * tau0 + R10 * tau1 + R20 * tau2 - (w1 * Jw2 - w2 * Jw1)
    b1 = R01 * tau0 + R11 * tau1 + R21 * tau2 - (w2 * Jw0 - w0 * Jw2)
    b2 = R02 * tau0 + R12 * tau1 + R22 * tau2 - (w0 * Jw1 - w1 * Jw0)
    for i in range(3):
        out[9 + i] = Jinv[i, 0] * b0 + Jinv[i, 1] * b1 + Jinv[i, 2] * b2


@kernel
def srb_rk4(m, g, J, Jinv, x, f_sum, f_c, pf, h, substeps):  # fmt: skip
    """RK4 of :func:`srb_rhs` over ``substeps`` steps of ``h`` from ``x`` (real or complex,
    for the complex-step Jacobians); returns the new state."""
    x = x.copy()
    k1, k2, k3, k4 = np.empty_like(x), np.empty_like(x), np.empty_like(x), np.empty_like(x)
    xt = np.empty_like(x)
    for _ in range(substeps):
        _rhs_into(m, g, J, Jinv, x, f_sum, f_c, pf, k1)
        for i in range(12):
            xt[i] = x[i] + 0.5 * h * k1[i]
        _rhs_into(m, g, J, Jinv, xt, f_sum, f_c, pf, k2)
        for i in range(12):
            xt[i] = x[i] + 0.5 * h * k2[i]
        _rhs_into(m, g, J, Jinv, xt, f_sum, f_c, pf, k3)
        for i in range(12):
            xt[i] = x[i] + h * k3[i]
        _rhs_into(m, g, J, Jinv, xt, f_sum, f_c, pf, k4)
        for i in range(12):
            x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`srb_rk4`, real and complex."""
    for dtype in (np.float64, np.complex128):
        z3 = np.zeros(3, dtype)
        srb_rk4(1.0, 9.81, np.eye(3), np.eye(3), np.zeros(NX, dtype), z3, z3, z3, 1e-3, 1)


def A_op(dt_s: float) -> np.ndarray:
    """Constant state matrix of the Euler discretization (26) of eq. (25)."""
    A = np.eye(NX)
    A[0:3, 3:6] = dt_s * np.eye(3)
    A[6:9, 9:12] = dt_s * np.eye(3)
    return A


def d_op(params: SRBParams, dt_s: float) -> np.ndarray:
    """Gravity offset d_op of eq. (26)."""
    d = np.zeros(NX)
    d[5] = -dt_s * params.gravity_mps2
    return d


def E_op(params: SRBParams, dt_s: float) -> np.ndarray:
    """Disturbance matrix E_op of eq. (26): a force on the COM."""
    E = np.zeros((NX, NW))
    E[3:6, :] = dt_s / params.mass_kg * np.eye(3)
    return E


def B_op_leg(params: SRBParams, arm: np.ndarray, psi: complex | float, dt_s: float) -> np.ndarray:
    """Columns of B_op in eq. (26) for one leg with foot vector ``arm`` = p_j - r (12 x 3)."""
    B = np.zeros((NX, 3), dtype=np.result_type(arm, psi))
    B[3:6, :] = dt_s / params.mass_kg * np.eye(3)
    B[9:12, :] = dt_s * params.inertia_inv @ rotation_z(psi).T @ hat(arm)
    return B
