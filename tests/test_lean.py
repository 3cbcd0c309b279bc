"""The lean (RobustLaw.lean_offset, controllers ``lean`` and ``h2_observer_lean``): the static
balance's gain, its sign and clip, the law built from the spec, and the template's footholds
moving downwind under a sustained force while the MPC's prediction stays the normal one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robustgait.control.robust_law import RobustLaw
from robustgait.spec import Scenario
from robustgait.validation.laws import (
    LEAN,
    laws_from_artifacts,
    lean_controller_fields,
    lean_gain,
)
from robustgait.validation.srb import run_srb_trial


def _normal(loop, orbit) -> RobustLaw:
    contact = np.array([loop.sched.contact(k) for k in range(loop.M)])
    return RobustLaw.zero(orbit.Z, contact)


def test_the_gain_is_the_static_balance_and_the_offset_is_downwind_and_clipped(spec) -> None:
    r = spec.robot
    g = lean_gain(spec)
    assert g == pytest.approx(r.com_height_m / (r.mass_kg * r.gravity_mps2), rel=1e-15)
    # the moment of the weight about the COM cancels that of the ground's reaction -F, h below
    F = 50.0
    assert r.mass_kg * r.gravity_mps2 * (g * F) == pytest.approx(r.com_height_m * F)
    law = RobustLaw(
        np.zeros((12, 1)), np.zeros((2, 1, 16)), np.zeros((2, 16)), np.ones((2, 4), bool),
        lean_m_per_N=g, lean_max_m=0.12,
    )  # fmt: skip
    dp = law.lean_offset(np.array([F, -F, 7.0]))
    np.testing.assert_allclose(dp, [[g * F, -g * F]] * 2)  # both landing feet, downwind
    np.testing.assert_array_equal(law.lean_offset(np.array([1e4, -1e4, 0.0])), [[0.12, -0.12]] * 2)
    np.testing.assert_array_equal(law.lean_offset(None), np.zeros((2, 2)))
    plain = dataclasses.replace(law, lean_m_per_N=None)
    np.testing.assert_array_equal(plain.lean_offset(np.array([F, F, 0.0])), np.zeros((2, 2)))
    assert law.moves_footholds and not plain.moves_footholds


def test_the_lean_law_of_the_spec(spec, orbit) -> None:
    """Its observer filters over one stance, is clipped where the offset is, and does not
    enter the MPC's prediction."""
    contact = np.ones((spec.gait.period_samples, 4), bool)
    law = laws_from_artifacts(spec, {"gait": {"z_aug": orbit.Z, "contact": contact}}, (LEAN,))[LEAN]
    f = lean_controller_fields(spec)
    stance_s = spec.gait.period_samples // 2 * spec.gait.dt_s
    assert law.observer_gain == pytest.approx(spec.gait.dt_s / stance_s)
    assert law.observer_max_N * law.lean_m_per_N == pytest.approx(spec.validation.lean_max_m)
    assert law.mpc_disturbance(np.ones(3)) is None and not law.observer_predicts
    assert law.lean_m_per_N == f["lean_m_per_N"] and np.all(law.K == 0)
    # lean_max_y_m = 0: the feet lean only along x
    along_x = dataclasses.replace(law, **lean_controller_fields(spec.model_copy(update={
        "validate_": spec.validation.model_copy(update={"lean_max_y_m": 0.0})})))  # fmt: skip
    dp = along_x.lean_offset(np.array([30.0, 30.0, 0.0]))
    assert np.all(dp[:, 1] == 0.0) and np.all(dp[:, 0] > 0.0)


def test_the_template_leans_downwind_under_a_sustained_force(spec, loop, orbit) -> None:
    """A 40 N lateral push (half sine over 3 s): with the lean, the stance feet stand downwind
    of where the normal MPC's stand, by about the gain times the filtered force; without a
    force the lean changes nothing but rounding."""
    normal = _normal(loop, orbit)
    lean = dataclasses.replace(normal, name=LEAN, **lean_controller_fields(spec))
    calm = Scenario(kind="none", duration_s=1.0)
    a, b = (run_srb_trial(spec, calm, law, orbit.Z[0]) for law in (normal, lean))
    # (the residual on the orbit is rounding, about 1e-13 N, so the offset is about 1e-16 m)
    np.testing.assert_allclose(a.data["z_aug"], b.data["z_aug"], rtol=0, atol=1e-12)
    push = Scenario(kind="push", axis="y", peak_N=40.0, start_s=0.5, end_s=3.5, duration_s=3.5)
    logs = [run_srb_trial(spec, push, law, orbit.Z[0]) for law in (normal, lean)]
    assert all(log.survived for log in logs)
    t = np.arange(logs[0].data["z_aug"].shape[0]) * spec.gait.dt_s
    window = (t > 1.8) & (t < 2.4)  # near the push's peak, after the filter caught up
    offset = []
    for log in logs:
        z = log.data["z_aug"][window]
        offset.append(np.mean(z[:, [13, 15]] - z[:, [1]]))  # stance feet y relative to the COM
    moved = offset[1] - offset[0]
    expected = lean_gain(spec) * 40.0  # 0.082 m at the peak
    assert 0.5 * expected < moved < 1.1 * expected, (moved, expected)
