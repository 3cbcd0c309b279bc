"""Gait specifications: validated, frozen pydantic models read from TOML.

A spec holds every parameter of DESIGN.md §2 with the paper's value as default. The physical
parameters of the A1 (mass, composite inertia, nominal foot positions, COM height) are written
into the spec files under ``gaits/`` so that the product never reads ``shared/``.

The resolved spec (file + ``--set`` overrides) is what gets hashed into every artifact
(:func:`canonical_json`, :func:`spec_sha256`).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from robustgait.errors import UserError

LEG_NAMES = ("FR", "FL", "RR", "RL")


class SpecError(UserError, ValueError):
    """A gait spec that cannot be used; the message is one line naming the field and the fix."""


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec12 = Annotated[list[float], Field(min_length=12, max_length=12)]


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


class MPC(_Frozen):
    """Convex QP MPC of eq. (5) on the Euler linearization (26)."""

    horizon: int = Field(7, ge=1, description="N, prediction horizon (samples)")
    Q_diag: Vec12 = Field(
        default=[3e5, 3e5, 3e6, 1e4, 1e4, 1e4, 1e5, 1e5, 1e5, 5e3, 5e3, 5e3],
        description="state weight diag(Q_r, Q_rdot, Q_alpha, Q_omega)",
    )
    P_scale: float = Field(10.0, gt=0, description="terminal weight P = P_scale * Q")
    R_diag: Vec12 = Field(default=[1.0] * 12, description="input weight diag(R) (1/N^2)")
    friction_mu: float = Field(0.6, gt=0, description="friction coefficient of the linearized cone")
    f_max_N: float = Field(250.0, gt=0, description="upper bound on each normal force (N)")
    qp_solver: Literal["daqp", "piqp", "clarabel"] = Field("daqp", description="QP backend")
    position_reference: Literal["absolute", "reanchored"] = Field(
        "absolute",
        description="absolute: the paper's reference r_0 + (v t, 0) with Q on x, y; "
        "reanchored: the x, y reference is re-anchored to the current COM at every sample (the "
        "MPC tracks velocity; the closed loop is translation invariant and the robust law acts "
        "on translation-invariant coordinates, robustgait.model.invariance)",
    )

    @field_validator("Q_diag", "R_diag")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        if min(v) <= 0:
            raise ValueError("all entries must be positive")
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


class Scenario(_Frozen):
    """A disturbance scenario for ``robustgait validate`` (a named table ``[scenarios.NAME]``).

    ``none``: no disturbance. ``push``: a half-sine force on the COM along ``axis`` with peak
    ``peak_N`` from ``start_s`` to ``end_s``. ``random_force``: a seeded, smooth random force in
    the horizontal plane with magnitude at most ``max_N`` and correlation time
    ``correlation_time_s``. The full-order plant also honours ``terrain`` and ``payload_kg``.
    """

    kind: Literal["none", "push", "random_force"]
    duration_s: float = Field(10.0, gt=0, le=600, description="simulated time (s)")
    axis: Literal["x", "y"] = Field("y", description="push direction (world axes)")
    peak_N: float = Field(0.0, ge=0, description="peak of the half-sine push (N)")
    start_s: float = Field(5.0, ge=0, description="push start (s)")
    end_s: float = Field(7.0, gt=0, description="push end (s)")
    max_N: float = Field(0.0, ge=0, description="largest random-force magnitude (N)")
    correlation_time_s: float = Field(0.5, gt=0, description="random-force correlation time (s)")
    seed: int = Field(0, ge=0, description="seed of the random force and of the terrain")
    payload_kg: float = Field(0.0, ge=0, description="payload fixed to the trunk (kg), A1 only")
    terrain: bool = Field(False, description="rough terrain of random blocks, A1 only")
    terrain_block_height_m: float = Field(0.05, gt=0, description="block height (m)")
    terrain_length_m: float = Field(30.0, gt=0, description="terrain length (m)")
    force_start_s: float | None = Field(
        None,
        ge=0,
        description="no disturbance force acts before this time (s); default (unset): when "
        "every controller is fully on, a1.law_start_s + a1.law_ramp_s on the A1 and 0 on the "
        "template (its robust law is on from t = 0); issue 8, trap 26",
    )

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        for name in sorted(self.model_fields_set):
            kinds = _KIND_FIELDS.get(name)
            # a dumped spec repeats every default: only a value that would act is refused
            changed = getattr(self, name) != type(self).model_fields[name].default
            if kinds is not None and self.kind not in kinds and changed:
                hint = _RIGHT_FIELD.get((self.kind, name), "remove it")
                raise ValueError(f"'{name}' does not apply to a {self.kind} scenario; {hint}")
        if self.kind == "push":
            if self.end_s <= self.start_s:
                raise ValueError(f"push starts at {self.start_s} s but ends at {self.end_s} s")
            if self.end_s > self.duration_s:
                raise ValueError(
                    f"push ends at {self.end_s} s after the run ends ({self.duration_s} s)"
                )
        if self.kind == "random_force" and self.max_N <= 0:
            raise ValueError("random_force needs max_N > 0")
        return self


# Fields that only some scenario kinds read (all others apply to every kind); a value other
# than the default on another kind would be silently ignored, so the spec refuses it (issue 7).
_KIND_FIELDS: dict[str, tuple[str, ...]] = {
    "axis": ("push",),
    "peak_N": ("push",),
    "start_s": ("push",),
    "end_s": ("push",),
    "max_N": ("random_force",),
    "correlation_time_s": ("random_force",),
}
_RIGHT_FIELD: dict[tuple[str, str], str] = {
    ("random_force", "peak_N"): "the random force's magnitude is max_N",
    ("push", "max_N"): "the push's magnitude is peak_N",
    ("random_force", "start_s"): "the force's start time is force_start_s",
    ("none", "start_s"): "the force's start time is force_start_s",
}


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
    recovery_band_m: float = Field(0.05, gt=0, description="|y error| band for recovery (m)")
    reanchor_xy: bool = Field(
        False, description="A1: re-anchor the x, y reference to the measured COM (trap 18)"
    )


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


class GaitSpec(_Frozen):
    """A whole gait spec: what every stage reads."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="artifact folder name")
    robot: Robot = Robot()
    gait: Gait = Gait()
    mpc: MPC = MPC()
    plant: Plant = Plant()
    orbit: Orbit = Orbit()
    linearize: Linearize = Linearize()
    floquet: Floquet = Floquet()
    synth: Synth = Synth()
    scenarios: dict[str, Scenario] = Field(default_factory=dict)
    failure: Failure = Failure()
    validate_: Validate = Field(Validate(), alias="validate")
    wbc: WBC = WBC()
    a1: A1Loop = A1Loop()

    @model_validator(mode="after")
    def _cross_checks(self) -> GaitSpec:
        M = self.gait.period_samples
        if self.floquet.vertices != "all":
            bad = [k for k in self.floquet.vertices if not 0 <= k < M]
            if bad:
                raise ValueError(
                    f"floquet.vertices {bad} outside 0..{M - 1} (gait.period_samples = {M})"
                )
            if not self.floquet.vertices:
                raise ValueError("floquet.vertices must name at least one sample")
        if self.mpc.horizon >= M // 2:
            raise ValueError(f"mpc.horizon must be shorter than one step ({M // 2} samples)")
        return self

    # --- derived quantities -------------------------------------------------------------
    @property
    def validation(self) -> Validate:
        return self.validate_

    def scenario(self, name: str) -> Scenario:
        if name not in self.scenarios:
            known = ", ".join(sorted(self.scenarios)) or "none defined"
            raise SpecError(
                f"unknown scenario '{name}' (spec has: {known}); add a [scenarios.{name}] table"
            )
        return self.scenarios[name]

    def vertex_indices(self) -> list[int]:
        M = self.gait.period_samples
        return list(range(M)) if self.floquet.vertices == "all" else list(self.floquet.vertices)


