"""The layered loop's records from a gait spec: the trial layer's adapters, so that
:mod:`robustgait.sim.layered` takes records and never reads a spec.

``mpc.position_reference`` is the one re-anchoring switch
(:data:`robustgait.validation.trial.POSITION_REFERENCES`):
``"absolute"`` (the paper's), ``"reanchored"`` (the MPC re-anchors its x, y reference to the
COM at every sample, on both plants; :mod:`robustgait.model.invariance`) and ``"touchdown"``
(the A1 loop re-anchors its horizontal reference at every touchdown, trap 18; the MPC keeps the
absolute reference; refused on the template by
:func:`~robustgait.validation.trial.check_plant_reference`).
"""

from __future__ import annotations

import mujoco

from robustgait.control.mpc import ConvexMPC
from robustgait.control.robust_law import RobustLaw
from robustgait.control.wbc import WBCParams
from robustgait.model.schedule import TrotSchedule
from robustgait.model.srb import SRBParams
from robustgait.sim.disturbances import Disturbance
from robustgait.sim.layered import LayeredConfig, LayeredLoop, LoopSettings
from robustgait.spec import GaitSpec

__all__ = [
    "layered_config_from_spec",
    "layered_loop_from_spec",
    "loop_settings_from_spec",
    "wbc_params_from_spec",
]

def layered_config_from_spec(spec: GaitSpec) -> LayeredConfig:
    """The loop's design choices as the spec's ``[a1]`` table states them."""
    a = spec.a1
    return LayeredConfig(
        base_target=a.base_target,
        law_start_s=a.law_start_s,
        law_ramp_s=a.law_ramp_s,
        calf_on_block_fails=a.calf_on_block_fails,
        diagnostics=a.diagnostics,
    )


def wbc_params_from_spec(spec: GaitSpec) -> WBCParams:
    """WBC weights of eq. (33) from ``spec.wbc``; friction and force bound from ``spec.mpc``
    so both layers use the same cone."""
    w = spec.wbc
    return WBCParams(
        gamma_tau=w.gamma_tau,
        gamma_f=w.gamma_f,
        gamma_delta=w.gamma_delta,
        kp=w.kp,
        kd=w.kd,
        mu=spec.mpc.friction_mu,
        f_max_N=spec.mpc.f_max_N,
        base_output="com",
    )


def loop_settings_from_spec(spec: GaitSpec) -> LoopSettings:
    """The robust term's entry point (``validate.feedback``), the touchdown re-anchoring
    (``mpc.position_reference = "touchdown"``), the swing apex and the WBC backend."""
    return LoopSettings(
        feedback=spec.validation.feedback,
        reanchor_at_touchdown=spec.mpc.position_reference == "touchdown",
        swing_apex_m=spec.wbc.swing_apex_m,
        wbc_backend=spec.wbc.qp_solver,
    )


def layered_loop_from_spec(
    spec: GaitSpec,
    law: RobustLaw,
    model: mujoco.MjModel,
    disturbance: Disturbance | None = None,
    config: LayeredConfig | None = None,
) -> LayeredLoop:
    """The layered loop of ``spec`` with ``law`` on the scene ``model``.

    ``config`` None is :class:`LayeredConfig`'s defaults (not the spec's ``[a1]`` table:
    :func:`layered_config_from_spec` gives that).
    """
    params, sched = SRBParams.from_spec(spec), TrotSchedule.from_spec(spec)
    mpc = ConvexMPC(params, sched, spec)
    wbc = wbc_params_from_spec(spec)
    return LayeredLoop(law, model, mpc, wbc, loop_settings_from_spec(spec), disturbance, config)
