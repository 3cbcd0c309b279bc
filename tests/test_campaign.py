"""Campaigns: statistics, kill -9 and resume, determinism across executors (process
pool and a real Dask LocalCluster), bad input, and the fair start of forces."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.stats import binomtest
from typer.testing import CliRunner

from robustgait.assemble import disturbance
from robustgait.cli import app
from robustgait.pipeline import load_laws
from robustgait.spec import Scenario
from robustgait.validation.campaign import Plan, run_campaign
from robustgait.validation.executors import DaskExecutor, ProcessExecutor
from robustgait.validation.laws import ALL as CONTROLLERS
from robustgait.validation.records import RecordStore
from robustgait.validation.stats import mcnemar_exact_p, paired_counts, survival_curve
from tests.conftest import PAPER_SPEC

TINY_S = 1.5  # simulated seconds of a template trial in these tests (~0.1 s of CPU)
KILL_TRIALS = 8  # seeds of the killed campaign (x 3 controllers)


def _cli(*args: str):
    return CliRunner().invoke(app, ["validate", str(PAPER_SPEC), *args])


def _one_line_error(r, needle: str) -> None:
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.output


# ----------------------------------------------------------------------------- statistics
@pytest.mark.parametrize(("b", "c"), [(0, 6), (3, 9), (10, 10), (1, 0), (17, 5)])
def test_mcnemar_exact_is_the_two_sided_binomial_test(b: int, c: int) -> None:
    assert mcnemar_exact_p(b, c) == pytest.approx(binomtest(b, b + c, 0.5).pvalue, rel=1e-12)


def test_mcnemar_golden_values() -> None:
    assert mcnemar_exact_p(0, 6) == 2 / 64  # every discordant pair one way: 2 * 2^-6
    assert mcnemar_exact_p(0, 0) == 1.0


def test_paired_counts_use_only_common_seeds() -> None:
    rob = {0: True, 1: True, 2: False, 3: False, 4: True}
    nor = {0: True, 1: False, 2: True, 3: False}
    p = paired_counts("h2", rob, nor)
    assert (p.both, p.only_robust, p.only_normal, p.neither, p.pairs) == (1, 1, 1, 1, 4)
    assert p.mcnemar_p == 1.0


def test_survival_curve_counts_survivors_to_the_end() -> None:
    grid = np.array([0.0, 5.0, 10.0, 30.0])
    curve = survival_curve(np.array([4.0, 12.0, 0.0]), np.array([False, False, True]), grid, 30.0)
    np.testing.assert_array_equal(curve, [1.0, 2 / 3, 2 / 3, 1 / 3])


def test_survival_curve_reaches_zero_when_every_trial_failed() -> None:
    """The time grid of :func:`robustgait.validation.report.survival` ends at the longest
    simulated time, here the latest failure: nobody is still going there."""
    from robustgait.validation.report import survival
    from robustgait.validation.runner import TrialRecord

    recs = [TrialRecord("normal", s, 1.0, False, t, "tilt", 0.1, t, 0.0, 0.1)
            for s, t in enumerate((0.4, 1.2, 2.5))]  # fmt: skip
    grid, frac = survival(recs, terrain=False, terrain_length_m=30.0)
    assert grid[-1] == 2.5 and frac[0] == 1.0 and frac[-1] == 0.0
    assert np.all(np.diff(frac) <= 0)


# ----------------------------------------------------------------------------- fair start
def test_forces_start_after_the_robust_law_is_on() -> None:
    sc = Scenario(kind="random_force", max_N=50.0, duration_s=4.0, seed=2)
    gated, free = disturbance(sc, law_on_s=1.5), disturbance(sc)
    assert not any(gated(t).any() for t in np.arange(0.0, 1.5, 1e-3))
    for t in (1.5, 2.0, 3.7):
        np.testing.assert_array_equal(gated(t), free(t))
    assert free(0.5).any()
    forced = disturbance(sc.model_copy(update={"force_start_s": 0.0}), law_on_s=1.5)
    np.testing.assert_array_equal(forced(0.5), free(0.5))


def test_a_field_of_another_kind_is_refused(tmp_path) -> None:
    r = _cli("--out", str(tmp_path), "--scenario", "random_force",
             "--set", "scenarios.random_force.peak_N=55")  # fmt: skip
    _one_line_error(r, "max_N")


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--scenario", "random_force", "--trials", "2", "--workers", "0"], "--workers 0"),
        (["--scenario", "flat", "--trials", "2"], "nothing to draw per seed"),
        (["--scenario", "terrain", "--trials", "2"], "only the A1"),
        (
            ["--scenario", "random_force", "--trials", "1", "--scheduler", "tcp://127.0.0.1:9"],
            "no Dask scheduler answers",
        ),
        (["--scenario", "flat", "--plant", "a1", "--model", "missing.xml"], "no such MJCF"),
        (["--scenario", "random_force", "--controller", "normal,pid"], "--controller normal,pid"),
    ],
)
def test_bad_campaign_input_is_one_line(pipeline, args, needle) -> None:
    _one_line_error(_cli("--out", str(pipeline), *args), needle)


def test_a_model_lacking_a_joint_is_one_line(pipeline, tmp_path) -> None:
    """A missing foot site is added by the canonical scene; a joint the pattern does not find
    cannot be, and is one line before any trial runs."""
    from robustgait.sim.a1 import a1_mjcf

    bad = tmp_path / "a1_renamed_knee.xml"
    bad.write_text(a1_mjcf().replace('"RL_calf_joint"', '"RL_knee"'))
    r = _cli("--out", str(pipeline), "--plant", "a1", "--scenario", "flat", "--model", str(bad))
    _one_line_error(r, "names 'RL_calf_joint', which the model does not have")


# ----------------------------------------------------------------------------- resume
def _records(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.glob("*.json")}


def test_kill_minus_9_then_resume_loses_and_repeats_nothing(pipeline) -> None:
    """SIGKILL a real campaign process mid-way; the same command then finishes it."""
    args = [
        "--out", str(pipeline), "--scenario", "random_force", "--trials", str(KILL_TRIALS),
        "--workers", "1", "--set", f"scenarios.random_force.duration_s={TINY_S}",
    ]  # fmt: skip
    folder = pipeline / "validate" / "srb-random_force-trials"
    art = folder.with_suffix(".h5")
    exe = [sys.executable, "-m", "robustgait", "validate", str(PAPER_SPEC), *args]
    proc = subprocess.Popen(
        exe, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 120
    while len(_records(folder / "records")) < 4 and time.time() < deadline:
        assert proc.poll() is None, "the campaign ended before it could be killed"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _records(folder / "records")
    total = KILL_TRIALS * len(CONTROLLERS)
    assert 4 <= len(before) < total
    with h5py.File(art) as h:  # always readable, and says it is not complete
        assert not h.attrs["complete"] and h.attrs["trials_done"] <= len(before)
    r = _cli(*args)
    assert r.exit_code == 0, r.output
    after = _records(folder / "records")
    assert len(after) == total
    assert {k: after[k] for k in before} == before  # finished trials were not run again
    with h5py.File(art) as h:
        assert h.attrs["complete"] and h.attrs["trials_done"] == total
        assert h["done"][()].all()
        for c in CONTROLLERS:
            np.testing.assert_array_equal(h[c]["seeds"][()], np.arange(KILL_TRIALS))
            assert h[c].attrs["trials"] == KILL_TRIALS
        assert "mcnemar_p" in h["h2"]["vs_normal"].attrs
    assert (folder.parent / "srb-random_force-trials-success.png").stat().st_size > 5_000
    fewer = [a if a != str(KILL_TRIALS) else "5" for a in args]  # a smaller --trials: no runs
    assert _cli(*fewer).exit_code == 0
    assert _records(folder / "records") == after
    with h5py.File(art) as h:
        assert h.attrs["trials_done"] == 5 * len(CONTROLLERS) and h["normal"].attrs["trials"] == 5
    pair = [*args, "--controller", "normal,h2"]  # a subset of the controllers: no runs either
    assert _cli(*pair).exit_code == 0
    assert _records(folder / "records") == after
    with h5py.File(art) as h:
        assert json.loads(h.attrs["controllers_json"]) == ["normal", "h2"]


@pytest.mark.parametrize("damage", [b"", b'{"controller": "h2", "seed"'])
def test_a_damaged_record_is_moved_aside_and_its_trial_rerun(pipeline, damage: bytes) -> None:
    """An emptied or truncated record: one warning line naming it, the same outcome again."""
    args = [
        "--out", str(pipeline), "--scenario", "random_force", "--trials", "2", "--workers", "1",
        "--controller", "normal,h2", "--set", f"scenarios.random_force.duration_s={TINY_S}",
        "--seed", "11",
    ]  # fmt: skip
    assert _cli(*args).exit_code == 0
    folder = pipeline / "validate" / "srb-random_force-trials"
    rec = folder / "records" / "h2-s12.json"
    good = json.loads(rec.read_text())
    rec.write_bytes(damage)
    r = _cli(*args)
    assert r.exit_code == 0, r.output
    warnings = [ln for ln in r.output.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and str(rec) in warnings[0] and "damaged" in warnings[0], r.output
    aside = list((folder / "damaged").glob("h2-s12*.json"))
    assert len(aside) == 1 and aside[0].read_bytes() == damage
    again = json.loads(rec.read_text())
    assert {k: v for k, v in again.items() if k != "wall_s"} == {
        k: v for k, v in good.items() if k != "wall_s"
    }
    shutil.rmtree(folder)
    folder.with_suffix(".h5").unlink()


def test_the_record_store_sets_a_damaged_record_aside(tmp_path) -> None:
    from robustgait.validation.runner import TrialRecord

    lines: list[str] = []
    store = RecordStore(tmp_path, {"magnitude": 1.0}, lines.append)
    rec = TrialRecord("normal", 3, 1.0, True, 0.0, "", 1.0, 1.0, 0.0, 0.1)
    assert store.append(rec)
    (store.records_dir / "h2-s3.json").write_text('{"controller": "h2", "se')
    (store.records_dir / "h2-s4.json").write_text('{"controller": "h2"}')  # fields missing
    assert {k: r.outcome() for k, r in store.load().items()} == {("normal", 3): rec.outcome()}
    assert len(lines) == 2 and all(ln.startswith("warning: damaged record") for ln in lines)
    assert sorted(p.name for p in store.damaged_dir.iterdir()) == ["h2-s3.json", "h2-s4.json"]
    (store.records_dir / "h2-s3.json").write_text("")  # damaged again: kept beside the first
    store.load()
    assert sorted(p.name for p in store.damaged_dir.iterdir())[:2] == ["h2-s3.1.json", "h2-s3.json"]


def test_a_campaign_key_mismatch_names_the_fields_and_what_to_copy(tmp_path) -> None:
    import json as _json

    from robustgait.spec import canonical_json, load_spec
    from robustgait.validation.records import CampaignMismatch

    def about(*sets: str) -> dict:
        return {"spec": _json.loads(canonical_json(load_spec(PAPER_SPEC, list(sets))))}

    key = {"spec_sha256": "a", "magnitude": 55.0}
    RecordStore(tmp_path, key, about=about())
    with pytest.raises(CampaignMismatch) as exc:
        RecordStore(tmp_path, {**key, "spec_sha256": "b"},
                    about=about("scenarios.random_force.correlation_time_s=0.3"),
                    inputs=("gait.h5", "synth.h5"))  # fmt: skip
    msg = str(exc.value)
    assert "spec (scenarios.random_force.correlation_time_s)" in msg, msg
    assert "copy gait.h5, synth.h5 into it" in msg and "\n" not in msg
    RecordStore(tmp_path, key, about=about())  # the same campaign resumes


def _key_and_about(*sets: str) -> tuple[dict, dict]:
    from robustgait.spec import canonical_json, load_spec

    sp = load_spec(PAPER_SPEC, list(sets))
    plan = Plan(sp, "a1", "terrain", {}, np.zeros(12), [0], 0.05)
    about = json.loads(canonical_json(sp))
    about["scenarios"] = {"terrain": about["scenarios"]["terrain"]}
    return plan.key(), {"spec": about}


def test_the_campaign_key_leaves_out_only_what_the_rmpc_records_carry() -> None:
    """[rmpc] and validate.rmpc_vertices decide only the RMPC's records (they carry their
    network's digest), so they leave the key alone; any other field changes it. A spec dump
    from before validate.rmpc_vertices existed keys as today's does, so those campaigns
    resume."""
    from robustgait.validation.campaign import campaign_spec_sha256

    key, about = _key_and_about()
    assert campaign_spec_sha256(about["spec"]) == key["spec_sha256"]
    for carried in ("rmpc.seed=1", "validate.rmpc_vertices=orbit_mean"):
        assert _key_and_about(carried)[0] == key, carried
    for other in ("validate.recovery_band_m=0.07", "scenarios.terrain.terrain_block_height_m=0.06"):
        assert _key_and_about(other)[0]["spec_sha256"] != key["spec_sha256"], other
    older = json.loads(json.dumps(about["spec"]))
    del older["validate"]["rmpc_vertices"]
    assert campaign_spec_sha256(older) == key["spec_sha256"]


def test_a_campaign_keyed_by_an_earlier_formula_resumes_only_with_the_same_spec(tmp_path):
    """A manifest whose key hashed validate.rmpc_vertices too (the formula of the sessions
    that added it) resumes under today's key when its stored spec agrees on every field the
    key covers, and its manifest is rewritten to today's key; a stored spec that differs in a
    covered field is refused, naming the field."""
    from robustgait.validation.campaign import campaign_spec_sha256
    from robustgait.validation.records import CampaignMismatch

    def earlier(about: dict) -> dict:  # the key of that formula: only [rmpc] left out
        data = {k: v for k, v in about["spec"].items() if k != "rmpc"}
        sha = hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode())
        return {**key, "spec_sha256": sha.hexdigest()}

    key, about = _key_and_about("validate.rmpc_vertices=orbit_mean")
    for name, stored, resumes in (
        ("same", about, True),
        ("other", _key_and_about("validate.recovery_band_m=0.07")[1], False),
    ):
        folder = tmp_path / name
        RecordStore(folder, earlier(stored), about=stored)
        assert earlier(stored) != key
        if resumes:
            RecordStore(folder, key, about=about, rekey=campaign_spec_sha256)
            manifest = json.loads((folder / "campaign.json").read_text())
            assert manifest["spec_sha256"] == key["spec_sha256"]
            RecordStore(folder, key, about=about)  # now a plain match
        else:
            with pytest.raises(CampaignMismatch, match=r"validate\.recovery_band_m"):
                RecordStore(folder, key, about=about, rekey=campaign_spec_sha256)
    RecordStore(tmp_path / "plain", earlier(about), about=about)
    with pytest.raises(CampaignMismatch):  # without rekey, the earlier key is refused
        RecordStore(tmp_path / "plain", key, about=about)


def test_a_damaged_campaign_manifest_is_one_line(tmp_path) -> None:
    from robustgait.validation.records import CampaignMismatch

    RecordStore(tmp_path, {"magnitude": 70.0})
    (tmp_path / "campaign.json").write_text("{")
    with pytest.raises(CampaignMismatch, match="campaign.json is damaged"):
        RecordStore(tmp_path, {"magnitude": 70.0})


# ----------------------------------------------------------------------------- executors
def test_dask_local_cluster_equals_the_process_pool_seed_for_seed(pipeline, spec, tmp_path):
    """Outcomes are bit-identical on a pool of 1 or 2 workers and on a 2-worker LocalCluster."""
    sp = spec.model_copy(
        update={
            "scenarios": {
                **spec.scenarios,
                "random_force": spec.scenario("random_force").model_copy(
                    update={"duration_s": TINY_S, "max_N": 60.0}
                ),
            }
        }
    )
    laws, arts = load_laws(sp, pipeline, CONTROLLERS)
    plan = Plan(sp, "srb", "random_force", laws, arts["gait"]["z_aug"][0], [3, 4, 5], 60.0)
    outcomes = {}
    for label, ex in (
        ("pool1", ProcessExecutor(1)),
        ("pool2", ProcessExecutor(2)),
        ("dask", DaskExecutor(None, 2)),
    ):
        try:
            recs = run_campaign(plan, RecordStore(tmp_path / label, plan.key()), ex)
        finally:
            ex.close()
        assert len(recs) == 3 * len(CONTROLLERS)
        outcomes[label] = {k: r.outcome() for k, r in recs.items()}
    assert outcomes["pool1"] == outcomes["pool2"] == outcomes["dask"]
    recs = run_campaign(plan, RecordStore(tmp_path / "dask", plan.key()), ProcessExecutor(1))
    assert len({recs[("normal", s)].max_abs_y_m for s in plan.seeds}) == 3  # seeds differ
    for r in recs.values():
        assert r.survived == (r.failure_reason == "")


def test_a_folder_of_another_campaign_is_refused(tmp_path) -> None:
    from robustgait.validation.records import CampaignMismatch

    RecordStore(tmp_path, {"magnitude": 70.0})
    with pytest.raises(CampaignMismatch, match="magnitude"):
        RecordStore(tmp_path, {"magnitude": 50.0})


# ----------------------------------------------------------------------------- A1
def test_a1_terrain_campaign_records_distance(pipeline, tmp_path) -> None:
    """A tiny terrain campaign on the full-order robot: it runs length / speed seconds."""
    length = 0.75  # m: 1.5 s at 0.5 m/s
    out = tmp_path / "art"  # a copy: the session's pipeline folder stays free of campaigns
    shutil.copytree(pipeline, out, ignore=shutil.ignore_patterns("validate"))
    r = _cli("--out", str(out), "--plant", "a1", "--scenario", "terrain", "--trials", "1",
             "--controller", "normal", "--workers", "1",
             "--set", f"scenarios.terrain.terrain_length_m={length}")  # fmt: skip
    assert r.exit_code == 0, r.output
    with h5py.File(out / "validate" / "a1-terrain-trials.h5") as h:
        assert h.attrs["magnitude_field"] == "terrain_block_height_m"
        g = h["normal"]
        assert g["simulated_s"][0] == pytest.approx(length / 0.5, abs=2e-3)
        assert 0.2 < g["distance_m"][0] <= length + 0.1
        assert json.loads(h.attrs["controllers_json"]) == ["normal"]


def _dies_once(task: tuple[str, int]) -> int:
    """A task whose first attempt at i = 2 kills its worker process (a lost worker)."""
    marker, i = Path(task[0]), task[1]
    if i == 2 and not marker.exists():
        marker.touch()
        os._exit(1)
    time.sleep(0.05)
    return i


@pytest.mark.slow  # kills worker processes of a pool and of a Dask cluster: ~10 s
@pytest.mark.parametrize("kind", ["pool", "dask"])
def test_a_lost_worker_is_retried_and_counted_once(tmp_path, kind: str) -> None:
    ex = ProcessExecutor(2) if kind == "pool" else DaskExecutor(None, 2)
    marker = tmp_path / "died"
    try:
        got = list(ex.map_unordered(_dies_once, [(str(marker), i) for i in range(6)],
                                    key=lambda t: f"dies-once-{t[1]}"))  # fmt: skip
    finally:
        ex.close()
    assert marker.exists()  # a worker really died
    assert sorted(got) == list(range(6))


def test_a1_campaign_trials_run_without_per_tick_diagnostics(spec, monkeypatch) -> None:
    """Campaigns keep outcomes only: the runner turns the opt-in diagnostics off
    even where the spec leaves them on for single runs."""
    import robustgait.validation.a1 as a1
    from robustgait.control.robust_law import RobustLaw
    from robustgait.validation.runner import TrialTask, run_trial, trial_scenario

    class Seen(Exception):
        pass

    def spy(*args, config=None, **kwargs):
        raise Seen(config.diagnostics)

    monkeypatch.setattr(a1, "run_a1_trial", spy)
    assert spec.a1.diagnostics
    law = RobustLaw.zero(np.zeros((spec.gait.period_samples, 16)), np.ones((60, 4), bool))
    sc = trial_scenario(spec, spec.scenario("random_force"), 0, 60.0)
    task = TrialTask(spec, "a1", sc, "normal", 0, law, np.zeros(16))
    with pytest.raises(Seen) as seen:
        run_trial(task)
    assert seen.value.args == (False,)


# ----------------------------------------------------------------------------- refusals
# Each option that would do nothing is refused with one line naming what applies, before any
# artifact is read (so an empty --out folder is enough).
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--scenario", "random_force", "--seed", "3"], "--seed applies to a campaign only"),
        (["--scenario", "random_force", "--calibrate"], "--calibrate applies to a campaign"),
        (["--scenario", "random_force", "--calibrate-trials", "4"], "--calibrate-trials applies"),
        (["--scenario", "random_force", "--workers", "2"], "--workers applies to a campaign"),
        (["--scenario", "random_force", "--scheduler", "tcp://h:1"], "--scheduler applies"),
        (["--scenario", "random_force", "--cluster", "local"], "--cluster applies"),
        (["--scenario", "push", "--sweep", "peak", "--workers", "2"], "a sweep uses every core"),
        (["--scenario", "push", "--sweep", "peak", "--trials", "2"], "exclude each other"),
        (["--scenario", "random_force", "--trials", "2", "--calibrate-trials", "3"],
         "add --calibrate"),
        (["--scenario", "payload_push"], "payload_kg = 4.54, which only the A1 has"),
        (["--scenario", "push", "--plant", "a1", "--sweep", "peak"], "use --plant srb"),
        (["--scenario", "flat", "--video", "x.mp4"], "use --plant a1"),
        (["--scenario", "flat", "--plant", "a1", "--video-size", "640x480"], "add --video"),
        (["--scenario", "flat", "--plant", "a1", "--video", "x.mp4", "--video-size", "big"],
         "WIDTHxHEIGHT"),
        (["--scenario", "flat", "--plant", "a1", "--video", "x.mp4", "--video-size", "641x480"],
         "must be even"),
        (["--scenario", "random_force", "--plant", "xyz"], "--plant xyz"),
        (["--scenario", "random_force", "--trials", "2",
          "--set", "scenarios.random_force.seed=3"], "pass --seed 3"),
        (["--scenario", "flat", "--set", "scenarios.flat.terrain_length_m=10"],
         "terrain = true"),
        (["--scenario", "flat", "--set", "scenarios.flat.terrain_block_height_m=0.02"],
         "terrain_block_height_m"),
    ],
)  # fmt: skip
def test_an_option_that_does_nothing_is_refused(tmp_path, args, needle) -> None:
    _one_line_error(_cli("--out", str(tmp_path), *args), needle)
    assert not (tmp_path / "validate").exists()


def test_the_default_seed_and_terrain_fields_are_not_refused(spec) -> None:
    from robustgait.validation.request import make_request

    sc = Scenario.model_validate(spec.scenario("flat").model_dump())  # a dump repeats defaults
    assert sc.terrain_length_m == 30.0
    req = make_request(scenario="random_force", mode="trials", trials=2)
    assert req.check(spec).seed == 0  # the shipped spec's 'seed = 0' is the default


def test_a_trial_task_carries_a_resolved_validated_scenario(spec) -> None:
    from pydantic import ValidationError

    from robustgait.control.robust_law import RobustLaw
    from robustgait.validation.runner import trial_scenario

    law = RobustLaw.zero(np.zeros((61, 16)), np.ones((60, 4), bool))
    plan = Plan(spec, "srb", "random_force", {"normal": law}, np.zeros(16), [4, 5], 37.5)
    tasks = plan.tasks()
    assert [(t.seed, t.scenario.seed, t.scenario.max_N) for t in tasks] == [
        (4, 4, 37.5),
        (5, 5, 37.5),
    ]
    assert all(t.magnitude == 37.5 for t in tasks)
    with pytest.raises(ValidationError, match="max_N"):  # checked, not copied blindly
        trial_scenario(spec, spec.scenario("random_force"), 0, -1.0)
    with pytest.raises(ValidationError, match="duration_s"):  # a terrain run too long
        trial_scenario(spec.model_copy(update={"gait": spec.gait.model_copy(
            update={"speed_mps": 0.01})}), spec.scenario("terrain"), 0, 0.05)  # fmt: skip


# ----------------------------------------------------------------------------- sector
def test_sector_attrs_flag_raw_terms_beyond_the_certificate(spec) -> None:
    from robustgait.stages.validate import _warn_sector
    from robustgait.validation.report import sector_attrs

    sp = spec.model_copy(update={"synth": spec.synth.model_copy(update={"sector_min": 0.5})})
    ok, bad = sector_attrs(sp, 39.0), sector_attrs(sp, 41.0)
    assert ok["certified_raw_v_N"] == sp.validation.v_max_N / 0.5 == 40.0
    assert not ok["raw_exceeds_certificate"] and bad["raw_exceeds_certificate"]
    said: list[str] = []
    from robustgait.artifacts import Group

    _warn_sector(Group(attrs=ok), said.append)
    assert said == []
    _warn_sector(Group(attrs=bad), said.append)
    assert len(said) == 1 and said[0].startswith("WARNING") and "sector_min" in said[0]


def test_raw_term_peak_is_the_stance_masked_term_before_the_limit() -> None:
    from robustgait.control.robust_law import RobustLaw
    from robustgait.validation.runner import raw_term_peak_N
    from robustgait.validation.trial import TrialLog

    n, M = 2, 2
    contact = np.array([[True, False, False, True], [False, True, True, False]])
    K = np.zeros((12, n))
    K[0, 0], K[3, 1] = 100.0, 7.0  # leg FR reads x0, leg FL reads x1
    law = RobustLaw(K, np.stack([np.eye(n)] * 3), np.zeros((M + 1, n)), contact, name="h2",
                    v_max_N=1.0)  # fmt: skip
    Z = np.array([[1.0, 1.0], [1.0, 1.0], [np.nan, 0.0]])
    log = TrialLog("h2", data={"z_aug": Z, "t": np.arange(3.0), "v": np.zeros((2, 12))})
    # k = 0: FR in stance, 100 N (beyond v_max_N = 1: raw, not limited); k = 1: FL, 7 N
    assert raw_term_peak_N(law, log) == 100.0
    assert raw_term_peak_N(law, log, law_on_s=1.0) == 7.0


def test_a1_video_paths_are_printed(pipeline, tmp_path, monkeypatch) -> None:
    import robustgait.sim.video as video

    frames: list = []

    class Sink:  # stands in for the mp4 writer (neither imageio nor ffmpeg on CI machines)
        def __init__(self, path, kind, width, height) -> None:
            self.path = path

        def write(self, frame) -> None:
            frames.append(frame.shape)

        def close(self) -> None:
            pass

    monkeypatch.setattr(video, "_writer_kind", lambda: "ffmpeg")
    monkeypatch.setattr(video, "_Sink", Sink)
    r = _cli("--out", str(pipeline), "--plant", "a1", "--scenario", "flat", "--controller",
             "normal", "--video", str(tmp_path / "run.mp4"), "--video-size", "160x120",
             "--set", "scenarios.flat.duration_s=0.2")  # fmt: skip
    if r.exit_code == 2 and "EGL" in r.output:  # no offscreen rendering on this machine
        pytest.skip(r.output.strip())
    assert r.exit_code == 0, r.output
    assert f"wrote {tmp_path / 'run-normal.mp4'}" in r.output
    assert frames and frames[0] == (120, 160, 3)
    (pipeline / "validate" / "a1-flat.h5").unlink()


def test_the_raw_term_before_a_fall_leaves_out_the_failures_last_second() -> None:
    from robustgait.control.robust_law import RobustLaw
    from robustgait.stages.validate import _warn_sector
    from robustgait.validation.report import sector_attrs
    from robustgait.validation.runner import FALL_WINDOW_S, raw_term_peaks
    from robustgait.validation.trial import TrialLog

    n, M = 1, 1
    K = np.zeros((12, n))
    K[2, 0] = 1.0  # FR's f_z reads the state
    law = RobustLaw(K, np.stack([np.eye(n)] * 2), np.zeros((M + 1, n)),
                    np.ones((M, 4), dtype=bool), name="h2")  # fmt: skip
    t = np.arange(0.0, 5.0, 0.25)
    z = np.where(t < 5.0 - FALL_WINDOW_S, 10.0, 300.0)  # walking at 10 N, falling at 300 N
    z[3] = 12.0
    data = {"z_aug": z[:, None], "t": t, "v": np.zeros((t.size, 12))}
    fell = TrialLog("h2", data=data, attrs={"survived": False, "failure_time_s": 5.0})
    assert raw_term_peaks(law, fell) == (300.0, 12.0)
    walked = TrialLog("h2", data=data, attrs={"survived": True, "failure_time_s": np.nan})
    assert raw_term_peaks(law, walked) == (300.0, 300.0)
    from robustgait.artifacts import Group
    from robustgait.spec import GaitSpec

    spec = GaitSpec(name="x")  # v_max_N 20, sector_min 1: 20 N certified
    said: list[str] = []
    _warn_sector(Group(attrs=sector_attrs(spec, 300.0, 12.0)), said.append)
    assert len(said) == 1 and "only in the last 1 s of a failure" in said[0], said
    said.clear()
    _warn_sector(Group(attrs=sector_attrs(spec, 300.0, 25.0)), said.append)
    assert "25.0 N outside the last 1 s" in said[0], said
    said.clear()
    _warn_sector(Group(attrs=sector_attrs(spec, 300.0)), said.append)  # a sweep: no split
    assert "N (" not in said[0] and "300.0 N" in said[0], said
