"""The tune stage: its periodic H2 norm against independent computations, the survival output,
its refusals, its cache and hash, and the paper's spec reproducing the paper's gains."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.analysis.certify.periodic_h2 import periodic_h2, shaped
from robustgait.analysis.tune import Budgets, design_key
from robustgait.analysis.tune.output import survival_output
from robustgait.assemble import apply_design, design_of, tune_norm
from robustgait.cli import app
from robustgait.model.invariance import generators
from robustgait.spec import load_spec
from tests.conftest import PAPER_SPEC, ROOT, TUNED_SPEC

UNIT = Budgets(1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
TUNE = Budgets(0.5, 0.2, 0.5, 0.1, 45.0, 45.0)


def _system(spec, loop, orbit, exact_lin, budgets):
    from robustgait.analysis.jacobians import input_jacobians

    legs = [loop.sched.stance_legs(k) for k in range(loop.M)]
    hips = np.asarray(spec.robot.hip_offsets_m)[:, :2]
    D_u = input_jacobians(loop, orbit.Z, [s.qp for s in orbit.solutions])
    C = survival_output(orbit.Z, legs, hips, budgets, D_u)
    return exact_lin.A_cl, exact_lin.E, C


def test_input_jacobian_matches_central_differences(loop, orbit) -> None:
    from robustgait.analysis.jacobians import input_jacobians

    D = input_jacobians(loop, orbit.Z, [s.qp for s in orbit.solutions])
    k, h = 17, 1e-6
    z = orbit.Z[k]
    cols = []
    for j in range(z.size):
        e = np.zeros(z.size)
        e[j] = h
        up = loop.mpc.solve(k, (z + e)[:12], (z + e)[12:].reshape(2, 2)).u0
        um = loop.mpc.solve(k, (z - e)[:12], (z - e)[12:].reshape(2, 2)).u0
        cols.append((up - um) / (2 * h))
    assert np.abs(D[k] - np.stack(cols, axis=1)).max() < 1e-5 * np.abs(D[k]).max()


def test_survival_output_is_translation_invariant(spec, loop, orbit, exact_lin) -> None:
    """Every row but the force rows; the absolute MPC's forces do answer a translation (its
    position error), which is why only a re-anchored loop reduces (model/invariance.py)."""
    from robustgait.analysis.tune.output import FORCE_ROW

    _A, _E, C = _system(spec, loop, orbit, exact_lin, UNIT)
    T = generators(C.shape[2])
    assert np.abs(C[:, :FORCE_ROW] @ T).max() < 1e-15
    assert np.abs(C[:, FORCE_ROW:] @ T).max() > 1.0  # Q on x, y: about 300 N per metre


def test_periodic_h2_matches_brute_force_covariance_iteration(spec, loop, orbit, exact_lin) -> None:
    A, E, C = _system(spec, loop, orbit, exact_lin, UNIT)
    G = E * 50.0
    h2 = periodic_h2(A, G, C)
    assert h2.certified and h2.closure < 1e-10
    # independent: iterate the covariance from zero until it is periodic (rho = 0.79/period)
    P = np.zeros(A.shape[1:])
    for _ in range(300):
        acc = 0.0
        for k in range(A.shape[0]):
            acc += np.trace(C[k] @ P @ C[k].T)
            P = A[k] @ P @ A[k].T + G[k] @ G[k].T
    assert h2.norm_sq == pytest.approx(acc / A.shape[0], rel=1e-9)


def test_shaped_disturbance_limits(spec, loop, orbit, exact_lin) -> None:
    A, E, C = _system(spec, loop, orbit, exact_lin, UNIT)
    white = periodic_h2(A, E, C).norm_sq
    assert periodic_h2(*shaped(A, E, C, 0.0)).norm_sq == pytest.approx(white, rel=1e-10)
    slow = periodic_h2(*shaped(A, E, C, 0.9)).norm_sq
    assert slow > white  # a slow force builds up a larger velocity error than white noise


def test_paper_design_velocity_response_matches_the_measured_numbers(
    spec, loop, orbit, exact_lin
) -> None:
    """rms horizontal velocity per unit white force, measured on main before the tune stage:
    2.5e-3 (x) and 3.0e-3 (y) for the paper's design."""
    A, E, C = _system(spec, loop, orbit, exact_lin, UNIT)
    rows = periodic_h2(A, E, C).per_row_sq
    assert np.sqrt(rows[0]) == pytest.approx(2.5e-3, rel=0.04)
    assert np.sqrt(rows[1]) == pytest.approx(3.0e-3, rel=0.04)


