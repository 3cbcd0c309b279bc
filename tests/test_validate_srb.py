"""Validation on the template: the law, the cone, the orbit, campaigns, bad input."""

from __future__ import annotations

from dataclasses import replace

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.control.robust_law import RobustLaw
from robustgait.pipeline import load_laws
from robustgait.spec import GaitSpec, load_spec
from robustgait.validation.metrics import recovery_time_s, wilson_interval
from robustgait.validation.srb import run_srb_trial
from robustgait.validation.trial import PositionReferenceError
from tests.conftest import PAPER_SPEC

ATOL_ORBIT = 1e-8  # undisturbed run from the orbit: Newton residual 1e-14 grows at most ~1/rho
CONE_TOL_N = 1e-7  # daqp's primal feasibility tolerance on forces of ~60 N


def _spec(**scenarios) -> GaitSpec:
    from robustgait.spec import load_spec

    base = load_spec(PAPER_SPEC)
    return base.model_copy(update={"scenarios": {**base.scenarios, **scenarios}})


def test_zero_gain_law_is_exactly_the_normal_mpc(spec, orbit, loop, pipeline):
    laws, arts = load_laws(spec, pipeline, ("normal", "h2"))
    sc = spec.scenario("push_moderate").model_copy(update={"duration_s": 6.0})
    h2 = laws["h2"]
    zero = RobustLaw(np.zeros_like(h2.K), h2.Lambda_inv, h2.Z_star, h2.contact, True, "zeroK")
    a = run_srb_trial(spec, sc, laws["normal"], arts["gait"]["z_aug"][0], loop=loop)
    b = run_srb_trial(spec, sc, zero, arts["gait"]["z_aug"][0], loop=loop)
    np.testing.assert_array_equal(a.data["z_aug"], b.data["z_aug"])
    np.testing.assert_array_equal(a.data["u"], b.data["u"])


def test_undisturbed_run_stays_on_the_orbit(spec, orbit, loop):
    law = RobustLaw.zero(orbit.Z, loop.sched.contact_table())
    sc = spec.scenario("flat").model_copy(update={"duration_s": 3.0})
    log = run_srb_trial(spec, sc, law, orbit.Z[0], loop=loop)
    ks = np.arange(log.data["z_aug"].shape[0]) % loop.M
    assert log.survived
    assert np.abs(log.data["z_aug"] - orbit.Z[ks]).max() < ATOL_ORBIT


def _random_law(orbit, loop, rng, scale: float) -> RobustLaw:
    """A deliberately large random gain in the original coordinates (Lambda = I)."""
    n = orbit.Z.shape[1]
    return RobustLaw(
        K=rng.standard_normal((12, n)) * scale,
        Lambda_inv=np.repeat(np.eye(n)[None], loop.M + 1, axis=0),
        Z_star=orbit.Z,
        contact=loop.sched.contact_table(),
        name="big",
    )


@pytest.mark.parametrize("feedback", ["qp_offset", "project"])
def test_applied_forces_stay_in_the_cone_and_bounds(orbit, loop, feedback):
    """Trap 7: a large robust term must not push any applied force out of the cone."""
    spec = _spec().model_copy(
        update={"validate_": _spec().validation.model_copy(update={"feedback": feedback})}
    )
    law = _random_law(orbit, loop, np.random.default_rng(0), 400.0)
    sc = spec.scenario("push_moderate").model_copy(update={"duration_s": 6.0})
    log = run_srb_trial(spec, sc, law, orbit.Z[0], loop=loop)
    f = log.data["u"].reshape(-1, 4, 3)
    assert np.all(f[~log.data["contact"]] == 0.0)
    assert np.all(loop.mpc.cone.slacks(f) >= -CONE_TOL_N)
    assert np.all((f[..., 2] >= -CONE_TOL_N) & (f[..., 2] <= loop.mpc.f_max + CONE_TOL_N))
    assert log.attrs["constraint_active_samples"] > 0  # the test exercised the constraints


