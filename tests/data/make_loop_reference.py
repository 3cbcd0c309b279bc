"""Writes ``loop_reference.npz``: the layered loop's trajectory over its first simulated second.

The fixture pins what the controller does, so that speed work on the loop (WBC assembly, MPC
build, measurement, logging) can be checked to change nothing (``tests/test_loop_reference.py``,
tolerance 1e-9). It was generated from the code before that work (commit 63507dc) with::

    .venv/bin/python tests/data/make_loop_reference.py

Two runs on flat ground, both from the same stored orbit Z (so the test does not depend on the
orbit search): the normal MPC, and a random nonzero robust law acting from t = 0
(``law_start_s = 0``) with the spec's size limit. qpos is kept every ``EVERY`` ms, f_des at
every MPC sample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robustgait.assemble import layered_loop
from robustgait.control.robust_law import RobustLaw
from robustgait.sim.layered import LayeredConfig
from robustgait.spec import GaitSpec, load_spec
from robustgait.validation.a1 import build_scene

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "gaits" / "paper" / "trot_0p5.toml"
OUT = Path(__file__).with_name("loop_reference.npz")
SECONDS = 1.0
EVERY = 2  # keep qpos every 2 ms (the fixture stays small)
LAW_SEED, LAW_SCALE = 7, 30.0


def random_law(Z: np.ndarray, contact: np.ndarray, v_max_N: float) -> RobustLaw:
    """A random gain in the original coordinates (Lambda = I), seeded."""
    n = Z.shape[1]
    rng = np.random.default_rng(LAW_SEED)
    return RobustLaw(
        K=rng.standard_normal((12, n)) * LAW_SCALE,
        Lambda_inv=np.repeat(np.eye(n)[None], contact.shape[0] + 1, axis=0),
        Z_star=Z,
        contact=contact,
        name="random",
        v_max_N=v_max_N,
    )


def run(spec: GaitSpec, law: RobustLaw, config: LayeredConfig) -> tuple[np.ndarray, np.ndarray]:
    """qpos every EVERY ms (after each step) and f_des per MPC sample over SECONDS."""
    loop = layered_loop(spec, law, build_scene(spec.scenario("flat")), config=config)
    qpos, f_des = [], []
    for i in range(round(SECONDS / loop.h)):
        loop.tick()
        if loop.mpc_ran:
            f_des.append(loop.f_des.copy())
        if i % EVERY == EVERY - 1:
            qpos.append(loop.data.qpos.copy())
    return np.array(qpos), np.array(f_des)


def main() -> None:
    from robustgait.analysis.orbit import find_orbit
    from robustgait.assemble import orbit_settings, template_loop

    spec = load_spec(SPEC)
    tl = template_loop(spec)
    Z = find_orbit(tl, orbit_settings(spec)).Z
    contact = tl.sched.contact_table()
    normal = RobustLaw.zero(Z, contact)
    robust = random_law(Z, contact, spec.validation.v_max_N)
    q_n, f_n = run(spec, normal, LayeredConfig())
    q_r, f_r = run(spec, robust, LayeredConfig(law_start_s=0.0, law_ramp_s=0.0))
    np.savez_compressed(
        OUT, Z=Z, qpos_normal=q_n, f_des_normal=f_n, qpos_robust=q_r, f_des_robust=f_r
    )
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
