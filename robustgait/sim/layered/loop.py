"""The layered controller of paper §V (Fig. 1) on the full-order A1 in MuJoCo.

High level, every MPC sample (dt = 6.25 ms, 160 Hz): the SRB state is measured from MuJoCo
(:mod:`robustgait.sim.measure`), the MPC of eq. (5) computes the ground-reaction forces, and
the robust law of eq. (22) adds ``v = K Lambda_k^{-1}(z - z*_k)`` (``RobustLaw``; K = 0 is the
normal MPC), either as a cost offset inside the MPC QP or added and projected on the friction
cone (:attr:`LoopSettings.feedback`). The result, f_des, is held for the next 6 or 7 WBC steps.

Low level, every 1 ms: the QP whole-body controller of eq. (33) tracks f_des, a base target
and the swing-foot Bézier curves (:mod:`robustgait.control.swing`) from the
lift-off position to the Raibert foothold, re-planned from the current state every MPC sample.

Phase locking (trap 17 of docs/design.md): the contact schedule and the robust law are indexed
by the MPC sample k (the gait clock), never by the 1 ms step, so contact switches land on MPC
updates. The sample k is taken at the first 1 ms step at or after ``k dt``.

Coordinates (same as :mod:`robustgait.sim.template`, so K and the orbit apply): the MPC state is
``x~ = (r - r_ref, rdot, alpha, omega_body)`` with r the whole-robot COM and
``r_ref = r_0 + (v t, 0)`` horizontal, moving at the commanded speed; with
``mpc.position_reference = "touchdown"`` (:attr:`LoopSettings.reanchor_at_touchdown`) the
reference is re-anchored at every touchdown so that the horizontal error equals the orbit's
(trap 18). The augmented state of the robust law is
``z = (x~, p_front, p_rear)`` with the measured stance-foot (x, y) relative to r_ref.

Timing of MuJoCo calls (trap 14): ``mj_step1`` (kinematics of the current state),
measurement, MPC, WBC, ``ctrl`` and ``xfrc_applied``, ``mj_step2``; contact forces are read
after ``mj_step2``.
"""


from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from robustgait.control.mpc import ConvexMPC
from robustgait.control.robust_law import RobustLaw
from robustgait.control.swing import base_swing_targets
from robustgait.control.wbc import WBCParams, WBCStatus, WBCTargets, WholeBodyController
from robustgait.sim.base_plan import BasePlan, orbit_plan, reference_plan, srb_prediction_plan
from robustgait.sim.disturbances import Disturbance, NoForce
from robustgait.sim.layered.config import LayeredConfig, LayeredConfigError, LoopSettings
from robustgait.sim.layered.swing_legs import (
    SwingLeg,
    offset_touchdowns,
    replan_touchdowns,
    update_swing_legs,
)
from robustgait.sim.measure import SRBMeasure
from robustgait.sim.timing import LoopStats, LoopTimer

__all__ = ["STEP_TIME_EPS_S", "TICK_RECORD", "TICK_RECORD_SIZE", "LayeredLoop"]

STEP_TIME_EPS_S = 1e-9  # k dt is compared with i h in floating point; far below h = 1 ms
TICK_RECORD: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("f_real", (4, 3)),
    ("f_wbc", (4, 3)),
    ("tau", (12,)),
    ("w", (3,)),
    ("wbc_delta_norm", ()),
)
"""Layout of ``LayeredLoop.tick_record``: the 1 ms quantities, one vector per step."""
TICK_RECORD_SIZE = sum(math.prod(shape) for _, shape in TICK_RECORD)  # 40


