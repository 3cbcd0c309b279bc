"""The spec sections of the closed loop: failure criteria, how the robust law is applied, the
whole-body controller and the full-order loop."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from robustgait.spec.base import _Frozen


class Failure(_Frozen):
    """When a validation trial counts as failed (same for every controller)."""

    max_tilt_rad: float = Field(0.6, gt=0, description="roll or pitch beyond this fails")
    com_height_min_m: float = Field(0.12, gt=0, description="COM below this fails (m)")
    com_height_max_m: float = Field(0.40, gt=0, description="COM above this fails (m)")
    max_leg_reach_m: float = Field(
        0.40, gt=0, description="stance foot farther than this from its hip fails (m)"
    )


class Validate(_Frozen):
    """How the robust law of eq. (22) is applied in closed loop."""

    LATER_FIELDS = ("lean_share", "lean_max_m", "lean_max_y_m", "lean_filter_s")

    feedback: Literal["qp_offset", "project"] = Field(
        "qp_offset",
        description="qp_offset: K Lambda^-1 dx enters the MPC QP as a linear cost offset on the "
        "first input (constraints kept by the QP); project: added after the QP, then projected "
        "on the friction cone and force bounds",
    )
    position_feedback: bool = Field(
        True, description="include the COM position error in dx (False: position-free, trap 21)"
    )
    v_max_N: float = Field(
        20.0,
        gt=0,
        description="scale the robust term down (direction kept) so no force component "
        "exceeds this (N); far from the orbit the linear gain does harm (trap 21); a huge "
        "value such as 1e9 removes the limit",
    )
    damper_Ns_per_m: float = Field(
        200.0,
        ge=0,
        description="gain of the 'damper' baseline: a horizontal force -damper * (rdot - "
        "rdot*_k) on the COM (N per m/s), split over the stance legs, with the same size "
        "limit v_max_N; what a hand-made term does without any synthesis",
    )
    foothold_max_m: float = Field(
        0.05,
        gt=0,
        description="h2_foothold: each component of the touchdown offset is clipped to this "
        "(m), a half of the 0.1 m reach budget of the survival output",
    )
    velocity_max_mps: float = Field(
        0.25,
        gt=0,
        description="h2_velocity: each component of the change of the MPC's tracked velocity "
        "is clipped to this (m/s), a half of the survival output's 0.5 m/s velocity budget",
    )
    observer_gain: float = Field(
        0.2,
        gt=0,
        le=1,
        description="observer: the filter gain L of the disturbance observer whose estimate "
        "the MPC predicts with (time constant about dt / L: 31 ms at 0.2)",
    )
    observer_max_N: float = Field(
        60.0,
        gt=0,
        description="observer: each component of the estimated horizontal force is clipped to "
        "this (N), about what the paper's pyramid lets two stance legs push (0.7/sqrt 2 of m g; "
        "the octagon allows 0.65 m g, 79 N)",
    )
    observer_innovation_N: float | None = Field(
        None,
        gt=0,
        description="observer, h2_observer: each component of the observer's innovation (the "
        "residual minus the estimate) is clipped to this (N) before the gain, so that one "
        "sample's impact moves the estimate by at most L times it; none: the linear filter",
    )
    observer_feedforward: float = Field(
        0.0,
        ge=0,
        le=1,
        description="observer: the share of the estimated force also cancelled on the MPC's "
        "first input (as a cost offset, like v); 0: the estimate enters the prediction only",
    )
    lean_share: float = Field(
        1.0,
        gt=0,
        description="lean, h2_observer_lean: the landing feet move downwind by lean_share * "
        "h / (m g) per newton of the observer's estimated horizontal force (robot.com_height_m, "
        "robot.mass_kg): 1 is the static balance of a sustained force, the support h F / (m g) "
        "downwind of the COM",
    )
    lean_max_m: float = Field(
        0.15,
        gt=0,
        description="lean, h2_observer_lean: each component of the lean's offset is clipped to "
        "this (m), half the 0.30 m of horizontal reach a 0.40 m leg has at the 0.27 m hip height",
    )
    lean_max_y_m: float | None = Field(
        None,
        ge=0,
        description="lean, h2_observer_lean: the clip of the lean's lateral component (m); "
        "none: lean_max_m; 0: the feet lean only along x",
    )
    lean_filter_s: float | None = Field(
        None,
        gt=0,
        description="lean: the time constant of its observer's filter (s), L = dt / lean_filter_s; "
        "none: one stance (M/2 samples), the time one foothold carries the robot. Its estimate "
        "is clipped where the offset is (lean_max_m), and it moves only the footholds, not the "
        "MPC's prediction. h2_observer_lean leans on h2_observer's own observer",
    )
    rmpc_vertices: Literal["network", "orbit_mean"] = Field(
        "network",
        description="rmpc2, rmpc3: network: the trained network's vertices at every sample; "
        "orbit_mean: an ablation, one constant vertex set, the network's mean output on the "
        "nominal orbit (no state error, no prediction error) over a period",
    )
    recovery_band_m: float = Field(0.05, gt=0, description="|y error| band for recovery (m)")

    @model_validator(mode="before")
    @classmethod
    def _removed_fields(cls, data: Any) -> Any:
        if isinstance(data, dict) and "reanchor_xy" in data:
            raise ValueError(
                "reanchor_xy was removed; set mpc.position_reference = 'touchdown' instead"
            )
        return data


class WBC(_Frozen):
    """Whole-body controller of eq. (31)-(33) (full-order plant only; trap 20)."""

    gamma_tau: float = Field(1.0, gt=0, description="gamma_1, torque weight")
    gamma_f: float = Field(1e4, gt=0, description="gamma_2, force-tracking weight")
    gamma_delta: float = Field(1e6, gt=0, description="gamma_3, output-defect weight")
    kp: float = Field(400.0, ge=0, description="K_P of the output dynamics (1/s^2)")
    kd: float = Field(40.0, ge=0, description="K_D of the output dynamics (1/s)")
    swing_apex_m: float = Field(0.08, gt=0, description="swing-foot apex height (m)")
    qp_solver: Literal["daqp", "piqp"] = Field("daqp", description="WBC QP backend")


class A1Loop(_Frozen):
    """Design choices of the full-order layered loop (not in the paper; the same for every
    controller of a comparison, trap 18). See :class:`robustgait.sim.layered.LayeredConfig`."""

    base_target: Literal["mpc_prediction", "orbit", "reference"] = Field(
        "mpc_prediction",
        description="what the WBC's base task tracks: the MPC's one-sample prediction, the "
        "template orbit, or the paper's heuristic (r0 + v t, 0, z0)",
    )
    law_start_s: float = Field(1.0, ge=0, description="robust term off before this time (s)")
    law_ramp_s: float = Field(0.5, ge=0, description="then ramped in over this time (s)")
    calf_on_block_fails: bool = Field(
        False, description="a calf resting on a terrain block ends the trial"
    )
    diagnostics: bool = Field(
        True, description="per-tick WBC diagnostics and the transmission probe (off: campaigns)"
    )
    orbit: Literal["template", "measured"] = Field(
        "template",
        description="x*_k of eq. (22) on the A1: the template orbit, or the A1's own limit "
        "cycle under the normal MPC (measured once per validation)",
    )
    orbit_settle_s: float = Field(8.0, gt=0, description="normal-MPC run to measure x*_k (s)")
