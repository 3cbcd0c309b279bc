"""Oracle of :func:`robustgait.sim.base_plan.srb_prediction`: the base plan in numpy."""

from __future__ import annotations

import numpy as np

from robustgait.model.rotations import matrix_from_rpy
from robustgait.model.srb import SRBParams, cross3, euler_rates
from robustgait.sim.base_plan import BasePlan, plan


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
