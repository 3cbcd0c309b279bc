"""Gait specs: the paper's defaults, shipped files, overrides and canonical hashing."""

from __future__ import annotations

import json
import tomllib

import pytest

from robustgait.spec import (
    GaitSpec,
    SpecError,
    canonical_json,
    first_names,
    load_spec,
    one_scenario,
    spec_differences,
    spec_sha256,
    without_fields,
)
from tests.conftest import ROOT


def test_defaults_are_the_papers_values():
    s = GaitSpec(name="x")
    assert s.mpc.horizon == 7 and s.gait.period_samples == 60
    assert s.gait.dt_s == pytest.approx(0.375 / 60)
    assert s.mpc.Q_diag[:3] == [3e5, 3e5, 3e6] and s.mpc.P_scale == 10 and s.mpc.R_diag == [1] * 12
    assert s.floquet.vertices == [0, 15, 45, 59]


@pytest.mark.parametrize("name, speed", [("trot_0p5", 0.5), ("trot_0p3", 0.3), ("trot_0p1", 0.1)])
@pytest.mark.parametrize("folder, prefix", [("", ""), ("paper", "paper_")])
def test_shipped_gaits_load_and_share_the_robot(name, speed, folder, prefix):
    path = ROOT / "gaits" / folder / f"{name}.toml"
    s = load_spec(path)
    assert s.name == prefix + name and s.gait.speed_mps == speed
    assert s.robot == load_spec(ROOT / "gaits" / "trot_0p5.toml").robot
    raw = tomllib.loads(path.read_text())
    assert "robot" in raw and "inertia_kgm2" in raw["robot"]  # written out, not defaulted
    assert s.tune.search is (folder == "")  # the shipped gaits tune, the paper's do not


@pytest.mark.parametrize("name", ["trot_0p5", "trot_0p3", "trot_0p1"])
def test_a_tuned_gait_differs_from_its_paper_spec_only_in_name_tune_and_comments(name):
    tuned = load_spec(ROOT / "gaits" / f"{name}.toml").model_dump()
    paper = load_spec(ROOT / "gaits" / "paper" / f"{name}.toml").model_dump()
    diff = {k for k in tuned if tuned[k] != paper[k]}
    assert diff <= {"name", "tune", "wbc"}, diff  # the search starts from the paper's design


def test_overrides_are_validated_and_hashed(tmp_path):
    base = load_spec(ROOT / "gaits" / "trot_0p5.toml")
    s = load_spec(ROOT / "gaits" / "trot_0p5.toml", ["synth.W_v=0", "floquet.vertices='all'"])
    assert s.synth.W_v == 0 and s.vertex_indices() == list(range(60))
    assert spec_sha256(s) != spec_sha256(base)
    assert " " not in canonical_json(s)
    with pytest.raises(SpecError, match="dotted.key=value"):
        load_spec(ROOT / "gaits" / "trot_0p5.toml", ["nokey"])


def test_bad_toml_syntax(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("name = \n")
    with pytest.raises(SpecError, match="not valid TOML"):
        load_spec(p)


@pytest.mark.parametrize(
    ("override", "field", "value"),
    [
        ("scenarios.push.peak_N=inf", "scenarios.push.peak_N", "inf"),
        ("gait.speed_mps=nan", "gait.speed_mps", "nan"),  # NaN passes `ge=0`: it compares false
        ("synth.W_v=nan", "synth.W_v", "nan"),  # a union (scalar or 12 entries)
        ("synth.W_v=[0,0,0,0,0,0,0,0,0,0,0,-inf]", "synth.W_v.11", "-inf"),
        ("synth.W_x=[0,0,0,0,0,0,nan,0,0,0,0,0]", "synth.W_x.6", "nan"),
        ("robot.inertia_kgm2=[[inf,0,0],[0,1,0],[0,0,1]]", "robot.inertia_kgm2.0.0", "inf"),
        ("validate.v_max_N=inf", "validate.v_max_N", "inf"),
    ],
)
def test_non_finite_numbers_are_refused_everywhere(override, field, value):
    with pytest.raises(SpecError) as exc:
        load_spec(ROOT / "gaits" / "trot_0p5.toml", [override])
    msg = str(exc.value)
    assert f"field '{field}' is {value}; give a finite number" in msg, msg


def test_non_finite_numbers_in_the_toml_file_are_refused(tmp_path):
    path = tmp_path / "inf.toml"
    path.write_text('name = "inf"\n[scenarios.push]\nkind = "push"\npeak_N = inf\n')
    with pytest.raises(SpecError, match="'scenarios.push.peak_N' is inf"):
        load_spec(path)


def test_differences_are_named_field_by_field_and_listed_in_one_line() -> None:
    """The refusals of stale artifacts, campaign folders and overwrites name what differs."""
    a = {"gait": {"speed_mps": 0.5, "period_samples": 60}, "mpc": {"Q": [1, 2]}}
    b = {"gait": {"speed_mps": 0.3, "period_samples": 60}, "mpc": {"Q": [1, 3]}, "tune": {}}
    assert spec_differences(a, b) == ["gait.speed_mps", "mpc.Q", "tune"]
    assert spec_differences(a, a) == []
    assert first_names(["a", "b"]) == "a, b"
    assert first_names(list("abcdef")) == "a, b, c, d and 2 more"


def test_tune_fixed_names_a_search_variable_once():
    path = ROOT / "gaits" / "trot_0p5.toml"
    assert load_spec(path).tune.fixed == ["raibert_gain_s"]  # the shipped specs hold k_v
    with pytest.raises(SpecError, match="tune.fixed.0"):
        load_spec(path, ['tune.fixed=["q_v"]'])
    with pytest.raises(SpecError, match="twice"):
        load_spec(path, ['tune.fixed=["raibert_gain_s","raibert_gain_s"]'])


def test_an_empty_tune_fixed_leaves_the_hash_as_it_was():
    """Specs that hold nothing (the paper's) keep the hash they had before ``tune.fixed``
    existed, so their artifacts and campaign records stay valid."""
    paper = load_spec(ROOT / "gaits" / "paper" / "trot_0p5.toml")
    assert '"fixed"' not in canonical_json(paper)
    tuned = load_spec(ROOT / "gaits" / "trot_0p5.toml")
    assert '"fixed":["raibert_gain_s"]' in canonical_json(tuned)
    assert GaitSpec.model_validate(json.loads(canonical_json(paper))) == paper


def test_spec_dump_cuts_copy_and_drop_only_what_they_name():
    data = json.loads(canonical_json(load_spec(ROOT / "gaits" / "trot_0p5.toml")))
    before = json.dumps(data, sort_keys=True)
    cut = without_fields(data, {"rmpc": None, "validate": ("rmpc_vertices",), "absent": ("x",)})
    assert "rmpc" not in cut and "rmpc_vertices" not in cut["validate"]
    assert {k: v for k, v in data["validate"].items() if k != "rmpc_vertices"} == cut["validate"]
    assert set(data) - set(cut) == {"rmpc"}
    assert len(data["scenarios"]) > 1
    one = one_scenario(data, "terrain")
    assert one["scenarios"] == {"terrain": data["scenarios"]["terrain"]}
    assert one_scenario(data, "no_such")["scenarios"] == {}
    assert json.dumps(data, sort_keys=True) == before  # neither changed its input
