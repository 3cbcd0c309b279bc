"""From a gait spec to the records and objects of the lower layers.

``model``, ``control``, ``sim`` and ``analysis`` take arrays and small parameter records and
never read a :class:`~robustgait.spec.GaitSpec` (``docs/design.md`` §4); this module is the one
place that turns the spec's sections into those records. The stages, the trials and the tests
build what they need here.

``mpc.position_reference`` is the one re-anchoring switch: ``"absolute"`` (the paper's),
``"reanchored"`` (the MPC re-anchors its x, y reference to the COM at every sample, on both
plants; :mod:`robustgait.model.invariance`) and ``"touchdown"`` (the A1 loop re-anchors its
horizontal reference at every touchdown, trap 18, while the MPC keeps the absolute reference;
refused on the template by :func:`robustgait.validation.trial.check_plant_reference`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from robustgait.analysis.orbit import OrbitSettings
from robustgait.analysis.tune import Budgets, Constraints, Design, SearchSettings
from robustgait.analysis.tune.design import VARIABLES
from robustgait.analysis.tune.evaluate import NormSettings
from robustgait.control.mpc import ConvexMPC, MPCSettings
from robustgait.control.qp import Backend
from robustgait.control.rmpc import RobustMPC
from robustgait.control.robust_law import RobustLaw
from robustgait.control.vertex_policy import LearnedRMPC
from robustgait.control.wbc import WBCParams
from robustgait.model.schedule import TrotSchedule
from robustgait.model.srb import SRBParams
from robustgait.sim.disturbances import (
    AXIS,
    Disturbance,
    Gated,
    HalfSinePush,
    NoForce,
    RandomForce,
)
from robustgait.sim.layered import LayeredConfig, LayeredLoop, LoopSettings
from robustgait.sim.template import TemplateLoop
from robustgait.spec import GaitSpec, Scenario

__all__ = [
    "apply_design",
    "convex_mpc",
    "design_of",
    "evaluation_context",
    "tune_constraints",
    "tune_norm",
    "tune_search",
    "disturbance",
    "force_start_s",
    "layered_config",
    "layered_loop",
    "loop_settings",
    "mpc_settings",
    "orbit_settings",
    "srb_params",
    "template_loop",
    "trot_schedule",
    "wbc_params",
]


# --- the template: eq. (1), (5), (25)-(26) ------------------------------------------------
def srb_params(spec: GaitSpec) -> SRBParams:
    """The SRB template's physical parameters (``[robot]``)."""
    J = np.asarray(spec.robot.inertia_kgm2, dtype=float)
    return SRBParams(
        mass_kg=spec.robot.mass_kg,
        inertia=J,
        inertia_inv=np.linalg.inv(J),
        gravity_mps2=spec.robot.gravity_mps2,
        com_height_m=spec.robot.com_height_m,
        foot_offsets_m=np.asarray(spec.robot.foot_offsets_m, dtype=float),
    )


def trot_schedule(spec: GaitSpec) -> TrotSchedule:
    """The contact schedule and Raibert gain (``[gait]``)."""
    g = spec.gait
    return TrotSchedule(g.period_samples, g.dt_s, g.speed_mps, g.raibert_gain_s)


def mpc_settings(spec: GaitSpec) -> MPCSettings:
    """The QP of eq. (5) (``[mpc]``)."""
    m = spec.mpc
    return MPCSettings(
        horizon=m.horizon,
        Q_diag=tuple(m.Q_diag),
        P_scale=m.P_scale,
        R_diag=tuple(m.R_diag),
        friction_mu=m.friction_mu,
        f_max_N=m.f_max_N,
        qp_solver=m.qp_solver,
        reanchored=m.position_reference == "reanchored",
        friction_faces=m.friction_faces,
    )


def convex_mpc(spec: GaitSpec, backend: Backend | None = None) -> ConvexMPC:
    """The nominal MPC pi(k, x) of the spec; ``backend`` overrides ``mpc.qp_solver``."""
    return ConvexMPC(srb_params(spec), trot_schedule(spec), mpc_settings(spec), backend)


