"""QP whole-body controller of the A1 (paper §V, eq. 31–33).

At every 1 ms step the controller solves, over joint torques τ (12), ground-reaction forces f of
the stance feet (3 each, world axes, acting on the robot) and the output defect δ,

.. math::

    \\min_{\\tau, f, \\delta}\\; \\tfrac{\\gamma_1}{2}\\|\\tau\\|^2
        + \\tfrac{\\gamma_2}{2}\\|f - f_{des}\\|^2 + \\tfrac{\\gamma_3}{2}\\|\\delta\\|^2

subject to

* output dynamics (eq. 32–33):
  :math:`\\ddot h = \\ddot h_{des} - K_P \\tilde h - K_D \\dot{\\tilde h} + \\delta`
  with :math:`\\tilde h = h - h_{des}`;
* no slip at the stance feet: :math:`J_c \\ddot q + \\dot J_c \\dot q = 0`;
* :math:`|\\tau_i| \\le \\tau_{max}`, the linearized friction cone
  :math:`|f_x|, |f_y| \\le \\mu/\\sqrt 2\\, f_z`, :math:`0 \\le f_z \\le f_{max}`;

where the accelerations are affine in (τ, f) through eq. (31) solved for q̈,
:math:`\\ddot q = D^{-1}(S^\\top \\tau + J_c^\\top f - F)`, with D, F from MuJoCo (``qM`` factor,
``qfrc_bias - qfrc_passive``). The outputs h are the base position (COM or trunk origin, world),
the base orientation (rotation-vector error of the trunk frame, world axes; targets given as
roll, pitch, yaw, Z-Y-X) and the swing-foot positions (foot-sphere centres, world).

Timing (DESIGN trap 14): call :meth:`WholeBodyController.step` between ``mj_step1`` and
``mj_step2`` (or use :meth:`WholeBodyController.advance`), and read contact forces after
``mj_step2``.

Speed (issue 9): the QP is built in place by MuJoCo's Jacobians and two compiled kernels
(:mod:`.wbc_kernels`, the arithmetic of the numpy it replaced), and solved first by a
certified KKT fast path: one Cholesky solve on the previous working set, accepted only when
the KKT conditions prove it optimal, else daqp (``_DaqpBackend``). On flat ground the working
set is empty and the fast path solves every step; the two agree to ~1e-12
(``tests/test_wbc_kkt.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from robustgait.control.wbc_kernels import (
    KKT_OK,
    assemble_qp,
    kkt_solve,
    output_rows,
    solution_parts,
    warm_up,
)
from robustgait.errors import UserError
from robustgait.model.a1_names import JOINT_NAMES, LEGS

__all__ = [
    "BACKENDS",
    "WBCConfigError",
    "WBCOutput",
    "WBCParams",
    "WBCStatus",
    "WBCTargets",
    "WholeBodyController",
    "rpy_from_matrix",
    "matrix_from_rpy",
]

BACKENDS: tuple[str, ...] = ("daqp", "piqp")
# Certificate of the KKT fast path (``_DaqpBackend``); each far inside daqp's own primal
# tolerance (1e-6) so that an accepted point is as optimal as daqp's.
KKT_PRIMAL_TOL = 1e-9  # N m, N: bounds and cone rows of the accepted point
KKT_DUAL_TOL = 1e-9  # sign of the working set's multipliers (the cost's units, ~1e7 when active)
KKT_EQ_TOL = 1e-9  # m/s², rad/s²: the equality (dynamics, no-slip) and working rows
_KKT_TOL = np.array([KKT_PRIMAL_TOL, KKT_DUAL_TOL, KKT_EQ_TOL])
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
    mu : float
        Friction coefficient of the linearized cone |f_x|, |f_y| <= mu / sqrt(2) f_z.
    f_max_N : float
        Upper bound of each stance foot's normal force.
    tau_max_Nm : float
        Torque bound; the smaller of it and the model's actuator control range is used.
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
    tau_max_Nm: float = 33.5
    base_output: Literal["com", "trunk"] = "com"
    fallback: Literal["previous", "gravity"] = "previous"

    def __post_init__(self) -> None:
        for name in ("gamma_tau", "gamma_f", "gamma_delta", "mu", "f_max_N", "tau_max_Nm"):
            value = getattr(self, name)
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
        from a packed plan (:func:`robustgait.control.wbc_kernels.base_swing_targets`), and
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


def matrix_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (Z-Y-X, as the SRB template's α)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (Z-Y-X) of a rotation matrix; pitch in [-π/2, π/2]."""
    return np.array(
        [
            math.atan2(R[2, 1], R[2, 2]),
            math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]),
        ]
    )


