"""Z-Y-X (roll, pitch, yaw) rotations of the SRB template (eq. 23) and the orientation error.

One home for every conversion: R = R_z(yaw) R_y(pitch) R_x(roll) from the angles and the
angles from R, each as a numpy form (complex-capable where the complex-step Jacobians need
it) and, beside it, the compiled kernel the 1 kHz loop calls; and the rotation-vector (log
map) error of the WBC's orientation output (eq. 32). The kernels compute the numpy forms'
arithmetic in the same order (``tests/test_kernels.py`` pairs each with its form).
"""

from __future__ import annotations

import math

import numpy as np

from robustgait.jit import kernel

__all__ = [
    "matrix_from_rpy",
    "rotation_error",
    "rotation_z",
    "rotation_zyx",
    "rpy_from_matrix",
    "rpy_from_xmat",
    "zyx_matrix_into",
]


def _zyx(cr, sr, cp, sp, cy, sy) -> np.ndarray:  # noqa: ANN001 - floats or complex
    """R = R_z(yaw) R_y(pitch) R_x(roll) from the cosines and sines of the three angles."""
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotation_zyx(alpha: np.ndarray) -> np.ndarray:
    """Rotation matrix R = R_z(yaw) R_y(pitch) R_x(roll), eq. (23), of ``alpha`` = (roll,
    pitch, yaw); numpy's trigonometry, so complex angles (complex-step Jacobians) work."""
    phi, theta, psi = alpha[0], alpha[1], alpha[2]
    return _zyx(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi))


def matrix_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """:func:`rotation_zyx` of real angles with ``math``'s trigonometry (that of the kernels,
    :func:`zyx_matrix_into`), for the loop's base plans."""
    r, p, y = rpy
    return _zyx(math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y))


@kernel
def zyx_matrix_into(r, p, y, R):  # fmt: skip
    """Kernel of :func:`matrix_from_rpy`: R_z(y) R_y(p) R_x(r) into ``R`` (3, 3)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)  # fmt: skip
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr


def rotation_z(psi: complex | float) -> np.ndarray:
    """R_z(psi) (3, 3), complex-capable (the yaw rotation of eq. 25-26)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0 * c], [s, c, 0.0 * c], [0.0 * c, 0.0 * c, 1.0 + 0.0 * c]])


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (Z-Y-X, eq. 23) of R = R_z(yaw) R_y(pitch) R_x(roll); pitch in
    [-π/2, π/2]. ``R`` is (3, 3)."""
    return np.array(
        [
            math.atan2(R[2, 1], R[2, 2]),
            math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]),
        ]
    )


@kernel
def rpy_from_xmat(xmat, out):  # fmt: skip
    """Kernel of :func:`rpy_from_matrix` on MuJoCo's row-major ``xmat`` (9,), into ``out``."""
    out[0] = math.atan2(xmat[7], xmat[8])
    out[1] = math.asin(max(-1.0, min(1.0, -xmat[6])))
    out[2] = math.atan2(xmat[3], xmat[0])


SMALL_ANGLE_SIN = 1e-12
"""Below this |sin(θ/2)| of the error quaternion the rotation vector is 2 (x, y, z): the limit
of 2 atan2(s, w) / s for s -> 0 (w -> 1), taken where the quotient would lose its digits."""


@kernel
def rotation_error(quat, rpy, out):  # fmt: skip
    """Rotation vector (log map) of R R_desᵀ in world axes into ``out`` (its rate is ω − ω_des
    for small errors; the orientation output of eq. 32).

    ``quat`` is the trunk's (w, x, y, z) quaternion and R_des = Rz(yaw) Ry(pitch) Rx(roll) of
    ``rpy``. Computed as q ⊗ q_des⁻¹ in scalar math: no gimbal lock and no yaw wrap-around,
    unlike a difference of roll-pitch-yaw angles.
    """
    w1, x1, y1, z1 = quat[0], quat[1], quat[2], quat[3]
    hr, hp, hy = 0.5 * rpy[0], 0.5 * rpy[1], 0.5 * rpy[2]
    cr, sr, cp, sp = math.cos(hr), math.sin(hr), math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    w2 = cy * cp * cr + sy * sp * sr
    x2 = cy * cp * sr - sy * sp * cr
    y2 = cy * sp * cr + sy * cp * sr
    z2 = sy * cp * cr - cy * sp * sr
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = -w1 * x2 + x1 * w2 - y1 * z2 + z1 * y2
    y = -w1 * y2 + x1 * z2 + y1 * w2 - z1 * x2
    z = -w1 * z2 - x1 * y2 + y1 * x2 + z1 * w2
    if w < 0.0:  # shortest rotation
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    k = 2.0 if s < SMALL_ANGLE_SIN else 2.0 * math.atan2(s, w) / s
    out[0] = k * x
    out[1] = k * y
    out[2] = k * z