class LayeredLoop:
    """MPC (+ robust law) at the gait clock, WBC at 1 kHz, on one MuJoCo scene.

    Parameters
    ----------
    law : RobustLaw
        The robust term of eq. (22); :meth:`RobustLaw.zero` gives the normal MPC.
    model : mujoco.MjModel
        A scene from :func:`robustgait.sim.a1.load_model` (1 ms time step).
    mpc : ConvexMPC
        The MPC of eq. (5); its ``params`` (SRB) and ``sched`` (gait clock) are the loop's.
    wbc_params : WBCParams
        Weights and gains of the whole-body controller, eq. (33).
    settings : LoopSettings
        The robust term's entry point, the reference anchoring, the swing apex, the WBC's
        QP backend.
    disturbance : callable, optional
        ``force(t_s) -> (3,)`` N on the whole-robot COM, world axes.
    config : LayeredConfig, optional
        Design choices beyond the paper.

    The robot starts at rest in the standing keyframe, lowered until the lowest foot touches
    the ground, and trots from t = 0 (MPC sample 0 is the touchdown of FR and RL). The trial
    layer builds the records from a gait spec (:mod:`robustgait.assemble`).
    """

    def __init__(
        self,
        law: RobustLaw,
        model: mujoco.MjModel,
        mpc: ConvexMPC,
        wbc_params: WBCParams,
        settings: LoopSettings,
        disturbance: Disturbance | None = None,
        config: LayeredConfig | None = None,
    ) -> None:
        self.law = law
        self.model = model
        self.settings = settings
        self.config = LayeredConfig() if config is None else config
        self.disturbance = NoForce() if disturbance is None else disturbance
        self.params = mpc.params
        self.sched = mpc.sched
        if law.M != self.sched.M:
            raise LayeredConfigError(
                f"the law's orbit has period {law.M} but gait.period_samples is {self.sched.M}; "
                "rebuild the laws from this spec's artifacts"
            )
        if law.n not in (12, 16):
            raise LayeredConfigError(
                f"the law acts on a state of dimension {law.n}; expected 12 (x~) or 16 "
                "(x~ and the two stance footholds)"
            )
        self.mpc = mpc
        wparams, backend = wbc_params, settings.wbc_backend
        self.wbc = WholeBodyController(model, wparams, backend=backend)
        self.wbc.diagnostics = self.config.diagnostics
        probing = self.config.diagnostics and self.config.transmission_probe_every > 0
        self.probe_every = self.config.transmission_probe_every if probing else 0
        self.probe = (
            WholeBodyController(model, wparams, backend=backend) if probing else None
        )
        self.meas = SRBMeasure(model, blocks_fail=self.config.calf_on_block_fails)
        self.h = float(model.opt.timestep)
        self.dt = self.sched.dt_s
        if self.h > self.dt:
            raise LayeredConfigError(
                f"the simulation step {self.h} s is longer than the MPC sample {self.dt} s; "
                "use the 1 ms model of robustgait.sim.a1"
            )
        self.apex_m = settings.swing_apex_m
        self.feedback = settings.feedback
        self.reanchor = settings.reanchor_at_touchdown
        self.stats = LoopStats()
        self.observer = law.observer(self.params.mass_kg)  # the MPC predicts with its estimate

        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        mujoco.mj_forward(model, data)
        lowest = float(np.min(data.site_xpos[self.meas.foot_sites, 2])) - self.meas.foot_radius_m
        data.qpos[2] -= lowest - self.config.ground_height_m
        mujoco.mj_forward(model, data)
        self.data = data
        tr = self.meas.trunk  # views into MjData's buffers (valid for the life of ``data``)
        self._xfrc, self._com_view, self._xipos_view = (
            data.xfrc_applied[tr], data.subtree_com[tr], data.xipos[tr]
        )
        self.ref0_xy = self.meas.com(data)[0:2].copy()
        self.ref_xy = self.ref0_xy.copy()  # reference position at t_ref_s
        self.t_ref_s = 0.0
        self.step_index = 0
        self.k = 0  # next MPC sample to run
        self.contact = np.zeros(4, dtype=bool)
        self.swing: dict[int, SwingLeg] = {}
        self.f_des = np.zeros((4, 3))
        self.v = np.zeros(12)
        self.x = np.zeros(12)
        self.z = np.zeros(16)
        self.base_plan: BasePlan | None = None
        self.mpc_margin_N = float("nan")
        self.mpc_active = False
        self._plan_inputs: tuple = (0, 0.0, np.zeros(12), np.zeros(3), np.zeros((4, 3)))
        self.last_wbc = None
        # The 1 ms quantities a log averages, written in place each step (TICK_RECORD order):
        # realized foot forces, the WBC's forces, torques, disturbance, |delta| (0 on fallback).
        self.tick_record = np.zeros(TICK_RECORD_SIZE)
        self.f_real = self.tick_record[0:12].reshape(4, 3)
        self.w = self.tick_record[36:39]
        self._f_wbc_record = self.tick_record[12:24].reshape(4, 3)
        self.touch = (-1, -1, 0)  # SRBMeasure.ground_touches of the last step
        self._mpc_ran = False
        self._c0 = 0.0
        self._tg, self._tg_probe = WBCTargets.packed(), WBCTargets.packed()

    # ------------------------------------------------------------------ clock and reference
    @property
    def t_s(self) -> float:
        """Simulated time of the current step (s)."""
        return self.step_index * self.h

    def reference_xy(self, t_s: float) -> np.ndarray:
        """Horizontal reference r_ref(t) = anchor + (v (t - t_anchor), 0)."""
        out = self.ref_xy.copy()
        out[0] += self.sched.speed_mps * (t_s - self.t_ref_s)
        return out

    def law_weight(self, t_s: float) -> float:
        """Weight in [0, 1] of the robust term at time t (start-up ramp of the config)."""
        c = self.config
        if t_s < c.law_start_s:
            return 0.0
        if c.law_ramp_s <= 0.0:
            return 1.0
        return min(1.0, (t_s - c.law_start_s) / c.law_ramp_s)

    # ------------------------------------------------------------------ high level
    def sample_state(
        self, k: int, t_s: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What MPC sample k reads after ``mj_step1``: the reference r_ref (re-anchored first
        at a touchdown with :attr:`LoopSettings.reanchor_at_touchdown`), x (eq. 25), the feet
        and z = (x, the stance feet's (x, y)). Calling it again at the same step gives the
        same values (a training environment observes before the update runs)."""
        meas, data, sched = self.meas, self.data, self.sched
        if self.reanchor and sched.is_touchdown(k):
            com = meas.com(data)
            self.ref_xy = com[0:2] - self.law.Z_star[k % self.law.M, 0:2]
            self.t_ref_s = t_s
        ref = self.reference_xy(t_s)
        x, feet, z = meas.mpc_sample(data, sched.stance_legs(k), ref)
        return ref, x, feet, z

    @property
    def mpc_due(self) -> bool:
        """Whether the current step starts MPC sample ``k`` (its time has come)."""
        return self.t_s + STEP_TIME_EPS_S >= self.k * self.dt

    def _mpc_update(self, k: int, t_s: float) -> None:
        """Measure, run the MPC and the robust law, plan swings and the base target."""
        t0 = time.perf_counter()
        meas, sched = self.meas, self.sched
        contact = sched.contact(k)
        ref, x, feet, z = self.sample_state(k, t_s)
        stance_xy = z[12:16].reshape(2, 2)
        weight = self.law_weight(t_s)
        v = self.law(k, z[: self.law.n], weight)  # the ramp multiplies v
        dv = self.law.reference_offset(k, z[: self.law.n])
        dv = None if dv is None else dv * weight
        w_hat = None if self.observer is None else self.observer.update(t_s, x) * weight
        if w_hat is not None and self.law.observer_feedforward:
            v = v + self.law.observer_force(k, w_hat)
        tq = time.perf_counter()
        sol = self.mpc.solve(
            k, x, stance_xy, v_offset=v if self.feedback == "qp_offset" else None,
            ref_offset=dv, disturbance=self.law.mpc_disturbance(w_hat),
        )  # fmt: skip
        qp_s = time.perf_counter() - tq
        if self.feedback == "qp_offset":
            u = sol.u0
        else:
            u, changed = self.mpc.project(sol.u0 + v, contact)
            self.stats.projections += int(changed)
        f_des = u.reshape(4, 3)
        if self.observer is not None:
            self.observer.applied(u)
        self.mpc_margin_N = sol.margin_N
        # an inequality of the first input (8 cone rows, 6 bounds) is active (trap 7)
        self.mpc_active = sol.first_active
        # Swing legs: lift-off (stance -> swing) starts a curve from the current foot position.
        update_swing_legs(self.swing, contact, feet, k * self.dt, sched.half * self.dt)
        # Re-plan the touchdown point from the current state (Raibert, at the predicted COM).
        x0, x1, x2, v0, v1, _, _, _, psi = x[0:9].tolist()
        r0, r1 = ref.tolist()
        r0, r1 = x0 + r0, x1 + r1
        r_abs = np.array([r0, r1, x2])  # x[0:3] with r_ref added back
        p_z = self.config.ground_height_m + meas.foot_radius_m - self.config.touchdown_depth_m
        replan_touchdowns(self.swing, self.params, sched, t_s, (r0, r1), (v0, v1), psi, p_z)
        if self.law.moves_footholds and self.swing:
            # the foothold channel ramped as v; the lean's estimate is ramped already
            dp = self.law.touchdown_offset(k, z[: self.law.n]) * weight
            dp = dp + self.law.lean_offset(w_hat)
            offset_touchdowns(self.swing, sched.stance_legs(k + sched.half), dp)
        self.base_plan = self._base_plan(k, t_s, x, r_abs, f_des, feet, contact)
        self._plan_inputs = (k, t_s, x, r_abs, feet)
        self.contact, self.f_des, self.v, self.x, self.z = contact, f_des, v, x, z
        timer, total_s = self.stats.timer, time.perf_counter() - t0
        timer.mpc_qp_s.append(qp_s)
        timer.mpc_sample_s.append(total_s)
        timer.total_s[LoopTimer.MPC_QP] += qp_s
        timer.total_s[LoopTimer.MPC_OTHER] += total_s - qp_s

    def _base_plan(
        self,
        k: int,
        t_s: float,
        x: np.ndarray,
        r_abs: np.ndarray,
        f_des: np.ndarray,
        feet: np.ndarray,
        contact: np.ndarray,
    ) -> BasePlan:
        """The base target of ``config.base_target`` over the coming MPC interval."""
        target, p, dt = self.config.base_target, self.params, self.dt
        if target == "mpc_prediction":
            z_g = self.config.ground_height_m
            return srb_prediction_plan(p, z_g, dt, t_s, x, r_abs, f_des, feet, contact)
        if target == "orbit":
            return orbit_plan(self.law.Z_star, k, self.law.M, self.reference_xy(t_s), dt, t_s)
        return reference_plan(self.reference_xy(t_s), p.com_height_m, self.sched.speed_mps, t_s)

    # ------------------------------------------------------------------ low level
    def _targets(self, t_s: float, plan: BasePlan, f_des: np.ndarray, tg: WBCTargets) -> WBCTargets:
        """WBC targets at time t, written into the preallocated record ``tg``.

        WBCTargets is frozen (its fields cannot be rebound) but holds numpy arrays; updating
        them in place saves validating a new record at every 1 ms step. ``tg`` is
        :meth:`WBCTargets.packed`: the base plan (t0, P0, P1, P2) and the swing legs (p0, p1,
        lift-off and touchdown times) are packed into its ``plan_buffer`` and ``swing_plan``
        once per plan (both change only in :meth:`_mpc_update`, which makes a new plan and
        advances ``k``: the pair (plan, k) keys the packing), and one compiled kernel
        evaluates the base quadratic and the swing curves (the arithmetic of
        :func:`~robustgait.control.swing.swing_point_into`) into its buffers.
        """
        key = tg.plan_key
        if key[0] is not plan or key[1] != self.k:
            pb, sp = tg.plan_buffer, tg.swing_plan
            pb[0], pb[1], pb[2], pb[3, 0] = plan.P0, plan.P1, plan.P2, plan.t0_s
            sp.fill(np.nan)
            for leg, sw in self.swing.items():  # at most two legs
                sp[leg] = (*sw.p0_l, *sw.p1_l, sw.t_lo_s, sw.t_td_s)
            key[:] = (plan, self.k)
        base_swing_targets(
            t_s, tg.plan_buffer, tg.swing_plan, self.apex_m, tg.base_buffer, tg.swing_buffer,
            f_des, tg.f_des, self.contact, tg.stance,
        )  # fmt: skip
        return tg

    def _probe(self, t_s: float, f_wbc: np.ndarray) -> None:
        """How much of a change of f_des reaches the WBC's forces, per axis (trap 20).

        The WBC QP is re-solved (on a second controller, so the first one's warm start and
        counters are untouched) with the stance legs' f_des moved by ``transmission_probe_N``
        along x, y, z. ``f_des only``: every other target unchanged (trap 20's measurement).
        ``plan``: the base target re-planned from the changed f_des as well, i.e. the change
        of the MPC's output passed through the whole low level (differs from ``f_des only``
        for ``base_target = "mpc_prediction"`` only). Slopes are means over stance legs.
        """
        assert self.probe is not None and self.base_plan is not None
        st = self.contact
        if not st.any():
            return
        d = self.config.transmission_probe_N
        slopes = np.full(6, np.nan)
        k, t0, x, r_abs, feet = self._plan_inputs
        for axis in range(3):
            f_des = self.f_des.copy()
            f_des[st, axis] += d
            plans = (self.base_plan, self._base_plan(k, t0, x, r_abs, f_des, feet, st))
            for j, plan in enumerate(plans):
                if j == 1 and self.config.base_target != "mpc_prediction":
                    slopes[3 + axis] = slopes[axis]
                    continue
                tg = self._targets(t_s, plan, f_des, self._tg_probe)
                out = self.probe.step(self.data, tg)
                if out.status == WBCStatus.SOLVED:
                    slopes[3 * j + axis] = float(np.mean(out.f[st, axis] - f_wbc[st, axis])) / d
        self.stats.probe_slopes.append(slopes)

    def _disturb(self, t_s: float) -> None:
        """Disturbance force as a pure force at the whole-robot COM, via ``xfrc_applied``.

        MuJoCo applies ``xfrc_applied`` at the body's own COM (the trunk's ``xipos``); the
        couple ``(r_com - xipos) x f`` moves its line of action through the robot's COM. Scalar
        math on floats (the products of :func:`~robustgait.model.srb.cross3`, in its order).
        """
        w = self.disturbance(t_s)
        self.w[:] = w
        wx, wy, wz = self.w.tolist()
        if wx or wy or wz:
            cx, cy, cz = self._com_view.tolist()
            px, py, pz = self._xipos_view.tolist()
            ax, ay, az = cx - px, cy - py, cz - pz
            self._xfrc[:] = (wx, wy, wz, ay * wz - az * wy, az * wx - ax * wz, ax * wy - ay * wx)
        else:
            self._xfrc[:] = 0.0

    def tick_begin(self) -> None:
        """First half of a 1 ms step: ``mj_step1``, then the MPC update if a sample is due.

        Raises :class:`~robustgait.control.mpc.MPCError` when the MPC QP fails.
        """
        self.physics_begin()
        self.mpc_begin()

    def physics_begin(self) -> None:
        """``mj_step1``: the kinematics of the current state (the first part of
        :meth:`tick_begin`; a training environment observes between the two)."""
        t0 = time.perf_counter()
        mujoco.mj_step1(self.model, self.data)
        self._c0 = self.stats.timer.add(LoopTimer.PHYSICS, t0)
        self._mpc_ran = False

    def mpc_begin(self) -> None:
        """The MPC update if a sample is due (the second part of :meth:`tick_begin`)."""
        if self.mpc_due:
            self._mpc_update(self.k, self.t_s)
            self.k += 1
            self._mpc_ran = True

    def tick_end(self) -> None:
        """Second half: WBC (eq. 33), torques and disturbance, ``mj_step2``, then one pass over
        the contacts: the feet's forces (``f_real``) and the fall criterion's touches
        (``touch``, :meth:`~robustgait.sim.measure.SRBMeasure.scan_contacts`)."""
        data, t_s, timer, T = self.data, self.t_s, self.stats.timer, LoopTimer
        assert self.base_plan is not None
        c = time.perf_counter()
        targets = self._targets(t_s, self.base_plan, self.f_des, self._tg)
        c = timer.add(T.WBC_TARGETS, c)
        out = self.wbc.step(data, targets)
        wbc_s = out.build_time_s + out.solve_time_s
        timer.total_s[T.WBC_BUILD] += out.build_time_s
        timer.total_s[T.WBC_SOLVE] += out.solve_time_s
        rec = self.tick_record
        np.copyto(self._f_wbc_record, out.f)
        rec[24:36] = out.tau
        delta = out.delta_norm
        rec[39] = delta if math.isfinite(delta) else 0.0  # NaN on a fallback: counted as 0
        c1 = timer.add(T.WBC_OUTPUT, c + wbc_s)
        timer.wbc_s.append(wbc_s)
        data.ctrl[:] = out.tau
        self._disturb(t_s)
        c = timer.add(T.DISTURBANCE, c1)
        timer.tick_s.append(c - self._c0)
        every = self.probe_every
        if every and self.step_index % every == every - 1:
            self._probe(t_s, out.f)
            c = timer.add(T.PROBE, c)
        self.last_wbc = out
        mujoco.mj_step2(self.model, data)
        c = timer.add(T.PHYSICS, c)
        self.touch = self.meas.scan_contacts(data, self.f_real)
        timer.add(T.CONTACT_FORCES, c)
        self.step_index += 1

    def tick(self) -> None:
        """One 1 ms step (:meth:`tick_begin` then :meth:`tick_end`)."""
        self.tick_begin()
        self.tick_end()

    @property
    def mpc_ran(self) -> bool:
        """Whether the last :meth:`tick` ran an MPC update (a new gait sample)."""
        return self._mpc_ran
