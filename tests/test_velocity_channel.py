"""The correction as a change of the MPC's tracked velocity (analysis/velocity_channel.py): the
cost offset against a rebuilt reference, the input Jacobian against central differences of the
solver, and ``h2_velocity`` in the nonlinear template against its design."""

from __future__ import annotations

import copy
import dataclasses

import h5py
import numpy as np
import pytest

from robustgait.analysis.certify.periodic import periodic_product, spectral_radius
from robustgait.analysis.jacobians import reference_jacobians
from robustgait.model.schedule import reference_horizon
from robustgait.model.srb import NX
from tests.reference.mpc import solve_differences
from tests.reference.period_map import template_period_map


def test_the_velocity_reference_gain_is_the_rebuilt_reference(loop, orbit) -> None:
    """g - Gamma dv equals the linear term of an MPC whose reference horizon was rebuilt at
    the commanded speed plus dv_x (reference_horizon), and shifted by hand for dv_y."""
    mpc, Z, k, dv = loop.mpc, orbit.Z, 7, np.array([0.03, -0.02])
    x, st = Z[k, :NX], Z[k, NX:].reshape(2, 2)
    other = copy.deepcopy(mpc)
    faster = dataclasses.replace(mpc.sched, speed_mps=mpc.sched.speed_mps + dv[0])
    X = reference_horizon(mpc.params, faster, mpc.N)
    t = mpc.dt * np.arange(1, mpc.N + 1)
    X[:, 1], X[:, 4] = dv[1] * t, dv[1]
    other.x_des = X.reshape(-1)
    other._condense_constants()
    np.testing.assert_allclose(
        mpc.build(k, x, st).g - mpc.velocity_reference_gain @ dv,
        other.build(k, x, st).g,
        rtol=1e-10,
        atol=1e-8,
    )


def test_reference_jacobians_match_central_differences_of_the_solver(loop, orbit) -> None:
    """J_k by complex steps at the active set against (u0(+h) - u0(-h)) / 2h of the solver
    the loops use (daqp, compiled path), at three samples."""
    Z = orbit.Z
    J = reference_jacobians(loop, Z, [s.qp for s in orbit.solutions])
    for k in (0, 17, 44):
        np.testing.assert_allclose(
            J[k], solve_differences(loop, Z, k, "ref_offset", 2, 1e-5), rtol=1e-6, atol=1e-6
        )
    assert np.abs(J).max() > 1.0  # N per m/s: the channel does move the forces


def test_h2_velocity_in_the_template_is_the_loop_it_was_designed_for(pipeline, spec) -> None:
    """The period map of the template running ``h2_velocity`` (central differences of
    run_srb_trial, no force) has the spectral radius of prod_k (A_k + B_k J_k K_r Lambda_inv_k),
    the one synth recorded; its force term is zero."""
    from robustgait.artifacts import read_artifact
    from robustgait.pipeline import load_laws

    law = load_laws(spec, pipeline, ("h2_velocity",))[0]["h2_velocity"]
    lin = read_artifact(pipeline / "linearize.h5", "linearize", spec)
    fl = read_artifact(pipeline / "floquet.h5", "floquet", spec)
    with h5py.File(pipeline / "synth.h5") as h:
        g = h["periodic_velocity"]
        K_r, J, rho = g["K"][()], g["J"][()], g.attrs["rho"]
        assert g.attrs["certified"] and g.attrs["survival_h2"] < h.attrs["survival_h2_normal"]
    assert np.array_equal(law.K_ref, K_r) and not law.K.any() and np.abs(K_r).max() > 0
    A, B = lin["A_cl"], lin["B"]
    M = A.shape[0]
    Li = fl["Lambda_inv"][:M]
    designed = spectral_radius(
        periodic_product(np.stack([A[k] + B[k] @ J[k] @ K_r @ Li[k] for k in range(M)]))
    )
    assert designed == pytest.approx(rho, rel=1e-9)
    assert spectral_radius(template_period_map(spec, law)) == pytest.approx(designed, rel=1e-4)
