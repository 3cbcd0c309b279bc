"""The WBC's base target over one MPC interval (``LayeredConfig.base_target``, trap 16).

A plan is a quadratic in ``tau = t - t0_s``: ``P0 + tau P1 + tau^2 P2`` stacks (18,) = COM
position, velocity, acceleration (world), trunk roll-pitch-yaw, angular velocity and
acceleration (world axes). It is made once per MPC sample and evaluated at every 1 ms step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.jit import kernel
from robustgait.model.rotations import matrix_from_rpy, zyx_matrix_into
from robustgait.model.srb import SRBParams, euler_rates_into

__all__ = [
    "BasePlan",
    "orbit_plan",
    "plan",
    "reference_plan",
    "srb_prediction",
    "srb_prediction_plan",
    "warm_up",
]


@dataclass
class BasePlan:
    """Base target over one MPC interval as a quadratic in tau = t - t0_s (see the module)."""

    t0_s: float
    P0: np.ndarray
    P1: np.ndarray
    P2: np.ndarray


def plan(
    t0_s: float,
    r0: np.ndarray,
    rd0: np.ndarray,
    acc: np.ndarray,
    alpha0: np.ndarray,
    alpha_d: np.ndarray,
    alpha_dd: np.ndarray,
    om_w: np.ndarray,
    om_dot_w: np.ndarray,
) -> BasePlan:
    z = np.zeros(3)
    P0 = np.concatenate([r0, rd0, acc, alpha0, om_w, om_dot_w])
    P1 = np.concatenate([rd0, acc, z, alpha_d, om_dot_w, z])
    P2 = np.concatenate([0.5 * acc, z, z, 0.5 * alpha_dd, z, z])
    return BasePlan(t0_s, P0, P1, P2)


@kernel
def srb_prediction(
    mass, gravity, inertia, inertia_inv, ground_z, dt, x, r_abs, f_des, feet, contact, P0, P1,
    P2,
):  # fmt: skip
    """Quadratic base plan of :func:`srb_prediction_plan` into
    ``P0``, ``P1``, ``P2`` (18,): SRB dynamics (eq. 1) under f_des from the measured state."""
    R = np.empty((3, 3))
    zyx_matrix_into(x[6], x[7], x[8], R)
    acc = np.empty(3)
    for i in range(3):
        a = f_des[0, i]
        for leg in range(1, 4):
            a += f_des[leg, i]
        acc[i] = a / mass
    acc[2] -= gravity
    tau = np.zeros(3)
    for leg in range(4):
        if contact[leg]:
            a0, a1 = feet[leg, 0] - r_abs[0], feet[leg, 1] - r_abs[1]
            a2 = ground_z - r_abs[2]
            f0, f1, f2 = f_des[leg, 0], f_des[leg, 1], f_des[leg, 2]
            tau[0] += a1 * f2 - a2 * f1
            tau[1] += a2 * f0 - a0 * f2
            tau[2] += a0 * f1 - a1 * f0
    om = x[9:12]
    Iom = np.empty(3)
    for i in range(3):
        Iom[i] = inertia[i, 0] * om[0] + inertia[i, 1] * om[1] + inertia[i, 2] * om[2]
    b = np.empty(3)  # R^T tau - omega x (I omega)
    b[0] = (
        R[0, 0] * tau[0] + R[1, 0] * tau[1] + R[2, 0] * tau[2] - (om[1] * Iom[2] - om[2] * Iom[1])
    )
    b[1] = (
        R[0, 1] * tau[0] + R[1, 1] * tau[1] + R[2, 1] * tau[2] - (om[2] * Iom[0] - om[0] * Iom[2])
    )
    b[2] = (
        R[0, 2] * tau[0] + R[1, 2] * tau[1] + R[2, 2] * tau[2] - (om[0] * Iom[1] - om[1] * Iom[0])
    )
    om_dot = np.empty(3)
    for i in range(3):
        om_dot[i] = inertia_inv[i, 0] * b[0] + inertia_inv[i, 1] * b[1] + inertia_inv[i, 2] * b[2]
    a_d = np.empty(3)
    euler_rates_into(x[6], x[7], om[0], om[1], om[2], a_d)
    a_n = np.empty(3)
    euler_rates_into(x[6] + a_d[0] * dt, x[7] + a_d[1] * dt, om[0] + om_dot[0] * dt,
                     om[1] + om_dot[1] * dt, om[2] + om_dot[2] * dt, a_n)  # fmt: skip
    for i in range(3):
        om_w = R[i, 0] * om[0] + R[i, 1] * om[1] + R[i, 2] * om[2]
        omd_w = R[i, 0] * om_dot[0] + R[i, 1] * om_dot[1] + R[i, 2] * om_dot[2]
        a_dd = (a_n[i] - a_d[i]) / dt
        P0[i], P0[3 + i], P0[6 + i] = r_abs[i], x[3 + i], acc[i]
        P0[9 + i], P0[12 + i], P0[15 + i] = x[6 + i], om_w, omd_w
        P1[i], P1[3 + i], P1[6 + i] = x[3 + i], acc[i], 0.0
        P1[9 + i], P1[12 + i], P1[15 + i] = a_d[i], omd_w, 0.0
        P2[i], P2[3 + i], P2[6 + i] = 0.5 * acc[i], 0.0, 0.0
        P2[9 + i], P2[12 + i], P2[15 + i] = 0.5 * a_dd, 0.0, 0.0


def srb_prediction_plan(
    p: SRBParams,
    ground_z_m: float,
    dt: float,
    t_s: float,
    x: np.ndarray,
    r_abs: np.ndarray,
    f_des: np.ndarray,
    feet: np.ndarray,
    contact: np.ndarray,
) -> BasePlan:
    """``mpc_prediction``: the SRB dynamics (eq. 1) under f_des from the measured state, what
    the MPC's model predicts for the sample, to second order in time
    (:func:`srb_prediction`, float64 input)."""
    P0, P1, P2 = np.empty(18), np.empty(18), np.empty(18)
    srb_prediction(
        p.mass_kg, p.gravity_mps2, p.inertia, p.inertia_inv, ground_z_m, dt, x, r_abs, f_des, feet,
        contact, P0, P1, P2,
    )  # fmt: skip
    return BasePlan(t_s, P0, P1, P2)


def orbit_plan(
    Z_star: np.ndarray, k: int, M: int, ref_xy: np.ndarray, dt: float, t_s: float
) -> BasePlan:
    """``orbit``: the template's periodic orbit z*_k, phase-locked."""
    zs, zn = Z_star[k % M], Z_star[k % M + 1]
    r0 = zs[0:3].copy()
    r0[0:2] += ref_xy
    acc = (zn[3:6] - zs[3:6]) / dt
    om_w = matrix_from_rpy(zs[6:9]) @ zs[9:12]
    om_dot_w = (matrix_from_rpy(zn[6:9]) @ zn[9:12] - om_w) / dt
    a_d = (zn[6:9] - zs[6:9]) / dt
    return plan(t_s, r0, zs[3:6], acc, zs[6:9], a_d, np.zeros(3), om_w, om_dot_w)


def reference_plan(ref_xy: np.ndarray, z0_m: float, speed_mps: float, t_s: float) -> BasePlan:
    """``reference``: the heuristic of the paper's text, (r_0 + v t, 0, z_0), zero angles."""
    r0 = np.array([ref_xy[0], ref_xy[1], z0_m])
    rd0 = np.array([speed_mps, 0.0, 0.0])
    z = np.zeros(3)
    return plan(t_s, r0, rd0, z, z, z, z, z, z)


def warm_up() -> None:
    """Compile (or load from the cache) :func:`srb_prediction` for the loop's types."""
    P = np.zeros(18)
    srb_prediction(1.0, 9.81, np.eye(3), np.eye(3), 0.0, 0.01, np.zeros(12), np.zeros(3),
                   np.zeros((4, 3)), np.zeros((4, 3)), np.ones(4, dtype=bool), P, P.copy(),
                   P.copy())  # fmt: skip