def test_seeded_random_force_trial_is_deterministic(spec, orbit, loop):
    law = RobustLaw.zero(orbit.Z, loop.sched.contact_table())
    sc = spec.scenario("random_force").model_copy(update={"duration_s": 2.0, "seed": 7})
    a = run_srb_trial(spec, sc, law, orbit.Z[0], loop=loop)
    b = run_srb_trial(spec, sc, law, orbit.Z[0], loop=loop)
    np.testing.assert_array_equal(a.data["w"], b.data["w"])
    np.testing.assert_array_equal(a.data["z_aug"], b.data["z_aug"])
    assert np.abs(a.data["w"]).max() > 1.0
    assert np.linalg.norm(a.data["w"], axis=1).max() <= sc.max_N + 1e-9


def test_metrics():
    t = np.arange(0, 10, 0.5)
    err = np.where((t > 5) & (t < 7.5), 0.2, 0.01)
    assert recovery_time_s(t, err, 6.0, 0.05) == pytest.approx(1.5)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)


def test_validate_cli_writes_groups_and_plots(pipeline):
    r = CliRunner().invoke(
        app,
        [
            "validate",
            str(PAPER_SPEC),
            "--out",
            str(pipeline),
            "--scenario",
            "push_moderate",
            "--set",
            "scenarios.push_moderate.duration_s=7.5",
        ],
    )
    assert r.exit_code == 0, r.output
    path = pipeline / "validate" / "srb-push_moderate.h5"
    with h5py.File(path) as h:
        assert set(h) == {"normal", "h2", "hinf", "damper", "inputs"}  # inputs: for replay
        assert list(h["inputs/laws"]) == sorted(["normal", "h2", "hinf", "damper"])
        for g in (h[c] for c in ("normal", "h2", "hinf", "damper")):
            for name in ("t", "x", "u", "u_mpc", "w", "contact"):
                assert name in g
            for a in (
                "survived",
                "failure_time_s",
                "failure_reason",
                "max_abs_y_m",
                "recovery_time_s",
                "constraint_active_fraction",
            ):
                assert a in g.attrs
    assert (pipeline / "validate" / "srb-push_moderate-com.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--scenario", "nope"], "unknown scenario"),
        (["--scenario", "push", "--set", "scenarios.push.duraton_s=3"], "unknown field"),
        (["--scenario", "push", "--set", "scenarios.push.duration_s=-1"], "duration_s"),
        (["--scenario", "push", "--set", "scenarios.push.start_s=8"], "ends"),
        (["--scenario", "random_force", "--trials", "0"], "at least one trial"),
        (["--scenario", "push", "--controller", "lqr"], "--controller"),
    ],
)
def test_bad_scenarios_are_one_line_errors(tmp_path, args, needle):
    r = CliRunner().invoke(app, ["validate", str(PAPER_SPEC), "--out", str(tmp_path), *args])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.output


def test_success_plot_handles_all_and_none(tmp_path):
    """Wilson bounds at 0 % and 100 % must not give negative error bars."""
    import json

    from robustgait.artifacts import Group
    from robustgait.plots.template import success_plot

    root = Group(attrs={"scenario": "random_force", "scenario_json": json.dumps({})})
    for name, k in (("normal", 10), ("h2", 0)):
        lo, hi = wilson_interval(k, 10)
        root.groups[name] = Group(
            attrs={"success_rate": k / 10, "ci_low": lo, "ci_high": hi, "trials": 10}
        )
    assert success_plot(root, tmp_path / "s.png").stat().st_size > 5_000


def test_robust_term_is_limited_in_size_not_direction(orbit, loop):
    """validate.v_max_N scales v down, keeping its direction (trap 21)."""
    rng = np.random.default_rng(1)
    n = orbit.Z.shape[1]
    free = _random_law(orbit, loop, rng, 500.0)
    capped = replace(free, v_max_N=20.0)
    z = orbit.Z[3] + 0.05 * rng.standard_normal(n)
    v, vc = free(3, z), capped(3, z)
    assert np.abs(v).max() > 20.0
    assert np.abs(vc).max() == pytest.approx(20.0)
    np.testing.assert_allclose(vc / np.linalg.norm(vc), v / np.linalg.norm(v), rtol=1e-12)
    small = orbit.Z[3] + 1e-6
    np.testing.assert_array_equal(capped(3, small), free(3, small))


