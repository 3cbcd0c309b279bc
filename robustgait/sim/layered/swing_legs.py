"""The swing legs of the layered loop: which legs are in the air, where each lifted off, and
the touchdown point re-planned with Raibert's rule (:func:`~robustgait.model.schedule.
raibert_foothold_xy`) from the current state at every MPC sample.

The curve between lift-off and touchdown is the Bézier of
:mod:`robustgait.control.swing`, evaluated by the whole-body controller's target
kernel from the records kept here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from robustgait.model.schedule import TrotSchedule, raibert_foothold_xy
from robustgait.model.srb import SRBParams

__all__ = ["SwingLeg", "offset_touchdowns", "replan_touchdowns", "update_swing_legs"]


@dataclass
class SwingLeg:
    """A swing in progress: lift-off position, gait-clock times, planned touchdown."""

    p0: np.ndarray
    t_lo_s: float
    t_td_s: float
    p1: np.ndarray
    p0_l: list[float] = field(default_factory=list)  # p0 and p1 as floats (fast scalar math)
    p1_l: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.p0_l, self.p1_l = self.p0.tolist(), self.p1.tolist()


def update_swing_legs(
    swing: dict[int, SwingLeg],
    contact: np.ndarray,
    feet: np.ndarray,
    t_lo_s: float,
    T_sw_s: float,
) -> None:
    """End the swings of legs in stance; a lift-off (stance -> swing) starts a curve from the
    current foot position ``feet[leg]``, touching down ``T_sw_s`` later (in place)."""
    for leg, c in enumerate(contact.tolist()):
        if c:
            swing.pop(leg, None)
        elif leg not in swing:
            swing[leg] = SwingLeg(feet[leg].copy(), t_lo_s, t_lo_s + T_sw_s, feet[leg].copy())


def replan_touchdowns(
    swing: dict[int, SwingLeg],
    params: SRBParams,
    sched: TrotSchedule,
    t_s: float,
    com_xy: tuple[float, float],
    vel_xy: tuple[float, float],
    psi: float,
    p_z: float,
) -> None:
    """Re-plan every swing leg's touchdown point (in place): Raibert's rule at the COM
    predicted at the planned touchdown time, at height ``p_z``."""
    if not swing:
        return
    r0, r1 = com_xy
    v0, v1 = vel_xy
    c_psi, s_psi = math.cos(psi), math.sin(psi)
    for leg, sw in swing.items():
        lead = max(0.0, sw.t_td_s - t_s)
        xy = raibert_foothold_xy(
            params, sched, leg, r0 + v0 * lead, r1 + v1 * lead, v0, v1, c_psi, s_psi
        )
        sw.p1_l = [xy[0], xy[1], p_z]
        sw.p1 = np.array(sw.p1_l)


def offset_touchdowns(swing: dict[int, SwingLeg], legs: tuple[int, int], dp: np.ndarray) -> None:
    """Add the foothold channel's offset ``dp`` (2, 2) to the planned touchdown points of the
    landing pair ``legs`` (front leg first), after :func:`replan_touchdowns` (in place)."""
    for s, leg in enumerate(legs):
        sw = swing.get(leg)
        if sw is not None:
            sw.p1_l = [sw.p1_l[0] + float(dp[s, 0]), sw.p1_l[1] + float(dp[s, 1]), sw.p1_l[2]]
            sw.p1 = np.array(sw.p1_l)
