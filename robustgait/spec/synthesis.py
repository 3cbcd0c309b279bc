"""The spec sections the synthesis stages read: robot, gait, MPC, plant, orbit, linearization,
Floquet transform and LMI synthesis."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from robustgait.spec.base import Vec3, Vec12, _Frozen


class Robot(_Frozen):
    """Single-rigid-body template of the A1 (eq. 1), from the robot's composite parameters."""

    mass_kg: float = Field(12.453, gt=0, description="total mass (kg)")
    inertia_kgm2: list[Vec3] = Field(
        default=[
            [0.14107, -0.000254, -0.009661],
            [-0.000254, 0.36719, -0.000396],
            [-0.009661, -0.000396, 0.39964],
        ],
        description="composite inertia about the COM in body axes (kg m^2), standing pose",
    )
    com_height_m: float = Field(0.2504, gt=0, description="nominal COM height above ground (m)")
    foot_offsets_m: list[Annotated[list[float], Field(min_length=2, max_length=2)]] = Field(
        default=[
            [0.19428, -0.13360],
            [0.19428, 0.13050],
            [-0.17173, -0.13360],
            [-0.17173, 0.13050],
        ],
        description="nominal foot (x, y) relative to the COM in body axes (m), legs FR, FL, RR, RL",
    )
    gravity_mps2: float = Field(9.81, gt=0, description="gravitational acceleration (m/s^2)")
    hip_offsets_m: list[Vec3] = Field(
        default=[
            [0.19428, -0.04855, 0.01960],
            [0.19428, 0.04545, 0.01960],
            [-0.17173, -0.04855, 0.01960],
            [-0.17173, 0.04545, 0.01960],
        ],
        description="hip (abduction joint) positions relative to the COM, body axes (m), "
        "legs FR, FL, RR, RL; used for the foot-reach failure check",
    )

    @field_validator("inertia_kgm2")
    @classmethod
    def _inertia_spd(cls, v: list[list[float]]) -> list[list[float]]:
        import numpy as np

        J = np.asarray(v, dtype=float)
        if J.shape != (3, 3) or not np.allclose(J, J.T, atol=1e-12):
            raise ValueError("must be a symmetric 3x3 matrix")
        if np.linalg.eigvalsh(J).min() <= 0:
            raise ValueError("must be positive definite")
        return v

    @field_validator("foot_offsets_m")
    @classmethod
    def _four_feet(cls, v: list[list[float]]) -> list[list[float]]:
        if len(v) != 4:
            raise ValueError("needs one (x, y) pair per leg FR, FL, RR, RL")
        return v


class Gait(_Frozen):
    """Trot schedule and foot placement (Raibert's heuristic at touchdown)."""

    speed_mps: float = Field(0.5, ge=0, le=2.0, description="forward speed command (m/s)")
    period_samples: int = Field(60, gt=0, description="M, samples per gait period (two steps)")
    dt_s: float = Field(0.00625, gt=0, description="sample time (s), 160 Hz")
    raibert_gain_s: float = Field(
        0.03,
        ge=0,
        description="velocity-error gain k_v (s) of p = hip + T_st/2 v + k_v (v - v_des); trap 9",
    )

    @field_validator("period_samples")
    @classmethod
    def _even(cls, v: int) -> int:
        if v % 2 != 0 or v < 4:
            raise ValueError("must be even and at least 4 (two equal steps of a trot)")
        return v


PAPER_FRICTION_FACES = 4  # the paper's pyramid (robustgait.model.friction.PAPER_FACES)


class MPC(_Frozen):
    """Convex QP MPC of eq. (5) on the Euler linearization (26)."""

    LATER_FIELDS = ("friction_faces",)

    horizon: int = Field(7, ge=1, description="N, prediction horizon (samples)")
    Q_diag: Vec12 = Field(
        default=[3e5, 3e5, 3e6, 1e4, 1e4, 1e4, 1e5, 1e5, 1e5, 5e3, 5e3, 5e3],
        description="state weight diag(Q_r, Q_rdot, Q_alpha, Q_omega)",
    )
    P_scale: float = Field(10.0, gt=0, description="terminal weight P = P_scale * Q")
    R_diag: Vec12 = Field(default=[1.0] * 12, description="input weight diag(R) (1/N^2)")
    friction_mu: float = Field(0.6, gt=0, description="friction coefficient of the planning cone")
    friction_faces: int = Field(
        PAPER_FRICTION_FACES,
        ge=PAPER_FRICTION_FACES,
        description="faces of the polygon inscribed in the planning cone, in the MPC and the "
        "WBC alike (a multiple of 4; robustgait.model.friction): 4 is the paper's pyramid "
        "|f_x|, |f_y| <= mu/sqrt(2) f_z, which keeps 71 % of the cone on each axis; 8 keeps "
        "92 % in every direction",
    )
    f_max_N: float = Field(250.0, gt=0, description="upper bound on each normal force (N)")
    qp_solver: Literal["daqp", "piqp", "clarabel"] = Field("daqp", description="QP backend")
    position_reference: Literal["absolute", "reanchored", "touchdown"] = Field(
        "absolute",
        description="absolute: the paper's reference r_0 + (v t, 0) with Q on x, y; "
        "reanchored: the x, y reference is re-anchored to the current COM at every sample (the "
        "MPC tracks velocity; the closed loop is translation invariant and the robust law acts "
        "on translation-invariant coordinates, robustgait.model.invariance); touchdown (A1 "
        "only): the MPC keeps the absolute reference and the layered loop re-anchors it to the "
        "measured COM at every touchdown (trap 18)",
    )

    @field_validator("Q_diag", "R_diag")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        if min(v) <= 0:
            raise ValueError("all entries must be positive")
        return v

    @field_validator("friction_faces")
    @classmethod
    def _faces(cls, v: int) -> int:
        if v % 4:
            raise ValueError(
                f"{v} is not a multiple of 4 (4: the paper's pyramid; 8 keeps 92 % of the cone)"
            )
        return v


