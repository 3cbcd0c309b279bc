"""The foothold as a second synthesized input (analysis/foothold_channel.py): its input
matrix against complex steps of the loop, the predictor against a simulation of the linear
loop, and the ``h2_foothold`` law in the nonlinear template against its design."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from robustgait.analysis.certify.periodic import periodic_product, spectral_radius
from robustgait.analysis.foothold_channel import (
    touchdown_input,
    touchdown_predictor,
    touchdown_sample,
)
from robustgait.analysis.jacobians import complex_step_jacobian
from tests.reference.period_map import template_period_map


def test_touchdown_offset_enters_the_loop_as_its_input_matrix(loop, orbit) -> None:
    """d z_{k+1} / d dp of TemplateLoop.advance, by complex steps at every sample, is B^p_k:
    the identity on the new footholds before a touchdown and zero elsewhere."""
    Z = orbit.Z
    M, half = loop.M, loop.sched.half
    Bp = touchdown_input(M, half)
    u = np.tile([0.0, 0.0, 30.0], 4)
    for k in range(M):
        J = complex_step_jacobian(
            lambda d, k=k: loop.advance(k, Z[k], u, np.zeros(3), d.reshape(2, 2)), np.zeros(4)
        )
        np.testing.assert_allclose(J, Bp[k], atol=1e-14)
    assert np.count_nonzero(Bp.any(axis=(1, 2))) == 2  # one touchdown per half period


def test_predictor_is_the_offset_the_linear_loop_reaches_at_touchdown() -> None:
    """G_j dz_j equals K_p Lambda_inv_{k_td} dz_{k_td} with dz simulated through the linear
    closed loop A_k + B_k K_v Lambda_inv_k from j (an independent forward simulation)."""
    rng = np.random.default_rng(3)
    M, half, n, m, nu = 8, 4, 5, 3, 2
    A = rng.normal(scale=0.4, size=(M, n, n))
    B = rng.normal(size=(M, n, nu))
    Li = rng.normal(size=(M + 1, m, n))
    K_v, K_p = rng.normal(size=(nu, m)), rng.normal(size=(4, m))
    G = touchdown_predictor(A, B, K_v, K_p, Li, half)
    for j in range(M):
        dz = rng.normal(size=n)
        x = dz.copy()
        kt = touchdown_sample(j, half)
        for k in range(j, kt):
            x = (A[k] + B[k] @ K_v @ Li[k]) @ x
        np.testing.assert_allclose(G[j] @ dz, K_p @ Li[kt] @ x, rtol=1e-12, atol=1e-12)
    assert [touchdown_sample(j, half) for j in range(M)] == [3, 3, 3, 3, 7, 7, 7, 7]


def _designed_loop(lin, fl, K_v, predictor) -> np.ndarray:
    """A_k + B_k K_v Lambda_inv_k + B^p_k predictor_k (B^p is nonzero only before touchdown)."""
    A, B = lin["A_cl"], lin["B"]
    M = A.shape[0]
    Li = fl["Lambda_inv"][:M]
    Bp = touchdown_input(M, M // 2)
    return np.stack([A[k] + B[k] @ K_v @ Li[k] + Bp[k] @ predictor[k] for k in range(M)])


def test_h2_foothold_in_the_template_is_the_loop_it_was_designed_for(pipeline, spec) -> None:
    """The period map of the nonlinear template running ``h2_foothold`` (central differences
    of run_srb_trial, no force) has the spectral radius of the designed linear loop, which is
    the one synth recorded, and the offset is not zero: the law applies the channel with the
    right sign, sample and slot order."""
    from robustgait.artifacts import read_artifact
    from robustgait.pipeline import load_laws

    laws, _ = load_laws(spec, pipeline, ("h2_foothold",))
    law = laws["h2_foothold"]
    lin = read_artifact(pipeline / "linearize.h5", "linearize", spec)
    fl = read_artifact(pipeline / "floquet.h5", "floquet", spec)
    with h5py.File(pipeline / "synth.h5") as h:
        g = h["periodic_foothold"]
        K_v, K_p, P, rho = g["K"][()], g["K_p"][()], g["predictor"][()], g.attrs["rho"]
        assert g.attrs["certified"] and g.attrs["survival_h2"] < h.attrs["survival_h2_normal"]
        assert g.attrs["coordinates"] == spec.synth.foothold_coordinates == "invariant"
    assert np.abs(K_p).max() > 0 and np.array_equal(law.foothold, P)
    designed = spectral_radius(periodic_product(_designed_loop(lin, fl, K_v, P)))
    assert designed == pytest.approx(rho, rel=1e-9)
    applied = spectral_radius(template_period_map(spec, law))
    assert applied == pytest.approx(designed, rel=1e-4)


def test_the_invariant_offset_sees_no_absolute_position(pipeline, spec) -> None:
    """The shipped offset is K_p zeta (invariance.selection, an independent map): moving the
    COM and both stance footholds together by the same horizontal vector leaves it unchanged,
    so it is no spring to the absolute reference (trap 22); a lateral velocity error moves it,
    clipped to validate.foothold_max_m."""
    from robustgait.model.invariance import selection
    from robustgait.pipeline import load_laws

    law = load_laws(spec, pipeline, ("h2_foothold",))[0]["h2_foothold"]
    with h5py.File(pipeline / "synth.h5") as h:
        K_p = h["periodic_foothold/K_p"][()]
    kt = law.M // 2 - 1
    zs = law.Z_star[kt]
    dz = np.zeros(zs.size)
    dz[4] = 0.05  # lateral velocity error (m/s)
    np.testing.assert_allclose(
        law.touchdown_offset(kt, zs + dz).reshape(-1),
        np.clip(K_p @ selection(zs.size) @ dz, -law.foothold_max_m, law.foothold_max_m),
        rtol=1e-12,
        atol=1e-15,
    )
    assert np.abs(law.touchdown_offset(kt, zs + dz)).max() > 1e-4
    shift = np.zeros(zs.size)
    shift[[0, 12, 14]], shift[[1, 13, 15]] = 0.3, -0.2
    for k in (0, kt, law.M - 1):
        np.testing.assert_allclose(
            law.touchdown_offset(k, law.Z_star[k] + dz + shift),
            law.touchdown_offset(k, law.Z_star[k] + dz),
            atol=1e-12,
        )


def test_a_structured_gain_keeps_its_zeros_and_lowers_the_norm(spec, loop, orbit, exact_lin):
    """periodic_h2_gain with a mask: the fixed entries stay 0, and K = 0 is still a candidate."""
    from robustgait.analysis.periodic_gain import periodic_h2_gain
    from robustgait.analysis.tune.output import force_selection
    from tests.test_tune import TUNE, _system

    A, E, C = _system(spec, loop, orbit, exact_lin, TUNE)
    n = A.shape[1]
    Li = np.stack([np.eye(n)] * A.shape[0])
    D = force_selection([loop.sched.stance_legs(k) for k in range(loop.M)], TUNE)
    mask = np.zeros((12, n), dtype=bool)
    mask[:, 3:5] = True  # forces from the horizontal velocity error only
    r = periodic_h2_gain(A, exact_lin.B, E * 50.0, C, D, Li, 0.98, maxiter=30, mask=mask)
    assert np.all(r.K[~mask] == 0.0) and np.abs(r.K[mask]).max() > 0
    assert r.h2.certified and np.sqrt(r.h2.norm_sq) <= r.h2_open + 1e-12


def test_the_a1_swing_legs_land_at_the_offset_raibert_point(pipeline, spec) -> None:
    """In the layered loop each re-plan puts the landing pair's touchdown point at Raibert's
    rule plus the ramped touchdown offset, front leg in the first slot (an independent re-plan
    of the same sample without the channel gives the difference)."""
    import copy

    from robustgait.assemble import layered_loop
    from robustgait.pipeline import load_laws
    from robustgait.sim.layered import LayeredConfig
    from robustgait.sim.layered.swing_legs import replan_touchdowns
    from robustgait.validation.a1 import build_scene

    law = load_laws(spec, pipeline, ("h2_foothold",))[0]["h2_foothold"]
    cfg = LayeredConfig(law_start_s=0.0, law_ramp_s=0.2, diagnostics=False)
    loop = layered_loop(spec, law, build_scene(spec.scenario("flat")), config=cfg)
    checked = 0
    for _ in range(400):
        loop.tick()
        if not (loop.mpc_ran and loop.swing):
            continue
        k, t_s, x, r_abs, _feet = loop._plan_inputs
        plain = copy.deepcopy(loop.swing)
        p_z = next(iter(plain.values())).p1[2]
        replan_touchdowns(plain, loop.params, loop.sched, t_s, (r_abs[0], r_abs[1]),
                          (x[3], x[4]), x[8], p_z)  # fmt: skip
        dp = law.touchdown_offset(k, loop.z[: law.n]) * loop.law_weight(t_s)
        for s, leg in enumerate(loop.sched.stance_legs(k + loop.sched.half)):
            np.testing.assert_allclose(loop.swing[leg].p1 - plain[leg].p1, [*dp[s], 0.0],
                                       atol=1e-12)  # fmt: skip
        checked += np.abs(dp).max() > 1e-4
    assert checked > 20