def test_apply_design_round_trips_and_keys_depend_on_the_design() -> None:
    s = load_spec(TUNED_SPEC)
    d = design_of(s)
    assert d.friction_mu == pytest.approx(s.tune.plant_friction_mu - s.tune.friction_margin)
    d2 = replace(d, q_v=1e5)
    s2 = apply_design(s, d2)
    assert s2.mpc.Q_diag[3:5] == [1e5, 1e5] and s2.mpc.Q_diag[2] == s.mpc.Q_diag[2]
    assert design_of(s2) == d2
    assert design_key(d, "c") != design_key(d2, "c") != design_key(d2, "c2")
    assert d.with_vector(d.vector()) == d
    assert tune_norm(s).correlation == pytest.approx(np.exp(-s.gait.dt_s / 0.5))


def test_search_holds_the_fixed_variables_at_the_start() -> None:
    """``tune.fixed`` removes a variable from the simplex: every design the search asks for
    keeps the start's value of it, while the free ones move to the (synthetic) optimum."""
    from robustgait.analysis.tune import Constraints, Design, SearchSettings, search
    from robustgait.analysis.tune.design import VARIABLES
    from robustgait.analysis.tune.evaluate import Evaluation

    start = Design("absolute", 1e5, 1e4, 1e5, 1e3, 0.03, 0.7)
    target = {"log10_q_r": 5.5, "log10_q_v": 4.5, "log10_q_att": 5.2, "log10_q_w": 2.5,
              "raibert_gain_s": 0.08}  # fmt: skip

    def fake(d: Design) -> Evaluation:
        x = d.vector(VARIABLES)
        h2 = 1.0 + float(sum((x[i] - target[v]) ** 2 for i, v in enumerate(VARIABLES)))
        return Evaluation(d, design_key(d, ""), feasible=True, h2=h2)

    settings = SearchSettings(
        references=("absolute",), max_evaluations=200,
        bounds={v: ((0.0, 0.12) if v == "raibert_gain_s" else (2.0, 7.0)) for v in VARIABLES},
        steps={v: (0.02 if v == "raibert_gain_s" else 0.5) for v in VARIABLES},
        xatol=1e-3, fixed=("raibert_gain_s",),
    )  # fmt: skip
    res = search(start, settings, Constraints(0.01, 5.0, 0.9), fake)
    assert {e.design.raibert_gain_s for e in res.evaluations} == {0.03}
    assert np.log10(res.best.design.q_v) == pytest.approx(4.5, abs=0.02)
    free = search(start, replace(settings, fixed=()), Constraints(0.01, 5.0, 0.9), fake)
    assert free.best.design.raibert_gain_s == pytest.approx(0.08, abs=0.01)


def _tune(args: list[str]):
    return CliRunner().invoke(app, ["tune", *args])


@pytest.mark.slow
def test_tune_refuses_a_design_that_lags_its_speed(tmp_path) -> None:
    """A re-anchored MPC with the paper's velocity weight trots at 0.41 m/s for 0.5."""
    r = _tune(
        [str(PAPER_SPEC), "--out", str(tmp_path), "--set", "tune.search=true",
         "--set", 'tune.references=["reanchored"]', "--set", "tune.max_evaluations=1"]
    )  # fmt: skip
    assert r.exit_code == 2, r.output
    assert "no feasible design" in r.output and "off the command" in r.output
    assert not (tmp_path / "tune.h5").exists()


@pytest.mark.slow
def test_an_evaluation_without_an_orbit_is_infeasible_with_its_reason() -> None:
    from robustgait.stages.tune import _NoCache, evaluator

    s = load_spec(PAPER_SPEC)
    e = evaluator(s, _NoCache())(replace(design_of(s), friction_mu=0.05))
    assert not e.feasible and e.reason.startswith("no orbit") and not np.isfinite(e.h2)


