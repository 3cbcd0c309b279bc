"""The ``[tune]`` section: the search of the nominal MPC's own design by a certified norm."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from robustgait.spec.base import Vec3, _Frozen


class Tune(_Frozen):
    """Choose the MPC's Q entries (r, rdot, attitude, omega), its position reference, the
    Raibert gain and its friction coefficient by the certified H2 norm of the normal MPC's
    periodic closed loop from w to a survival-aligned output (docs/design.md §7).

    With ``search = false`` the stage evaluates the spec's own design once and passes it on
    unchanged (the paper's specs). With ``search = true`` the spec's values are the start of
    the search, and the chosen design replaces them in every later stage.
    """

    LATER_FIELDS = ("fixed",)

    search: bool = Field(False, description="search the design (true) or keep the spec's")
    references: list[Literal["absolute", "reanchored"]] = Field(
        default=["absolute", "reanchored"], min_length=1, description="references searched"
    )
    max_evaluations: int = Field(24, ge=1, le=500, description="evaluations per reference")
    log10_q_r: tuple[float, float] = Field((3.0, 7.0), description="bounds of log10 Q on x, y")
    log10_q_v: tuple[float, float] = Field((3.0, 7.0), description="bounds of log10 Q on vx, vy")
    log10_q_att: tuple[float, float] = Field(
        (3.0, 7.0), description="bounds of log10 Q on roll, pitch, yaw"
    )
    log10_q_w: tuple[float, float] = Field((2.0, 5.0), description="bounds of log10 Q on omega")
    raibert_gain_s: tuple[float, float] = Field(
        (0.0, 0.12), description="bounds of the Raibert velocity gain k_v (s)"
    )
    fixed: list[
        Literal["log10_q_r", "log10_q_v", "log10_q_att", "log10_q_w", "raibert_gain_s"]
    ] = Field(
        default=[],
        description="variables held at the spec's value, not searched. The shipped specs hold "
        "raibert_gain_s: the template places each foothold exactly where Raibert's rule puts "
        "it, while the A1's swing leg chases a target that moves with the velocity error, so "
        "the norm over-credits the gain (docs/design.md trap 38)",
    )
    plant_friction_mu: float = Field(
        0.8, gt=0, description="the plant's foot friction (the A1 model's 0.8)"
    )
    friction_margin: float = Field(
        0.1,
        ge=0,
        description="the MPC plans with plant_friction_mu - friction_margin (its polygon of "
        "mpc.friction_faces faces is inscribed in that cone); the margin covers the "
        "whole-body controller's force-tracking error. The norm cannot see the cone (its "
        "constraints are inactive on the orbit), so the coefficient is set by this rule and "
        "only checked through the orbit's margin",
    )
    speed_tolerance: float = Field(
        0.01, gt=0, lt=1, description="a design must trot within this fraction of the command"
    )
    min_margin_N: float = Field(5.0, ge=0, description="Assumption 2's margin at least (N)")
    max_rho: float = Field(
        0.9, gt=0, lt=1, description="periodic spectral radius of the normal MPC at most"
    )
    w_scale_N: Vec3 = Field(default=[50.0, 50.0, 50.0], description="w = diag(w_scale) w_hat")
    correlation_time_s: float = Field(
        0.5,
        ge=0,
        description="the disturbance is an Ornstein-Uhlenbeck force with this correlation time "
        "(the random_force scenario's 0.5 s); 0 is white noise per sample",
    )
    budget_velocity_mps: float = Field(
        0.5,
        gt=0,
        description="rms horizontal velocity error allowed: a third of the 1.5 m/s at which "
        "the measured A1 failures run out of reach (3 sigma)",
    )
    budget_tilt_rad: float = Field(
        0.2, gt=0, description="rms roll, pitch allowed: a third of failure.max_tilt_rad 0.6"
    )
    budget_yaw_rad: float = Field(
        0.5, gt=0, description="rms yaw allowed: heading does not fail a trial, so loosely held"
    )
    budget_reach_m: float = Field(
        0.1,
        gt=0,
        description="rms horizontal foothold-to-hip distance allowed: a third of the 0.3 m of "
        "horizontal reach a 0.40 m leg has at the 0.27 m hip height",
    )
    budget_force_xy_N: float = Field(
        45.0,
        gt=0,
        description="rms horizontal force deviation of the MPC allowed per stance leg and axis "
        "(1.5x the 30 N an inscribed pyramid of mu 0.7 offers at the nominal 61 N per leg); "
        "calibrated on eight measured designs (docs/design.md §7): the 3-sigma value, 10 N, "
        "ranks the paper's design first, and without force rows the norm rewards cheap control",
    )
    budget_force_z_N: float = Field(
        45.0, gt=0, description="rms normal force deviation allowed per stance leg (N)"
    )
    objective: Literal["h2"] = Field("h2", description="the norm minimized")

    @model_validator(mode="after")
    def _bounds(self) -> Tune:
        for name in ("log10_q_r", "log10_q_v", "log10_q_att", "log10_q_w", "raibert_gain_s"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}: lower bound {lo} must be below upper bound {hi}")
        if len(set(self.fixed)) != len(self.fixed):
            raise ValueError(f"fixed lists a variable twice: {self.fixed}")
        if self.friction_margin >= self.plant_friction_mu:
            raise ValueError("friction_margin must be below plant_friction_mu")
        return self
