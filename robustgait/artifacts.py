"""The only h5py code: atomic artifact writes, checked reads, and inspection
(``docs/design.md`` § Artifacts).

Every artifact carries root attributes ``schema``, ``schema_version``, ``robustgait_version``,
``created_utc``, ``spec_json`` (the whole resolved spec), ``spec_sha256`` (its hash),
``stage_spec_sha256`` (the hash of the spec sections the stage depends on,
:data:`robustgait.spec.STAGE_SECTIONS`), ``inputs_json`` (the upstream files with their
sha256), ``dependency_versions_json`` (the versions of the packages that decide the numbers,
:data:`DEPENDENCIES`) and ``git_commit`` (the project's commit, "unknown" outside a git
checkout, with "+dirty" when the tree has changes). A read refuses a file whose schema,
version, stage spec hash or upstream hash does not match, with a one-line message that names
the command to re-run.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import importlib.metadata
import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from robustgait import __version__
from robustgait.errors import UserError
from robustgait.files import write_atomic
from robustgait.spec import (
    GaitSpec,
    canonical_json,
    first_names,
    spec_differences,
    spec_sha256,
    stage_view,
)

SCHEMA_VERSIONS: dict[str, int] = {
    "tune": 2,  # 2: force rows (force_sq)
    "gait": 3,  # 2: drift_m (relative periodic orbit); 3: tune.h5 upstream
    "linearize": 1,
    "floquet": 2,  # 2: S, the coordinates of the robust law (translation-invariant or full)
    "synth": 4,  # 2: S, sector_min, stagewise norms on the synthesized output; 3: the flags
    # bound_holds_at_vertices, bound_holds_every_k, periodic_loop_stable (were certificate_holds);
    # 4: periodic_foothold (the touchdown offset as a second input)
    "rmpc": 2,  # the vertex network of the RL-based robust MPC (rmpc2.h5, rmpc3.h5); 2: its
    # stage hash leaves out a1.diagnostics (spec.load.OBSERVATION_ONLY)
    "validate": 2,  # 2: the certificate's sector (v_max_N, sector_min, raw peak), survival
}


DEPENDENCIES = ("numpy", "scipy", "cvxpy", "clarabel", "daqp", "mujoco", "numba", "h5py")
"""The packages whose versions every artifact records: they decide its numbers."""


@functools.cache
def dependency_versions() -> dict[str, str]:
    """Installed version of each of :data:`DEPENDENCIES` ("not installed" if absent)."""
    out = {}
    for name in DEPENDENCIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@functools.cache
def git_commit() -> str:
    """The commit of the checkout the package runs from (``+dirty`` with uncommitted
    changes), or "unknown" when it is not a git checkout or git is missing."""
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
            check=True,
        ).stdout.strip()  # fmt: skip

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}+dirty" if dirty else commit


class ArtifactError(UserError, RuntimeError):
    """A missing, unreadable or stale artifact; the message names the command to re-run."""


@dataclass
class Group:
    """Datasets (with optional units) and attributes of one HDF5 group."""

    data: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    groups: dict[str, Group] = field(default_factory=dict)


@dataclass
class Artifact:
    """A read artifact: root group plus provenance."""

    path: Path
    root: Group

    @property
    def attrs(self) -> dict[str, Any]:
        return self.root.attrs

    def __getitem__(self, name: str) -> np.ndarray:
        return self.root.data[name]

    def group(self, name: str) -> Group:
        return self.root.groups[name]


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_group(h: h5py.Group, g: Group) -> None:
    for name, arr in g.data.items():
        ds = h.create_dataset(name, data=np.asarray(arr))
        if name in g.units:
            ds.attrs["units"] = g.units[name]
    for k, v in g.attrs.items():
        h.attrs[k] = v
    for name, sub in g.groups.items():
        _write_group(h.create_group(name), sub)


def write_artifact(
    path: Path,
    stage: str,
    spec: GaitSpec,
    root: Group,
    inputs: list[Path] | None = None,
) -> Path:
    """Write atomically (:func:`robustgait.files.write_atomic`): all of it or nothing."""
    path = Path(path)
    inputs_json = json.dumps(
        [
            {
                "stage": _stage_of(p),
                "path": os.path.relpath(p, path.parent),
                "sha256": file_sha256(p),
            }
            for p in (inputs or [])
        ],
        sort_keys=True,
        separators=(",", ":"),
    )

    def fill(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h:
            h.attrs["schema"] = f"robustgait/{stage}"
            h.attrs["schema_version"] = SCHEMA_VERSIONS[stage]
            h.attrs["robustgait_version"] = __version__
            h.attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            h.attrs["spec_json"] = canonical_json(spec)
            h.attrs["spec_sha256"] = spec_sha256(spec)
            h.attrs["stage_spec_sha256"] = spec_sha256(spec, stage)
            h.attrs["inputs_json"] = inputs_json
            h.attrs["dependency_versions_json"] = json.dumps(dependency_versions(), sort_keys=True)
            h.attrs["git_commit"] = git_commit()
            _write_group(h, root)

    write_atomic(path, fill)
    return path


def _stage_of(p: Path) -> str:
    return Path(p).stem


def _read_group(h: h5py.Group) -> Group:
    g = Group()
    for k, v in h.attrs.items():
        g.attrs[k] = v.item() if isinstance(v, np.generic) else v
    for name, obj in h.items():
        if isinstance(obj, h5py.Dataset):
            g.data[name] = obj[()]
            if "units" in obj.attrs:
                g.units[name] = str(obj.attrs["units"])
        else:
            g.groups[name] = _read_group(obj)
    return g


def load(path: Path) -> Artifact:
    """Read any artifact without checks (for inspect); ArtifactError if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as h:
            return Artifact(path, _read_group(h))
    except (OSError, KeyError) as exc:
        raise ArtifactError(
            f"{path}: not a readable HDF5 artifact ({type(exc).__name__}); delete it and re-run "
            "the stage that writes it"
        ) from None


