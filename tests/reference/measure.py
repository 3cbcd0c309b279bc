"""Oracles of :mod:`robustgait.sim.measure`: the MPC sample's reading (:func:`read_state`) and
the leg reach in numpy."""

from __future__ import annotations

import mujoco
import numpy as np

from robustgait.model.rotations import rpy_from_matrix
from robustgait.sim.measure import SRBMeasure


def read_state_numpy(com, xmat, qvel, jac, site_xpos, sites, legs, ref):  # noqa: ANN001, ANN201
    """(x~ (12,), feet (4, 3), z (16,)) of eq. (25): see :func:`srb_state`."""
    x = np.concatenate([com - [ref[0], ref[1], 0.0], jac @ qvel,
                        rpy_from_matrix(xmat.reshape(3, 3)), qvel[3:6]])  # fmt: skip
    feet = site_xpos[sites]
    z = np.concatenate([x, (feet[legs, 0:2] - ref).ravel()])
    return x, feet, z


def com_velocity(meas: SRBMeasure, data: mujoco.MjData) -> np.ndarray:
    """Whole-robot COM velocity rdot = J_com qdot (world, m/s)."""
    mujoco.mj_jacSubtreeCom(meas.model, data, meas._jac_com, meas.trunk)
    return meas._jac_com @ data.qvel


def srb_state(meas: SRBMeasure, data: mujoco.MjData, ref_xy: np.ndarray) -> np.ndarray:
    """The MPC state x~ (12,) = (r - r_ref, rdot, alpha, omega_body), eq. (25).

    ``ref_xy`` (2,) is the horizontal reference position r_ref; z stays absolute.
    """
    x = np.empty(12)
    tr = meas.trunk
    x[0:3] = data.subtree_com[tr]
    x[0:2] -= ref_xy
    mujoco.mj_jacSubtreeCom(meas.model, data, meas._jac_com, tr)
    np.matmul(meas._jac_com, data.qvel, out=x[3:6])  # com_velocity
    x[6:9] = rpy_from_matrix(data.xmat[tr].reshape(3, 3))
    x[9:12] = data.qvel[3:6]  # free joint: angular velocity in the body frame
    return x


def footholds_xy(meas: SRBMeasure, data: mujoco.MjData, legs: tuple[int, int], ref_xy: np.ndarray
) -> np.ndarray:
    """(x, y) of the two given legs' feet relative to r_ref, shape (2, 2), front leg first."""
    ids = [meas.foot_sites[legs[0]], meas.foot_sites[legs[1]]]
    return data.site_xpos[ids, 0:2] - ref_xy


def leg_reach(meas: SRBMeasure, data: mujoco.MjData) -> np.ndarray:
    """Distance (4,) from each hip (abduction joint) to its foot-sphere centre, m."""
    d = data.site_xpos[meas.foot_sites] - data.xpos[meas.hip_bodies]
    return np.sqrt((d * d).sum(axis=1))
