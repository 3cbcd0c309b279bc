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
* :math:`|\\tau_i| \\le \\tau_{max}`, the MPC's polygon friction cone
  (:mod:`robustgait.model.friction`; the paper's :math:`|f_x|, |f_y| \\le \\mu/\\sqrt 2\\, f_z`
  with 4 faces), :math:`0 \\le f_z \\le f_{max}`;

where the accelerations are affine in (τ, f) through eq. (31) solved for q̈,
:math:`\\ddot q = D^{-1}(S^\\top \\tau + J_c^\\top f - F)`, with D, F from MuJoCo (``qM`` factor,
``qfrc_bias - qfrc_passive``). The outputs h are the base position (COM or trunk origin, world),
the base orientation (rotation-vector error of the trunk frame, world axes; targets given as
roll, pitch, yaw, Z-Y-X) and the swing-foot positions (foot-sphere centres, world).

Timing (``docs/design.md``, Trap 14): call :meth:`WholeBodyController.step` between
``mj_step1`` and ``mj_step2`` (or use :meth:`WholeBodyController.advance`), and read contact
forces after ``mj_step2``.

Speed: the QP is built in place by MuJoCo's Jacobians and two compiled kernels
(:mod:`.kernels`, the arithmetic of the numpy it replaced), and solved first by a
certified KKT fast path: one Cholesky solve on the previous working set, accepted only when
the KKT conditions prove it optimal, else daqp (:mod:`.backends`). On flat ground the working
set is empty and the fast path solves every step; the two agree to ~1e-12
(``tests/test_wbc_kkt.py``).
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from robustgait.control.wbc.backends import (
    BACKENDS,
    _DaqpBackend,
    _Pattern,
    _PiqpBackend,
)
from robustgait.control.wbc.kernels import assemble_qp, output_rows, solution_parts, warm_up
from robustgait.control.wbc.records import (
    N_JOINTS,
    N_LEGS,
    WBCConfigError,
    WBCOutput,
    WBCParams,
    WBCStatus,
    WBCTargets,
)
from robustgait.model.a1_names import JOINT_NAMES, LEGS
from robustgait.model.rotations import rpy_from_matrix

__all__ = ["WholeBodyController"]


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
        cap = self.params.tau_max_Nm
        self.tau_max_Nm = ctrl_max.copy() if cap is None else np.minimum(cap, ctrl_max)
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
        joints = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES}
        for i in range(N_JOINTS):
            jid = int(model.actuator_trnid[i, 0])
            ok = (
                model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
                and jid in joints
                and model.jnt_dofadr[jid] == 6 + i
                and model.actuator_gear[i, 0] == 1.0
            )
            if not ok:
                raise WBCConfigError(
                    f"actuator {i} must drive the joint of dof {6 + i} with gear 1; build the "
                    "scene with robustgait.sim.a1.load_scene"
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
        cone = p.cone
        A = np.zeros((n_eq + cone.faces * n_c, n))
        A[:n_h, N_JOINTS + n_f :] = -np.eye(n_h)  # output rows: ... - δ = b
        # The MPC's polygon cone, one row per face and stance foot: n_i . f_xy - c f_z <= 0.
        A[n_eq:, N_JOINTS : N_JOINTS + n_f] = cone.block(n_c)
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
        MuJoCo's Jacobians and ``mj_solveM``, :mod:`.kernels`).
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
        # J̇q̇ = 0 (``docs/design.md``, Trap 15).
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
        """One simulation step with the WBC in the loop (``docs/design.md``, Trap 14).

        ``mj_step1`` (kinematics, D, F of the current state), :meth:`step`, write ``ctrl``,
        ``mj_step2`` (constraint forces, integration). Contact forces read afterwards belong to
        this step.
        """
        mujoco.mj_step1(self.model, data)
        out = self.step(data, targets)
        data.ctrl[:] = out.tau
        mujoco.mj_step2(self.model, data)
        return out