def test_touchdown_reanchoring_is_refused_on_the_template(orbit, loop) -> None:
    """``mpc.position_reference = "touchdown"`` is the A1 loop's mode: the template has no
    touchdown re-anchoring, so it refuses the spec instead of running it as "absolute"."""
    spec = load_spec(PAPER_SPEC, overrides=["mpc.position_reference=touchdown"])
    law = RobustLaw.zero(orbit.Z, loop.sched.contact_table())
    with pytest.raises(PositionReferenceError, match="A1 layered loop only") as info:
        run_srb_trial(spec, spec.scenario("flat"), law, orbit.Z[0], loop=loop)
    assert "'absolute' or 'reanchored'" in str(info.value)


@pytest.mark.parametrize("mode", [[], ["--trials", "2"], ["--sweep", "peak"]])
def test_touchdown_reanchoring_is_refused_before_any_work(tmp_path, mode) -> None:
    """Every template request (single, campaign, sweep) refuses 'touchdown' in one line, before
    it reads an upstream artifact (the empty --out folder has none) or starts a trial."""
    scenario = "push_moderate" if mode[:1] == ["--sweep"] else "random_force"
    r = CliRunner().invoke(
        app,
        ["validate", str(PAPER_SPEC), "--out", str(tmp_path), "--plant", "srb", "--scenario",
         scenario, "--set", "mpc.position_reference=touchdown", *mode],
    )  # fmt: skip
    assert r.exit_code == 2, r.output
    assert "applies to the A1 layered loop only" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


# ----------------------------------------------------------------------------- overwrite
def _single_artifact(tmp_path, spec, controllers=("normal", "h2")):
    from robustgait.artifacts import Group, write_artifact

    path = tmp_path / "validate" / "srb-push.h5"
    root = Group(groups={c: Group(attrs={"survived": True}) for c in controllers})
    return write_artifact(path, "validate", spec, root)


class _Files:
    model_attrs: dict = {}


def _request(controllers=("normal", "h2")):
    from robustgait.validation.request import make_request

    return make_request(plant="srb", scenario="push", controllers=controllers)


def test_a_single_run_of_other_inputs_is_not_overwritten(tmp_path):
    from robustgait.pipeline import OverwriteError, check_overwrite

    spec = load_spec(PAPER_SPEC)
    path = _single_artifact(tmp_path, spec)
    check_overwrite(path, spec, _request(), _Files())  # the same inputs: replaced
    other_scenario = load_spec(PAPER_SPEC, ["scenarios.flat.duration_s=3"])
    check_overwrite(path, other_scenario, _request(), _Files())  # not what this run reads
    stronger = load_spec(PAPER_SPEC, ["scenarios.push.peak_N=120", "synth.W_v=0.001"])
    with pytest.raises(OverwriteError) as exc:
        check_overwrite(path, stronger, _request(), _Files())
    msg = str(exc.value)
    assert "scenarios.push.peak_N" in msg and "synth.W_v" in msg and "--force" in msg
    with pytest.raises(OverwriteError, match="--controller"):
        check_overwrite(path, spec, _request(("normal",)), _Files())
    path.write_bytes(b"damaged")
    check_overwrite(path, stronger, _request(), _Files())  # a damaged file is replaced


def test_validate_refuses_to_overwrite_a_run_of_other_inputs_without_force(pipeline):
    args = ["validate", str(PAPER_SPEC), "--out", str(pipeline), "--scenario", "push",
            "--controller", "normal", "--set", "scenarios.push.duration_s=5.5",
            "--set", "scenarios.push.end_s=5.5"]  # fmt: skip
    path = pipeline / "validate" / "srb-push.h5"
    assert CliRunner().invoke(app, args).exit_code == 0
    before = path.read_bytes()
    r = CliRunner().invoke(app, [*args, "--set", "scenarios.push.peak_N=60"])
    assert r.exit_code == 2 and "scenarios.push.peak_N" in r.output, r.output
    assert [ln for ln in r.output.splitlines() if ln.strip()][-1].startswith("error: ")
    assert path.read_bytes() == before
    r = CliRunner().invoke(app, [*args, "--set", "scenarios.push.peak_N=60", "--force"])
    assert r.exit_code == 0 and f"wrote {path}" in r.output, r.output
    path.unlink()
