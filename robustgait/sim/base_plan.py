"""The WBC's base target over one MPC interval (``LayeredConfig.base_target``, trap 16).

A plan is a quadratic in ``tau = t - t0_s``: ``P0 + tau P1 + tau^2 P2`` stacks (18,) = COM
position, velocity, acceleration (world), trunk roll-pitch-yaw, angular velocity and
acceleration (world axes). It is made once per MPC sample and evaluated at every 1 ms step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.control.mpc_kernels import srb_prediction
from robustgait.control.wbc import matrix_from_rpy
from robustgait.model.srb import SRBParams, cross3, euler_rates

__all__ = [
    "BasePlan",
    "orbit_plan",
    "plan",
    "reference_plan",
    "srb_prediction_plan",
    "srb_prediction_plan_numpy",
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
    the MPC's model predicts for the sample, to second order in time. Compiled
    (:func:`~robustgait.control.mpc_kernels.srb_prediction`, float64 input);
    :func:`srb_prediction_plan_numpy` is the same in numpy."""
    P0, P1, P2 = np.empty(18), np.empty(18), np.empty(18)
    srb_prediction(
        p.mass_kg, p.gravity_mps2, p.inertia, p.inertia_inv, ground_z_m, dt, x, r_abs, f_des, feet,
        contact, P0, P1, P2,
    )  # fmt: skip
    return BasePlan(t_s, P0, P1, P2)


def srb_prediction_plan_numpy(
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
    the MPC's model predicts for the sample, to second order in time."""
    R = matrix_from_rpy(x[6:9])
    acc = f_des.sum(axis=0) / p.mass_kg
    acc[2] -= p.gravity_mps2
    tau = np.zeros(3)
    for leg in np.flatnonzero(contact):
        arm = feet[leg] - r_abs
        arm[2] = ground_z_m - r_abs[2]  # eq. (25): foot on the ground
        tau += cross3(arm, f_des[leg])
    om = x[9:12]
    om_dot = p.inertia_inv @ (R.T @ tau - cross3(om, p.inertia @ om))
    a_d = euler_rates(x[6:9], om)
    a_dd = (euler_rates(x[6:9] + a_d * dt, om + om_dot * dt) - a_d) / dt
    return plan(t_s, r_abs, x[3:6], acc, x[6:9], a_d, a_dd, R @ om, R @ om_dot)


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
