"""The translation symmetry of a re-anchored MPC and the invariant robust law.

Checks: the nonlinear closed loop is invariant (independently of the linearization), the
reduction of the linearization is exact, the absolute-tracking loop is refused, and the
certificate of every law is that of the law as applied (an unstable masked gain is caught).
"""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.analysis.certify import (
    applied_spectral_radius,
    periodic_product,
    periodic_spectral_radius,
)
from robustgait.analysis.jacobians import exact_linearization
from robustgait.analysis.orbit import find_orbit
from robustgait.artifacts import read_artifact
from robustgait.assemble import orbit_settings, template_loop
from robustgait.model import invariance
from robustgait.model.srb import NX
from robustgait.pipeline import load_laws
from robustgait.spec import load_spec
from tests.conftest import PAPER_SPEC

REANCHORED = ["mpc.position_reference=reanchored"]
#: The nonlinear loop is invariant up to rounding of a 30-sample simulation (~1e-15 per
#: operation on states of order one); a symmetry broken by the MPC shows at order 1e-2.
INVARIANCE_ATOL = 1e-11
#: Complex-step Jacobians are exact: S A = A_red S holds to rounding.
REDUCTION_ATOL = 1e-12
#: Two computations of one periodic spectral radius (plain products, no cancellation).
RHO_RTOL = 1e-8


@pytest.fixture(scope="module")
def ra_spec():
    return load_spec(PAPER_SPEC, REANCHORED)


@pytest.fixture(scope="module")
def ra_loop(ra_spec):
    return template_loop(ra_spec)


@pytest.fixture(scope="module")
def ra_orbit(ra_spec, ra_loop):
    return find_orbit(ra_loop, orbit_settings(ra_spec))


@pytest.fixture(scope="module")
def ra_lin(ra_loop, ra_orbit):
    return exact_linearization(ra_loop, ra_orbit.Z, [s.qp for s in ra_orbit.solutions])


@pytest.fixture(scope="module")
def ra_pipeline(tmp_path_factory):
    from typer.testing import CliRunner

    from robustgait.cli import app

    out = tmp_path_factory.mktemp("ra")
    args = ["run", str(PAPER_SPEC), "--out", str(out), "--set", REANCHORED[0]]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    return out


def _simulate(loop, z0, n, shift=np.zeros(2)):
    z = z0 + invariance.generators(z0.size) @ shift
    out = [z]
    for k in range(n):
        z = loop.step(k, z).z_next
        out.append(z)
    return np.array(out)


def test_selection_lift_and_generators_fit_together() -> None:
    for n in (12, 16):
        S, R, T = invariance.selection(n), invariance.lift(n), invariance.generators(n)
        assert np.allclose(S @ R, np.eye(n - 2)) and np.allclose(S @ T, 0.0)
        P = np.eye(n)[:, :2].T  # picks the COM's x, y
        assert np.allclose(R @ S + T @ P, np.eye(n))


def test_reanchored_loop_is_translation_invariant(ra_loop, ra_orbit) -> None:
    """F(z + T c) = F(z) + T c for the nonlinear loop (MPC, plant, Raibert), over 30 samples."""
    c = np.array([0.37, -0.21])
    base = _simulate(ra_loop, ra_orbit.Z[0], 30)
    moved = _simulate(ra_loop, ra_orbit.Z[0], 30, c)
    T = invariance.generators(base.shape[1])
    assert np.abs(moved - base - T @ c).max() < INVARIANCE_ATOL


def test_absolute_tracking_breaks_the_symmetry(loop, orbit) -> None:
    c = np.array([0.05, 0.0])
    base = _simulate(loop, orbit.Z[0], 30)
    moved = _simulate(loop, orbit.Z[0], 30, c)
    T = invariance.generators(base.shape[1])
    assert np.abs(moved - base - T @ c).max() > 1e-3


