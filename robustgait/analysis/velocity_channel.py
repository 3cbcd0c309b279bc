"""The correction as a change of the MPC's tracked velocity (controller ``h2_velocity``).

Instead of a force added to the MPC's first input (eq. 22's v, which the QP receives as a cost
offset), the correction moves the horizontal velocity the MPC tracks over its whole horizon,
``dv_k = K_r Lambda_inv_k S dz_k`` (2 numbers), so the MPC itself plans the forces for it,
within its cones, over the horizon. On the orbit (no active inequality, Assumption 2) the first
input responds linearly, ``u_k = pi(k, z_k) + J_k dv_k`` with J_k the complex-step Jacobian
through the KKT system (:func:`robustgait.analysis.jacobians.reference_jacobians`), so the
channel enters the exact linearization (eq. 9) as

.. math:: z_{k+1} = A_k z_k + B_k J_k dv_k + E_k w_k, \\qquad y_k = C_k z_k + D_k J_k dv_k,

where D_k carries the MPC's forces into the survival output's force rows. K_r minimizes the same
certified periodic H2 norm as ``h2_periodic`` (:mod:`robustgait.analysis.periodic_gain`): the
two controllers differ only in the channel, which is what the comparison measures.
"""

from __future__ import annotations

import numpy as np

from robustgait.analysis.periodic_gain import PeriodicGain, periodic_h2_gain


def velocity_design(
    A: np.ndarray,
    B: np.ndarray,
    J: np.ndarray,
    G_w: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Lambda_inv: np.ndarray,
    a: float,
) -> PeriodicGain:
    """K_r (2, m) of least periodic H2 norm (module docstring); A, B, G_w, C, D, Lambda_inv as
    for :func:`~robustgait.analysis.periodic_gain.periodic_h2_gain`, J (M, 12, 2)."""
    B_r = np.einsum("kij,kjl->kil", B, J)
    D_r = np.einsum("kij,kjl->kil", D, J)
    return periodic_h2_gain(A, B_r, G_w, C, D_r, Lambda_inv, a)
