"""The command line end to end: stages, run/staleness, inspect, and every bad-input case."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.spec import Scenario
from tests.conftest import PAPER_SPEC

runner = CliRunner()
SPEC = str(PAPER_SPEC)


def invoke(*args: str):
    return runner.invoke(app, list(args))


def _one_line_error(r, *needles: str) -> None:
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    # one error line, last; anything before it is indented progress output
    assert len(errors) == 1 and lines[-1] == errors[0], r.output
    assert all(ln.startswith("  ") for ln in lines[:-1]), r.output
    for n in needles:
        assert n in errors[0], errors[0]


def _no_leftovers(folder: Path) -> None:
    assert not list(folder.glob(".*.tmp")), list(folder.iterdir())


# --- the happy path ------------------------------------------------------------------------
def test_run_writes_every_artifact_and_plot(pipeline):
    for stage in ("tune", "gait", "linearize", "floquet", "synth"):
        assert (pipeline / f"{stage}.h5").is_file()
    pngs = ("tune.png", "gait_orbit.png", "H_norm.png", "multipliers.png", "stagewise_norms.png")
    for png in pngs:
        assert (pipeline / png).stat().st_size > 10_000


def test_contract_attributes_and_datasets(pipeline):
    with h5py.File(pipeline / "gait.h5") as h:
        assert h.attrs["schema"] == "robustgait/gait"
        assert h.attrs["period_residual"] <= 1e-9
        assert h.attrs["constraint_margin"] > 0
        M = int(h.attrs["M"])
        assert h["x"].shape == (M, 12) and h["r_feet"].shape == (M, 4, 3)
        assert h["contact"].dtype == bool
    with h5py.File(pipeline / "linearize.h5") as h:
        assert h.attrs["method"] == "exact"
        assert h.attrs["period_map_fd_rel_err"] <= 1e-5
        n = int(h.attrs["n"])
        assert h["A_cl"].shape == (M, n, n) and h["A_cl_paper"].shape == (M, 12, 12)
    with h5py.File(pipeline / "floquet.h5") as h:
        assert h.attrs["real_root"]
        assert h.attrs["recursion_residual"] <= 1e-8
        assert h.attrs["max_cond_Lambda"] <= 1e3
        assert h["Lambda"].shape[0] == M + 1
    with h5py.File(pipeline / "synth.h5") as h:
        for norm in ("h2", "hinf"):
            g = h[norm]
            assert g.attrs["status"] == "optimal"
            assert np.all(g["vertex_norm_sq"][()] < g.attrs["mu"])
            assert g.attrs["periodic_spectral_radius"] < 1
            assert g["W_v"].shape == (12, 12) and g["w_scale"].shape == (3,)


def test_provenance_links_each_artifact_to_its_inputs(pipeline):
    from robustgait.artifacts import file_sha256

    with h5py.File(pipeline / "synth.h5") as h:
        inputs = json.loads(h.attrs["inputs_json"])
        spec_json = h.attrs["spec_json"]
    assert {i["stage"] for i in inputs} == {"floquet", "linearize", "gait"}
    for i in inputs:
        assert file_sha256(pipeline / i["path"]) == i["sha256"]
    assert json.loads(spec_json)["name"] == "paper_trot_0p5"


def test_run_again_skips_current_stages(pipeline):
    r = invoke("run", SPEC, "--out", str(pipeline))
    assert r.exit_code == 0
    assert r.output.count("current") == 5  # tune, gait, linearize, floquet, synth


def test_inspect_human_and_json(pipeline):
    r = invoke("inspect", str(pipeline / "floquet.h5"))
    assert r.exit_code == 0 and "A_bar" in r.output and "@recursion_residual" in r.output
    r = invoke("inspect", str(pipeline / "synth.h5"), "--json")
    info = json.loads(r.output)
    assert info["groups"]["h2"]["datasets"]["K"]["shape"][0] == 12


def test_determinism_same_spec_same_numbers(tmp_path, pipeline):
    _copy(pipeline / "tune.h5", tmp_path / "tune.h5")
    r = invoke("gait", SPEC, "--out", str(tmp_path))
    assert r.exit_code == 0
    with h5py.File(tmp_path / "gait.h5") as a, h5py.File(pipeline / "gait.h5") as b:
        for name in ("x", "u", "z_aug", "r_feet"):
            np.testing.assert_array_equal(a[name][()], b[name][()])
        assert a.attrs["spec_sha256"] == b.attrs["spec_sha256"]


# --- bad input -----------------------------------------------------------------------------
def test_unknown_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_SPEC.read_text().replace("speed_mps", "sped_mps"))
    _one_line_error(invoke("gait", str(bad), "--out", str(tmp_path)), "gait.sped_mps", "unknown")
    assert not (tmp_path / "gait.h5").exists()


def test_mistyped_value(tmp_path):
    _one_line_error(
        invoke("gait", SPEC, "--out", str(tmp_path), "--set", "gait.speed_mps=fast"),
        "gait.speed_mps",
    )


@pytest.mark.parametrize(
    "override, field",
    [
        ("robot.mass_kg=-1", "robot.mass_kg"),
        ("gait.period_samples=61", "gait.period_samples"),
        ("floquet.vertices=[0, 60]", "vertices"),
        ("mpc.horizon=0", "mpc.horizon"),
        ("robot.inertia_kgm2=[[1,0,0],[0,-1,0],[0,0,1]]", "robot.inertia_kgm2"),
    ],
)
def test_physically_invalid_values(tmp_path, override, field):
    _one_line_error(invoke("gait", SPEC, "--out", str(tmp_path), "--set", override), field)
    assert not list(tmp_path.iterdir())


def test_missing_spec_file(tmp_path):
    _one_line_error(invoke("gait", str(tmp_path / "nope.toml")), "no such gait spec")


def test_missing_upstream(tmp_path):
    _one_line_error(invoke("linearize", SPEC, "--out", str(tmp_path)), "robustgait gait")
    assert not (tmp_path / "linearize.h5").exists()


@pytest.fixture
def tiny(tmp_path, spec) -> Path:
    """Hand-made gait, linearize, floquet and synth artifacts of the default spec (a few bytes
    each, provenance chained like the real ones): what the checks of a read look at."""
    from robustgait.artifacts import Group, write_artifact
    from robustgait.pipeline import ORDER, STAGES, artifact_path

    for stage in ORDER:
        inputs = [artifact_path(tmp_path, u) for u in STAGES[stage].UPSTREAM]
        g = Group(data={"x": np.arange(3.0)}, attrs={"M": 60})
        write_artifact(artifact_path(tmp_path, stage), stage, spec, g, inputs)
    return tmp_path


def test_upstream_from_a_different_spec(tiny):
    r = invoke("floquet", SPEC, "--out", str(tiny), "--set", "gait.speed_mps=0.3")
    _one_line_error(r, "different spec")
    _no_leftovers(tiny)


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def test_upstream_of_an_older_schema(tmp_path, tiny):
    g = tiny / "gait.h5"
    (tiny / "linearize.h5").unlink()
    with h5py.File(g, "a") as h:
        h.attrs["schema_version"] = 0
    _one_line_error(invoke("linearize", SPEC, "--out", str(tmp_path)), "schema version")
    assert not (tmp_path / "linearize.h5").exists()


def test_stale_upstream_by_hash(tmp_path, tiny):
    with h5py.File(tmp_path / "gait.h5", "a") as h:
        h.attrs["note"] = "edited after linearize"  # changes the file's sha256
    _one_line_error(invoke("floquet", SPEC, "--out", str(tmp_path)), "changed")


@pytest.mark.parametrize("damage", ["truncate", "text"])
def test_truncated_or_non_hdf5_upstream(tmp_path, tiny, damage):
    g = tmp_path / "gait.h5"
    (tiny / "linearize.h5").unlink()
    data = g.read_bytes()
    g.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not hdf5\n")
    _one_line_error(invoke("linearize", SPEC, "--out", str(tmp_path)), "HDF5")
    r = invoke("inspect", str(g))
    assert r.exit_code == 2


def test_lmi_solve_that_is_not_optimal(tmp_path, pipeline, monkeypatch):
    """A non-optimal SDP status is an error, not a result, and leaves no synth.h5."""
    import robustgait.stages.synth as synth_stage
    from robustgait.analysis.lmi import SynthesisResult

    for s in ("tune", "gait", "linearize", "floquet"):
        _copy(pipeline / f"{s}.h5", tmp_path / f"{s}.h5")

    def fake(norm, A_bar, vertices, W_v, w_scale, **kw):
        m = A_bar.shape[0]
        return SynthesisResult(np.zeros((12, m)), float("nan"), "infeasible", 0.1, -1.0, {})

    monkeypatch.setattr(synth_stage, "synthesize", fake)
    _one_line_error(invoke("synth", SPEC, "--out", str(tmp_path)), "infeasible")
    assert not (tmp_path / "synth.h5").exists()
    _no_leftovers(tmp_path)


def test_changing_a_synth_field_makes_only_synth_stale(tiny, spec):
    """``run`` reruns exactly :func:`stale_stages` (run_pipeline); a synth field stales synth."""
    from robustgait.pipeline import stale_stages

    assert stale_stages(spec, tiny) == []
    changed = spec.model_copy(
        update={"synth": spec.synth.model_copy(update={"w_scale_N": [40.0, 40.0, 40.0]})}
    )
    assert stale_stages(changed, tiny) == ["synth"]
    faster = spec.model_copy(update={"gait": spec.gait.model_copy(update={"speed_mps": 0.3})})
    assert stale_stages(faster, tiny) == ["tune", "gait", "linearize", "floquet", "synth"]
    mine = spec.model_copy(update={"scenarios": {**spec.scenarios, "mine": Scenario(kind="none")}})
    assert stale_stages(mine, tiny) == []  # adding a scenario stales nothing


@pytest.mark.slow  # fast twin: test_changing_a_synth_field_makes_only_synth_stale
def test_adding_a_scenario_makes_nothing_stale(tmp_path, pipeline):
    for s in ("tune", "gait", "linearize", "floquet", "synth"):
        _copy(pipeline / f"{s}.h5", tmp_path / f"{s}.h5")
    r = invoke("run", SPEC, "--out", str(tmp_path), "--set", "scenarios.mine.kind=none")
    assert r.exit_code == 0 and r.output.count("current") == 5, r.output


@pytest.mark.parametrize(
    ("command", "override", "field"),
    [
        (["synth"], "synth.W_v=nan", "synth.W_v"),
        (["validate", "--scenario", "push"], "scenarios.push.peak_N=inf", "peak_N"),
    ],
)
def test_non_finite_values_are_one_line(tmp_path, command, override, field):
    r = invoke(command[0], SPEC, *command[1:], "--out", str(tmp_path), "--set", override)
    _one_line_error(r, field, "finite number")
    assert not list(tmp_path.iterdir())


def test_run_rebuilds_every_damaged_stage_in_one_run(tmp_path, pipeline):
    """floquet.h5 and synth.h5 truncated: one `run` rebuilds both (the floquet stage's
    multipliers plot does not stop on the damaged synth.h5)."""
    for s in ("tune", "gait", "linearize", "floquet", "synth"):
        _copy(pipeline / f"{s}.h5", tmp_path / f"{s}.h5")
    for s in ("floquet", "synth"):
        data = (tmp_path / f"{s}.h5").read_bytes()
        (tmp_path / f"{s}.h5").write_bytes(data[: len(data) // 3])
    r = invoke("run", SPEC, "--out", str(tmp_path))
    assert r.exit_code == 0, r.output
    stages = ("tune", "gait", "linearize", "floquet", "synth")
    rows = [ln.split() for ln in r.output.splitlines()]
    status = {w[0]: w[1] for w in rows if len(w) == 4 and w[0] in stages and w[3] == "s"}
    assert status == {
        "tune": "current", "gait": "current", "linearize": "current", "floquet": "ran",
        "synth": "ran",
    }  # fmt: skip
    assert invoke("run", SPEC, "--out", str(tmp_path)).output.count("current") == 5


# --- progress and help text ----------------------------------------------------------------
def _rec(controller: str, seed: int, survived: bool):
    from robustgait.validation.runner import TrialRecord

    return TrialRecord(controller, seed, 1.0, survived, 0.0, "", 0.0, 1.0, 0.0, 0.1)


def test_a_campaign_without_a_terminal_prints_running_counts():
    from robustgait.cli import PLAIN_EVERY_S, PLAIN_EVERY_TRIALS, _CampaignProgress

    lines: list[str] = []
    now = [0.0]
    prog = _CampaignProgress(None, ("normal", "h2"), lines.append, clock=lambda: now[0])
    records: dict = {}
    prog("trials", None, records, 40)
    assert lines == ["trials: 0/40 trials done"]
    for seed in range(PLAIN_EVERY_TRIALS // 2):
        for c in ("normal", "h2"):
            records[(c, seed)] = _rec(c, seed, survived=c == "h2")
            prog("trials", records[(c, seed)], records, 40)
    assert lines[-1] == f"trials: {PLAIN_EVERY_TRIALS}/40 trials done; normal 0/5 h2 5/5"
    assert len(lines) == 2
    now[0] += PLAIN_EVERY_S  # a slow campaign: a line per minute even between N trials
    records[("normal", 99)] = _rec("normal", 99, True)
    prog("trials", records[("normal", 99)], records, 40)
    assert len(lines) == 3 and lines[-1].startswith(f"trials: {PLAIN_EVERY_TRIALS + 1}/40")


def test_the_progress_bar_shows_the_description_not_its_markup():
    import io

    from rich.console import Console

    from robustgait.cli import _progress_bar

    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, markup=False, width=120)
    with _progress_bar(console) as bar:
        task = bar.add_task("x", total=4)
        bar.update(task, completed=1, description="trials: normal 1/1 [a]")
        bar.refresh()
    text = buf.getvalue()
    assert "trials: normal 1/1 [a]" in text and "[progress.description]" not in text
    assert _progress_bar(Console(file=io.StringIO())).__enter__() is None  # no terminal


def test_the_scenario_help_names_the_table():
    r = invoke("validate", "--help")
    assert "[scenarios.NAME]" in " ".join(r.output.split()), r.output


def test_version():
    from robustgait import __version__

    r = invoke("--version")
    assert r.exit_code == 0 and r.output.strip() == f"robustgait {__version__}"


def test_scenarios_lists_kind_and_magnitude():
    r = invoke("scenarios", SPEC)
    assert r.exit_code == 0, r.output
    rows = {ln.split()[0]: ln for ln in r.output.splitlines()}
    assert {"flat", "push", "random_force", "terrain", "payload_push"} <= set(rows)
    assert "push" in rows["push"] and "peak_N = 100" in rows["push"]
    assert "random_force" in rows["random_force"] and "max_N =" in rows["random_force"]
    assert "terrain_block_height_m = 0.05" in rows["terrain"]
    assert "payload 4.54 kg" in rows["payload_push"]


def test_inspect_prints_small_values_and_the_spec_on_request(tiny):
    r = invoke("inspect", str(tiny / "gait.h5"))
    assert r.exit_code == 0, r.output
    assert "x: (3,) float64 = [0.0, 1.0, 2.0]" in r.output and "spec_json" not in r.output
    r = invoke("inspect", str(tiny / "gait.h5"), "--spec")
    line = [ln for ln in r.output.splitlines() if ln.startswith("spec_json = ")]
    assert len(line) == 1 and json.loads(line[0].removeprefix("spec_json = "))["name"]
    info = json.loads(invoke("inspect", str(tiny / "gait.h5"), "--json").output)
    assert info["datasets"]["x"]["value"] == [0.0, 1.0, 2.0]