@pytest.mark.slow
def test_tune_caches_every_evaluation_by_its_hash(tmp_path) -> None:
    over = ['tune.references=["absolute"]', "tune.max_evaluations=3"]
    sets = [a for o in over for a in ("--set", o)]
    r = _tune([str(TUNED_SPEC), "--out", str(tmp_path), *sets])
    assert r.exit_code == 0, r.output
    cache = tmp_path / "tune-cache"
    first = sorted(cache.iterdir())
    with h5py.File(tmp_path / "tune.h5") as h:
        keys = json.loads(h["evaluations"].attrs["keys_json"])
        wall = h["evaluations/wall_s"][()]
        chosen = json.loads(h.attrs["chosen_json"])
    assert {f"{k}.json" for k in keys} == {p.name for p in first}
    # a second run computes nothing: every evaluation comes from the cache, bit for bit
    r = _tune([str(TUNED_SPEC), "--out", str(tmp_path), *sets])
    assert r.exit_code == 0, r.output
    with h5py.File(tmp_path / "tune.h5") as h:
        assert np.array_equal(h["evaluations/wall_s"][()], wall)
        assert json.loads(h.attrs["chosen_json"]) == chosen
    assert sorted(cache.iterdir()) == first
    # a damaged cache file is recomputed, not trusted
    first[0].write_text("{")
    assert _tune([str(TUNED_SPEC), "--out", str(tmp_path), *sets]).exit_code == 0
    json.loads(first[0].read_text())
    # a field the evaluation reads changes every key; synth's fields change none
    from robustgait.artifacts import is_current

    art = tmp_path / "tune.h5"
    assert is_current(art, "tune", load_spec(TUNED_SPEC, [*over, "synth.W_v=1e-3"]))
    assert not is_current(art, "tune", load_spec(TUNED_SPEC, [*over, "tune.budget_reach_m=0.2"]))


def test_the_stage_chain_starts_with_tune() -> None:
    from robustgait.pipeline import ORDER
    from robustgait.stages import gait

    assert ORDER[0] == "tune" and gait.UPSTREAM == ("tune",)


#: How closely the paper's gains are reproduced, relative to the largest entry: the reference
#: was recorded with OpenBLAS's Haswell kernel, and with that kernel (OPENBLAS_CORETYPE=Haswell)
#: main reproduces it bit for bit. With the AVX-512 kernel of another machine the upstream
#: artifacts agree to 4e-12 (Lambda_inv; A_cl to 3e-14), and the SDPs amplify that: measured
#: 2026-12-24, h2 K 5.0e-8 and mu 6.8e-10, H-inf mu 6.5e-8 and K 4.0e-3 (its K is determined
#: only that well: ||K|| 2.4e3 against mu 1.25). A changed design variable moves mu by far
#: more (W_v +1 % moves h2 mu by 5e-3 and H-inf mu by 8e-3, relative), so mu carries the
#: claim and K is checked as far as the LMI determines it.
PAPER_RTOL = {"h2_K": 1e-6, "h2_mu": 1e-6, "hinf_mu": 1e-6, "hinf_K": 2e-2}


def test_paper_spec_reproduces_the_paper_gains(pipeline: Path) -> None:
    """The paper's spec (no search) gives the gains main gave before the tune stage existed,
    to what the LMIs determine across BLAS kernels (:data:`PAPER_RTOL`)."""
    ref = np.load(ROOT / "tests" / "data" / "paper_gains.npz")
    with h5py.File(pipeline / "synth.h5") as h:
        for norm in ("h2", "hinf"):
            got = {"K": h[f"{norm}/K"][()], "mu": h[norm].attrs["mu"]}
            for what, value in got.items():
                key = f"{norm}_{what}"
                scale = float(np.abs(ref[key]).max())
                assert np.abs(value - ref[key]).max() <= PAPER_RTOL[key] * scale, key
    with h5py.File(pipeline / "tune.h5") as h:
        assert not h.attrs["search"] and h.attrs["evaluations"] == 1


#: The shipped search's choice as the search without warm starts made it (b3122b6: 120
#: evaluations of 51 simulated periods and exact Newton each): the warm-started search must
#: choose the same design, each weight within 1 % and the norm within 0.1 %.
SHIPPED_CHOICE = {"q_r": 418227.0, "q_v": 43457.4, "q_att": 261037.0, "q_w": 780.223,
                  "raibert_gain_s": 0.03, "friction_mu": 0.7}  # fmt: skip
SHIPPED_H2 = 2.9093536


