"""The polygon friction cone (robustgait.model.friction, docs/design.md Trap 42): its
geometry against the Coulomb cone, its projection against a conic solver, the paper's pyramid
row for row, and the QP's KKT differentiation with its faces active."""

from __future__ import annotations

import dataclasses
import math

import cvxpy as cp
import numpy as np
import pytest

from robustgait.analysis.jacobians import complex_step_jacobian, first_input_at_active_set
from robustgait.assemble import template_loop, wbc_params
from robustgait.model.friction import PAPER_FACES, FrictionCone
from robustgait.model.srb import NX
from robustgait.spec import load_spec
from robustgait.spec.load import canonical_json
from tests.conftest import PAPER_SPEC, ROOT, TUNED_SPEC

OCTAGON_AXIS_SHARE = 0.9  # the octagon keeps at least this share of its cone per axis


def _vertices(cone: FrictionCone) -> np.ndarray:
    """(faces, 2) the polygon's vertices at f_z = 1: the intersections of adjacent faces."""
    ang = np.arctan2(cone.normals[:, 1], cone.normals[:, 0])
    N = cone.normals[np.argsort(ang)]
    out = []
    for a, b in zip(N, np.roll(N, -1, axis=0), strict=True):
        out.append(np.linalg.solve(np.array([a, b]), [cone.c, cone.c]))
    return np.array(out)


@pytest.mark.parametrize("faces", [4, 8, 12, 16])
def test_the_polygon_is_inscribed_in_the_cone_and_keeps_cos_pi_over_n(faces) -> None:
    mu = 0.7
    cone = FrictionCone(mu, faces)
    np.testing.assert_allclose(np.linalg.norm(cone.normals, axis=1), 1.0, rtol=1e-15)
    # inscribed: every vertex on the circle of radius mu, so the polygon lies inside the cone
    np.testing.assert_allclose(np.linalg.norm(_vertices(cone), axis=1), mu, rtol=1e-12)
    # in every direction, the boundary's distance is at least mu cos(pi/n), and reaches it
    theta = np.linspace(0.0, 2.0 * np.pi, 7201)
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    reach = cone.c / np.max(d @ cone.normals.T, axis=1)  # the ray's exit from the polygon
    assert reach.min() == pytest.approx(mu * math.cos(math.pi / faces), rel=1e-12)
    assert reach.max() <= mu * (1 + 1e-12)
    # on the axes it keeps exactly mu cos(pi/n): faces stand normal to x and y
    for axis in range(2):
        e = np.zeros(3)
        e[axis], e[2] = cone.c, 1.0
        assert cone.slacks(e).min() == pytest.approx(0.0, abs=1e-15)
    assert cone.axis_cap_N(100.0) == pytest.approx(100.0 * mu * math.cos(math.pi / faces))


def test_four_faces_are_the_papers_pyramid_bit_for_bit() -> None:
    mu = 0.7
    c = mu / np.sqrt(2.0)
    old = np.array([[1.0, 0.0, -c], [-1.0, 0.0, -c], [0.0, 1.0, -c], [0.0, -1.0, -c]])
    rows = FrictionCone(mu, 4).rows
    np.testing.assert_array_equal(rows, old)
    assert not np.signbit(rows[:, :2][rows[:, :2] == 0.0]).any()  # no signed zeros


def test_the_spec_default_is_the_papers_pyramid() -> None:
    from robustgait.spec.synthesis import MPC, PAPER_FRICTION_FACES

    assert MPC().friction_faces == PAPER_FRICTION_FACES == PAPER_FACES


def test_faces_must_be_a_multiple_of_four() -> None:
    for faces in (3, 6, 0):
        with pytest.raises(ValueError, match="multiple of 4"):
            FrictionCone(0.7, faces)
    with pytest.raises(ValueError, match="multiple of 4"):
        load_spec(PAPER_SPEC, ["mpc.friction_faces=6"])


@pytest.mark.parametrize("faces", [4, 8])
def test_projection_is_the_nearest_point_of_the_polygon(faces) -> None:
    """Against Clarabel on the same polygon (f_z held), points inside and outside."""
    cone, rng = FrictionCone(0.7, faces), np.random.default_rng(faces)
    fz = rng.uniform(0.0, 120.0, 40)
    fxy = rng.normal(0.0, 70.0, (40, 2))
    got = cone.project_xy(fxy, fz)
    p = cp.Variable(2)
    q, z = cp.Parameter(2), cp.Parameter(nonneg=True)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(p - q)), [cone.normals @ p <= cone.c * z])
    inside = 0
    for j in range(fxy.shape[0]):
        q.value, z.value = fxy[j], fz[j]
        prob.solve(solver=cp.CLARABEL)
        np.testing.assert_allclose(got[j], p.value, atol=1e-6 * max(1.0, fz[j]))
        if np.all(cone.slacks(np.append(fxy[j], fz[j])) >= 0):
            inside += 1
            np.testing.assert_array_equal(got[j], fxy[j])
    assert 0 < inside < fxy.shape[0]  # both cases were exercised