class Plant(_Frozen):
    """Integration of the nonlinear SRB plant (eq. 1) over one sample."""

    rk4_substeps: int = Field(4, ge=1, le=100, description="RK4 substeps per sample")


class Orbit(_Frozen):
    """Search for the periodic orbit (Assumption 1) and its acceptance."""

    max_periods: int = Field(200, ge=1, description="periods of plain simulation at most")
    settle_tol: float = Field(1e-7, gt=0, description="switch to Newton shooting below this change")
    period_residual_tol: float = Field(1e-9, gt=0, description="required ||P(x) - x||_inf")
    newton_iters: int = Field(8, ge=1, description="Newton shooting iterations at most")


class Linearize(_Frozen):
    """Closed-loop Jacobians along the orbit (eq. 9, 28-30)."""

    method: Literal["exact", "paper"] = Field("exact", description="Jacobians used downstream")
    fd_step: float = Field(
        1e-6, gt=0, description="central-difference step of the period-map check"
    )


class Floquet(_Frozen):
    """Discrete Floquet transform (Theorem 2) and the polytope vertices (eq. 16)."""

    vertices: list[int] | Literal["all"] = Field(
        default=[0, 15, 45, 59], description="sample indices k of the polytope vertices, or 'all'"
    )
    fast_threshold: float = Field(
        1e-6, gt=0, lt=1, description="multipliers below this per period are split off as fast"
    )


class Synth(_Frozen):
    """H2 / H-infinity LMIs of Theorem 3 with the D-term penalty on v (trap 5)."""

    W_v: float | Vec12 = Field(
        2e-3, description="penalty on v in z = [C x; W_v v] (m/N), scalar or 12 diagonal entries"
    )
    W_x: Vec12 = Field(
        default=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.3, 0.3, 0.0, 0.0, 0.0],
        description="extra performance rows W_x x~ beside z = r (m per state unit); the "
        "default 0.3 m/rad on roll, pitch, yaw stops the gain from buying position with "
        "tilt; all zero (with W_v = 0) reproduces the paper's z = r",
    )
    w_scale_N: Vec3 = Field(default=[50.0, 50.0, 50.0], description="disturbance scaling (N)")
    foothold_coordinates: Literal["invariant", "floquet"] = Field(
        "invariant",
        description="h2_foothold: the touchdown offset sees the translation-invariant "
        "coordinates (heights, velocities, attitude, rates, footholds relative to the COM) at "
        "every re-plan, or the Floquet coordinates of eq. (22) through the touchdown predictor",
    )
    foothold_budget_m: float = Field(
        0.02,
        ge=0,
        description="h2_foothold: rms budget of the touchdown offset in the survival output "
        "(m, Bryson's rule); 0: no offset rows, only the reach rows price it",
    )
    observer_gain: float = Field(
        0.2,
        gt=0,
        le=1,
        description="h2_observer: the filter gain L of the disturbance observer the force term "
        "is designed with and applied with (validate.observer_gain sets the plain observer "
        "controller's)",
    )
    observer_feedforward: float = Field(
        0.0,
        ge=0,
        le=1,
        description="h2_observer: the share c of the observer's estimate cancelled on the "
        "first input in that design (validate.observer_feedforward: the plain observer's)",
    )
    observer_grid: bool = Field(
        False,
        description="the disturbance-observer study: certified survival norms of the normal "
        "MPC predicting with the observer's estimate on a grid of filter gains L and "
        "feedforward shares c (synth.h5/periodic_observer); no controller reads it",
    )
    output: Literal["paper", "survival"] = Field(
        "paper",
        description="paper: z = r (plus the W_x rows), eq. (9)'s C; survival: the tune stage's "
        "output (horizontal velocity, attitude, foothold-to-hip reach, each divided by its "
        "[tune] budget), plus the W_x rows",
    )
    sector_min: float = Field(
        1.0,
        gt=0,
        le=1,
        description="saturation-aware design: the LMIs also hold with v scaled by any constant "
        "beta in [sector_min, 1] (each vertex doubled with sector_min * B_bar); with the size "
        "limit validate.v_max_N the certificate then covers raw terms up to v_max_N / sector_min; "
        "1 is the plain design",
    )
    solver: Literal["CLARABEL", "SCS"] = Field("CLARABEL", description="SDP solver for cvxpy")

    @field_validator("w_scale_N")
    @classmethod
    def _pos(cls, v: list[float]) -> list[float]:
        if min(v) <= 0:
            raise ValueError("all entries must be positive")
        return v

    @field_validator("W_x")
    @classmethod
    def _nonneg_x(cls, v: list[float]) -> list[float]:
        if min(v) < 0:
            raise ValueError("must be non-negative")
        return v

    @field_validator("W_v")
    @classmethod
    def _nonneg(cls, v: float | list[float]) -> float | list[float]:
        vals = [v] if isinstance(v, int | float) else v
        if min(vals) < 0:
            raise ValueError("must be non-negative (0 reproduces the paper's LMIs exactly)")
        return v
