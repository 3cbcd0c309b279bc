"""The compiled MPC sample path against the numpy code it replaces.

``ConvexMPC.solve`` takes a compiled build and one plain daqp call for float64 input
(:mod:`robustgait.control.mpc_kernels`); ``ConvexMPC.solve_general`` is the numpy build with
:class:`~robustgait.control.qp.QPSolver`, the path of complex input and the other backends.
The two must give the same QP, the same active set and the same forces on the orbit (where
no constraint is active and the compiled path's interior solve answers) and off it (where daqp
does); every other kernel of the MPC sample (base plan, footholds, state reader) is checked
against its numpy form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robustgait.assemble import convex_mpc, layered_loop, trot_schedule
from robustgait.control import mpc_kernels
from robustgait.control.mpc import MPCError
from robustgait.control.robust_law import RobustLaw
from robustgait.model.rotations import rpy_from_matrix
from robustgait.model.schedule import TrotSchedule, raibert_foothold, raibert_foothold_xy
from robustgait.model.srb import NX
from robustgait.sim.base_plan import srb_prediction_plan
from robustgait.sim.layered import LayeredConfig
from robustgait.spec import load_spec
from robustgait.validation.a1 import build_scene
from tests.conftest import PAPER_SPEC
from tests.reference.base_plan import srb_prediction_plan_numpy
from tests.reference.measure import com_velocity, footholds_xy, srb_state
from tests.reference.mpc import build_qp_compiled, build_qp_numpy

# The compiled build sums the matrix products left to right where numpy's BLAS may group and
# fuse them differently: the same numbers up to a few ulps of the largest term.
RTOL_BUILD = 1e-12
ATOL_U_N = 1e-9  # forces of ~60 N through the QP: round-off of the build (seen 2e-13 N)
ATOL_PLAN = 1e-12  # base plan entries of order one (seen ~1e-15; a_dd divides by dt)
ATOL_RAIBERT_M = 1e-15  # the same formula on floats, one matrix product done by hand
PERTURBATIONS = (0.0, 1e-2, 1e-1, 0.3)  # the orbit states, then further and further off it
SEED = 0


def _states(orbit, rng):
    """(k, x, stance_xy, v_offset) on every orbit sample and perturbed copies of it."""
    for k in range(orbit.Z.shape[0] - 1):
        for scale in PERTURBATIONS:
            z = orbit.Z[k] + scale * rng.standard_normal(orbit.Z.shape[1])
            for v in (None, 10.0 * rng.standard_normal(12)):
                yield k, z[:NX], z[NX:].reshape(2, 2).copy(), v


@pytest.mark.parametrize("reference", ["absolute", "reanchored"])
def test_fast_solve_is_the_general_solve(orbit, reference) -> None:
    spec = load_spec(PAPER_SPEC, overrides=[f"mpc.position_reference={reference}"])
    mpc = convex_mpc(spec)
    assert mpc.fast
    rng = np.random.default_rng(SEED)
    n_active = 0
    for k, x, st, v in _states(orbit, rng):
        fast, gen = mpc.solve(k, x, st, v), mpc.solve_general(k, x, st, v)
        np.testing.assert_allclose(fast.u0, gen.u0, rtol=0, atol=ATOL_U_N)
        np.testing.assert_allclose(fast.U, gen.U, rtol=0, atol=ATOL_U_N)
        np.testing.assert_array_equal(fast.qp.active_rows, gen.qp.active_rows)
        np.testing.assert_array_equal(fast.qp.active_bounds, gen.qp.active_bounds)
        assert fast.margin_N == pytest.approx(gen.margin_N, abs=ATOL_U_N)
        assert fast.qp.status == gen.qp.status == "optimal"
        n_active += int(gen.qp.active_rows.any() or gen.qp.active_bounds.any())
    # both branches ran: the interior solve on the orbit, daqp where the cone or a bound binds
    assert n_active > 20
    assert orbit.constraint_margin_N > 0


def test_compiled_build_is_the_numpy_build(loop, orbit) -> None:
    """H and g of the kernel (with and without the cost offset) against ConvexMPC.build."""
    mpc = loop.mpc
    rng = np.random.default_rng(SEED + 1)
    for k, x, st, v in _states(orbit, rng):
        H, g = build_qp_compiled(mpc, k, x, st, v)
        H_ref, g_ref = build_qp_numpy(mpc, k, x, st, v)
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=RTOL_BUILD * abs(H_ref).max())
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=RTOL_BUILD * abs(g_ref).max())


def test_complex_input_takes_the_general_path(loop, orbit) -> None:
    """Complex-step callers get the numpy build; the compiled path never sees them."""
    k = 3
    x = orbit.Z[k, :NX] + 1e-20j * np.arange(NX)
    data = loop.mpc.build(k, x, orbit.Z[k, NX:].reshape(2, 2))
    assert data.H.dtype == complex and abs(data.H.imag).max() > 0


def test_qp_failure_is_the_same_mpc_error(spec, loop, orbit, monkeypatch) -> None:
    mpc = convex_mpc(spec)
    monkeypatch.setattr(mpc_kernels, "interior_solution", lambda *a: False)  # daqp's turn
    monkeypatch.setattr(mpc, "_daqp_solve", lambda *a: (np.zeros(42), 0.0, -1, {}))
    with pytest.raises(MPCError, match="sample 4 with status 'daqp_exitflag_-1'.*feasible"):
        mpc.solve(4, orbit.Z[4, :NX], orbit.Z[4, NX:].reshape(2, 2))


def test_raibert_on_floats_is_raibert(loop) -> None:
    rng = np.random.default_rng(SEED + 2)
    for _ in range(200):
        leg = int(rng.integers(4))
        r, v, psi = rng.standard_normal(2), rng.standard_normal(2), float(rng.uniform(-1, 1))
        ref = raibert_foothold(loop.params, loop.sched, leg, r, v, psi)
        xy = raibert_foothold_xy(
            loop.params, loop.sched, leg, *r.tolist(), *v.tolist(), math.cos(psi), math.sin(psi)
        )
        np.testing.assert_allclose(xy, ref, rtol=0, atol=ATOL_RAIBERT_M)


@pytest.fixture(scope="module")
def a1_loop(spec, orbit):
    """A layered loop on flat ground, about to start (standing up and first steps)."""
    law = RobustLaw.zero(orbit.Z, trot_schedule(spec).contact_table())
    return layered_loop(
        spec, law, build_scene(spec.scenario("flat")), config=LayeredConfig()
    )


def test_sample_path_readers_and_plan_match_numpy(a1_loop) -> None:
    """At many MPC samples of a run: the state reader against MuJoCo's own readers, and the
    compiled base plan against the numpy plan (also with a perturbed f_des, the probe's use)."""
    loop = a1_loop
    rng = np.random.default_rng(SEED + 3)
    checked = 0
    for _ in range(400):
        loop.tick()
        if not loop.mpc_ran:
            continue
        k, t_s, x, r_abs, feet = loop._plan_inputs
        data, meas = loop.data, loop.meas
        ref = loop.reference_xy(t_s)
        x_ref = np.concatenate(
            [
                data.subtree_com[meas.trunk] - np.array([*ref, 0.0]),
                com_velocity(meas, data),
                rpy_from_matrix(data.xmat[meas.trunk].reshape(3, 3)),
                data.qvel[3:6],
            ]
        )
        np.testing.assert_allclose(srb_state(meas, data, ref), x_ref, rtol=0, atol=1e-15)
        for f_des in (loop.f_des, loop.f_des + rng.standard_normal((4, 3))):
            args = (loop.params, 0.0, loop.dt, t_s, x, r_abs, f_des, feet, loop.contact)
            a, b = srb_prediction_plan(*args), srb_prediction_plan_numpy(*args)
            for P, Q in ((a.P0, b.P0), (a.P1, b.P1), (a.P2, b.P2)):
                np.testing.assert_allclose(P, Q, rtol=0, atol=ATOL_PLAN)
            assert a.t0_s == b.t0_s
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("variant", ["identity", "S", "no_position", "unlimited"])
def test_compiled_robust_term_is_the_numpy_law(variant) -> None:
    rng = np.random.default_rng(SEED + 4)
    M, n = 60, 16
    table = TrotSchedule(M=M, dt_s=0.00625, speed_mps=0.5, raibert_gain_s=0.03).contact_table()
    m = 14 if variant == "S" else n
    law = RobustLaw(
        K=30.0 * rng.standard_normal((12, m)),
        Lambda_inv=rng.standard_normal((M + 1, m, m)),
        Z_star=rng.standard_normal((M + 1, n)),
        contact=table,
        position_feedback=variant != "no_position",
        v_max_N=None if variant == "unlimited" else 20.0,
        S=rng.standard_normal((m, n)) if variant == "S" else None,
    )
    for k in range(-2, 2 * M + 3):
        z, w = rng.standard_normal(n), float(rng.uniform())
        v, ref = law(k, z, w), law.call_numpy(k, z) * w
        np.testing.assert_allclose(v, ref, rtol=0, atol=1e-12 * max(1.0, abs(ref).max()))
        assert (v[~np.repeat(table[k % M], 3)] == 0).all()


def test_mpc_sample_reader_is_the_separate_readers(a1_loop) -> None:
    loop = a1_loop
    for _ in range(60):
        loop.tick()
        data, meas = loop.data, loop.meas
        ref = loop.reference_xy(loop.t_s)
        for legs in ((0, 3), (1, 2)):
            x, feet, z = meas.mpc_sample(data, legs, ref)
            np.testing.assert_allclose(x, srb_state(meas, data, ref), rtol=0, atol=1e-15)
            np.testing.assert_array_equal(feet, meas.feet(data))
            np.testing.assert_array_equal(z[:12], x)
            np.testing.assert_array_equal(z[12:].reshape(2, 2), footholds_xy(meas, data, legs, ref))


def test_contact_table_and_stance_mask() -> None:
    sched = TrotSchedule(M=60, dt_s=0.00625, speed_mps=0.5, raibert_gain_s=0.03)
    for k in range(-3, 130):
        c = sched.contact(k)
        assert c.tolist() == [leg in sched.stance_legs(k) for leg in range(4)]
        c[:] = False  # a copy: the schedule's table is unchanged
    assert sched.contact_table().sum() == 2 * 60
    Z, table = np.zeros((61, 16)), sched.contact_table()
    law = RobustLaw(np.ones((12, 16)), np.repeat(np.eye(16)[None], 61, axis=0), Z, table)
    for k in (0, 29, 30, 59, 61):
        v = law(k, np.ones(16))
        np.testing.assert_array_equal(v != 0, np.repeat(table[k % 60], 3))
