"""Oracle of :func:`robustgait.sim.measure.read_state`: the MPC sample's reading in numpy."""

from __future__ import annotations

import numpy as np

from robustgait.model.rotations import rpy_from_matrix


def read_state_numpy(com, xmat, qvel, jac, site_xpos, sites, legs, ref):  # noqa: ANN001, ANN201
    """(x~ (12,), feet (4, 3), z (16,)) of eq. (25): see :meth:`SRBMeasure.srb_state`."""
    x = np.concatenate([com - [ref[0], ref[1], 0.0], jac @ qvel,
                        rpy_from_matrix(xmat.reshape(3, 3)), qvel[3:6]])  # fmt: skip
    feet = site_xpos[sites]
    z = np.concatenate([x, (feet[legs, 0:2] - ref).ravel()])
    return x, feet, z
