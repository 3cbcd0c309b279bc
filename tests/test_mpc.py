"""The MPC QP (eq. 5): backends agree, constraints hold, and eq. (29) matches the QP."""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.analysis.jacobians import paper_mpc_gain
from robustgait.assemble import convex_mpc
from robustgait.control.qp import BACKENDS, QPSolver
from robustgait.model.srb import NX, B_op_leg

ATOL_BACKENDS_N = 1e-5  # interior-point backends run at 1e-10 tolerances; forces ~60 N
RTOL_EQ29 = 1e-6  # central differences of an exact active-set QP solution, step 1e-5
RTOL_BUILD = 1e-12  # the same sums in another order (structured build vs dense products)


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_agree_on_orbit_states(spec, loop, orbit, backend):
    mpc = convex_mpc(spec, backend)
    for k in (0, 17, 31, 59):
        x, st = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
        ref = loop.mpc.solve(k, x, st)
        sol = mpc.solve(k, x, st)
        np.testing.assert_allclose(sol.u0, ref.u0, atol=ATOL_BACKENDS_N)


def test_swing_legs_carry_no_force_and_cone_holds(orbit, loop):
    for k, s in enumerate(orbit.solutions):
        f = s.u0.reshape(4, 3)
        assert np.all(f[~loop.sched.contact(k)] == 0.0)
        st = f[loop.sched.contact(k)]
        assert np.all(loop.mpc.cone.slacks(st) >= -1e-9)
        assert np.all((st[:, 2] >= 0) & (st[:, 2] <= loop.mpc.f_max))


def test_assumption2_margin_is_positive(orbit):
    assert orbit.constraint_margin_N > 1.0
    assert all(not s.qp.active_rows.any() and not s.qp.active_bounds.any() for s in orbit.solutions)


def test_eq29_gain_matches_finite_differences_of_the_qp(loop, orbit):
    """d pi/d x of eq. (29) (uncondensed KKT) against central differences of the condensed QP
    solved by daqp, with the foot vectors frozen as the paper assumes."""
    mpc = loop.mpc
    solver = QPSolver("daqp")
    for k in (0, 40):
        x0, st = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
        data = mpc.build(k, x0, st)
        qSu = mpc.q_bar[:, None] * data.Su

        def u0(x, data=data, qSu=qSu, k=k):
            # only the linear term moves with x when the foot vectors are frozen
            g = qSu.T @ (mpc.Sx @ x + mpc.Sd - mpc.x_des) - mpc._r_bar[k] * mpc._u_des
            res = solver.solve(data.H, g, mpc.lb, mpc.ub, mpc.G, mpc.h)
            assert res.ok
            return mpc.first_input(data, res.x)

        h = 1e-5
        fd = np.stack([(u0(x0 + h * e) - u0(x0 - h * e)) / (2 * h) for e in np.eye(NX)], axis=1)
        K29 = paper_mpc_gain(mpc, k, x0, st)
        assert np.linalg.norm(K29 - fd) / np.linalg.norm(fd) < RTOL_EQ29


def test_solve_time_is_recorded(orbit):
    assert all(s.qp.solve_time_s > 0 for s in orbit.solutions)


@pytest.mark.parametrize("dtype", [float, complex])
def test_structured_build_is_the_condensed_qp(loop, orbit, dtype):
    """H = S_u' Q S_u + R and g = S_u' Q (x_free - x_des) - R u_des with S_u assembled from
    the horizon's B_op blocks directly (eq. 26), for real and complex-step input."""
    mpc = loop.mpc
    for k in (0, 27, 33, 59):
        x = orbit.Z[k, :NX].astype(dtype) + (1e-3j if dtype is complex else 0.0)
        st = orbit.Z[k, NX:].reshape(2, 2)
        data = mpc.build(k, x, st)
        feet = mpc.horizon_feet(k, x, st)
        A = mpc.Sx[:NX]
        Su = np.zeros((mpc.N * NX, 6 * mpc.N), dtype=data.H.dtype)
        for j in range(mpc.N):
            B = np.zeros((NX, 6), dtype=data.H.dtype)
            for s, leg in enumerate(data.legs[j]):
                arm = np.array([feet[j, leg, 0] - x[0], feet[j, leg, 1] - x[1], -x[2]])
                B[:, 3 * s : 3 * s + 3] = B_op_leg(loop.params, arm, x[8], mpc.dt)
            blk = B
            for i in range(j, mpc.N):
                Su[i * NX : (i + 1) * NX, 6 * j : 6 * j + 6] = blk
                blk = A @ blk
        r = mpc._r_bar[k]
        H = Su.T @ (mpc.q_bar[:, None] * Su) + np.diag(r)
        g = Su.T @ (mpc.q_bar * (mpc.Sx @ x + mpc.Sd - mpc.x_des)) - r * mpc._u_des
        np.testing.assert_allclose(data.H, H, rtol=RTOL_BUILD, atol=RTOL_BUILD * abs(H).max())
        np.testing.assert_allclose(data.g, g, rtol=RTOL_BUILD, atol=RTOL_BUILD * abs(g).max())
        np.testing.assert_allclose(data.Su, Su, rtol=RTOL_BUILD, atol=1e-15)