def planner(spec: GaitSpec, law: RobustLaw | None = None) -> ConvexMPC | LearnedRMPC:
    """The MPC a controller runs: the normal MPC of eq. (5), or, for a law with a vertex
    network (``rmpc2``, ``rmpc3``), the robust MPC over that network's vertices."""
    mpc = convex_mpc(spec)
    if law is None or law.rmpc is None:
        return mpc
    return LearnedRMPC(RobustMPC(mpc, law.rmpc.p), law.rmpc)


def template_loop(
    spec: GaitSpec,
    backend: Backend | None = None,
    compiled: bool = False,
    law: RobustLaw | None = None,
) -> TemplateLoop:
    """The nonlinear template in closed loop with the MPC (``[plant]`` substeps); ``compiled``
    integrates with the SRB kernel (the tune stage's evaluations); ``law`` with a vertex
    network runs its robust MPC (:func:`planner`)."""
    mpc = convex_mpc(spec, backend) if law is None else planner(spec, law)
    return TemplateLoop(mpc, spec.plant.rk4_substeps, compiled)


def orbit_settings(spec: GaitSpec) -> OrbitSettings:
    """How the periodic orbit is searched for and accepted (``[orbit]``)."""
    o = spec.orbit
    return OrbitSettings(o.max_periods, o.settle_tol, o.period_residual_tol, o.newton_iters)


# --- the tune stage: the nominal MPC's own design ----------------------------------------
def design_of(spec: GaitSpec) -> Design:
    """The spec's own design; with ``tune.search`` its friction coefficient follows the rule
    ``tune.plant_friction_mu - tune.friction_margin``."""
    Q, t = spec.mpc.Q_diag, spec.tune
    mu = t.plant_friction_mu - t.friction_margin if t.search else spec.mpc.friction_mu
    ref = spec.mpc.position_reference
    return Design(
        position_reference=ref,
        q_r=Q[0],
        q_v=Q[3],
        q_att=Q[6],
        q_w=Q[9],
        raibert_gain_s=spec.gait.raibert_gain_s,
        friction_mu=float(f"{mu:.6g}"),
    )


def apply_design(spec: GaitSpec, d: Design) -> GaitSpec:
    """The spec with design ``d`` in ``[mpc]`` and ``[gait]`` (validated again)."""
    data = spec.model_dump(mode="json", by_alias=True)
    data["mpc"]["Q_diag"] = d.q_diag(tuple(spec.mpc.Q_diag))
    data["mpc"]["position_reference"] = d.position_reference
    data["mpc"]["friction_mu"] = d.friction_mu
    data["gait"]["raibert_gain_s"] = d.raibert_gain_s
    return GaitSpec.model_validate(data)


def evaluation_context(spec: GaitSpec) -> str:
    """Everything an evaluation reads besides its design, as canonical JSON (the cache key's
    context): the template, the MPC's other fields, the orbit search and the norm."""
    import json

    data = spec.model_dump(mode="json", by_alias=True)
    tune = {k: v for k, v in data["tune"].items() if k not in _SEARCH_ONLY}
    keep = {k: data[k] for k in ("robot", "gait", "mpc", "plant", "orbit")}
    ctx = {**keep, "tune": tune, "evaluation_version": EVALUATION_VERSION}
    return json.dumps(ctx, sort_keys=True, separators=(",", ":"))


#: Bumped whenever :func:`robustgait.analysis.tune.evaluate` computes something else for the
#: same inputs, so that no cached evaluation of older code is reused.
EVALUATION_VERSION = 2  # 2: the force rows


#: ``[tune]`` fields that steer the search but do not change what an evaluation computes.
_SEARCH_ONLY = ("search", "references", "max_evaluations", "fixed", *VARIABLES)


def tune_search(spec: GaitSpec) -> SearchSettings:
    t = spec.tune
    return SearchSettings(
        references=tuple(t.references),
        max_evaluations=t.max_evaluations,
        bounds={v: tuple(getattr(t, v)) for v in VARIABLES},
        steps={v: (0.02 if v == "raibert_gain_s" else 0.5) for v in VARIABLES},
        xatol=0.01,
        fixed=tuple(t.fixed),
    )


