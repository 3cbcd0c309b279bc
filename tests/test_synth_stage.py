"""The synth stage's certificates (docs/design.md, traps 24-25): one output z for mu, the
vertices and every k; a single-vertex synthesis is written and its H2 mu is the Riccati
optimum; the sector doubling is wired into the stage (its certificate itself is tested on a
small synthetic polytope in tests/test_polytope.py)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from typer.testing import CliRunner

from robustgait.analysis.certify import vertex_norms_sq
from robustgait.analysis.polytope import input_weight, performance_output, polytope_vertices
from robustgait.artifacts import read_artifact
from robustgait.cli import app
from robustgait.spec import load_spec
from tests.conftest import PAPER_SPEC

#: H2 mu of the LMIs against the DARE optimum: the margin eps = 1e-5 of the scaled problem
#: costs ~1e-5..1e-4 relative (tests/test_lmi.py MU_RTOL); 1e-3 is required.
DARE_RTOL = 1e-3
#: A frozen-sample norm and the same sample's vertex norm are one computation on one system.
SAME_NORM_RTOL = 1e-9

runner = CliRunner()


@pytest.fixture(scope="module")
def single_vertex(pipeline, tmp_path_factory):
    out = tmp_path_factory.mktemp("one")
    for s in ("gait", "linearize"):
        shutil.copy(pipeline / f"{s}.h5", out / f"{s}.h5")
    sets = ["floquet.vertices=[15]"]
    args = ["run", str(PAPER_SPEC), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    return out, load_spec(PAPER_SPEC, sets)


def test_single_vertex_synthesis_writes_both_norms(single_vertex) -> None:
    out, spec = single_vertex
    syn = read_artifact(out / "synth.h5", "synth", spec)
    for norm in ("h2", "hinf"):
        g = syn.group(norm)
        assert g.attrs["bound_holds_at_vertices"], g.attrs["status"]
        assert g.attrs["periodic_loop_stable"]
        assert np.all(g.data["vertex_norm_sq"] < g.attrs["mu"])


def test_single_vertex_h2_mu_is_the_riccati_optimum(single_vertex) -> None:
    """With one vertex, Theorem 3 is the LTI H2 state-feedback problem: mu = trace(E'PE) with
    P from the DARE of (A_bar, B_bar, C'C, W_v'W_v)."""
    out, spec = single_vertex
    fl = read_artifact(out / "floquet.h5", "floquet", spec)
    syn = read_artifact(out / "synth.h5", "synth", spec)
    k = int(fl["vertices"][0])
    C = performance_output(fl["C_bar"], fl["Lambda"], fl["S"], spec.synth.W_x)[k]
    A, B = fl["A_bar"], fl["B_bar"][k]
    Ew = fl["E_bar"][k] * np.asarray(spec.synth.w_scale_N)
    Wv = input_weight(spec.synth.W_v)
    P = solve_discrete_are(A, B, C.T @ C, Wv.T @ Wv)
    assert syn.group("h2").attrs["mu"] == pytest.approx(np.trace(Ew.T @ P @ Ew), rel=DARE_RTOL)


def test_stagewise_norms_use_the_synthesized_output(single_vertex) -> None:
    """Trap 24: the every-k norm at the vertex's own sample is the vertex norm (same z, W_x
    rows included); computed on C_bar alone it would be smaller."""
    out, spec = single_vertex
    assert any(w > 0 for w in spec.synth.W_x)
    fl = read_artifact(out / "floquet.h5", "floquet", spec)
    syn = read_artifact(out / "synth.h5", "synth", spec)
    k = int(fl["vertices"][0])
    for norm in ("h2", "hinf"):
        g = syn.group(norm)
        assert g.data["stagewise_norm_sq"][k] == pytest.approx(
            g.data["vertex_norm_sq"][0], rel=SAME_NORM_RTOL
        )


@pytest.mark.slow
def test_sector_vertices_certify_the_scaled_term(pipeline, tmp_path) -> None:
    """Wiring on the real gait: synth.sector_min doubles the stored vertices and the bound holds
    for K and sector_min * K (slow: re-solves the gait's LMIs over 8 vertices; the certificate
    is covered fast by tests/test_polytope.py::test_sector_certificate_covers_the_scaled_term)."""
    for s in ("tune", "gait", "linearize", "floquet"):
        shutil.copy(pipeline / f"{s}.h5", tmp_path / f"{s}.h5")
    sets = ["synth.sector_min=0.5"]
    r = runner.invoke(app, ["synth", str(PAPER_SPEC), "--out", str(tmp_path), "--set", sets[0]])
    assert r.exit_code == 0, r.output
    spec = load_spec(PAPER_SPEC, sets)
    fl = read_artifact(tmp_path / "floquet.h5", "floquet", spec)
    syn = read_artifact(tmp_path / "synth.h5", "synth", spec)
    C = performance_output(fl["C_bar"], fl["Lambda"], fl["S"], spec.synth.W_x)
    verts = polytope_vertices(fl["B_bar"], fl["E_bar"], C, fl["vertices"])
    g = syn.group("h2")
    assert g.data["vertex_norm_sq"].size == 2 * len(verts)
    w = np.asarray(spec.synth.w_scale_N)
    for beta in (1.0, 0.5, 0.75):
        vn = vertex_norms_sq(
            "h2", fl["A_bar"], verts, beta * g.data["K"], input_weight(spec.synth.W_v), w
        )
        assert np.all(vn < g.attrs["mu"]), beta
