"""The polytope of eq. (16) (robustgait.analysis.polytope): sector doubling on a small synthetic
system, the output rows, the input weight.

The sector certificate (``synth.sector_min``): with each vertex doubled by ``sector_min *
B_bar``, the bound of Theorem 3 holds for the robust term scaled by any beta in
[sector_min, 1]; without the doubling it does not (checked on the same system, so the test
fails if the doubling were dropped).
"""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.analysis.certify import vertex_norms_sq
from robustgait.analysis.lmi import Vertex, synthesize
from robustgait.analysis.polytope import (
    PolytopeError,
    input_weight,
    performance_output,
    polytope_vertices,
    sector_vertices,
)
from robustgait.errors import UserError
from robustgait.model import invariance

SECTOR_MIN = 0.5
#: Scalings of the robust term checked inside the sector [SECTOR_MIN, 1].
BETAS = (1.0, 0.75, SECTOR_MIN)
#: Without the doubling, the gain scaled by SECTOR_MIN must exceed the bound by at least this
#: factor on this system (measured: H2 3.1, H-infinity 25), so the check cannot pass by rounding.
UNDOUBLED_EXCESS = 2.0


def _system() -> tuple[np.ndarray, list[Vertex], np.ndarray, np.ndarray]:
    """Three states, one unstable mode, one input, two vertices (two input directions)."""
    A = np.array([[1.6, 0.2, 0.0], [0.0, 0.9, 0.3], [0.0, -0.2, 0.7]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    E = np.array([[0.1], [0.3], [1.0]])
    verts = [
        Vertex(np.array([[1.0], [0.2], [0.0]]), E, C),
        Vertex(np.array([[0.6], [0.5], [0.3]]), E, C),
    ]
    return A, verts, np.array([[0.01]]), np.array([1.0])


def test_sector_vertices_doubles_with_scaled_input() -> None:
    _, verts, _, _ = _system()
    assert sector_vertices(verts, 1.0) is verts
    doubled = sector_vertices(verts, SECTOR_MIN)
    assert len(doubled) == 2 * len(verts)
    for v, d in zip(verts, doubled[len(verts) :], strict=True):
        np.testing.assert_array_equal(d.B_bar, SECTOR_MIN * v.B_bar)
        assert d.E_bar is v.E_bar and d.C_bar is v.C_bar


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_sector_certificate_covers_the_scaled_term(norm: str) -> None:
    """The bound holds for K and for every beta * K, beta in [sector_min, 1], at the original
    vertices; the gain of the undoubled polytope breaks it at beta = sector_min."""
    A, verts, W_v, w = _system()
    res = synthesize(norm, A, sector_vertices(verts, SECTOR_MIN), W_v, w)
    assert res.scaling["certified"], res.status
    for beta in BETAS:
        vn = vertex_norms_sq(norm, A, verts, beta * res.K, W_v, w)
        assert np.all(vn < res.mu), (beta, vn, res.mu)

    plain = synthesize(norm, A, verts, W_v, w)
    assert plain.scaling["certified"], plain.status
    assert np.all(vertex_norms_sq(norm, A, verts, plain.K, W_v, w) < plain.mu)
    scaled = vertex_norms_sq(norm, A, verts, SECTOR_MIN * plain.K, W_v, w)
    assert np.max(scaled) > UNDOUBLED_EXCESS * plain.mu, (scaled, plain.mu)


def test_polytope_vertices_pick_the_samples() -> None:
    rng = np.random.default_rng(0)
    B, E, C = rng.standard_normal((6, 3, 2)), rng.standard_normal((6, 3, 1)), np.ones((6, 2, 3))
    verts = polytope_vertices(B, E, C, [4, 1], SECTOR_MIN)
    assert len(verts) == 4
    np.testing.assert_array_equal(verts[0].B_bar, B[4])
    np.testing.assert_array_equal(verts[1].E_bar, E[1])
    np.testing.assert_array_equal(verts[3].B_bar, SECTOR_MIN * B[1])
    assert len(polytope_vertices(B, E, C, [4, 1])) == 2


def test_input_weight_scalar_or_diagonal() -> None:
    np.testing.assert_array_equal(input_weight(2e-3), 2e-3 * np.eye(12))
    np.testing.assert_array_equal(input_weight([1.0, 2.0], nu=2), np.diag([1.0, 2.0]))


def test_performance_output_refuses_rows_the_invariant_law_cannot_see() -> None:
    """W_x on the absolute x position is refused (one line, a UserError) in the translation-
    invariant coordinates, and stacked below C_bar where the coordinates carry it."""
    n = 16
    S_inv = invariance.selection(n)
    m = 4
    Lam = np.random.default_rng(1).standard_normal((3, S_inv.shape[0], m))
    C_bar = np.ones((3, 3, m))
    W_x = np.zeros(12)
    W_x[0] = 1.0
    with pytest.raises(PolytopeError, match="synth.W_x weights state rows \\[0\\]") as info:
        performance_output(C_bar, Lam, S_inv, W_x)
    assert isinstance(info.value, UserError)
    np.testing.assert_array_equal(performance_output(C_bar, Lam, S_inv, np.zeros(12)), C_bar)
    W_x = np.zeros(12)
    W_x[6] = 2.0  # roll is seen in both coordinates
    C = performance_output(C_bar, Lam, S_inv, W_x)
    L = invariance.state_rows(S_inv)
    assert C.shape == (3, 4, m)
    np.testing.assert_array_equal(C[1, 3], 2.0 * (L @ Lam[1])[6])
