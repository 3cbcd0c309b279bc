"""Same control: the layered loop's first simulated second against a stored reference.

``tests/data/loop_reference.npz`` holds qpos (every 2 ms) and f_des (every MPC sample) of the
loop as it was before the speed work (``tests/data/make_loop_reference.py`` says how it was
made): on flat ground with the normal MPC, and with a random nonzero robust law acting from
t = 0. The fast paths (preallocated WBC assembly, cached MPC build, per-tick diagnostics off)
must reproduce it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from robustgait.assemble import trot_schedule
from robustgait.control.robust_law import RobustLaw
from robustgait.sim.layered import LayeredConfig

DATA = Path(__file__).parent / "data"
TRAJ_ATOL = 1e-9  # trajectories agree to 1e-9 over the first simulated second (m, rad)
F_DES_ATOL_N = 1e-9 * 100.0  # the same relative agreement on forces of ~100 N


def _maker():
    spec = importlib.util.spec_from_file_location("make_ref", DATA / "make_loop_reference.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ref():
    return np.load(DATA / "loop_reference.npz")


@pytest.mark.parametrize(("which", "diagnostics"), [("normal", True), ("robust", False)])
def test_first_second_matches_the_reference(spec, ref, which, diagnostics) -> None:
    """Diagnostics off (campaigns) or on (single runs): the control is the same."""
    mk = _maker()
    Z = ref["Z"]
    contact = trot_schedule(spec).contact_table()
    if which == "normal":
        law = RobustLaw.zero(Z, contact)
        config = LayeredConfig(diagnostics=diagnostics)
    else:
        law = mk.random_law(Z, contact, spec.validation.v_max_N)
        config = LayeredConfig(law_start_s=0.0, law_ramp_s=0.0, diagnostics=diagnostics)
    qpos, f_des = mk.run(spec, law, config)
    assert qpos.shape == ref[f"qpos_{which}"].shape
    np.testing.assert_allclose(qpos, ref[f"qpos_{which}"], rtol=0, atol=TRAJ_ATOL)
    np.testing.assert_allclose(f_des, ref[f"f_des_{which}"], rtol=0, atol=F_DES_ATOL_N)