def read_artifact(
    path: Path, stage: str, spec: GaitSpec, spec_arg: str = "SPEC", remake: str | None = None
) -> Artifact:
    """Read an upstream artifact and check schema, version, spec hash and its own inputs.

    ``remake`` is the command that makes it (default ``robustgait <stage> SPEC``)."""
    path = Path(path)
    remake = remake or f"robustgait {stage} {spec_arg}"
    if not path.is_file():
        raise ArtifactError(f"{path}: missing {stage} artifact; run `{remake}` first")
    try:
        with h5py.File(path, "r") as h:
            art = Artifact(path, _read_group(h))
    except (OSError, KeyError):
        raise ArtifactError(
            f"{path}: truncated or not an HDF5 file; re-run `robustgait {stage} {spec_arg}`"
        ) from None
    a = art.attrs
    if a.get("schema") != f"robustgait/{stage}":
        raise ArtifactError(
            f"{path}: schema '{a.get('schema')}' is not robustgait/{stage}; re-run `{remake}`"
        )
    if a.get("schema_version") != SCHEMA_VERSIONS[stage]:
        raise ArtifactError(
            f"{path}: schema version {a.get('schema_version')} but this robustgait reads "
            f"{SCHEMA_VERSIONS[stage]}; re-run `{remake}`"
        )
    if a.get("stage_spec_sha256") != spec_sha256(spec, stage):
        raise ArtifactError(
            f"{path}: made from a different spec ({_differing(a, spec, stage)}); "
            f"re-run `{remake}`"
        )
    stale = stale_inputs(art)
    if stale:
        raise ArtifactError(
            f"{path}: its input {stale[0]} changed since it was written; re-run "
            f"`robustgait run {spec_arg}`"
        )
    return art


def _differing(attrs: dict, spec: GaitSpec, stage: str) -> str:
    """The fields of ``stage``'s sections in which the artifact's spec and ``spec`` differ."""
    try:
        old = json.loads(attrs.get("spec_json", ""))
    except json.JSONDecodeError:
        return "hash mismatch"
    fields = spec_differences(stage_view(old, stage), json.loads(canonical_json(spec, stage)))
    if not fields:
        return "hash mismatch"
    return f"it differs in {first_names(fields)}"


def stale_inputs(art: Artifact) -> list[str]:
    """Upstream files whose current sha256 differs from the one recorded in ``art``."""
    out = []
    for item in json.loads(art.attrs.get("inputs_json", "[]")):
        p = (art.path.parent / item["path"]).resolve()
        if not p.is_file() or file_sha256(p) != item["sha256"]:
            out.append(str(p))
    return out


def is_current(path: Path, stage: str, spec: GaitSpec) -> bool:
    """True when ``path`` exists, reads, and matches this spec, schema and its inputs."""
    try:
        read_artifact(path, stage, spec)
    except ArtifactError:
        return False
    return True


INSPECT_MAX_VALUES = 12
"""``inspect`` prints the values of datasets with at most this many entries (a gain row, a
stance mask, a multiplier set); larger ones by shape only."""


def _value(arr: np.ndarray) -> Any:
    a = np.asarray(arr)
    if a.dtype.kind in "SOU":
        return a.astype(str).tolist()
    if a.dtype.kind == "c":
        return [str(complex(x)) for x in a.ravel()] if a.ndim else str(complex(a))
    return a.tolist()


def describe(path: Path, with_spec: bool = False) -> dict[str, Any]:
    """Provenance, attributes, dataset shapes and the values of small datasets (at most
    :data:`INSPECT_MAX_VALUES` entries) of an artifact (for ``robustgait inspect``); the
    resolved spec under ``spec_json`` with ``with_spec``."""
    art = load(path)

    def walk(g: Group) -> dict[str, Any]:
        return {
            "attrs": {
                k: (v if isinstance(v, int | float | str | bool) else str(v))
                for k, v in g.attrs.items()
                if k != "spec_json"
            },
            "datasets": {
                name: {
                    "shape": list(np.shape(arr)),
                    "dtype": str(np.asarray(arr).dtype),
                    **({"units": g.units[name]} if name in g.units else {}),
                    **({"value": _value(arr)} if np.size(arr) <= INSPECT_MAX_VALUES else {}),
                }
                for name, arr in g.data.items()
            },
            "groups": {name: walk(sub) for name, sub in g.groups.items()},
        }

    out = walk(art.root)
    out["path"] = str(path)
    if with_spec:
        out["spec_json"] = art.attrs.get("spec_json", "")
    return out
