"""The WBC's records: parameters (eq. 33's weights, gains, limits), targets, status, output.

The controller (:mod:`robustgait.control.wbc.controller`) takes :class:`WBCParams` once and a
:class:`WBCTargets` at every 1 ms step, and returns a :class:`WBCOutput`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from robustgait.errors import UserError
from robustgait.model.friction import PAPER_FACES, FrictionCone

__all__ = ["N_JOINTS", "N_LEGS", "WBCConfigError", "WBCOutput", "WBCParams", "WBCStatus",
           "WBCTargets"]  # fmt: skip

N_JOINTS = 12
N_LEGS = 4


class WBCConfigError(UserError, ValueError):
    """Bad WBC parameter, target or model (the message names the field and the fix)."""


class WBCStatus:
    """Named outcomes of one WBC step (a step never raises on a failed solve)."""

    SOLVED = "solved"
    FALLBACK_PREVIOUS = "fallback_previous"  # QP failed: previous step's torques reused
    FALLBACK_GRAVITY = "fallback_gravity"  # QP failed: static gravity/f_des compensation

    FALLBACKS = frozenset({FALLBACK_PREVIOUS, FALLBACK_GRAVITY})


@dataclass(frozen=True)
class WBCParams:
    """Weights, gains and limits of the WBC QP (eq. 33; paper §VI-A values as defaults).

    Attributes
    ----------
    gamma_tau, gamma_f, gamma_delta : float
        γ₁ (torques, 1/(N m)²), γ₂ (force tracking, 1/N²), γ₃ (output defect, s⁴/m²).
    kp, kd : float
        K_P (1/s²) and K_D (1/s) of the output dynamics, the same for every output.
    mu, friction_faces : float, int
        The MPC's friction cone: the polygon of ``friction_faces`` faces inscribed in the cone
        of ``mu`` (:class:`~robustgait.model.friction.FrictionCone`; 4: the paper's
        |f_x|, |f_y| <= mu / sqrt(2) f_z).
    f_max_N : float
        Upper bound of each stance foot's normal force.
    tau_max_Nm : float or None
        Torque bound; the smaller of it and the model's actuator control range is used. None
        (default): the control range alone, which the scene sets to each joint's effective
        torque limit (:mod:`robustgait.sim.robot.canonical`; 33.5 N m on the A1).
    base_output : {"com", "trunk"}
        Base position output: the whole-robot COM (as the SRB template's r) or the trunk origin.
    fallback : {"previous", "gravity"}
        What a failed solve applies: the last solved torques (gravity compensation if there is
        none yet), or always the static compensation ``tau = F_j - J_c,j^T f_des``.
    """

    gamma_tau: float = 1.0
    gamma_f: float = 1e4
    gamma_delta: float = 1e6
    kp: float = 400.0
    kd: float = 40.0
    mu: float = 0.6
    f_max_N: float = 250.0
    tau_max_Nm: float | None = None
    base_output: Literal["com", "trunk"] = "com"
    fallback: Literal["previous", "gravity"] = "previous"
    friction_faces: int = PAPER_FACES

    @property
    def cone(self) -> FrictionCone:
        return FrictionCone(self.mu, self.friction_faces)

    def __post_init__(self) -> None:
        for name in ("gamma_tau", "gamma_f", "gamma_delta", "mu", "f_max_N", "tau_max_Nm"):
            value = getattr(self, name)
            if value is None and name == "tau_max_Nm":
                continue
            if not (math.isfinite(value) and value > 0):
                raise WBCConfigError(f"{name} must be finite and > 0 (got {value})")
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise WBCConfigError(f"{name} must be finite and >= 0 (got {value})")
        if self.base_output not in ("com", "trunk"):
            raise WBCConfigError(f"base_output must be 'com' or 'trunk' (got {self.base_output!r})")
        if self.fallback not in ("previous", "gravity"):
            raise WBCConfigError(
                f"fallback must be 'previous' or 'gravity' (got {self.fallback!r})"
            )


def _vec(value: object, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise WBCConfigError(f"{name} must have shape {shape} (got {arr.shape})")
    if not np.all(np.isfinite(arr)):
        raise WBCConfigError(f"{name} must be finite (got {arr})")
    return arr


_BASE_FIELDS = ("base_pos", "base_vel", "base_acc", "base_rpy", "base_omega", "base_omega_dot")
_ZERO3 = (0.0, 0.0, 0.0)
_ZERO43 = ((0.0,) * 3,) * 4


@dataclass(frozen=True)
class WBCTargets:
    """Targets of one WBC step (world frame, SI).

    Attributes
    ----------
    stance : (4,) bool
        Stance mask in ``LEGS`` order (FR, FL, RR, RL).
    f_des : (4, 3)
        Desired ground-reaction forces on the robot, N (rows of swing legs are ignored).
    base_pos, base_vel, base_acc : (3,)
        Base position target (COM or trunk, per ``WBCParams.base_output``) and its derivatives.
    base_rpy : (3,)
        Trunk roll, pitch, yaw target (Z-Y-X), rad.
    base_omega, base_omega_dot : (3,)
        Trunk angular velocity (rad/s) and acceleration (rad/s²) targets in world axes.
    swing_pos, swing_vel, swing_acc : (4, 3)
        Foot-centre targets of the swing legs (rows of stance legs are ignored).
    """

    stance: np.ndarray
    f_des: np.ndarray
    base_pos: np.ndarray
    base_rpy: np.ndarray
    base_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_omega_dot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    swing_pos: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    swing_vel: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    swing_acc: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))

    @classmethod
    def packed(cls) -> WBCTargets:
        """A zero record for a caller that updates targets in place at 1 kHz.

        Every record's six base fields are views of one (18,) array, ``base_buffer``, in the
        order pos, vel, acc, rpy, omega, omega_dot, and its swing fields are
        ``swing_buffer[0:3]`` of a (3, 4, 3) array, so a caller writes the base in one
        operation and each swing leg's (pos, vel, acc) in one (and the WBC passes two arrays to
        its compiled kernels instead of nine). A packed record also carries ``plan_buffer``
        (4, 18) and ``swing_plan`` (4, 8), work arrays for a caller that evaluates the targets
        from a packed plan (:func:`robustgait.control.swing.base_swing_targets`), and
        ``plan_key``, a two-element list the caller may use to remember what they hold.
        """
        z = np.zeros(3)
        tg = cls(np.zeros(N_LEGS, bool), np.zeros((N_LEGS, 3)), z, z)
        object.__setattr__(tg, "plan_buffer", np.zeros((4, 18)))
        object.__setattr__(tg, "swing_plan", np.full((N_LEGS, 8), np.nan))
        object.__setattr__(tg, "plan_key", [None, None])
        return tg

    def __post_init__(self) -> None:
        stance = np.array(self.stance, dtype=bool)
        if stance.shape != (N_LEGS,):
            raise WBCConfigError(f"stance must have shape (4,) (got {stance.shape})")
        object.__setattr__(self, "stance", stance)
        buf, swing = np.empty(18), np.empty((3, N_LEGS, 3))
        for i, name in enumerate(_BASE_FIELDS):
            buf[3 * i : 3 * i + 3] = _vec(getattr(self, name), (3,), name)
            object.__setattr__(self, name, buf[3 * i : 3 * i + 3])
        object.__setattr__(self, "f_des", _vec(self.f_des, (N_LEGS, 3), "f_des"))
        for i, name in enumerate(("swing_pos", "swing_vel", "swing_acc")):
            swing[i] = _vec(getattr(self, name), (N_LEGS, 3), name)
            object.__setattr__(self, name, swing[i])
        object.__setattr__(self, "base_buffer", buf)
        object.__setattr__(self, "swing_buffer", swing)


@dataclass(frozen=True, init=False)
class WBCOutput:
    """Result of one WBC step.

    Attributes
    ----------
    tau : (12,) joint torques to apply, N m (joint order of ``JOINT_NAMES``).
    f : (4, 3) the QP's ground-reaction forces, N, zero rows for swing legs (on a fallback:
        ``f_des`` of the stance legs).
    delta_norm : Euclidean norm of the output defect δ (m/s², rad/s²; NaN on a fallback).
    status : one of :class:`WBCStatus`.
    solve_time_s, build_time_s : wall times of the QP solve and of building it.
    noslip_residual : max |J_c q̈ + J̇_c q̇| over stance-foot rows implied by (tau, f), m/s²
        (NaN with ``diagnostics`` off).
    qacc : (18,) generalized acceleration implied by (tau, f) through eq. (31) (None with
        ``diagnostics`` off).
    n_iter : daqp's (or PIQP's) iterations; 0 on the KKT fast path (the previous working set
        was certified optimal: no iteration needed) and on a fallback before any solver ran.
    fast_path : whether the certified KKT fast path solved this step (``WholeBodyController``:
        ``kkt_fast_path``; daqp solved it otherwise).
    """

    tau: np.ndarray
    f: np.ndarray
    delta_norm: float
    status: str
    solve_time_s: float
    build_time_s: float
    noslip_residual: float
    qacc: np.ndarray | None
    n_iter: int
    fast_path: bool = False

    def __init__(
        self,
        tau: np.ndarray,
        f: np.ndarray,
        delta_norm: float,
        status: str,
        solve_time_s: float,
        build_time_s: float,
        noslip_residual: float,
        qacc: np.ndarray | None,
        n_iter: int,
        fast_path: bool = False,
    ) -> None:
        # One write of the instance dict instead of the frozen dataclass's ten
        # object.__setattr__ calls (0.9 against 1.5 µs, once per 1 ms step); still frozen.
        object.__setattr__(
            self,
            "__dict__",
            {
                "tau": tau,
                "f": f,
                "delta_norm": delta_norm,
                "status": status,
                "solve_time_s": solve_time_s,
                "build_time_s": build_time_s,
                "noslip_residual": noslip_residual,
                "qacc": qacc,
                "n_iter": n_iter,
                "fast_path": fast_path,
            },
        )
