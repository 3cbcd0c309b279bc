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
    substeps. ``feet`` (4, 3) are world foot positions; swing legs must have zero force."""
    f = u.reshape(4, 3)
    f_contact = f.sum(axis=0)
    pf_sum = cross(feet, f).sum(axis=0)
    f_sum = f_contact + w
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = srb_rhs(params, x, f_sum, f_contact, pf_sum)
        k2 = srb_rhs(params, x + 0.5 * h * k1, f_sum, f_contact, pf_sum)
        k3 = srb_rhs(params, x + 0.5 * h * k2, f_sum, f_contact, pf_sum)
        k4 = srb_rhs(params, x + h * k3, f_sum, f_contact, pf_sum)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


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