def tune_constraints(spec: GaitSpec) -> Constraints:
    t = spec.tune
    return Constraints(t.speed_tolerance, t.min_margin_N, t.max_rho)


def tune_norm(spec: GaitSpec) -> NormSettings:
    t = spec.tune
    tau = t.correlation_time_s
    a = float(np.exp(-spec.gait.dt_s / tau)) if tau > 0 else 0.0
    return NormSettings(
        w_scale_N=tuple(t.w_scale_N),
        correlation=a,
        budgets=Budgets(
            t.budget_velocity_mps,
            t.budget_tilt_rad,
            t.budget_yaw_rad,
            t.budget_reach_m,
            t.budget_force_xy_N,
            t.budget_force_z_N,
        ),
        hips_xy=np.asarray(spec.robot.hip_offsets_m, dtype=float)[:, 0:2],
    )


# --- disturbances of a scenario ---------------------------------------------------------
def force_start_s(sc: Scenario, law_on_s: float) -> float:
    """When the scenario's force may start: ``sc.force_start_s``, or by default ``law_on_s``,
    the time from which every controller is fully on."""
    return law_on_s if sc.force_start_s is None else sc.force_start_s


def disturbance(sc: Scenario, law_on_s: float = 0.0) -> Disturbance:
    """The scenario's force on the COM.

    ``law_on_s`` is when the plant's robust law is fully on (the A1: ``a1.law_start_s`` +
    ``a1.law_ramp_s``; the template: 0); no force acts before :func:`force_start_s`.
    """
    if sc.kind == "push":
        force: Disturbance = HalfSinePush(AXIS[sc.axis], sc.peak_N, sc.start_s, sc.end_s)
    elif sc.kind == "random_force":
        force = RandomForce(sc.max_N, sc.correlation_time_s, sc.duration_s, sc.seed)
    else:
        return NoForce()
    start = force_start_s(sc, law_on_s)
    return force if start <= 0.0 else Gated(force, start)


# --- the full-order layered loop: eq. (31)-(33) ---------------------------------------
def layered_config(spec: GaitSpec) -> LayeredConfig:
    """The loop's design choices as the spec's ``[a1]`` table states them."""
    a = spec.a1
    return LayeredConfig(
        base_target=a.base_target,
        law_start_s=a.law_start_s,
        law_ramp_s=a.law_ramp_s,
        calf_on_block_fails=a.calf_on_block_fails,
        diagnostics=a.diagnostics,
    )


def wbc_params(spec: GaitSpec) -> WBCParams:
    """WBC weights of eq. (33) from ``[wbc]``; friction and force bound from ``[mpc]``, so
    both layers use the same cone."""
    w = spec.wbc
    return WBCParams(
        gamma_tau=w.gamma_tau,
        gamma_f=w.gamma_f,
        gamma_delta=w.gamma_delta,
        kp=w.kp,
        kd=w.kd,
        mu=spec.mpc.friction_mu,
        friction_faces=spec.mpc.friction_faces,
        f_max_N=spec.mpc.f_max_N,
        base_output="com",
    )


def loop_settings(spec: GaitSpec) -> LoopSettings:
    """The robust term's entry point (``validate.feedback``), the touchdown re-anchoring
    (``mpc.position_reference = "touchdown"``), the swing apex and the WBC backend."""
    return LoopSettings(
        feedback=spec.validation.feedback,
        reanchor_at_touchdown=spec.mpc.position_reference == "touchdown",
        swing_apex_m=spec.wbc.swing_apex_m,
        wbc_backend=spec.wbc.qp_solver,
    )


def layered_loop(
    spec: GaitSpec,
    law: RobustLaw,
    model: mujoco.MjModel,
    force: Disturbance | None = None,
    config: LayeredConfig | None = None,
) -> LayeredLoop:
    """The layered loop of ``spec`` with ``law`` on the scene ``model``.

    ``config`` None is :class:`LayeredConfig`'s defaults (not the spec's ``[a1]`` table:
    :func:`layered_config` gives that).
    """
    return LayeredLoop(
        law, model, planner(spec, law), wbc_params(spec), loop_settings(spec), force, config
    )
