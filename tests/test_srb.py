"""The SRB template (eq. 1) against its Euler linearization (eq. 25-26) and complex steps."""

from __future__ import annotations

import numpy as np

from robustgait.analysis.jacobians import complex_step_jacobian
from robustgait.assemble import srb_params
from robustgait.model.srb import A_op, B_op_leg, E_op, srb_rhs, srb_step

RTOL_FD = 1e-6  # central differences with step 1e-6 on O(1) quantities: error ~1e-10
RTOL_CS = 1e-10  # complex step vs central differences: limited by the differences


def _fd(f, x0, h=1e-6):
    cols = []
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = h
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
    return np.stack(cols, axis=1)


def _state(psi=0.3):
    x = np.zeros(12)
    x[0:3] = [0.1, -0.05, 0.25]
    x[3] = 0.5
    x[8] = psi
    return x


def _feet():
    return np.array([[0.3, -0.18, 0.0], [0.3, 0.08, 0.0], [-0.07, -0.18, 0.0], [-0.07, 0.08, 0.0]])


def test_input_matrix_of_eq25_matches_nonlinear_dynamics(spec):
    """At roll = pitch = 0, omega = 0, d(rhs)/du of eq. (1) equals B_op/dt of eq. (25)."""
    p = srb_params(spec)
    x, feet = _state(), _feet()

    def rhs_u(u):
        f = u.reshape(4, 3)
        return srb_rhs(p, x, f.sum(0), f.sum(0), np.cross(feet, f).sum(0))

    J = _fd(rhs_u, np.zeros(12))
    for leg in range(4):
        B = B_op_leg(p, feet[leg] - x[0:3], x[8], 1.0)
        np.testing.assert_allclose(J[:, 3 * leg : 3 * leg + 3], B, rtol=RTOL_FD, atol=1e-9)


def test_state_matrix_of_eq25_and_the_term_it_drops(spec):
    """d(rhs)/dx has the identity blocks of A_op, plus the COM-position dependence of the
    torque that eq. (30) ignores (docs/design.md §3 trap 2)."""
    p = srb_params(spec)
    feet = _feet()
    f = np.tile([0.0, 0.0, 61.0], 4).reshape(4, 3)

    def rhs_x(x):
        return srb_rhs(p, x, f.sum(0), f.sum(0), np.cross(feet, f).sum(0))

    J = _fd(rhs_x, _state())
    Ac = A_op(1.0) - np.eye(12)
    np.testing.assert_allclose(J[0:3], Ac[0:3], atol=1e-9)
    np.testing.assert_allclose(J[6:9, 9:12], np.eye(3), atol=1e-9)
    # torque depends on r through r_j = p_j - r: a non-zero block absent from eq. (25)
    assert np.abs(J[9:12, 0:3]).max() > 1.0


def test_disturbance_enters_as_a_force_on_the_com(spec):
    p = srb_params(spec)
    x, feet, u = _state(), _feet(), np.zeros(12)
    # the plant is affine in w at fixed x, u: a large step (N) has no truncation error
    J = _fd(lambda w: srb_step(p, x, u, w, feet, 0.00625, 4), np.zeros(3), h=1e-2)
    dt = 0.00625
    np.testing.assert_allclose(J[3:6], E_op(p, dt)[3:6], rtol=1e-9)
    np.testing.assert_allclose(J[0:3], 0.5 * dt * E_op(p, dt)[3:6], rtol=1e-9)
    assert np.abs(J[9:12]).max() < 1e-12  # no moment about the COM


def test_complex_step_matches_central_differences_through_rk4(spec):
    p = srb_params(spec)
    feet = _feet()
    u = np.tile([3.0, -2.0, 61.0], 4)
    x0 = _state() + 0.05 * np.random.default_rng(0).standard_normal(12)

    def step(x):
        return srb_step(p, x, u, np.zeros(3), feet, 0.00625, 4)

    Jcs = complex_step_jacobian(step, x0)
    Jfd = _fd(step, x0)
    assert np.linalg.norm(Jcs - Jfd) / np.linalg.norm(Jcs) < RTOL_CS