@dataclass
class _Pattern:
    """Per-stance-pattern constants and work arrays of the QP.

    The QP is ``min ½xᵀHx + gᵀx`` s.t. ``A_eq x = b_eq`` (first ``n_eq`` rows of ``A``),
    ``G x <= 0`` (the friction-pyramid rows below them) and ``x_lo <= x <= x_hi``, with
    ``x = (τ, f_stance, δ)``. ``A`` has δ's ``-I`` block and the cone rows filled in once; each
    step only overwrites the (τ, f) columns of the equality rows, ``g`` and ``b_eq``.
    """

    stance: np.ndarray
    swing: np.ndarray
    n_h: int
    n_eq: int
    n_f: int
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b_eq: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    J: np.ndarray  # (n_eq, nv): output rows, then stance-foot rows
    X: np.ndarray  # J D⁻¹
    vec: np.ndarray  # (4, n_eq): rows J̇q̇, output targets h_des (first n_h), rates, ff accel.
    idx: np.ndarray  # int64 [feet_rows (12) | stance legs | swing legs | n_c] (wbc_kernels)
    f_slots: np.ndarray  # (n_f,) entries of the stance legs' forces in the (12,) force vector
    foot_offset: np.ndarray  # (4, 3) from the foot centre to the point used (stance: contact)
    J_base: np.ndarray | None = None  # J[0:3] (view; the COM Jacobian's rows)
    backend: _DaqpBackend | _PiqpBackend | None = None

    @property
    def jdq(self) -> np.ndarray:
        """J̇ q̇ of the output and stance-foot rows."""
        return self.vec[0]

    @property
    def h_des(self) -> np.ndarray:
        """Output targets minus the current outputs (n_h,)."""
        return self.vec[1, : self.n_h]

    @property
    def hd_des(self) -> np.ndarray:
        return self.vec[2, : self.n_h]

    @property
    def a_ff(self) -> np.ndarray:
        return self.vec[3, : self.n_h]

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def A_eq(self) -> np.ndarray:
        return self.A[: self.n_eq]

    @property
    def G(self) -> np.ndarray:
        return self.A[self.n_eq :]


