"""What a validation's trials read, frozen into its artifact: the laws exactly as applied,
the orbit's start, the seeds, the model and the environment.

A campaign artifact (``validate/<plant>-<scenario>-trials.h5``) and a single run's artifact
carry an ``inputs`` group beside their results, so that any of their trials can be run again
from the artifact alone (``robustgait replay``), after ``synth`` or ``run`` have overwritten
the folder's upstream files. A campaign artifact also holds its records (``records_json``,
the files of its record folder as one list)::

    inputs/
      attrs   plant, scenario, magnitude, model_path ('' for the spec's own), model_file,
              model_sha256, command, environment_json, spec_json (the resolved spec),
              controllers_json (their order)
              scenario_json (single runs: the resolved scenario)
      data    seeds, z0, model_mjcf (the MJCF text of a file outside any package; a package
              file is named by its path and hash)
      laws/<controller>/   every field of its RobustLaw (:func:`law_group`)

The environment (:func:`environment`) is what a replay compares first when a record differs:
the commit, the dependency versions, the BLAS kernel, the model.
"""

from __future__ import annotations

import ctypes
import json
import os
import platform
import re
import shlex
import sys
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from robustgait.artifacts import Group, dependency_versions, git_commit
from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, canonical_json
from robustgait.validation.campaign import Plan
from robustgait.validation.runner import TrialRecord

__all__ = [
    "TrialInputs",
    "environment",
    "inputs_group",
    "law_from_group",
    "law_group",
    "read_inputs",
    "read_records",
    "records_data",
    "text_of",
]

NONE_FIELDS = "none_fields_json"  # the law fields that are None
TUPLE_FIELDS = "tuple_fields_json"  # the law fields stored as arrays that are tuples
NETWORK = "rmpc"


def text_of(v: Any) -> str:
    """A stored string attribute as text (h5py may give bytes)."""
    return v.decode() if isinstance(v, bytes | np.bytes_) else str(v)


def law_group(law: RobustLaw) -> Group:
    """Every field of ``law`` (arrays as datasets, scalars as attributes, the vertex network
    as a subgroup): :func:`law_from_group` gives back a law of the same :meth:`digest`."""
    g = Group(attrs={"digest": law.digest()})
    none, tuples = [], []
    for f in fields(law):
        v = getattr(law, f.name)
        if v is None:
            none.append(f.name)
        elif isinstance(v, np.ndarray):
            g.data[f.name] = v
        elif isinstance(v, tuple):
            tuples.append(f.name)
            g.data[f.name] = np.asarray(v, dtype=float)
        elif f.name == NETWORK:
            net = Group(attrs={"p": v.p, "layers": len(v.weights)})
            for i, (W, b) in enumerate(zip(v.weights, v.biases, strict=True)):
                net.data[f"W{i}"], net.data[f"b{i}"] = W, b
            net.data.update(d_max=v.d_max, obs_scale=v.obs_scale, x_star=v.x_star)
            g.groups[NETWORK] = net
        else:
            g.attrs[f.name] = v
    g.attrs[NONE_FIELDS], g.attrs[TUPLE_FIELDS] = json.dumps(none), json.dumps(tuples)
    return g


def law_from_group(g: Group, check: bool = True) -> RobustLaw:
    """The law :func:`law_group` stored (``check``: ValueError when its digest no longer
    matches)."""
    from robustgait.control.vertex_policy import VertexNetwork

    none, tuples = json.loads(g.attrs[NONE_FIELDS]), json.loads(g.attrs[TUPLE_FIELDS])
    kw: dict[str, Any] = {}
    for f in fields(RobustLaw):
        if f.name in none:
            kw[f.name] = None
        elif f.name == NETWORK and NETWORK in g.groups:
            n = g.groups[NETWORK]
            layers = int(n.attrs["layers"])
            kw[f.name] = VertexNetwork(
                tuple(n.data[f"W{i}"] for i in range(layers)),
                tuple(n.data[f"b{i}"] for i in range(layers)),
                n.data["d_max"], n.data["obs_scale"], n.data["x_star"], int(n.attrs["p"]),
            )  # fmt: skip
        elif f.name in tuples:
            kw[f.name] = tuple(float(x) for x in g.data[f.name])
        elif f.name in g.data:
            kw[f.name] = g.data[f.name]
        elif f.name in g.attrs:
            v = g.attrs[f.name]
            kw[f.name] = text_of(v) if isinstance(v, bytes | np.bytes_) else v
    law = RobustLaw(**kw)
    if check and law.digest() != g.attrs["digest"]:
        raise ValueError(f"the stored law '{law.name}' does not read back to its digest")
    return law


