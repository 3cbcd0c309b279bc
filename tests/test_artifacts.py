"""Atomic writes and checked reads of artifacts (docs/design.md §6)."""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.artifacts import ArtifactError, Group, read_artifact, write_artifact
from robustgait.spec import GaitSpec


def test_round_trip_keeps_data_units_and_provenance(tmp_path, spec):
    g = Group(data={"x": np.arange(6.0).reshape(2, 3)}, attrs={"M": 60}, units={"x": "m"})
    g.groups["h2"] = Group(data={"K": np.eye(2)}, attrs={"mu": 1.5})
    p = write_artifact(tmp_path / "gait.h5", "gait", spec, g)
    art = read_artifact(p, "gait", spec)
    np.testing.assert_array_equal(art["x"], g.data["x"])
    assert art.root.units["x"] == "m" and art.attrs["M"] == 60
    assert art.group("h2").attrs["mu"] == 1.5
    assert art.attrs["schema"] == "robustgait/gait" and len(art.attrs["spec_sha256"]) == 64


def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path, spec):
    p = write_artifact(tmp_path / "gait.h5", "gait", spec, Group(data={"x": np.ones(3)}))
    before = p.read_bytes()
    bad = Group(data={"x": np.ones(3), "y": np.array([object()])})  # h5py cannot store it
    with pytest.raises(TypeError):
        write_artifact(p, "gait", spec, bad)
    assert p.read_bytes() == before
    assert [q.name for q in tmp_path.iterdir()] == ["gait.h5"]


def test_spec_hash_mismatch_is_refused(tmp_path, spec):
    p = write_artifact(tmp_path / "gait.h5", "gait", spec, Group(data={"x": np.ones(3)}))
    other = GaitSpec.model_validate({**spec.model_dump(), "gait": {"speed_mps": 0.3}})
    with pytest.raises(ArtifactError, match=r"different spec \(it differs in .*gait.speed_mps"):
        read_artifact(p, "gait", other)


def test_wrong_schema_is_refused(tmp_path, spec):
    p = write_artifact(tmp_path / "gait.h5", "linearize", spec, Group())
    with pytest.raises(ArtifactError, match="schema"):
        read_artifact(p, "gait", spec)


def test_every_artifact_records_dependency_versions_and_the_commit(tmp_path, spec):
    import importlib.metadata
    import json
    import subprocess
    from pathlib import Path

    from robustgait.artifacts import DEPENDENCIES

    p = write_artifact(tmp_path / "gait.h5", "gait", spec, Group(data={"x": np.zeros(2)}))
    attrs = read_artifact(p, "gait", spec).attrs
    versions = json.loads(attrs["dependency_versions_json"])
    assert {"numpy", "scipy", "cvxpy", "clarabel", "daqp", "mujoco", "numba"} <= set(versions)
    assert set(versions) == set(DEPENDENCIES)
    assert versions["numpy"] == importlib.metadata.version("numpy") == np.__version__
    repo = Path(__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip
    assert attrs["git_commit"].removesuffix("+dirty") == head


def test_an_a1_validation_records_its_model_and_hash(tmp_path, spec):
    import hashlib

    from robustgait.sim.a1 import a1_mjcf
    from robustgait.validation.robot import model_provenance

    own = model_provenance(spec, "a1", None)
    assert own["model_sha256"] == hashlib.sha256(a1_mjcf().encode()).hexdigest()
    assert own["model_sha256"] != "robustgait.sim.a1" and "built-in" in own["model_path"]
    path = tmp_path / "other.xml"
    path.write_text(a1_mjcf().replace("robustgait_a1", "other_a1"))
    theirs = model_provenance(spec, "a1", str(path))
    assert theirs == {
        "model_path": str(path.resolve()),
        "model_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
    }
    assert model_provenance(spec, "srb", None) == {}
