"""Trot contact schedule, reference trajectory and Raibert foot placement.

A period of M samples holds two steps of M/2: the diagonal pair (FR, RL) stands during the
first half, (FL, RR) during the second. Each stance pair is listed front leg first, so the
two foothold "slots" of the linearized state (``docs/design.md``, Trap 1) keep their meaning.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from robustgait.jit import kernel
from robustgait.model.rotations import rotation_z
from robustgait.model.srb import SRBParams

PAIR_A = (0, 3)  # FR, RL
PAIR_B = (1, 2)  # FL, RR


@dataclass(frozen=True)
class TrotSchedule:
    """Contact schedule indexed by MPC sample (trap 17)."""

    M: int
    dt_s: float
    speed_mps: float
    raibert_gain_s: float

    @property
    def half(self) -> int:
        return self.M // 2

    @property
    def stance_time_s(self) -> float:
        return self.half * self.dt_s

    def stance_legs(self, k: int) -> tuple[int, int]:
        """The two stance legs at sample k (front leg first)."""
        return PAIR_A if (k % self.M) < self.half else PAIR_B

    def contact(self, k: int) -> np.ndarray:
        """Contact flags (4,) of sample k (a new array; the caller may change it)."""
        return self._contact_rows[k % self.M].copy()

    @cached_property
    def _contact_rows(self) -> np.ndarray:
        table = np.zeros((self.M, 4), dtype=bool)
        for k in range(self.M):
            table[k, list(self.stance_legs(k))] = True
        return table

    def is_touchdown(self, k: int) -> bool:
        """True when sample k starts a new stance phase."""
        return (k % self.half) == 0

    def contact_table(self) -> np.ndarray:
        return np.array([self.contact(k) for k in range(self.M)])


def raibert_foothold(
    params: SRBParams,
    sched: TrotSchedule,
    leg: int | np.ndarray,
    r_xy: np.ndarray,
    v_xy: np.ndarray,
    psi: complex | float,
) -> np.ndarray:
    """Foothold (x, y) chosen at touchdown by Raibert's heuristic.

    .. math:: p = r + R_z(\\psi) d_j + \\tfrac{T_{st}}{2} \\dot r + k_v (\\dot r - v_{des})

    with ``d_j`` the nominal foot offset of leg j, all in the horizontal plane. ``leg`` may be
    an array of legs, with ``r_xy`` (len(leg), 2): then one foothold per row.
    """
    d = params.foot_offsets_m[leg] @ rotation_z(psi)[0:2, 0:2].T
    v_des = np.array([sched.speed_mps, 0.0])
    return r_xy + d + 0.5 * sched.stance_time_s * v_xy + sched.raibert_gain_s * (v_xy - v_des)


@kernel
def raibert_xy(off, c, s, r0, r1, v0, v1, half_t, gain, v_des, out):  # fmt: skip
    """Kernel of :func:`raibert_foothold` for one leg: the foothold (x, y) into ``out`` (2,).

    ``off`` (2,) is the leg's nominal offset d_j, ``c, s`` = cos, sin of the yaw psi, ``r0,
    r1`` and ``v0, v1`` the COM's position and velocity, ``half_t`` = T_st / 2, ``gain`` = k_v,
    ``v_des`` the commanded forward speed. The rotation is written out term by term (numpy's
    matrix product may round the last bit differently).
    """
    d0 = off[0] * c + off[1] * -s
    d1 = off[0] * s + off[1] * c
    out[0] = r0 + d0 + half_t * v0 + gain * (v0 - v_des)
    out[1] = r1 + d1 + half_t * v1 + gain * (v1 - 0.0)


def raibert_foothold_xy(
    params: SRBParams,
    sched: TrotSchedule,
    leg: int,
    r_x: float,
    r_y: float,
    v_x: float,
    v_y: float,
    cos_psi: float,
    sin_psi: float,
) -> tuple[float, float]:
    """:func:`raibert_xy` of one leg on floats (the layered loop's swing re-plan)."""
    out = np.empty(2)
    raibert_xy(
        params.foot_offsets_m[leg], cos_psi, sin_psi, r_x, r_y, v_x, v_y,
        0.5 * sched.stance_time_s, sched.raibert_gain_s, sched.speed_mps, out,
    )  # fmt: skip
    return float(out[0]), float(out[1])


def reference_horizon(params: SRBParams, sched: TrotSchedule, n: int) -> np.ndarray:
    """Desired states x_des at the n samples after the current one, in coordinates that move
    with the reference (the reference COM is at the origin now): r_des = (v t, 0, z0),
    rdot_des = (v, 0, 0), alpha_des = omega_des = 0."""
    X = np.zeros((n, 12))
    t = sched.dt_s * np.arange(1, n + 1)
    X[:, 0] = sched.speed_mps * t
    X[:, 2] = params.com_height_m
    X[:, 3] = sched.speed_mps
    return X


def reference_state(params: SRBParams, sched: TrotSchedule, k: int) -> np.ndarray:
    """Absolute desired state at sample k (the reference starts at x = 0 at k = 0)."""
    x = np.zeros(12)
    x[0] = sched.speed_mps * sched.dt_s * k
    x[2] = params.com_height_m
    x[3] = sched.speed_mps
    return x
