"""Records of the layered loop: its design choices (:class:`LayeredConfig`) and the settings a
gait spec gives it (:class:`LoopSettings`), with their checks.

The trial layer builds both (:mod:`robustgait.assemble`); the loop never reads a spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from robustgait.errors import UserError

__all__ = [
    "BASE_TARGETS",
    "FEEDBACKS",
    "BaseTarget",
    "LayeredConfig",
    "LayeredConfigError",
    "LoopSettings",
]

BaseTarget = Literal["mpc_prediction", "orbit", "reference"]
BASE_TARGETS: tuple[str, ...] = ("mpc_prediction", "orbit", "reference")
Feedback = Literal["qp_offset", "project"]
FEEDBACKS: tuple[str, ...] = ("qp_offset", "project")


class LayeredConfigError(UserError, ValueError):
    """A bad setting of the layered loop (the message names the field and the fix)."""



@dataclass(frozen=True)
class LayeredConfig:
    """Design choices of the layered loop that are not in the paper (the same for every
    controller of a comparison).

    Attributes
    ----------
    base_target : {"mpc_prediction", "orbit", "reference"}
        What the WBC's base outputs (COM position, trunk orientation; eq. 32) track.
        ``mpc_prediction``: the MPC's own one-sample prediction from the measured state under
        f_des (position, velocity and acceleration of eq. 26 integrated over the sample), so
        the base task asks for the accelerations the MPC planned and does not fight it (trap
        16). ``orbit``: the periodic orbit z*_k of the template, phase-locked. ``reference``:
        the heuristic of the paper's text, (r_0 + v t, 0, z_0) and zero angles.
    ground_height_m : float
        Height the swing planner assumes for every touchdown (blind: the planner does not
        see the blocks of the rough terrain).
    touchdown_depth_m : float
        The swing curve ends this far below the foot-on-ground height, so a foot arriving on
        time presses into the ground instead of hovering.
    diagnostics : bool
        Per-tick diagnostics: the WBC's q̈ and no-slip residual, and the transmission probe.
        On for single runs; off for campaigns (they cost ≈ 15 % of the loop).
    transmission_probe_every : int
        Every this many WBC steps, the WBC QP is re-solved with f_des perturbed along x, y and
        z (trap 20) to measure how much of a change of f_des reaches the feet
        (:meth:`LayeredLoop._probe`); 0 disables (as does ``diagnostics = False``).
    transmission_probe_N : float
        Size of that perturbation (N); small, so the active set of the QP stays the same.
    law_start_s, law_ramp_s : float
        The robust term is off before ``law_start_s`` and ramps linearly to its full value over
        ``law_ramp_s``. The robot starts at rest, far from the orbit (speed 0 against 0.5 m/s,
        footholds not the orbit's), where the linear gain of eq. (22) does not apply (trap 21);
        by 1 s the normal MPC has brought it onto the gait. Pushes start at 5 s.
    calf_on_block_fails : bool
        Whether a calf touching a terrain block ends a trial (see
        :meth:`robustgait.sim.measure.SRBMeasure.ground_touches`); by default such stumbles
        are counted, and only a calf on the floor, or the trunk, a hip or a thigh on anything,
        is a failure.
    """

    base_target: BaseTarget = "mpc_prediction"
    ground_height_m: float = 0.0
    touchdown_depth_m: float = 0.0
    diagnostics: bool = True
    transmission_probe_every: int = 100
    transmission_probe_N: float = 1.0
    calf_on_block_fails: bool = False
    law_start_s: float = 1.0
    law_ramp_s: float = 0.5

    def __post_init__(self) -> None:
        if self.base_target not in BASE_TARGETS:
            raise LayeredConfigError(
                f"base_target must be one of {', '.join(BASE_TARGETS)} (got {self.base_target!r})"
            )
        if not self.touchdown_depth_m >= 0:
            raise LayeredConfigError(
                f"touchdown_depth_m must be >= 0 (got {self.touchdown_depth_m}); e.g. 0.0"
            )
        if not (self.law_start_s >= 0 and self.law_ramp_s >= 0):
            raise LayeredConfigError(
                f"law_start_s and law_ramp_s must be >= 0 (got {self.law_start_s}, "
                f"{self.law_ramp_s}); 0 applies the robust term from the start"
            )
        if self.transmission_probe_every < 0:
            raise LayeredConfigError(
                "transmission_probe_every must be >= 0 (got "
                f"{self.transmission_probe_every}); 0 disables the probe"
            )
        if not self.transmission_probe_N > 0:
            raise LayeredConfigError(
                f"transmission_probe_N must be > 0 (got {self.transmission_probe_N}); e.g. 1.0"
            )


@dataclass(frozen=True)
class LoopSettings:
    """What the gait spec says about the layered loop, beside the MPC and the WBC weights.

    Attributes
    ----------
    feedback : {"qp_offset", "project"}
        How the robust term of eq. (22) reaches the plant: a cost offset on the MPC's first
        input, or added after the QP and projected on the friction cone and force bounds.
    reanchor_at_touchdown : bool
        Re-anchor the horizontal reference r_ref to the measured COM at every touchdown, so
        that the horizontal error equals the orbit's (trap 18; ``mpc.position_reference =
        "touchdown"``). The MPC itself keeps the absolute reference.
    swing_apex_m : float
        Apex height of the swing-foot curves (m).
    wbc_backend : str
        QP backend of the whole-body controller.
    """

    feedback: Feedback = "qp_offset"
    reanchor_at_touchdown: bool = False
    swing_apex_m: float = 0.08
    wbc_backend: str = "daqp"

    def __post_init__(self) -> None:
        if self.feedback not in FEEDBACKS:
            raise LayeredConfigError(
                f"feedback must be one of {', '.join(FEEDBACKS)} (got {self.feedback!r})"
            )
        if not self.swing_apex_m > 0:
            raise LayeredConfigError(
                f"swing_apex_m must be > 0 (got {self.swing_apex_m}); e.g. 0.08"
            )
