"""Stage ``gait``: the nominal MPC's periodic orbit (Assumptions 1-2).

Reads the spec as resolved by ``tune.h5`` (the pipeline applies the chosen design); writes
``gait.h5`` (docs/design.md §6).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robustgait.analysis.orbit import Orbit, find_orbit
from robustgait.artifacts import Artifact, Group
from robustgait.assemble import orbit_settings, template_loop
from robustgait.model.schedule import raibert_foothold, reference_state
from robustgait.model.srb import NX
from robustgait.sim.template import TemplateLoop
from robustgait.spec import GaitSpec

NAME = "gait"
#: A relative orbit (re-anchored MPC) whose mean speed misses the command by more than this
#: fraction is reported: 1e4 on the velocity trotted at 0.41 m/s for 0.5 commanded.
SPEED_WARN_FRACTION = 0.02
UPSTREAM: tuple[str, ...] = ("tune",)


def absolute_states(loop: TemplateLoop, Z: np.ndarray) -> np.ndarray:
    """SRB states in world coordinates (the reference starts at x = 0 at k = 0)."""
    X = Z[:, :NX].copy()
    X[:, 0] += loop.sched.speed_mps * loop.sched.dt_s * np.arange(Z.shape[0])
    return X


def foot_vectors(loop: TemplateLoop, orbit: Orbit) -> np.ndarray:
    """(M, 4, 3) foot minus COM in world axes: the stance footholds, and for swing legs the
    Raibert foothold predicted from the current state for their next touchdown (the one the
    MPC plans with once the touchdown is inside its horizon)."""
    M, half, dt = loop.M, loop.sched.half, loop.sched.dt_s
    out = np.zeros((M, 4, 3))
    for k in range(M):
        x, stance = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
        t_td = (half - k % half) * dt
        for leg in range(4):
            out[k, leg, 0:2] = raibert_foothold(
                loop.params, loop.sched, leg, x[0:2] + x[3:5] * t_td, x[3:5], x[8]
            )
        for s, leg in enumerate(loop.sched.stance_legs(k)):
            out[k, leg, 0:2] = stance[s]
        out[k, :, 0:2] -= x[0:2]
        out[k, :, 2] = -x[2]
    return out


def run(spec: GaitSpec, upstream: dict[str, Artifact], progress: Callable[[str], None]) -> Group:
    loop = template_loop(spec)
    orbit = find_orbit(loop, orbit_settings(spec), progress)
    M = loop.M
    X = absolute_states(loop, orbit.Z)
    g = Group()
    g.data = {
        "x": X[:M],
        "u": orbit.U,
        "contact": loop.sched.contact_table(),
        "r_feet": foot_vectors(loop, orbit),
        "x_des": np.array([reference_state(loop.params, loop.sched, k) for k in range(M)]),
        "z_aug": orbit.Z,
        "margin_per_sample": np.array([s.margin_N for s in orbit.solutions]),
        "newton_residuals": np.array(orbit.newton_residuals),
        "drift_m": orbit.drift_m,
    }
    g.units = {"u": "N", "r_feet": "m", "margin_per_sample": "N", "drift_m": "m"}
    g.attrs = {
        "M": M,
        "dt": loop.sched.dt_s,
        "N": loop.mpc.N,
        "period_residual": orbit.period_residual,
        "constraint_margin": orbit.constraint_margin_N,
        "observed_contraction": orbit.observed_contraction,
        "periods_simulated": orbit.periods_simulated,
        "qp_solver": loop.mpc.solver.backend,
        "position_reference": spec.mpc.position_reference,
        "state_layout": "r(3), rdot(3), alpha=roll,pitch,yaw(3), omega body(3)",
        "z_aug_layout": "x with r_xy relative to the reference (12), p_front(2), p_rear(2)",
    }
    speed = loop.sched.speed_mps + float(orbit.drift_m[0]) / (M * loop.sched.dt_s)
    g.attrs["mean_speed_mps"] = speed
    if abs(speed - loop.sched.speed_mps) > SPEED_WARN_FRACTION * max(loop.sched.speed_mps, 0.1):
        progress(
            f"warning: the orbit trots at {speed:.3f} m/s against the command "
            f"{loop.sched.speed_mps:.3f} m/s (a re-anchored MPC has no position term to remove "
            "a velocity lag; raise mpc.Q_diag on vx, vy)"
        )
    progress(
        f"orbit: residual {orbit.period_residual:.1e}, margin {orbit.constraint_margin_N:.2f} N, "
        f"observed contraction {orbit.observed_contraction:.4f}/period"
    )
    return g