class _DaqpBackend:
    """Dense DAQP workspace of one stance pattern, reused with ``update`` (working set kept),
    behind the certified KKT fast path.

    Fast path (``fast``): the QP is first solved on the working set of the previous solve of
    this pattern (its bounds fixed, its cone rows held as equalities) by one Cholesky solve
    of the KKT system (:func:`~robustgait.control.wbc_kernels.kkt_solve`; H is diagonal), and
    that point is accepted only when the KKT conditions certify it optimal: every bound and
    cone row holds to :data:`KKT_PRIMAL_TOL`, the equality and working rows to
    :data:`KKT_EQ_TOL`, and the multipliers of the working set have the right sign to
    :data:`KKT_DUAL_TOL`. The QP is strictly convex, so a certified point is its unique
    optimum (up to those tolerances), the one daqp would return. Otherwise daqp solves it as
    before and its active set becomes the next guess.
    """

    def __init__(self, pat: _Pattern) -> None:
        import daqp

        self._daqp = daqp
        n, n_eq, n_g = pat.n, pat.n_eq, pat.G.shape[0]
        self._n, self._n_eq = n, n_eq
        self._bu = np.concatenate([pat.x_hi, np.zeros(n_eq + n_g)])
        self._bl = np.concatenate([pat.x_lo, np.zeros(n_eq), np.full(n_g, -np.inf)])
        self._sense = np.zeros(n + n_eq + n_g, dtype=np.int32)
        self._sense[n : n + n_eq] = 5  # equality rows
        self._eq = slice(n, n + n_eq)
        self._model: object | None = None
        self._Hd = np.ascontiguousarray(np.diag(pat.H))
        self._ws = np.zeros(n + n_g, dtype=np.int8)  # working set guess (kkt_solve's layout)
        self._x = np.zeros(n)
        self._lam = np.zeros(n_eq + n_g)

    def solve(self, pat: _Pattern, fast: bool) -> tuple[np.ndarray | None, int, bool]:
        """(x or None, daqp iterations, whether the certified fast path solved it)."""
        if fast:
            code = kkt_solve(
                self._Hd, pat.g, pat.A, pat.b_eq, pat.x_lo, pat.x_hi, self._n_eq, self._ws,
                _KKT_TOL, self._x, self._lam,
            )  # fmt: skip
            if code == KKT_OK:
                return self._x, 0, True
        self._bu[self._eq] = pat.b_eq
        self._bl[self._eq] = pat.b_eq
        if self._model is None:
            self._model = self._daqp.Model()
            flag, _ = self._model.setup(pat.H, pat.g, pat.A, self._bu, self._bl, self._sense)
            if flag < 0:
                self._model = None
                return None, 0, False
        elif self._model.update(f=pat.g, A=pat.A, bupper=self._bu, blower=self._bl) < 0:
            self._model = None
            return None, 0, False
        x, _, exitflag, info = self._model.solve()
        if exitflag < 1:
            self._model = None  # the next solve starts from a clean workspace
            return None, int(info.get("iterations", 0)), False
        # daqp's multipliers: > 0 at an upper bound (or an active cone row), < 0 at a lower
        lam = info["lam"]
        n = self._n
        np.sign(lam[:n], out=self._ws[:n], casting="unsafe")
        np.not_equal(lam[n + self._n_eq :], 0.0, out=self._ws[n:], casting="unsafe")
        return np.asarray(x, dtype=float), int(info["iterations"]), False


class _PiqpBackend:
    """Dense PIQP (interior point) of one stance pattern; missing bounds are ±inf (facts §13)."""

    def __init__(self, pat: _Pattern) -> None:
        import piqp

        self._piqp = piqp
        self._solver: object | None = None

    def solve(self, pat: _Pattern, fast: bool) -> tuple[np.ndarray | None, int, bool]:
        """(x or None, PIQP iterations, False): no fast path (PIQP is not exact)."""
        piqp = self._piqp
        A_eq = np.asfortranarray(pat.A_eq)
        if self._solver is None:
            solver = piqp.DenseSolver()
            solver.settings.verbose = False
            n_g = pat.G.shape[0]
            solver.setup(
                np.asfortranarray(pat.H),
                pat.g,
                A_eq,
                pat.b_eq,
                np.asfortranarray(pat.G),
                np.full(n_g, -np.inf),
                np.zeros(n_g),
                pat.x_lo,
                pat.x_hi,
            )
            self._solver = solver
        else:
            self._solver.update(c=pat.g, A=A_eq, b=pat.b_eq)
        status = self._solver.solve()
        n_iter = int(self._solver.result.info.iter)
        if status != piqp.PIQP_SOLVED:
            self._solver = None
            return None, n_iter, False
        return np.array(self._solver.result.x, dtype=float), n_iter, False