@pytest.mark.slow
def test_the_shipped_gait_tunes_and_every_later_stage_uses_the_choice(tmp_path) -> None:
    r = CliRunner().invoke(app, ["run", str(TUNED_SPEC), "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    with h5py.File(tmp_path / "tune.h5") as h:
        chosen = json.loads(h.attrs["chosen_json"])
        assert (
            h.attrs["chosen_feasible"]
            and h.attrs["chosen_h2"] < json.loads(h.attrs["start_h2_json"])["absolute"]
        )
        assert chosen["position_reference"] == "absolute"
        for name, value in SHIPPED_CHOICE.items():
            assert chosen[name] == pytest.approx(value, rel=0.01), name
        assert h.attrs["chosen_h2"] == pytest.approx(SHIPPED_H2, rel=1e-3)
    with h5py.File(tmp_path / "gait.h5") as h:
        used = json.loads(h.attrs["spec_json"])
        speed = h.attrs["mean_speed_mps"]
    assert used["mpc"]["position_reference"] == chosen["position_reference"]
    assert used["mpc"]["Q_diag"][3] == chosen["q_v"]
    assert used["gait"]["raibert_gain_s"] == chosen["raibert_gain_s"]
    assert abs(speed - 0.5) <= 0.01 * 0.5
    with h5py.File(tmp_path / "synth.h5") as h:
        assert h["h2"].attrs["status"] == "optimal"


def test_periodic_gain_gradient_matches_central_differences(spec, loop, orbit, exact_lin) -> None:
    from robustgait.analysis.periodic_gain import cost_and_gradient
    from robustgait.analysis.tune.output import force_selection

    A, E, C = _system(spec, loop, orbit, exact_lin, TUNE)
    B, n = exact_lin.B, A.shape[1]
    Li = np.stack([np.eye(n)] * A.shape[0])
    Dsel = force_selection([loop.sched.stance_legs(k) for k in range(loop.M)], TUNE)
    rng = np.random.default_rng(3)
    K, dK = rng.standard_normal((12, n)) * 5.0, rng.standard_normal((12, n))
    args = (A, B, E * 50.0, C, Dsel, Li, 0.98)
    J, g = cost_and_gradient(K, *args)
    h = 1e-4
    Jp, _ = cost_and_gradient(K + h * dK, *args)
    Jm, _ = cost_and_gradient(K - h * dK, *args)
    assert np.sum(g * dK) == pytest.approx((Jp - Jm) / (2 * h), rel=1e-6)


def test_periodic_gain_never_does_worse_than_the_normal_mpc(spec, loop, orbit, exact_lin) -> None:
    from robustgait.analysis.periodic_gain import periodic_h2_gain
    from robustgait.analysis.tune.output import force_selection

    A, E, C = _system(spec, loop, orbit, exact_lin, TUNE)
    n = A.shape[1]
    Li = np.stack([np.eye(n)] * A.shape[0])
    Dsel = force_selection([loop.sched.stance_legs(k) for k in range(loop.M)], TUNE)
    r = periodic_h2_gain(A, exact_lin.B, E * 50.0, C, Dsel, Li, 0.98, maxiter=30)
    assert r.h2.certified and r.h2.rho < 1
    assert np.sqrt(r.h2.norm_sq) <= r.h2_open + 1e-12


def test_synth_records_the_survival_norms_and_the_best_correction(pipeline: Path) -> None:
    with h5py.File(pipeline / "synth.h5") as h:
        open_ = h.attrs["survival_h2_normal"]
        best = h["periodic_bound"].attrs
        assert best["certified"] and best["rho"] < 1
        assert best["survival_h2"] <= open_ + 1e-12  # K = 0 is a candidate
        for norm in ("h2", "hinf"):
            assert np.isfinite(h[norm].attrs["survival_h2"])
    with h5py.File(pipeline / "tune.h5") as h:  # the same norm as the tune stage's
        assert open_ == pytest.approx(h.attrs["chosen_h2"], rel=1e-9)


def test_the_least_norm_correction_is_a_controller_applied_as_certified(pipeline, spec) -> None:
    """``h2_periodic`` applies synth.h5/periodic_bound's K exactly as the LMI gains are
    applied: the spectral radius of the loop read off the RobustLaw is the one synth recorded
    for that gain, and it is a campaign controller."""
    from robustgait.analysis.certify.applied import applied_spectral_radius
    from robustgait.artifacts import read_artifact
    from robustgait.pipeline import load_laws
    from robustgait.validation.laws import CONTROLLERS

    assert "h2_periodic" in CONTROLLERS
    laws, _ = load_laws(spec, pipeline, ("normal", "h2_periodic"))
    lin = read_artifact(pipeline / "linearize.h5", "linearize", spec)
    with h5py.File(pipeline / "synth.h5") as h:
        K, rho = h["periodic_bound/K"][()], h["periodic_bound"].attrs["rho"]
    law = laws["h2_periodic"]
    assert law.name == "h2_periodic" and np.array_equal(law.K, K) and np.abs(K).max() > 0
    applied = applied_spectral_radius(law, lin["A_cl"], lin["B"], invariant=False)
    assert applied == pytest.approx(rho, rel=1e-6)