# ---------------------------------------------------------------------------------------
def _format_error(err: ValidationError, source: str) -> str:
    e = err.errors()[0]
    loc = ".".join(str(p) for p in e["loc"]) or "spec"
    if e["type"] == "extra_forbidden":
        return f"{source}: unknown field '{loc}'; remove it or check its spelling"
    if e["type"] == "missing":
        return f"{source}: missing field '{loc}'; add it"
    msg = e["msg"].removeprefix("Value error, ")
    return f"{source}: field '{loc}': {msg}"


def _parse_value(text: str) -> Any:
    """Parse the right-hand side of ``--set key=value`` as a TOML value (bare strings allowed)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``dotted.key=value`` overrides to a raw spec dictionary (copy)."""
    out = json.loads(json.dumps(data))
    for item in overrides:
        if "=" not in item:
            raise SpecError(f"--set '{item}': expected dotted.key=value, e.g. gait.speed_mps=0.3")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SpecError(f"--set '{item}': '{p}' is not a table")
        node[parts[-1]] = _parse_value(value.strip())
    return out


def load_spec(path: str | Path, overrides: list[str] | None = None) -> GaitSpec:
    """Read a TOML gait spec, apply overrides and validate; raise :class:`SpecError`."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"{p}: no such gait spec; pass a TOML file such as gaits/trot_0p5.toml")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"{p}: not valid TOML ({exc}); fix the syntax") from None
    data = apply_overrides(data, overrides or [])
    try:
        return GaitSpec.model_validate(data)
    except ValidationError as err:
        raise SpecError(_format_error(err, str(p))) from None


# The spec sections each stage reads, itself and upstream: an artifact records the hash of
# these only, so changing e.g. synth.W_v makes synth.h5 stale but not gait.h5, and adding a
# scenario makes nothing stale.
_GAIT_SECTIONS = ("name", "robot", "gait", "mpc", "plant", "orbit")
STAGE_SECTIONS: dict[str, tuple[str, ...]] = {
    "gait": _GAIT_SECTIONS,
    "linearize": (*_GAIT_SECTIONS, "linearize"),
    "floquet": (*_GAIT_SECTIONS, "linearize", "floquet"),
    "synth": (*_GAIT_SECTIONS, "linearize", "floquet", "synth"),
}


def canonical_json(spec: GaitSpec, stage: str | None = None) -> str:
    """The resolved spec as canonical JSON: sorted keys, no whitespace.

    With ``stage``, only the sections that stage depends on (:data:`STAGE_SECTIONS`; all of
    them for stages not listed, such as validate).
    """
    data = spec.model_dump(mode="json", by_alias=True)
    if stage in STAGE_SECTIONS:
        data = {k: v for k, v in data.items() if k in STAGE_SECTIONS[stage]}
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def spec_sha256(spec: GaitSpec, stage: str | None = None) -> str:
    return hashlib.sha256(canonical_json(spec, stage).encode()).hexdigest()
