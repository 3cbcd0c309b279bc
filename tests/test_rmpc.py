"""The multi-stage robust MPC (``robustgait.control.rmpc``): zero vertices are the normal MPC,
every vertex's plan meets its constraints, the first input is common, and the disturbance
enters the prediction as the module's formula says (checked against a step-by-step roll-out
of the Euler model)."""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.assemble import convex_mpc
from robustgait.control.rmpc import D_DIM, RobustMPC, disturbance_matrix
from robustgait.model.srb import NX, A_op, d_op
from robustgait.spec import load_spec
from tests.conftest import PAPER_SPEC, TUNED_SPEC

ATOL_U_N = 1e-9
PERTURBATIONS = (0.0, 1e-2, 1e-1, 0.3)


def _states(orbit, rng, every=3):
    for k in range(0, orbit.Z.shape[0] - 1, every):
        for scale in PERTURBATIONS:
            z = orbit.Z[k] + scale * rng.standard_normal(orbit.Z.shape[1])
            yield k, z[:NX], z[NX:].reshape(2, 2).copy()


@pytest.mark.parametrize("p", [1, 2, 3])
@pytest.mark.parametrize("spec_path", [PAPER_SPEC, TUNED_SPEC])
def test_zero_vertices_are_the_normal_mpc(orbit, p, spec_path) -> None:
    mpc = convex_mpc(load_spec(spec_path))
    rmpc = RobustMPC(mpc, p)
    rng = np.random.default_rng(1)
    n_active = 0
    for k, x, st in _states(orbit, rng):
        normal = mpc.solve(k, x, st)
        robust = rmpc.solve(k, x, st, vertices=np.zeros((p, D_DIM)))
        np.testing.assert_allclose(robust.u0, normal.u0, rtol=0, atol=ATOL_U_N)
        # every vertex's plan is the normal plan
        for U in rmpc.vertex_inputs(robust.U):
            np.testing.assert_allclose(U, normal.U, rtol=0, atol=1e-7)
        n_active += int(normal.qp.active_rows.any() or normal.qp.active_bounds.any())
    assert n_active > 5  # both the interior solve and daqp's active set were compared


def test_v_offset_enters_as_in_the_normal_mpc(orbit) -> None:
    mpc = convex_mpc(load_spec(PAPER_SPEC))
    rmpc = RobustMPC(mpc, 2)
    rng = np.random.default_rng(2)
    for k, x, st in _states(orbit, rng, every=10):
        v = 10.0 * rng.standard_normal(12)
        np.testing.assert_allclose(
            rmpc.solve(k, x, st, v_offset=v).u0, mpc.solve(k, x, st, v).u0, atol=ATOL_U_N
        )


def test_every_vertex_plan_meets_its_constraints_and_shares_u0(orbit) -> None:
    mpc = convex_mpc(load_spec(PAPER_SPEC))
    rmpc = RobustMPC(mpc, 3)
    rng = np.random.default_rng(3)
    n_active, spread = 0, 0.0
    for k, x, st in _states(orbit, rng, every=6):
        d = rng.uniform(-1, 1, (3, D_DIM)) * np.array([3.0, 3.0, 3.0, 5.0, 5.0, 5.0])
        sol = rmpc.solve(k, x, st, vertices=d)
        Uj = rmpc.vertex_inputs(sol.U)
        for U in Uj:
            f = U.reshape(-1, 3)
            slack = mpc.cone.slacks(f)
            assert slack.min() >= -1e-8, "friction cone violated on a vertex"
            assert f[:, 2].min() >= -1e-8 and f[:, 2].max() <= mpc.f_max + 1e-8
        # the common first input: u_0 is one variable, the same on every vertex
        np.testing.assert_array_equal(Uj[:, :6], np.tile(sol.U[:6], (3, 1)))
        spread = max(spread, float(np.ptp(Uj[:, 6:], axis=0).max()))
        n_active += int(sol.qp.active_rows.any() or sol.qp.active_bounds.any())
        assert sol.margin_N >= -1e-8
    assert n_active > 0
    assert spread > 1.0  # the vertices' later forces differ: the plans are really per vertex


def test_prediction_is_the_euler_rollout_with_the_disturbance(orbit) -> None:
    spec = load_spec(PAPER_SPEC)
    mpc = convex_mpc(spec)
    rmpc = RobustMPC(mpc, 2)
    k = 5
    x, st = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
    d = np.array([[1.0, -2.0, 0.5, 3.0, -1.0, 2.0], [-1.0, 0.5, 0.0, 0.0, 2.0, -3.0]])
    sol = rmpc.solve(k, x, st, vertices=d)
    X = rmpc.predicted_states(k, x, st, sol.U, d)
    data = mpc.build(k, x, st)
    A, dop, Ed = A_op(mpc.dt), d_op(mpc.params, mpc.dt), disturbance_matrix(mpc.dt)
    for j, U in enumerate(rmpc.vertex_inputs(sol.U)):
        # B_op u of every sample from the condensed matrix: the columns of S_u's first block row
        Xn = mpc.Sx @ data.x0 + data.Su @ U + mpc.Sd  # the nominal prediction
        xi = data.x0.copy()
        xn = data.x0.copy()
        for i in range(mpc.N):
            Bu = Xn[i * NX : (i + 1) * NX] - (A @ xn + dop)  # B_op u_i, read off the nominal
            xn = A @ xn + dop + Bu
            xi = A @ xi + dop + Bu + Ed @ d[j]
            np.testing.assert_allclose(X[j, i], xi, rtol=0, atol=1e-12)


def test_a_disturbance_vertex_moves_u0_against_it(orbit) -> None:
    """All vertices at one d: the plan compensates a constant push, u_0 moves against it."""
    mpc = convex_mpc(load_spec(PAPER_SPEC))
    rmpc = RobustMPC(mpc, 2)
    k = 0
    x, st = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
    d = np.zeros((2, D_DIM))
    d[:, 1] = 2.0  # +2 m/s² along y on both vertices
    fy0 = mpc.solve(k, x, st).u0[1::3].sum()
    dfy = rmpc.solve(k, x, st, vertices=d).u0[1::3].sum() - fy0
    dfy2 = rmpc.solve(k, x, st, vertices=2 * d).u0[1::3].sum() - fy0
    # N: a force against the unmodeled acceleration, linear in it where nothing binds. Over the
    # 44 ms horizon the MPC sees little of it (1.6 N of the 25 N that would cancel it).
    assert dfy < -1.0
    assert dfy2 == pytest.approx(2 * dfy, rel=1e-9)


def test_rmpc_needs_a_vertex() -> None:
    with pytest.raises(ValueError, match="at least one vertex"):
        RobustMPC(convex_mpc(load_spec(PAPER_SPEC)), 0)
