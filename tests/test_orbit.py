"""The periodic orbit (Assumptions 1-2) and the exact Jacobians along it (traps 1, 2, 10)."""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.analysis.certify import periodic_product
from robustgait.analysis.jacobians import foothold_lift, paper_linearization
from robustgait.analysis.orbit import OrbitError, find_orbit, period_map
from robustgait.assemble import orbit_settings, template_loop
from robustgait.model.srb import NX
from robustgait.spec import GaitSpec

RTOL_PERIOD_MAP = 1e-5  # product of step Jacobians vs FD of the period map
RTOL_CONTRACTION = 0.03  # observed tail ratio vs spectral radius (tail has ~6 decades)


def test_orbit_is_periodic_to_1e_9(orbit):
    assert orbit.period_residual <= 1e-9
    np.testing.assert_allclose(orbit.Z[-1], orbit.Z[0], atol=1e-9)


def test_orbit_follows_the_speed_command(orbit, loop):
    # in coordinates moving with the reference the mean velocity equals the command
    v_mean = orbit.Z[:-1, 3].mean()
    assert abs(v_mean - loop.sched.speed_mps) < 1e-3


def _period_map_fd(loop, x0, h=1e-6):
    cols = []
    for e in np.eye(NX):
        cols.append(
            (period_map(loop, x0 + h * e)[0][-1] - period_map(loop, x0 - h * e)[0][-1]) / (2 * h)
        )
    return np.stack(cols, axis=1)


def test_exact_jacobians_compose_to_the_period_map(loop, orbit, exact_lin):
    """Trap 1: with the footholds in the state, the product of the step Jacobians is the
    Jacobian of the period map; and its spectral radius is the contraction seen in simulation."""
    x0 = orbit.Z[0, :NX]
    fd = _period_map_fd(loop, x0)
    Jx = periodic_product(exact_lin.A_cl) @ foothold_lift(loop, x0)
    assert np.linalg.norm(Jx - fd) / np.linalg.norm(fd) < RTOL_PERIOD_MAP
    rho = np.abs(np.linalg.eigvals(fd[:NX])).max()
    assert abs(orbit.observed_contraction - rho) / rho < RTOL_CONTRACTION


def test_paper_jacobians_miss_the_period_map(loop, orbit, exact_lin):
    """Traps 1-2: eq. (30) ignores foot vectors' and footholds' dependence on the state."""
    paper = paper_linearization(loop, orbit.Z)
    fd = _period_map_fd(loop, orbit.Z[0, :NX])[:NX]
    err = np.linalg.norm(periodic_product(paper.A_cl) - fd) / np.linalg.norm(fd)
    assert err > 1e-2


def test_touchdown_steps_are_rank_deficient(exact_lin, loop):
    """Trap 10: the step into a touchdown forgets the old footholds (rank 12 of 16)."""
    for k in range(loop.M):
        r = np.linalg.matrix_rank(exact_lin.A_cl[k])
        assert r == (12 if loop.sched.is_touchdown(k + 1) else 16)


def test_input_jacobian_acts_on_stance_legs_only(exact_lin, loop):
    for k in (0, 30):
        swing = ~loop.sched.contact(k)
        cols = np.repeat(swing, 3)
        assert np.all(exact_lin.B[k][:, cols] == 0.0)
        assert np.abs(exact_lin.B[k][:, ~cols]).max() > 0


def test_foot_placement_that_fights_tracking_is_refused():
    """Trap 9: a Raibert gain far above the default gives no orbit, with a clear error."""
    spec = GaitSpec.model_validate(
        {"name": "bad", "gait": {"raibert_gain_s": 0.6}, "orbit": {"max_periods": 60}}
    )
    with pytest.raises(OrbitError, match="orbit|diverged"):
        find_orbit(template_loop(spec), orbit_settings(spec))


def _warm_orbit(spec, J_guess):
    messages: list[str] = []
    orb = find_orbit(template_loop(spec), orbit_settings(spec), messages.append, J_guess)
    return orb, messages


def test_a_neighbours_jacobian_finds_the_same_orbit_by_broyden(spec, orbit):
    """The tune stage's warm start: a neighbouring design's period-map Jacobian ends the
    simulation early and Broyden's method finishes, with no Jacobian evaluated; the orbit is the
    one the cold search (51 periods, exact Newton) finds."""
    from dataclasses import replace

    from robustgait.analysis.jacobians import exact_linearization
    from robustgait.analysis.orbit import monodromy
    from robustgait.assemble import apply_design, design_of

    d = design_of(spec)
    near = apply_design(spec, replace(d, q_v=1.3 * d.q_v, q_att=0.8 * d.q_att))
    loop_n = template_loop(near)
    orb_n = find_orbit(loop_n, orbit_settings(near))
    lin = exact_linearization(loop_n, orb_n.Z, [s.qp for s in orb_n.solutions])
    J = monodromy(loop_n, lin.A_cl, orb_n.Z[0, :NX])[:NX]
    warm, messages = _warm_orbit(spec, J)
    assert any("quasi-Newton iterations" in m for m in messages), messages
    assert not any(m.startswith("Newton") for m in messages), messages
    assert warm.periods_simulated < orbit.periods_simulated / 2
    assert warm.period_residual <= 1e-9
    np.testing.assert_allclose(warm.Z, orbit.Z, atol=1e-9)


def test_a_useless_jacobian_falls_back_to_exact_newton(spec, orbit):
    """A guess far from the period map's Jacobian makes Broyden diverge: exact Newton takes
    over from the same point and the orbit is still the cold search's."""
    warm, messages = _warm_orbit(spec, -50.0 * np.eye(NX))
    assert any(m.startswith("Newton") for m in messages), messages
    np.testing.assert_allclose(warm.Z, orbit.Z, atol=1e-9)
