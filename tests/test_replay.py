"""Replay: an artifact's trials re-run from its own inputs, field for field, after the folder's
upstream files changed; a changed gain is caught; bad input is one line and exit code 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.control.robust_law import RobustLaw
from robustgait.control.vertex_policy import OBS_DIM, VertexNetwork
from robustgait.validation.replay import environment_changes, open_replay
from robustgait.validation.snapshot import law_from_group, law_group
from tests.conftest import PAPER_SPEC


def _run(*args: str):
    return CliRunner().invoke(app, [*args])


def _one_line_error(r, needle: str) -> None:
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.output


def test_a_law_reads_back_with_every_field() -> None:
    rng = np.random.default_rng(0)
    M, n = 6, 5
    contact = rng.random((M, 4)) > 0.5
    law = RobustLaw(rng.normal(size=(12, 3)), rng.normal(size=(M + 1, 3, n)),
                    rng.normal(size=(M + 1, n)), contact, False, "h2", v_max_N=30.0,
                    S=rng.normal(size=(n, n)), observer_gain=0.2, lean_m_per_N=0.002,
                    lean_max_m=(0.1, 0.05))  # fmt: skip
    back = law_from_group(law_group(law))
    assert back.digest() == law.digest()
    assert back.lean_max_m == (0.1, 0.05) and back.foothold is None and back.K_ref is None
    assert back.contact.dtype == bool and back.position_feedback is False
    net = VertexNetwork.zero(2, np.ones(6), np.ones(OBS_DIM), np.zeros((M + 1, 12)), (8,))
    rl = RobustLaw.zero(law.Z_star, contact)
    rl = RobustLaw(rl.K, rl.Lambda_inv, rl.Z_star, contact, name="rmpc2", rmpc=net)
    assert law_from_group(law_group(rl)).digest() == rl.digest()
    # the digest sees every field: another gain, another clip, another network
    K2 = law.K.copy()
    K2[0, 0] += 1e-12
    assert RobustLaw(K2, law.Lambda_inv, law.Z_star, contact).digest() != RobustLaw(
        law.K, law.Lambda_inv, law.Z_star, contact).digest()  # fmt: skip
    assert law_group(law).attrs["digest"] == law.digest()


def test_a_campaign_replays_from_its_artifact_after_synth_changed(campaign, tmp_path) -> None:
    """The folder's synth.h5 now gives other gains (as after a synth run with other weights):
    the artifact, not the folder, supplies them, and every record repeats bit for bit."""
    folder = tmp_path / "art"
    shutil.copytree(campaign.parent.parent, folder)
    art = folder / "validate" / campaign.name
    with h5py.File(folder / "synth.h5", "r+") as h:
        for name in ("h2/K", "hinf/K"):
            h[name][...] = 2.0 * h[name][()]
    r = _run("replay", str(art), "--workers", "1")
    assert r.exit_code == 0, r.output
    assert "replayed 12 trials: every field as recorded" in r.output
    r = _run("replay", str(art), "--seed", "1", "--controller", "h2", "--workers", "1")
    assert r.exit_code == 0 and "replayed 1 trials" in r.output, r.output


def _restamp(art: Path, controller: str, scale: float) -> None:
    """Scale a stored law's gain and re-stamp its digest: an artifact whose gain is not the
    one its records ran."""
    from robustgait.artifacts import load

    g = load(art).root.groups["inputs"].groups["laws"].groups[controller]
    g.data["K"] = scale * g.data["K"]
    law = law_from_group(g, check=False)
    with h5py.File(art, "r+") as h:
        h[f"inputs/laws/{controller}/K"][...] = g.data["K"]
        h[f"inputs/laws/{controller}"].attrs["digest"] = law.digest()


def test_a_changed_gain_is_caught(campaign, tmp_path) -> None:
    art = tmp_path / "a.h5"
    shutil.copy(campaign, art)
    _restamp(art, "h2", 1.5)
    r = _run("replay", str(art), "--controller", "h2", "--seeds", "2", "--workers", "1")
    assert r.exit_code == 1, r.output
    assert "h2 seed 0: DIFFERS in" in r.output and "law_sha256" in r.output
    assert "max_raw_v_N" in r.output
    # a gain changed without its digest does not read at all
    with h5py.File(art, "r+") as h:
        h["inputs/laws/hinf/K"][0, 0] += 1.0
    _one_line_error(_run("replay", str(art)), "does not read back to its digest")


def test_what_differs_from_today_is_named_commit_first(campaign, tmp_path) -> None:
    art = tmp_path / "a.h5"
    shutil.copy(campaign, art)
    with h5py.File(art, "r+") as h:
        env = json.loads(h["inputs"].attrs["environment_json"])
        env["commit"] = "0" * 40
        env["dependency_versions"]["numpy"] = "1.0.0"
        env["blas_kernel"] = "OpenBLAS Prescott"
        h["inputs"].attrs["environment_json"] = json.dumps(env)
    changes = environment_changes(open_replay(art).inputs)
    assert changes[0].startswith("commit: " + "0" * 40)
    assert changes[1].startswith("numpy: 1.0.0") and changes[2].startswith("BLAS kernel: ")
    assert environment_changes(open_replay(campaign).inputs) == []


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--seed", "7"], "holds no trial of seed 7 (its seeds: 0-2)"),
        (["--controller", "rmpc2"], "did not run 'rmpc2' (it ran normal, h2, hinf, damper)"),
        (["--seeds", "2", "--seed", "1"], "not both"),
    ],
)
def test_a_seed_or_controller_the_artifact_lacks_is_one_line(campaign, args, needle) -> None:
    _one_line_error(_run("replay", str(campaign), *args), needle)


def test_a_truncated_or_foreign_file_is_one_line(campaign, tmp_path) -> None:
    cut = tmp_path / "cut.h5"
    cut.write_bytes(campaign.read_bytes()[:4000])
    _one_line_error(_run("replay", str(cut)), "not a readable HDF5 artifact")
    synth = campaign.parent.parent / "synth.h5"
    _one_line_error(_run("replay", str(synth)), "a 'robustgait/synth' artifact")
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    _one_line_error(_run("replay", str(text)), "not a readable HDF5 artifact")
    _one_line_error(_run("replay", str(tmp_path / "none.h5")), "no such file")
    old = tmp_path / "old.h5"
    shutil.copy(campaign, old)
    with h5py.File(old, "r+") as h:
        del h["inputs"]
    _one_line_error(_run("replay", str(old)), "before artifacts kept their trials' inputs")


@pytest.mark.parametrize("plant", ["srb", "a1"])
def test_a_single_run_replays_its_logged_trajectory(pipeline, tmp_path, plant) -> None:
    out = tmp_path / "art"
    shutil.copytree(pipeline, out, ignore=shutil.ignore_patterns("validate"))
    sets = ["duration_s=1.0", "start_s=0.2", "end_s=0.8"]
    r = _run("validate", str(PAPER_SPEC), "--out", str(out), "--plant", plant, "--scenario",
             "push", "--controller", "normal,h2",
             *[a for s in sets for a in ("--set", f"scenarios.push.{s}")])  # fmt: skip
    assert r.exit_code == 0, r.output
    art = out / "validate" / f"{plant}-push.h5"
    r = _run("replay", str(art))
    assert r.exit_code == 0 and "replayed 2 trials: every field as recorded" in r.output, r.output
    with h5py.File(art, "r+") as h:  # one logged sample changed: the replay says where
        h["h2/t"][3] += 1e-9
    r = _run("replay", str(art), "--controller", "h2")
    assert r.exit_code == 1 and "h2 (single run): DIFFERS in t" in r.output, r.output
