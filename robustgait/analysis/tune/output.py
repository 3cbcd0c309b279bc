"""The survival-aligned output of the ``tune`` norm, each row divided by its budget.

Measured on the A1 (docs/design.md §3d), every failure runs the same chain: the disturbance
carries the trunk's horizontal velocity away, Raibert's footholds land behind, the stance legs
run out of reach, the joints saturate, and only then does the trunk tilt. The output therefore
holds, for the linearized closed loop (9) in the augmented state z (n = 16):

* the horizontal velocity error ``rdot_x, rdot_y`` (budget ``velocity_mps``);
* roll and pitch (``tilt_rad``) and yaw (``yaw_rad``);
* for each stance leg, the horizontal distance of its foothold from its hip,
  ``p - r_xy - R_z(psi) h_xy`` (``reach_m``), the reach that runs out first;
* for each stance leg, the MPC's force deviation ``D_u z`` (``force_xy_N`` horizontally,
  ``force_z_N`` vertically): the friction cone and lift-off bound what a stiff design can
  ask for, and without these rows the norm rewards cheap control (raising every Q against R
  lowers it, while the nonlinear loop saturates its cones and falls).

Each row is divided by its budget (Bryson's rule), so that the H2 norm is the rms of the
largest relative excursion. Every row is invariant under horizontal translations, so the
same output serves the absolute and the re-anchored MPC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.model.srb import NX

ROWS = (
    "vx", "vy", "roll", "pitch", "yaw",
    "front_reach_x", "front_reach_y", "rear_reach_x", "rear_reach_y",
    "front_fx", "front_fy", "front_fz", "rear_fx", "rear_fy", "rear_fz",
)  # fmt: skip
#: The output rows of each channel (the shares the tune artifact reports).
CHANNELS = {
    "velocity": (0, 1),
    "attitude": (2, 3, 4),
    "reach": (5, 6, 7, 8),
    "force": (9, 10, 11, 12, 13, 14),
}
#: The first of the force rows.
FORCE_ROW = 9


@dataclass(frozen=True)
class Budgets:
    """The acceptable rms excursion of each output (the inverse of its weight)."""

    velocity_mps: float
    tilt_rad: float
    yaw_rad: float
    reach_m: float
    force_xy_N: float
    force_z_N: float


def force_selection(stance_legs: list[tuple[int, int]], b: Budgets) -> np.ndarray:
    """D_sel (M, 15, 12): the output's force rows from a force vector u (12,): each stance
    leg's components divided by their budget (the rows above the force rows are zero)."""
    M = len(stance_legs)
    D = np.zeros((M, len(ROWS), 12))
    for k in range(M):
        for s, leg in enumerate(stance_legs[k]):
            for ax in range(3):
                D[k, FORCE_ROW + 3 * s + ax, 3 * leg + ax] = 1.0 / (
                    b.force_z_N if ax == 2 else b.force_xy_N
                )
    return D

def survival_output(
    Z: np.ndarray,
    stance_legs: list[tuple[int, int]],
    hips_xy: np.ndarray,
    b: Budgets,
    D_u: np.ndarray,
) -> np.ndarray:
    """C (M, 15, n) along the orbit Z (M+1, n): ``stance_legs[k]`` are sample k's two stance
    legs, front first (the order of the footholds in z), ``hips_xy`` (4, 2) the hips in body
    axes relative to the COM, ``D_u`` (M, 12, n) the MPC's input Jacobian
    (:func:`robustgait.analysis.jacobians.input_jacobians`)."""
    M, n = len(stance_legs), Z.shape[1]
    C = np.zeros((M, len(ROWS), n))
    for k in range(M):
        C[k, 0, 3] = C[k, 1, 4] = 1.0 / b.velocity_mps
        C[k, 2, 6] = C[k, 3, 7] = 1.0 / b.tilt_rad
        C[k, 4, 8] = 1.0 / b.yaw_rad
        psi = Z[k, 8]
        dR = np.array([[-np.sin(psi), -np.cos(psi)], [np.cos(psi), -np.sin(psi)]])
        for s, leg in enumerate(stance_legs[k]):
            rows = slice(5 + 2 * s, 7 + 2 * s)
            block = np.zeros((2, n))
            block[:, NX + 2 * s : NX + 2 * s + 2] = np.eye(2)  # the foothold
            block[:, 0:2] = -np.eye(2)  # minus the COM
            block[:, 8] = -dR @ hips_xy[leg]  # minus the hip's turn with yaw
            C[k, rows] = block / b.reach_m
    return C + np.einsum("kij,kjl->kil", force_selection(stance_legs, b), D_u)


def channel_shares(per_row_sq: np.ndarray) -> dict[str, float]:
    """The squared norm of each channel (they add up to the whole)."""
    return {name: float(per_row_sq[list(rows)].sum()) for name, rows in CHANNELS.items()}
