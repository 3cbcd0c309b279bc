"""The compiled contact pass (robustgait.sim.contacts) against the Python methods it replaces.

``SRBMeasure.scan_contacts`` must give the same foot forces as ``mj_contactForce`` summed per
foot (``foot_forces``) and the same fall verdict and stumble count as ``ground_touches``, on
every contact MuJoCo makes: feet, calves on blocks, the trunk and hips on the floor.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robustgait.sim.a1 import load_model
from robustgait.sim.measure import SRBMeasure
from robustgait.sim.terrain import BlockTerrain
from tests.reference.contacts import tumbling_states

FORCE_ATOL_N = 1e-9  # the same three products per contact, summed in another order


@pytest.mark.parametrize("blocks_fail", [False, True])
@pytest.mark.parametrize("terrain", [False, True])
def test_compiled_pass_equals_the_python_methods(terrain: bool, blocks_fail: bool) -> None:
    model = load_model(terrain=BlockTerrain(3.0, block_height_m=0.08, seed=3) if terrain else None)
    meas = SRBMeasure(model, blocks_fail=blocks_fail)
    assert meas.compiled_contacts
    f_fast, f_ref = np.zeros((4, 3)), np.zeros((4, 3))
    seen = {"falls": 0, "stumbles": 0, "feet": 0}
    x_m = (0.8, 3.4) if terrain else (-0.5, 1.5)  # the blocks lie on x in [0.6, 3.6]
    for data in tumbling_states(model, seed=7 + int(terrain), n_drops=20, x_m=x_m):
        fast = meas.scan_contacts(data, f_fast)
        ref = meas.ground_touches(data)
        meas.foot_forces(data, f_ref)
        assert fast == ref
        np.testing.assert_allclose(f_fast, f_ref, rtol=0, atol=FORCE_ATOL_N)
        seen["falls"] += ref[0] >= 0
        seen["stumbles"] += ref[2] > 0
        seen["feet"] += bool(np.any(f_ref[:, 2] > 1.0))
    # the comparison covered loaded feet, falls and (with blocks that do not fail) stumbles
    assert seen["feet"] > 100 and seen["falls"] > 20
    if terrain and not blocks_fail:
        assert seen["stumbles"] > 0


def test_pyramidal_cones_take_the_python_path() -> None:
    model = load_model()
    model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    meas = SRBMeasure(model)
    assert not meas.compiled_contacts
    f, f_ref = np.zeros((4, 3)), np.zeros((4, 3))
    for data in tumbling_states(model, seed=1, n_drops=3):
        assert meas.scan_contacts(data, f) == meas.ground_touches(data)
        np.testing.assert_array_equal(f, meas.foot_forces(data, f_ref))
