"""The certified norm of the correction inside the MPC's prediction
(analysis/observer_channel.py): the predicted force's input Jacobian against central
differences of the solver, the assembled periodic system against a forward simulation of the
nonlinear template with the observer, and the stage's record."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.analysis.certify.periodic_h2 import periodic_h2, shaped
from robustgait.analysis.jacobians import disturbance_jacobians
from robustgait.analysis.observer_channel import (
    feedforward_split,
    observer_design,
    observer_force_gain,
    observer_loop,
)
from robustgait.cli import app
from robustgait.control.robust_law import RobustLaw
from robustgait.model.srb import NX
from robustgait.validation.laws import damper_gain
from tests.conftest import PAPER_SPEC
from tests.reference.mpc import solve_differences


def _contact(loop) -> np.ndarray:
    return np.array([loop.sched.contact(k) for k in range(loop.M)])


def test_disturbance_jacobians_match_central_differences_of_the_solver(loop, orbit) -> None:
    """J_w by complex steps at the active set against (u0(+h) - u0(-h)) / 2h of the daqp solve
    the loops use, at three samples; the vertical column is not in J_w."""
    Z = orbit.Z
    J = disturbance_jacobians(loop, Z, [s.qp for s in orbit.solutions])
    assert J.shape == (loop.M, 12, 2)
    for k in (0, 17, 44):
        np.testing.assert_allclose(
            J[k], solve_differences(loop, Z, k, "disturbance", 3, 1e-3), rtol=1e-6, atol=1e-6
        )
    # the MPC pushes against a predicted force with its stance legs (0.13 of it at the
    # paper's weights, on the fixture's spec)
    share = np.array([J[k].reshape(4, 3, 2)[:, 0, 0].sum() for k in range(loop.M)])
    assert (share < -0.05).all()


@pytest.mark.parametrize("damping_Ns_per_m", [0.0, 200.0])
def test_the_observer_loop_is_the_template_with_the_observer(
    loop, orbit, exact_lin, damping_Ns_per_m
) -> None:
    """A small force sequence drives the nonlinear template from its orbit, the MPC predicting
    with the observer's estimate and cancelling c = 0.5 of it on u_0 (as run_srb_trial does),
    with a force term v = K dz beside it as h2_observer applies one (a velocity damper); the
    periodic system of observer_loop with A + B K, driven by the same force, predicts both the state
    error and the estimate over two periods to second order in the force."""
    M, Z, dt = loop.M, orbit.Z, loop.sched.dt_s
    A, B, E = exact_lin.A_cl, exact_lin.B, exact_lin.E
    n, L, c = A.shape[1], 0.3, 0.5
    scale = np.array([50.0, 50.0, 50.0])
    J = disturbance_jacobians(loop, Z, [s.qp for s in orbit.solutions])
    F = feedforward_split(_contact(loop))
    nz = np.zeros((M, 1, n)), np.zeros((M, 1, 12))
    K = damper_gain(n, damping_Ns_per_m)
    A_K = A + np.einsum("kij,jl->kil", B, K)
    A_o, G_o, _ = observer_loop(A_K, B, E * scale, *nz, J, F, L, c, scale[:2], 0.0)
    law = RobustLaw(
        K, np.stack([np.eye(n)] * 2), Z, _contact(loop), name="h2_observer", observer_gain=L,
        observer_feedforward=c,
    )  # fmt: skip
    obs = law.observer(loop.params.mass_kg)
    obs.max_N = 1e3
    rng = np.random.default_rng(4)
    s, z = np.zeros(A_o.shape[1]), Z[0].copy()
    worst = size = 0.0
    for i in range(2 * M):
        k = i % M
        w = scale * s[n + 2 : n + 5]  # the force of this sample, the shaped system's state
        w_hat = obs.update(i * dt, z[:NX])
        if i:
            size = max(size, np.abs(s[:n]).max())
            estimate_error = np.abs(w_hat[:2] - s[n : n + 2]).max()
            worst = max(worst, np.abs(z - Z[k] - s[:n]).max(), estimate_error)
        v = law(k, z) + law.observer_force(k, w_hat)
        u = loop.mpc.solve(k, z[:NX], z[NX:].reshape(2, 2), v_offset=v, disturbance=w_hat).u0
        obs.applied(u)
        z = loop.advance(k, z, u, w)
        s = A_o[k] @ s + G_o[k] @ (0.004 * rng.standard_normal(3))
    assert size > 1e-4  # the force moved the state
    assert worst < 1e-3 * max(size, np.abs(scale * 0.004).max()), (worst, size)


def test_without_its_channel_the_observer_loop_is_the_normal_mpc(loop, orbit, exact_lin) -> None:
    """With J = 0 and c = 0 the estimate never reaches the loop: the norm is the normal MPC's
    for every filter gain; with the channel the grid is certified and finite everywhere."""
    M = loop.M
    A, B, E = exact_lin.A_cl, exact_lin.B, exact_lin.E
    n = A.shape[1]
    rng = np.random.default_rng(0)
    C = rng.standard_normal((M, 3, n))
    D = rng.standard_normal((M, 3, 12))
    G, scale, a = E * 50.0, np.array([50.0, 50.0]), 0.9
    normal = np.sqrt(periodic_h2(*shaped(A, G, C, a)).norm_sq)
    F = feedforward_split(_contact(loop))
    zero = observer_design(A, B, G, C, D, np.zeros((M, 12, 2)), F, scale, a, feedforwards=(0.0,))
    np.testing.assert_allclose(zero.norms[:, 0], normal, rtol=1e-9)
    J = disturbance_jacobians(loop, orbit.Z, [s.qp for s in orbit.solutions])
    full = observer_design(A, B, G, C, D, J, F, scale, a)
    assert np.isfinite(full.norms).all() and full.h2.certified
    assert np.sqrt(full.h2.norm_sq) == full.norms.min()


def test_a_force_term_designed_on_the_observer_loop(loop, orbit, exact_lin) -> None:
    """observer_force_gain's K, applied to observer_loop independently (A + B K Lambda_inv,
    C + D K Lambda_inv), has the norm the design reports, certified, and below the observer's
    loop without it."""
    M = loop.M
    A, B, E = exact_lin.A_cl, exact_lin.B, exact_lin.E
    n = A.shape[1]
    rng = np.random.default_rng(1)
    C, D = rng.standard_normal((M, 3, n)), 0.01 * rng.standard_normal((M, 3, 12))
    Li = np.eye(n) + 0.1 * rng.standard_normal((M + 1, n, n))
    G, scale, a, L = E * 50.0, np.array([50.0, 50.0]), 0.9, 0.2
    J = disturbance_jacobians(loop, orbit.Z, [s.qp for s in orbit.solutions])
    F = feedforward_split(_contact(loop))
    best = observer_force_gain(A, B, G, C, D, J, F, Li, L, 0.0, scale, a, maxiter=30)
    KL = np.einsum("ij,kjl->kil", best.K, Li[:M])
    A_K = A + np.einsum("kij,kjl->kil", B, KL)
    C_K = C + np.einsum("kij,kjl->kil", D, KL)
    again = periodic_h2(*observer_loop(A_K, B, G, C_K, D, J, F, L, 0.0, scale, a))
    without = periodic_h2(*observer_loop(A, B, G, C, D, J, F, L, 0.0, scale, a))
    np.testing.assert_allclose(again.norm_sq, best.h2.norm_sq, rtol=1e-9)
    assert best.h2.certified and best.h2.norm_sq < 0.95 * without.norm_sq


def test_synth_records_the_observer_grid_only_when_asked(pipeline, tmp_path) -> None:
    """synth.h5/periodic_observer (synth.observer_grid, a study no controller reads): the grid,
    its least certified point, and J_w; by default synth leaves it out."""
    with h5py.File(pipeline / "synth.h5") as h:
        assert "periodic_observer" not in h and "periodic_observer_bound" in h
    for s in ("tune", "gait", "linearize", "floquet"):
        shutil.copy(pipeline / f"{s}.h5", tmp_path / f"{s}.h5")
    args = ["synth", str(PAPER_SPEC), "--out", str(tmp_path), "--set", "synth.observer_grid=true"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    with h5py.File(tmp_path / "synth.h5") as h:
        g = h["periodic_observer"]
        norms = g["survival_h2"][()]
        assert norms.shape == (g["gains"].shape[0], g["feedforwards"].shape[0])
        assert g.attrs["certified"] and g.attrs["best_survival_h2"] == np.nanmin(norms)
        assert g["J_w"].shape[1:] == (12, 2)
        b = h["periodic_observer_bound"]
        i = list(g["gains"][()]).index(b["observer_gain"][()])
        j = list(g["feedforwards"][()]).index(b["observer_feedforward"][()])
        # the force term designed on that loop can only lower its norm
        assert b.attrs["certified"] and b.attrs["survival_h2"] < norms[i, j]


def test_h2_observer_applies_the_observer_its_gain_was_designed_with(spec, pipeline) -> None:
    """The law reads L and c from synth.h5 (not validate.observer_*), and its K."""
    from robustgait.artifacts import load
    from robustgait.validation.laws import laws_from_artifacts

    arts = {s: load(pipeline / f"{s}.h5") for s in ("gait", "floquet", "synth")}
    other = spec.model_copy(
        update={"validation": spec.validation.model_copy(update={"observer_gain": 0.9})}
    )
    law = laws_from_artifacts(other, arts, ("h2_observer",))["h2_observer"]
    bound = arts["synth"].group("periodic_observer_bound").data
    assert law.observer_gain == float(bound["observer_gain"]) == spec.synth.observer_gain
    np.testing.assert_array_equal(law.K, bound["K"])