def test_relative_orbit_and_exact_reduction(ra_orbit, ra_lin) -> None:
    free = [i for i in range(NX) if i not in invariance.POSITION_ROWS]
    assert np.abs(ra_orbit.Z[-1, free] - ra_orbit.Z[0, free]).max() < 1e-9
    A, B, E, C = ra_lin.A_cl, ra_lin.B, ra_lin.E, ra_lin.C
    A_r, B_r, _E_r, _C_r, defect = invariance.reduce_linearization(A, B, E, C)
    assert defect < REDUCTION_ATOL
    S = invariance.selection(A.shape[1])
    assert np.abs(S @ A - A_r @ S).max() < REDUCTION_ATOL
    # the multipliers of the full state are the reduced ones and the two neutral translations
    full = np.sort(np.abs(np.linalg.eigvals(periodic_product(A))))[::-1]
    red = np.sort(np.abs(np.linalg.eigvals(periodic_product(A_r))))[::-1]
    assert np.allclose(full[:2], 1.0, atol=1e-9)
    assert np.allclose(full[2:6], red[:4], rtol=1e-6)


def test_absolute_tracking_refuses_the_reduction(exact_lin) -> None:
    with pytest.raises(ValueError, match="not translation invariant"):
        invariance.law_coordinates(True, exact_lin.A_cl, exact_lin.B, exact_lin.E, exact_lin.C)


def test_invariant_law_certificate_is_the_applied_loop(ra_pipeline, ra_spec) -> None:
    """synth.h5's periodic radius (reduced system, Floquet coordinates) equals the radius of
    the law as applied, read off the RobustLaw on the full 16-state linearization."""
    laws, _ = load_laws(ra_spec, ra_pipeline, ("h2", "hinf", "damper"))
    lin = read_artifact(ra_pipeline / "linearize.h5", "linearize", ra_spec)
    syn = read_artifact(ra_pipeline / "synth.h5", "synth", ra_spec)
    for name, law in laws.items():
        rho = applied_spectral_radius(law, lin["A_cl"], lin["B"], invariant=True)
        if name == "damper":  # no synthesis: only the stability of the applied loop is claimed
            assert rho < 1.0
            continue
        stored = syn.group(name).attrs["periodic_spectral_radius"]
        assert rho == pytest.approx(stored, rel=RHO_RTOL)
        assert rho < 1.0
        # the applied term ignores translations: the same v for z and z + T c
        z = law.Z_star[3] + 0.01
        T = invariance.generators(law.n)
        assert np.allclose(law(3, z), law(3, z + T @ np.array([0.4, -0.3])), atol=1e-9)


def test_masked_gain_is_caught(pipeline, spec) -> None:
    """docs/design.md, trap 23: the paper's full-state gain with the COM position masked (absolute
    footholds kept) is a different, unstable loop; the applied-law certificate says so."""
    masked = spec.model_copy(
        update={"validate_": spec.validation.model_copy(update={"position_feedback": False})}
    )
    laws, _ = load_laws(masked, pipeline, ("h2", "hinf"))
    lin = read_artifact(pipeline / "linearize.h5", "linearize", spec)
    syn = read_artifact(pipeline / "synth.h5", "synth", spec)
    for name, law in laws.items():
        rho_masked = applied_spectral_radius(law, lin["A_cl"], lin["B"], invariant=False)
        assert rho_masked > 1.0, name
        assert syn.group(name).attrs["periodic_spectral_radius"] < 1.0


def test_applied_radius_of_unmasked_law_matches_synth(pipeline, spec) -> None:
    laws, _ = load_laws(spec, pipeline, ("normal", "h2"))
    lin = read_artifact(pipeline / "linearize.h5", "linearize", spec)
    syn = read_artifact(pipeline / "synth.h5", "synth", spec)
    rho = applied_spectral_radius(laws["h2"], lin["A_cl"], lin["B"], invariant=False)
    assert rho == pytest.approx(syn.group("h2").attrs["periodic_spectral_radius"], rel=RHO_RTOL)
    rho0 = applied_spectral_radius(laws["normal"], lin["A_cl"], lin["B"], invariant=False)
    assert rho0 == pytest.approx(
        periodic_spectral_radius(
            lin["A_cl"], lin["B"], None, np.zeros((lin["A_cl"].shape[0] + 1, 1, 16))
        ),
        rel=RHO_RTOL,
    )
