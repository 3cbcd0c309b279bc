"""Oracle of :func:`robustgait.model.rotations.rotation_error`: the log map of R R_desᵀ."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from robustgait.model.rotations import matrix_from_rpy


def rotation_error_numpy(quat: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """Rotation vector of R R_desᵀ (world axes) from the matrices, by scipy's log map."""
    R = Rotation.from_quat(np.roll(quat, -1)).as_matrix()  # scipy: (x, y, z, w)
    return Rotation.from_matrix(R @ matrix_from_rpy(rpy).T).as_rotvec()