def test_the_octagon_keeps_the_grip_the_pyramid_throws_away() -> None:
    """Trap 42: the paper's pyramid keeps 70.7 % of the planning cone on each axis (a cap of
    60.5 N on the A1's total force per axis at mu 0.7); ``mpc.friction_faces = 8`` keeps at
    least 90 % in the MPC and the WBC alike. The shipped gaits and the paper's specs keep the
    pyramid (the octagon is worse on 6.25 cm blocks), and their dump leaves the field out."""
    weight = 12.453 * 9.81
    assert FrictionCone(0.7, 4).axis_cap_N(weight) == pytest.approx(60.47, abs=0.01)
    spec = load_spec(TUNED_SPEC, ["mpc.friction_faces=8"])
    cone = template_loop(spec).mpc.cone
    assert cone.c / cone.mu >= OCTAGON_AXIS_SHARE
    assert wbc_params(spec).cone == cone
    for path in [TUNED_SPEC, *sorted((ROOT / "gaits" / "paper").glob("*.toml"))]:
        s = load_spec(path)
        assert s.mpc.friction_faces == 4
        assert "friction_faces" not in canonical_json(s)  # the hashes from before are kept


@pytest.fixture(scope="module")
def octagon():
    """The paper's gait planning with 8 faces, and its orbit."""
    from robustgait.analysis.orbit import find_orbit
    from robustgait.assemble import orbit_settings

    spec = load_spec(PAPER_SPEC, ["mpc.friction_faces=8"])
    loop = template_loop(spec)
    return loop, find_orbit(loop, orbit_settings(spec))


def test_the_inactive_cone_leaves_the_orbit_unchanged(octagon, orbit) -> None:
    """The cone is inactive on the orbit (Assumption 2), so more faces change no sample of it;
    the margin is the same or larger (the octagon's faces are farther from the forces)."""
    _, orb8 = octagon
    np.testing.assert_array_equal(orb8.Z, orbit.Z)
    assert orb8.constraint_margin_N >= orbit.constraint_margin_N - 1e-9


def test_kkt_jacobian_with_diagonal_faces_active_matches_finite_differences(octagon, orbit):
    """A diagonal velocity error of 2.5 m/s per axis drives the octagon's diagonal faces active
    over the whole horizon; the complex step through the KKT system at that active set matches
    central differences of daqp's solution (eq. 28-30 with the new rows)."""
    loop, _ = octagon
    k, z = 7, orbit.Z[7].copy()
    z[3:5] += [2.5, -2.5]
    st = z[NX:].reshape(2, 2)
    sol = loop.mpc.solve(k, z[:NX], st)
    rows = np.flatnonzero(sol.qp.active_rows)
    diagonal = rows[np.abs(loop.mpc.cone.normals[rows % 8]).min(axis=1) > 0.5]
    assert diagonal.size >= loop.mpc.N, rows  # the test exercises the diagonal faces
    assert sol.first_active
    D = complex_step_jacobian(lambda zc: first_input_at_active_set(loop, k, sol.qp, zc), z)

    def u0(zz):
        s = loop.mpc.solve(k, zz[:NX], zz[NX:].reshape(2, 2))
        np.testing.assert_array_equal(s.qp.active_rows, sol.qp.active_rows)  # the same set
        return s.u0

    h = 1e-6
    fd = np.stack([(u0(z + h * e) - u0(z - h * e)) / (2 * h) for e in np.eye(z.size)], axis=1)
    np.testing.assert_allclose(D, fd, atol=1e-5 * np.abs(fd).max())
    # the active rows change the Jacobian, so the check is not the unconstrained one
    free = dataclasses.replace(sol.qp, active_rows=np.zeros_like(sol.qp.active_rows))
    D_free = complex_step_jacobian(lambda zc: first_input_at_active_set(loop, k, free, zc), z)
    assert np.abs(D - D_free).max() > 1e-2 * np.abs(D).max()
