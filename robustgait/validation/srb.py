"""Validation on the nonlinear SRB template: the robust law (eq. 22) against the normal MPC
(the paper's Fig. 4-5 study, and beyond it).

A trial starts on the orbit of ``gait.h5`` and runs the template loop of
:class:`~robustgait.sim.template.TemplateLoop` for the scenario's duration with the scenario's
force on the COM (zero-order hold over each 6.25 ms sample). The robust term reaches the plant
as ``spec.validation.feedback`` says:

``qp_offset``
    a linear cost offset on the MPC's first input (:meth:`ConvexMPC.solve`), so every force the
    plant receives satisfies the QP's friction cone and bounds;
``project``
    added after the QP and clipped to the cone and bounds (:meth:`ConvexMPC.project`).

Either way it acts only on stance legs (trap 7), and the log records how often the first
input's constraints were active.
"""

from __future__ import annotations

import numpy as np

from robustgait.assemble import disturbance, template_loop
from robustgait.control.mpc import MPCError
from robustgait.control.robust_law import RobustLaw
from robustgait.model.rotations import rotation_zyx
from robustgait.model.srb import NX
from robustgait.sim.template import TemplateLoop
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.metrics import recovery_time_s
from robustgait.validation.trial import Outcome, TrialLog, check_plant_reference, tilt_reason

ACTIVE_TOL_N = 1e-6  # a projection that moves a force by less than this is not "active"


def check_failure(loop: TemplateLoop, spec: GaitSpec, k: int, z: np.ndarray) -> str:
    """The first failure criterion (spec.failure) that z violates, or ''."""
    f = spec.failure
    x = z[:NX]
    if not np.all(np.isfinite(z)):
        return "state not finite"
    if max(abs(x[6]), abs(x[7])) > f.max_tilt_rad:
        return tilt_reason(max(abs(x[6]), abs(x[7])), f.max_tilt_rad)
    if not f.com_height_min_m <= x[2] <= f.com_height_max_m:
        return f"COM height {x[2]:.3f} m outside the band"
    R = rotation_zyx(x[6:9])
    hips = np.asarray(spec.robot.hip_offsets_m)
    for s, leg in enumerate(loop.sched.stance_legs(k)):
        hip = x[0:3] + R @ hips[leg]
        foot = np.array([z[NX + 2 * s], z[NX + 2 * s + 1], 0.0])
        reach = float(np.linalg.norm(foot - hip))
        if reach > f.max_leg_reach_m:
            return f"foot {('FR', 'FL', 'RR', 'RL')[leg]} {reach:.2f} m from its hip (reach)"
    return ""