class WholeBodyController:
    """QP whole-body controller of eq. (33) on the project's A1 model.

    Parameters
    ----------
    model : mujoco.MjModel
        A scene from :func:`robustgait.sim.a1.load_model` (free-floating A1, 12 motors, gear 1).
    params : WBCParams, optional
        Weights, gains and limits (paper defaults).
    backend : {"daqp", "piqp"}
        Dense QP solver; daqp (active set, exact) is the default.

    Attributes
    ----------
    n_steps, n_failures : int
        Steps taken and failed solves (handled by the fallback of ``params.fallback``).
    kkt_fast_path : bool
        With daqp (the default): try the certified KKT solve on the previous working set
        before daqp (see ``_DaqpBackend``); ``n_fast`` counts the steps it solved.
    diagnostics : bool
        Whether each step also computes q̈ and the no-slip residual of its solution (on by
        default; the layered loop turns it off for campaigns).
    mass_kg : float
        Robot mass (the trunk's subtree, payload included).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        params: WBCParams | None = None,
        backend: str = "daqp",
    ) -> None:
        if backend not in BACKENDS:
            raise WBCConfigError(f"backend must be one of {BACKENDS} (got {backend!r})")
        self.model = model
        self.params = WBCParams() if params is None else params
        self.backend = backend
        self._check_model(model)
        name2id = mujoco.mj_name2id
        self._trunk = name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._calf = [name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_calf") for leg in LEGS]
        self._site = [name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEGS]
        foot_geom = name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "FR_foot")
        self.foot_radius_m = float(model.geom_size[foot_geom, 0])
        self.mass_kg = float(model.body_subtreemass[self._trunk])
        self.gravity = np.array(model.opt.gravity, dtype=float)
        ctrl_max = np.minimum(-model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1])
        self.tau_max_Nm = np.minimum(self.params.tau_max_Nm, ctrl_max)
        self.n_steps = 0
        self.n_failures = 0
        self.n_fast = 0
        self.kkt_fast_path = backend == "daqp"
        self.diagnostics = True
        self._patterns: dict[bytes, _Pattern] = {}
        self._last_tau: np.ndarray | None = None
        self._down = np.array([0.0, 0.0, self.foot_radius_m])
        self._site_ids = np.array(self._site)
        # Jacobians of the four foot points (jac[0]) and their time derivatives (jac[1])
        self._jac = np.zeros((2, N_LEGS * 3, model.nv))
        self._jf, self._jdf = self._jac[0], self._jac[1]
        self._pts = np.zeros((N_LEGS, 3))  # the foot points (centre or contact point)
        self._F = np.zeros(model.nv)  # F = qfrc_bias - qfrc_passive of the last build
        self._com = self.params.base_output == "com"
        p = self.params
        self._prm = np.array([p.kp, p.kd, p.gamma_f, 1.0 if self._com else 0.0])
        first = int(self._site_ids[0])  # a slice of site_xpos is a view, a fancy index a copy
        contiguous = np.array_equal(self._site_ids, first + np.arange(N_LEGS))
        self._site_slice = slice(first, first + N_LEGS) if contiguous else None
        self._vdata: mujoco.MjData | None = None  # the MjData whose views _views holds
        self._v: tuple[np.ndarray, ...] = ()
        warm_up()
        self._jac_args = [
            (self._jf[3 * i : 3 * i + 3], self._jdf[3 * i : 3 * i + 3], self._pts[i], self._calf[i])
            for i in range(N_LEGS)
        ]

    def _views(self, data: mujoco.MjData) -> tuple[np.ndarray, ...]:
        """Views of the MjData arrays a build reads, made once per MjData (each attribute read
        of MjData makes a new numpy wrapper, ≈ 0.15 µs): qvel, the foot sites' positions (None
        if their ids are not contiguous), the base output's position, the trunk's quaternion
        and rotation matrix, qfrc_bias, qfrc_passive. MjData never reallocates its arrays."""
        if data is not self._vdata:
            tr = self._trunk
            base = data.subtree_com if self._com else data.xpos
            sites = None if self._site_slice is None else data.site_xpos[self._site_slice]
            self._v = (
                data.qvel, sites, base[tr], data.xquat[tr], data.xmat[tr], data.qfrc_bias,
                data.qfrc_passive,
            )  # fmt: skip
            self._vdata = data
        return self._v

    @staticmethod
    def _check_model(model: mujoco.MjModel) -> None:
        if model.nv != 18 or model.nu != N_JOINTS:
            raise WBCConfigError(
                f"model must be the free-floating A1 (nv = 18, nu = 12; got nv = {model.nv}, "
                f"nu = {model.nu}); build it with robustgait.sim.a1.load_model"
            )
        for i, name in enumerate(JOINT_NAMES):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            ok = (
                jid >= 0
                and model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
                and model.actuator_trnid[i, 0] == jid
                and model.jnt_dofadr[jid] == 6 + i
                and model.actuator_gear[i, 0] == 1.0
            )
            if not ok:
                raise WBCConfigError(
                    f"actuator {i} must drive {name} (dof {6 + i}) with gear 1; build the model "
                    "with robustgait.sim.a1.load_model"
                )

    # ------------------------------------------------------------------ setup per stance pattern
    def _new_backend(self, pat: _Pattern) -> _DaqpBackend | _PiqpBackend:
        return _DaqpBackend(pat) if self.backend == "daqp" else _PiqpBackend(pat)

    def _pattern(self, stance: np.ndarray) -> _Pattern:
        key = stance.tobytes()
        pat = self._patterns.get(key)
        if pat is not None:
            return pat
        p, nv = self.params, self.model.nv
        st = np.flatnonzero(stance)
        sw = np.flatnonzero(~stance)
        n_c, n_s = len(st), len(sw)
        n_h = 6 + 3 * n_s
        n_f = 3 * n_c
        n_eq = n_h + n_f
        n = N_JOINTS + n_f + n_h
        H = np.diag(
            np.concatenate(
                [
                    np.full(N_JOINTS, p.gamma_tau),
                    np.full(n_f, p.gamma_f),
                    np.full(n_h, p.gamma_delta),
                ]
            )
        )
        x_lo = np.full(n, -np.inf)
        x_hi = np.full(n, np.inf)
        x_lo[:N_JOINTS] = -self.tau_max_Nm
        x_hi[:N_JOINTS] = self.tau_max_Nm
        fz = N_JOINTS + 3 * np.arange(n_c) + 2
        x_lo[fz] = 0.0
        x_hi[fz] = p.f_max_N
        A = np.zeros((n_eq + 4 * n_c, n))
        A[:n_h, N_JOINTS + n_f :] = -np.eye(n_h)  # output rows: ... - δ = b
        # Linearized friction cone, 4 rows per stance foot: ±f_x − c f_z <= 0, ±f_y − c f_z <= 0.
        c = p.mu / math.sqrt(2.0)
        for k in range(n_c):
            col = N_JOINTS + 3 * k
            for r, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
                A[n_eq + 4 * k + r, col + axis] = sign
                A[n_eq + 4 * k + r, col + 2] = -c
        pat = _Pattern(
            stance=st,
            swing=sw,
            n_h=n_h,
            n_eq=n_eq,
            n_f=n_f,
            H=H,
            g=np.zeros(n),
            A=A,
            b_eq=np.zeros(n_eq),
            x_lo=x_lo,
            x_hi=x_hi,
            J=np.zeros((n_eq, nv)),
            X=np.zeros((n_eq, nv)),
            vec=np.zeros((4, n_eq)),
            idx=np.concatenate(
                [(3 * np.concatenate([sw, st])[:, None] + np.arange(3)).ravel(), st, sw, [n_c]]
            ).astype(np.int64),
            f_slots=(3 * st[:, None] + np.arange(3)).ravel(),
            foot_offset=np.where(stance[:, None], self._down, 0.0),
        )
        pat.J_base = pat.J[0:3]
        if p.base_output == "trunk":  # free joint: qvel[0:3] is the trunk origin's velocity
            pat.J[0:3, 0:3] = np.eye(3)
        pat.backend = self._new_backend(pat)
        self._patterns[key] = pat
        return pat

    # ------------------------------------------------------------------ the step
    def base_position(self, data: mujoco.MjData) -> np.ndarray:
        """Current base position output (COM or trunk origin, world, m)."""
        if self.params.base_output == "com":
            return data.subtree_com[self._trunk].copy()
        return data.xpos[self._trunk].copy()

    def hold_targets(self, data: mujoco.MjData) -> WBCTargets:
        """Targets that hold the current pose: all feet in stance, f_des = m g / 4 each."""
        R = data.xmat[self._trunk].reshape(3, 3)
        f_des = np.zeros((N_LEGS, 3))
        f_des[:, 2] = -self.mass_kg * self.gravity[2] / N_LEGS
        return WBCTargets(
            stance=np.ones(N_LEGS, dtype=bool),
            f_des=f_des,
            base_pos=self.base_position(data),
            base_rpy=rpy_from_matrix(R),
            swing_pos=data.site_xpos[self._site].copy(),
        )

    def _build(self, data: mujoco.MjData, targets: WBCTargets, pat: _Pattern) -> np.ndarray:
        """Fill the pattern's QP arrays for the current state; returns F = bias − passive.

        Structured and in place: the constant blocks (δ's −I, the cone rows, the zero columns of
        the orientation rows) were written when the pattern was made; here only the Jacobians,
        the elimination of q̈ and the right-hand sides change (two compiled kernels around
        MuJoCo's Jacobians and ``mj_solveM``, :mod:`.wbc_kernels`).
        """
        m = self.model
        qvel, sites, base_now, quat, xmat, bias, passive = self._views(data)
        # Feet (swing: sphere centres; stance: the contact point one radius below, fixed to
        # the calf). MuJoCo has no batched point Jacobian: one call per leg, nothing else.
        if sites is None:
            sites = data.site_xpos[self._site_ids]
        np.subtract(sites, pat.foot_offset, out=self._pts)
        for jac, jac_dot, point, calf in self._jac_args:
            mujoco.mj_jac(m, data, jac, None, point, calf)
            mujoco.mj_jacDot(m, data, jac_dot, None, point, calf)
        # Base position (rows 0:3; COM or the trunk origin, set up with the pattern) and
        # orientation (rows 3:6): world angular velocity ω = R ω_body, so ω̇ = R ω̇_body and
        # J̇q̇ = 0 (DESIGN trap 15).
        J = pat.J
        if self._com:
            mujoco.mj_jacSubtreeCom(m, data, pat.J_base, self._trunk)
        output_rows(
            self._jac, qvel, pat.idx, J, pat.vec, targets.base_buffer, targets.swing_buffer,
            base_now, quat, xmat, self._pts,
        )  # fmt: skip
        # Eliminate q̈ = D⁻¹(Sᵀτ + J_cᵀf − F) (eq. 31): X = J D⁻¹ from MuJoCo's sparse factor;
        # rows J q̈ + J̇q̇ = [ḧ_des − K_P h̃ − K_D h̃̇ + δ ; 0] (eq. 33), h̃ = h − h_des.
        mujoco.mj_solveM(m, data, pat.X, J)
        assemble_qp(
            J, pat.X, bias, passive, self._F, qvel, pat.vec, self.gravity, self._prm, pat.idx,
            pat.A, pat.b_eq, pat.g, targets.f_des,
        )  # fmt: skip
        return self._F

    def step(self, data: mujoco.MjData, targets: WBCTargets) -> WBCOutput:
        """Solve the WBC QP (eq. 33) for the current state; call between mj_step1 and mj_step2.

        Never raises on a failed solve: the fallback of ``params.fallback`` is applied, counted
        in ``n_failures`` and reported in ``status``.
        """
        t0 = time.perf_counter()
        pat = self._patterns.get(targets.stance.tobytes())
        if pat is None:
            pat = self._pattern(targets.stance)
        F = self._build(data, targets, pat)
        t1 = time.perf_counter()
        try:
            x, n_iter, fast = pat.backend.solve(pat, self.kkt_fast_path)
        except Exception:  # noqa: BLE001 - a solver error must never stop the simulation
            x, n_iter, fast = None, 0, False
            pat.backend = self._new_backend(pat)
        t2 = time.perf_counter()
        self.n_steps += 1

        tau, f = np.empty(N_JOINTS), np.empty((N_LEGS, 3))
        # |δ|, NaN if x has a non-finite entry (then tau, f are not written)
        delta_norm = math.nan if x is None else solution_parts(x, pat.idx, tau, f)
        if delta_norm == delta_norm:
            status = WBCStatus.SOLVED
            self._last_tau = tau
            self.n_fast += fast
        else:
            self.n_failures += 1
            f_st = targets.f_des[pat.stance].ravel()
            f.fill(0.0)
            f.reshape(-1)[pat.f_slots] = f_st
            if self.params.fallback == "previous" and self._last_tau is not None:
                tau = self._last_tau.copy()
                status = WBCStatus.FALLBACK_PREVIOUS
            else:
                # Static compensation: joint rows of eq. (31) with q̈ = 0 and f = f_des.
                Jc = pat.J[pat.n_h :]
                tau = np.clip(F[6:] - Jc[:, 6:].T @ f_st, -self.tau_max_Nm, self.tau_max_Nm)
                status = WBCStatus.FALLBACK_GRAVITY
        qacc, noslip_res = None, math.nan
        if self.diagnostics:
            qacc, noslip_res = self._diagnostics(data, pat, tau, f, F)
        return WBCOutput(
            tau, f, delta_norm, status, t2 - t1, t1 - t0, noslip_res, qacc, n_iter, fast
        )

    def _diagnostics(
        self, data: mujoco.MjData, pat: _Pattern, tau: np.ndarray, f: np.ndarray, F: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """q̈ of eq. (31) for (τ, f) and the no-slip residual max |J_c q̈ + J̇_c q̇|."""
        Jc = pat.J[pat.n_h :]
        gen = Jc.T @ f.reshape(-1)[pat.f_slots] - F
        gen[6:] += tau
        qacc = np.empty((1, self.model.nv))
        mujoco.mj_solveM(self.model, data, qacc, gen.reshape(1, -1))
        qacc = qacc.ravel()
        noslip = Jc @ qacc + pat.jdq[pat.n_h :]
        return qacc, float(np.abs(noslip).max()) if noslip.size else 0.0

    def qp_arrays(self, stance: np.ndarray) -> tuple[np.ndarray, ...] | None:
        """Copies of the dense daqp problem last built for a stance pattern: ``(H, g, A,
        bupper, blower, sense)`` (rows of A: equalities then cone rows; bounds first), for
        benchmarks against a plain solver call; None before the pattern's first daqp step."""
        pat = self._patterns.get(np.asarray(stance, dtype=bool).tobytes())
        if pat is None or not isinstance(pat.backend, _DaqpBackend):
            return None
        b = pat.backend
        bu, bl = b._bu.copy(), b._bl.copy()
        bu[b._eq] = bl[b._eq] = pat.b_eq  # the fast path leaves daqp's bounds as they were
        return tuple(a.copy() for a in (pat.H, pat.g, pat.A)) + (bu, bl, b._sense.copy())

    def advance(self, data: mujoco.MjData, targets: WBCTargets) -> WBCOutput:
        """One simulation step with the WBC in the loop (DESIGN trap 14).

        ``mj_step1`` (kinematics, D, F of the current state), :meth:`step`, write ``ctrl``,
        ``mj_step2`` (constraint forces, integration). Contact forces read afterwards belong to
        this step.
        """
        mujoco.mj_step1(self.model, data)
        out = self.step(data, targets)
        data.ctrl[:] = out.tau
        mujoco.mj_step2(self.model, data)
        return out