def blas_kernel() -> str:
    """The core OpenBLAS picked at run time (``OPENBLAS_CORETYPE`` forces it), or what numpy
    was built with when that cannot be asked."""
    maps = Path("/proc/self/maps")
    libs = re.findall(r"(/\S*openblas\S*\.so\S*)", maps.read_text()) if maps.exists() else []
    for lib in sorted(set(libs)):
        handle = ctypes.CDLL(lib)
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                     "openblas_get_corename64_", "openblas_get_corename"):  # fmt: skip
            fn = getattr(handle, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return f"OpenBLAS {fn().decode()}"
    return str(np.show_config(mode="dicts")["Build Dependencies"]["blas"].get("name", "unknown"))


def environment() -> dict[str, Any]:
    """What decides a trial's numbers besides its inputs: the commit, the dependency
    versions, the BLAS kernel, Python and the machine."""
    return {
        "commit": git_commit(),
        "dependency_versions": dependency_versions(),
        "blas_kernel": blas_kernel(),
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }


def command_line() -> str:
    """The command this process runs, as a user would type it."""
    return shlex.join(["robustgait", *sys.argv[1:]])


def _package_file(path: str) -> bool:
    """Whether the MJCF lies inside an installed package (named by path and hash only)."""
    return "site-packages" in Path(path).parts or "dist-packages" in Path(path).parts


def inputs_group(
    spec: GaitSpec,
    plant: str,
    scenario: str,
    laws: dict[str, RobustLaw],
    z0: np.ndarray,
    seeds: list[int],
    magnitude: float,
    model_attrs: dict[str, str],
    model_path: str | None,
    scenario_json: str = "",
    command: str = "",
) -> Group:
    """The ``inputs`` group (module text). ``model_attrs``: ``model_path`` (the file read) and
    ``model_sha256`` (:func:`robustgait.validation.robot.model_provenance`); ``model_path``
    the ``--model`` override (None: the spec's own); ``command`` the command line as typed
    (default: this process's arguments)."""
    file = model_attrs.get("model_path", "")
    g = Group(
        attrs={
            "plant": plant,
            "scenario": scenario,
            "magnitude": float(magnitude),
            "model_path": model_path or "",
            "model_file": file,
            "model_sha256": model_attrs.get("model_sha256", ""),
            "command": command or command_line(),
            "environment_json": json.dumps(environment(), sort_keys=True),
            "spec_json": canonical_json(spec),
            "scenario_json": scenario_json,
            "controllers_json": json.dumps(list(laws)),
        },
        data={"seeds": np.asarray(seeds, dtype=np.int64), "z0": np.asarray(z0)},
    )
    if file and Path(file).is_file() and not _package_file(file):
        g.data["model_mjcf"] = np.bytes_(Path(file).read_bytes())
    g.groups["laws"] = Group(groups={c: law_group(law) for c, law in laws.items()})
    return g


@dataclass(frozen=True)
class TrialInputs:
    """The ``inputs`` group read back (:func:`read_inputs`): the campaign's plan (a single
    run's: its one seed, no magnitude) and what else the trials read."""

    plan: Plan  # spec, plant, scenario, the laws as applied, z0, seeds, magnitude, --model
    model_file: str
    model_sha256: str
    model_mjcf: bytes | None
    command: str
    environment: dict[str, Any]
    scenario_json: str = ""


def read_inputs(g: Group) -> TrialInputs:
    """:class:`TrialInputs` of an artifact's ``inputs`` group (KeyError or ValueError when it
    is not one)."""
    a = g.attrs
    stored = g.groups["laws"].groups
    laws = {c: law_from_group(stored[c]) for c in json.loads(text_of(a["controllers_json"]))}
    mjcf = g.data.get("model_mjcf")
    plan = Plan(
        spec=GaitSpec.model_validate(json.loads(text_of(a["spec_json"]))),
        plant=text_of(a["plant"]),
        scenario_name=text_of(a["scenario"]),
        laws=laws,
        z0=np.asarray(g.data["z0"]),
        seeds=[int(s) for s in g.data["seeds"]],
        magnitude=float(a["magnitude"]),
        model_path=text_of(a["model_path"]) or None,
    )
    return TrialInputs(
        plan=plan,
        model_file=text_of(a["model_file"]),
        model_sha256=text_of(a["model_sha256"]),
        model_mjcf=None if mjcf is None else bytes(mjcf),
        command=text_of(a["command"]),
        environment=json.loads(text_of(a["environment_json"])),
        scenario_json=text_of(a.get("scenario_json", "")),
    )


RECORDS = "records_json"  # a campaign artifact's records (one JSON list, as stored)


def records_data(records: Iterable[TrialRecord]) -> np.bytes_:
    """Every record of a campaign artifact, in (controller, seed) order, as one dataset."""
    recs = sorted(records, key=lambda r: r.key)
    return np.bytes_(json.dumps([json.loads(r.to_json()) for r in recs], allow_nan=True))


def read_records(data: Any) -> dict[tuple[str, int], TrialRecord]:
    """The records :func:`records_data` stored, keyed (controller, seed)."""
    out = {}
    for d in json.loads(text_of(data)):
        rec = TrialRecord(**d)
        out[rec.key] = rec
    return out