def run_srb_trial(
    spec: GaitSpec,
    scenario: Scenario,
    law: RobustLaw,
    z0: np.ndarray,
    *,
    loop: TemplateLoop | None = None,
) -> TrialLog:
    """One closed-loop run of the template with ``law`` (K = 0: the normal MPC).

    ``z0`` is the orbit's augmented state at k = 0 (``gait.h5`` ``z_aug[0]``). The scenario
    is the trial's whole disturbance (campaigns and sweeps resolve their magnitude into it).
    ``mpc.position_reference = "touchdown"`` is refused (the A1 loop's mode; the template has
    no touchdown re-anchoring).
    """
    check_plant_reference(spec, "srb")
    loop = loop or template_loop(spec, law=law if law.rmpc is not None else None)
    mode = spec.validation.feedback
    dt, M = loop.sched.dt_s, loop.M
    n_steps = int(round(scenario.duration_s / dt))
    force = disturbance(scenario)
    Z = np.full((n_steps + 1, z0.size), np.nan)
    U = np.zeros((n_steps, 12))
    V = np.zeros((n_steps, 12))
    W = np.zeros((n_steps, 3))
    active = np.zeros(n_steps, dtype=bool)
    Z[0] = z0
    observer = law.observer(loop.params.mass_kg)
    outcome = Outcome(True)
    last = n_steps
    for i in range(n_steps):
        k = i % M
        z = Z[i]
        w = force(i * dt)
        v = law(k, z)
        dv = law.reference_offset(k, z)
        x, st = z[:NX], z[NX:].reshape(2, 2)
        w_hat = None if observer is None else observer.update(i * dt, x)
        if w_hat is not None and law.observer_feedforward:
            v = v + law.observer_force(k, w_hat)
        w_mpc = law.mpc_disturbance(w_hat)
        try:
            if mode == "qp_offset":
                sol = loop.mpc.solve(k, x, st, v_offset=v, ref_offset=dv, disturbance=w_mpc)
                u = sol.u0
                active[i] = sol.first_active
            else:
                sol = loop.mpc.solve(k, x, st, ref_offset=dv, disturbance=w_mpc)
                u, changed = loop.mpc.project(sol.u0 + v, loop.sched.contact(k))
                active[i] = changed and np.abs(u - sol.u0 - v).max() > ACTIVE_TOL_N
        except MPCError as exc:
            outcome, last = Outcome(False, i * dt, f"MPC QP failed: {exc}"), i
            break
        U[i], V[i], W[i] = u, v, w
        if observer is not None:
            observer.applied(u)
        dp = None
        if law.moves_footholds and loop.sched.is_touchdown(k + 1):
            dp = law.touchdown_offset(k, z) + law.lean_offset(w_hat)
        Z[i + 1] = loop.advance(k, z, u, w, dp)
        reason = check_failure(loop, spec, (i + 1) % M, Z[i + 1])
        if reason:
            outcome, last = Outcome(False, (i + 1) * dt, reason), i + 1
            break
    return _log(loop, spec, scenario, law, Z, U, V, W, active, outcome, last)


def _log(loop, spec, scenario, law, Z, U, V, W, active, outcome: Outcome, last: int) -> TrialLog:
    dt, M, v_ref = loop.sched.dt_s, loop.M, loop.sched.speed_mps
    n = last + 1
    t = dt * np.arange(n)
    Zs = Z[:n]
    X = Zs[:, :NX].copy()
    X[:, 0] += v_ref * t  # world coordinates
    ks = np.arange(n) % M
    orbit = law.Z_star
    y_err = Zs[:, 1] - orbit[ks, 1]
    z_err = Zs[:, 2] - orbit[ks, 2]
    steps = max(last, 1)
    contact = np.array([loop.sched.contact(i % M) for i in range(steps)])
    end_push = scenario.end_s if scenario.kind == "push" else 0.0
    log = TrialLog(controller=law.name)
    log.data = {
        "t": t,
        "x": X,
        "z_aug": Zs,
        "u": U[:steps],
        "u_mpc": U[:steps] - V[:steps],
        "v": V[:steps],
        "w": W[:steps],
        "contact": contact,
        "y_error": y_err,
        "constraint_active": active[:steps],
    }
    log.units = {"t": "s", "u": "N", "u_mpc": "N", "v": "N", "w": "N", "y_error": "m"}
    log.attrs = {
        **outcome.attrs(),
        "max_abs_y_m": float(np.nanmax(np.abs(y_err))),
        "max_abs_z_err_m": float(np.nanmax(np.abs(z_err))),
        "recovery_time_s": recovery_time_s(t, y_err, end_push, spec.validation.recovery_band_m)
        if outcome.survived
        else float("nan"),
        "constraint_active_fraction": float(active[:steps].mean()),
        "constraint_active_samples": int(active[:steps].sum()),
        "max_abs_v_N": float(np.abs(V[:steps]).max()),
        "mean_forward_speed_mps": float((X[-1, 0] - X[0, 0]) / max(t[-1], dt)),
        "feedback": spec.validation.feedback,
        "position_feedback": law.position_feedback,
        "duration_s": float(t[-1]),
    }
    return log
